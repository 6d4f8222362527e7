//! What the plots and the recording compute from the traces: the swarm's figures at every trace
//! instant (formation error, closest pair, clearance, links in use), and which UAV -> UAV links
//! were in force when (from the leader's `topology_epoch` events).

use crate::clearance::clearance;
use crate::run_data::{Event, RunData, Trace};
use anyhow::Result;

/// The swarm at each trace instant `t[k]`, over the UAVs whose trace reaches that row (a killed
/// UAV's trace ends at its kill, and it is out of every figure from then on, as in summary.json).
pub struct SwarmSeries {
    pub t: Vec<f64>,
    /// RMS over the pairs alive of |q_i - q_j| - |d_ij|, m (`NaN` with fewer than two UAVs).
    pub formation_error_m: Vec<f64>,
    /// min over the pairs alive of |q_i - q_j|, m.
    pub min_distance_m: Vec<f64>,
    /// min over the UAVs alive of the clearance to the nearest obstacle, m (`NaN` without obstacles).
    pub min_clearance_m: Vec<f64>,
    /// Directed UAV -> UAV links in use: the traces' `links_out`, summed.
    pub links_in_use: Vec<f64>,
}

/// Positions of every UAV, `None` once its trace has ended.
pub struct Positions {
    pub ids: Vec<u16>,
    /// `at[k][i]`: UAV `ids[i]` at row k.
    pub at: Vec<Vec<Option<[f64; 3]>>>,
    pub t: Vec<f64>,
}

impl Positions {
    /// The UAVs' positions by row; the time base is the longest UAV trace.
    pub fn of(run: &RunData) -> Result<Positions> {
        let uavs = run.uavs();
        let longest: Option<&Trace> = uavs.iter().map(|(_, t)| *t).max_by_key(|t| t.len());
        let t = longest.map(|tr| tr.t.clone()).unwrap_or_default();
        let mut cols = Vec::new();
        for (_, tr) in &uavs {
            cols.push([tr.col("x")?, tr.col("y")?, tr.col("z")?]);
        }
        let at = (0..t.len())
            .map(|k| cols.iter().map(|c| (k < c[0].len()).then(|| [c[0][k], c[1][k], c[2][k]])).collect())
            .collect();
        Ok(Positions { ids: uavs.iter().map(|(id, _)| *id).collect(), at, t })
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl SwarmSeries {
    pub fn of(run: &RunData) -> Result<SwarmSeries> {
        let pos = Positions::of(run)?;
        let s = &run.scenario;
        let links: Vec<&[f64]> = run.uavs().iter().map(|(_, tr)| tr.col("links_out")).collect::<Result<_>>()?;
        let n = pos.ids.len();
        let mut out = SwarmSeries {
            t: pos.t.clone(),
            formation_error_m: Vec::new(),
            min_distance_m: Vec::new(),
            min_clearance_m: Vec::new(),
            links_in_use: Vec::new(),
        };
        for (k, row) in pos.at.iter().enumerate() {
            let (mut sq, mut pairs, mut closest) = (0.0, 0u32, f64::NAN);
            for i in 0..n {
                for j in i + 1..n {
                    let (Some(a), Some(b)) = (row[i], row[j]) else { continue };
                    let d = dist(a, b);
                    sq += (d - s.desired_distance(pos.ids[i], pos.ids[j])).powi(2);
                    pairs += 1;
                    closest = if closest.is_nan() { d } else { closest.min(d) };
                }
            }
            out.formation_error_m.push(if pairs == 0 { f64::NAN } else { (sq / pairs as f64).sqrt() });
            out.min_distance_m.push(closest);
            let c = row.iter().flatten().map(|p| clearance(&s.obstacles.list, *p)).fold(f64::INFINITY, f64::min);
            out.min_clearance_m.push(if c.is_finite() { c } else { f64::NAN });
            out.links_in_use.push(links.iter().filter_map(|l| l.get(k)).sum());
        }
        Ok(out)
    }
}

/// A UAV -> UAV link: `listener` hears `source`.
pub type Arc = (u16, u16);

/// The directed UAV links in force over time: every pair before the first committed epoch
/// (the bootstrap and `full`), then each `topology_epoch`'s `arcs` from its `switch_at_s` on.
pub struct LinkTimeline {
    /// (from, arcs), in time order; the first entry starts at 0.
    pub epochs: Vec<(f64, Vec<Arc>)>,
}

/// Parses an event's `arcs=` list (`2<1 3<1 ...`, everything to the end of the detail).
fn arcs_of(e: &Event) -> Vec<Arc> {
    let Some(at) = e.detail.find("arcs=") else { return Vec::new() };
    let id = |s: &str| s.trim().trim_start_matches("uav").parse::<u16>().ok();
    e.detail[at + 5..]
        .split_whitespace()
        .filter_map(|a| a.split_once('<').and_then(|(l, s)| Some((id(l)?, id(s)?))))
        .collect()
}

impl LinkTimeline {
    pub fn of(run: &RunData) -> LinkTimeline {
        let ids = run.scenario.uav_ids();
        let all: Vec<Arc> =
            ids.iter().flat_map(|&l| ids.iter().filter(move |&&s| s != l).map(move |&s| (l, s))).collect();
        let mut epochs = vec![(0.0, all)];
        let mut committed: Vec<(f64, Vec<Arc>)> = run
            .events
            .iter()
            .filter(|e| e.kind == "topology_epoch")
            .map(|e| (e.field("switch_at_s").and_then(|v| v.parse().ok()).unwrap_or(e.t), arcs_of(e)))
            .collect();
        committed.sort_by(|a, b| a.0.total_cmp(&b.0));
        epochs.extend(committed);
        LinkTimeline { epochs }
    }

    /// The arcs in force at `t`.
    pub fn at(&self, t: f64) -> &[Arc] {
        let i = self.epochs.partition_point(|(from, _)| *from <= t).saturating_sub(1);
        &self.epochs[i].1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arcs_are_read_from_the_epoch_event() {
        let e = Event {
            t: 1.0,
            source: "uav1".into(),
            kind: "topology_epoch".into(),
            detail: "epoch=1 reason=initial links=3 weight_m=2.000 agreement_s=0.1 switch_at_s=1.5 arcs=2<1 3<1 3<2"
                .into(),
        };
        assert_eq!(arcs_of(&e), [(2, 1), (3, 1), (3, 2)]);
        let tl = LinkTimeline { epochs: vec![(0.0, vec![(1, 2), (2, 1)]), (1.5, arcs_of(&e))] };
        assert_eq!(tl.at(1.49), [(1, 2), (2, 1)]);
        assert_eq!(tl.at(1.5).len(), 3);
    }
}
