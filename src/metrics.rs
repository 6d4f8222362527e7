//! Ground-truth measurements of a run, fed with every peer's observation at the control rate.
//! Definitions are documented in docs/summary.md.

use anyhow::Result;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use teleswarm_agents::obstacles::ObstacleWorld;
use teleswarm_config::Scenario;
use teleswarm_proto::{EnergyLedger, Observation, PeerEvent, PeerId, SimTime};

/// A figure, or why it cannot be computed (it is then `null` in summary.json, with the reason).
pub type Figure<T> = Result<T, String>;

const NO_OBSTACLES: &str = "the scenario has no obstacles";

pub struct MetricsRecorder {
    ids: Vec<u16>,
    /// (index i, index j, desired distance |d_ij|) for every pair i < j of the template.
    pairs: Vec<(usize, usize, f64)>,
    world: ObstacleWorld,
    obstacle_names: Vec<String>,
    /// The farthest point of each obstacle along the pass axis.
    obstacle_extent: Vec<f64>,
    pass_axis: Vector3<f64>,
    hover_start: SimTime,
    /// The run's end (`duration_s`).
    end: SimTime,
    /// The end of the operator's script (its last waypoint), or of the run if that comes first.
    script_end: SimTime,
    positions: Vec<Vector3<f64>>,
    /// The obstacle clearance at each of `positions`, computed once per sample.
    clearances: Vec<f64>,
    /// The index in `ids` of each UAV id (`usize::MAX`: no such UAV), so a sample finds its UAV at once.
    index_of_id: Vec<usize>,
    sq_err_sum: f64,
    sq_err_n: u64,
    min_pair: f64,
    min_clearance: f64,
    leader_velocity: Vec<Vector3<f64>>,
    commanded_velocity: Vec<Vector3<f64>>,
    max_feedback_force: f64,
    /// passed[uav][obstacle]: when the UAV first got beyond the obstacle.
    passed_at: Vec<Vec<Option<SimTime>>>,
    events: Vec<PeerEvent>,
    /// Every peer's newest radio ledger (a ledger only grows: the newest is the run's account so far).
    energy: BTreeMap<PeerId, EnergyLedger>,
    /// UAVs killed by a fault, with when: out of every figure from then on.
    gone: Vec<Option<SimTime>>,
    /// Per metrics sample: (time, formation error of the UAVs alive, their minimum clearance,
    /// the radio energy of every peer so far). Per-fault figures are computed from it.
    series: Vec<Sample>,
}

/// The formation from the end of gathering to the end of the operator's script.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightFormation {
    pub rms_error_m: f64,
    pub peak_error_m: f64,
}

/// One metrics sample of the swarm as a whole.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub t: SimTime,
    /// RMS over the pairs alive of |q_i - q_j| - |d_ij|, m (0 without any).
    pub formation_error_m: f64,
    /// How many pairs of live UAVs that is.
    pub pairs: u32,
    pub min_clearance_m: f64,
    pub energy_j: f64,
}

impl MetricsRecorder {
    pub fn new(s: &Scenario) -> Result<Self> {
        let ids = s.uav_ids();
        let n = ids.len();
        let mut pairs = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                pairs.push((a, b, s.desired_distance(ids[a], ids[b])));
            }
        }
        let world = ObstacleWorld::new(&s.obstacles)?;
        let pass_axis = Vector3::from(s.metrics.pass_axis).normalize();
        let obstacle_extent = (0..world.len()).map(|o| world.farthest_extent_along(o, &pass_axis)).collect::<Vec<_>>();
        let obstacle_names = s.obstacles.list.iter().map(|o| o.name.clone()).collect();
        let n_obs = obstacle_extent.len();
        let unreported = if world.is_empty() { f64::INFINITY } else { world.clearance(&Vector3::zeros()) };
        Ok(MetricsRecorder {
            pairs,
            world,
            obstacle_names,
            obstacle_extent,
            pass_axis,
            hover_start: SimTime::from_secs_f64(s.duration_s - s.metrics.final_hover_s),
            end: SimTime::from_secs_f64(s.duration_s),
            script_end: SimTime::from_secs_f64(
                s.operator.script.waypoints.last().map_or(0.0, |w| w.t_s).clamp(0.0, s.duration_s),
            ),
            positions: vec![Vector3::zeros(); n],
            clearances: vec![unreported; n],
            index_of_id: index_of_id(&ids),
            sq_err_sum: 0.0,
            sq_err_n: 0,
            min_pair: f64::INFINITY,
            min_clearance: f64::INFINITY,
            leader_velocity: Vec::new(),
            commanded_velocity: Vec::new(),
            max_feedback_force: 0.0,
            passed_at: vec![vec![None; n_obs]; n],
            events: Vec::new(),
            energy: BTreeMap::new(),
            gone: vec![None; n],
            series: Vec::new(),
            ids,
        })
    }

    /// `peer` was killed at `at`: its later observations are ignored, and the pairs it is in leave
    /// the formation figures (the others keep their places in the template).
    pub fn lose(&mut self, peer: PeerId, at: SimTime) {
        if let PeerId::Uav(id) = peer
            && let Some(i) = self.ids.iter().position(|&x| x == id)
        {
            self.gone[i].get_or_insert(at);
        }
    }

    fn alive(&self, i: usize, now: SimTime) -> bool {
        self.gone[i].is_none_or(|at| now < at)
    }

    /// The swarm-wide samples, in time order.
    pub fn series(&self) -> &[Sample] {
        &self.series
    }

    pub fn record(&mut self, now: SimTime, observations: impl Iterator<Item = Observation>) {
        for o in observations {
            let peer = o.peer();
            match o {
                Observation::Uav { id, position_m, velocity_m_s, commanded_velocity_m_s, energy } => {
                    let Some(&i) = self.index_of_id.get(id as usize).filter(|&&i| i != usize::MAX) else { continue };
                    if !self.alive(i, now) {
                        continue;
                    }
                    self.energy.insert(peer, energy);
                    let p = Vector3::from(position_m);
                    self.positions[i] = p;
                    if let Some(c) = commanded_velocity_m_s {
                        self.leader_velocity.push(Vector3::from(velocity_m_s));
                        self.commanded_velocity.push(Vector3::from(c));
                    }
                    if !self.world.is_empty() {
                        self.clearances[i] = self.world.clearance(&p);
                        self.min_clearance = self.min_clearance.min(self.clearances[i]);
                    }
                    let along = p.dot(&self.pass_axis);
                    for (k, extent) in self.obstacle_extent.iter().enumerate() {
                        if self.passed_at[i][k].is_none() && along > *extent {
                            self.passed_at[i][k] = Some(now);
                            self.events.push(PeerEvent {
                                time: now,
                                kind: "passed_obstacle".to_string(),
                                detail: format!("uav{id} beyond {}", self.obstacle_names[k]),
                            });
                        }
                    }
                }
                Observation::Operator { feedback_force_n, energy, .. } => {
                    self.energy.insert(peer, energy);
                    self.max_feedback_force = self.max_feedback_force.max(Vector3::from(feedback_force_n).norm());
                }
            }
        }
        let (sq, n) = self.record_pairs(now);
        let clearance = if self.world.is_empty() {
            f64::INFINITY
        } else {
            (0..self.ids.len())
                .filter(|&i| self.alive(i, now))
                .map(|i| self.clearances[i])
                .fold(f64::INFINITY, f64::min)
        };
        self.series.push(Sample {
            t: now,
            formation_error_m: (sq / n.max(1) as f64).sqrt(),
            pairs: n,
            min_clearance_m: clearance,
            energy_j: self.energy.values().map(|l| l.total_joules()).sum(),
        });
    }

    /// Over the pairs of live UAVs, in template order: the sum of (|q_i - q_j| - |d_ij|)^2 and
    /// the count, with the least distance and, in the final hover, the run's sums updated. The
    /// checks that hold for the whole sample (nobody lost yet, the hover begun) are made once,
    /// not per pair (1,225 pairs at 50 UAVs, 200 samples a second).
    fn record_pairs(&mut self, now: SimTime) -> (f64, u32) {
        let everyone = self.gone.iter().all(Option::is_none);
        let hover = now >= self.hover_start;
        let (mut sq, mut n) = (0.0, 0u32);
        let (mut min_pair, mut hover_sq) = (self.min_pair, self.sq_err_sum);
        for &(a, b, d) in &self.pairs {
            if !everyone && (!self.alive(a, now) || !self.alive(b, now)) {
                continue;
            }
            let dist = (self.positions[a] - self.positions[b]).norm();
            min_pair = min_pair.min(dist);
            let e2 = (dist - d).powi(2);
            sq += e2;
            n += 1;
            if hover {
                hover_sq += e2;
            }
        }
        self.min_pair = min_pair;
        self.sq_err_sum = hover_sq;
        if hover {
            self.sq_err_n += n as u64;
        }
        (sq, n)
    }

    pub fn take_events(&mut self) -> Vec<PeerEvent> {
        std::mem::take(&mut self.events)
    }

    /// RMS of |q_i - q_j| - |d_ij| over every template pair and every sample of the final hover;
    /// the reason instead when no pair of live UAVs was sampled in it.
    pub fn formation_rms_error_m(&self) -> Figure<f64> {
        if self.sq_err_n == 0 {
            return Err(format!(
                "no pair of live UAVs was sampled in the final hover (the last metrics.final_hover_s = {:.3} s)",
                (self.end - self.hover_start).as_secs_f64()
            ));
        }
        Ok((self.sq_err_sum / self.sq_err_n as f64).sqrt())
    }

    /// The end of gathering: the first sample whose formation error is under 0.1 m (the figure
    /// faults recover to).
    pub fn formation_gathered_at(&self) -> Figure<SimTime> {
        self.series
            .iter()
            .find(|x| x.pairs > 0 && x.formation_error_m < crate::fault_report::RECOVERED_BELOW_M)
            .map(|x| x.t)
            .ok_or_else(|| "the formation never gathered (formation error under 0.1 m)".into())
    }

    /// The formation in flight, from the end of gathering to the end of the operator's script:
    /// the RMS of |q_i - q_j| - |d_ij| over every pair of live UAVs and every sample of that
    /// window (as `formation_rms_error_m` over the final hover), and the peak of the per-sample RMS.
    pub fn flight_formation(&self) -> Figure<FlightFormation> {
        let (gathered, end) = (self.formation_gathered_at()?, self.script_end);
        let window = self.series.iter().filter(|x| x.pairs > 0 && x.t >= gathered && x.t <= end);
        let (mut sq, mut n, mut peak) = (0.0, 0u64, 0.0f64);
        for x in window {
            sq += x.formation_error_m.powi(2) * x.pairs as f64;
            n += x.pairs as u64;
            peak = peak.max(x.formation_error_m);
        }
        if n == 0 {
            return Err(format!(
                "the formation gathered at {:.3} s, after the operator's script ended at {:.3} s",
                gathered.as_secs_f64(),
                end.as_secs_f64()
            ));
        }
        Ok(FlightFormation { rms_error_m: (sq / n as f64).sqrt(), peak_error_m: peak })
    }

    pub fn min_inter_uav_distance_m(&self) -> Figure<f64> {
        if self.min_pair.is_finite() { Ok(self.min_pair) } else { Err("no pair of live UAVs was ever sampled".into()) }
    }

    /// The smallest clearance of any live UAV to any obstacle (negative: inside one).
    pub fn min_obstacle_clearance_m(&self) -> Figure<f64> {
        if self.world.is_empty() {
            Err(NO_OBSTACLES.into())
        } else if self.min_clearance.is_finite() {
            Ok(self.min_clearance)
        } else {
            Err("no UAV was ever sampled".into())
        }
    }

    /// Zero-lag normalised cross-correlation (Pearson, pooled over x, y, z) of the leader's velocity
    /// with the commanded velocity it received, r_s = k_n q_m(t - T_m1); the reason instead when
    /// it is undefined (fewer than two samples, or a velocity that never varied).
    pub fn leader_velocity_tracking_corr(&self) -> Figure<f64> {
        if self.leader_velocity.len() < 2 {
            return Err(format!("the leader was sampled {} times; a correlation needs 2", self.leader_velocity.len()));
        }
        let n = self.leader_velocity.len() as f64;
        let mv = self.leader_velocity.iter().sum::<Vector3<f64>>() / n;
        let mc = self.commanded_velocity.iter().sum::<Vector3<f64>>() / n;
        let (mut num, mut sv, mut sc) = (0.0, 0.0, 0.0);
        for (v, c) in self.leader_velocity.iter().zip(&self.commanded_velocity) {
            let (dv, dc) = (v - mv, c - mc);
            num += dv.dot(&dc);
            sv += dv.norm_squared();
            sc += dc.norm_squared();
        }
        match (sc > 0.0, sv > 0.0) {
            (true, true) => Ok(num / (sv * sc).sqrt()),
            (false, _) => Err("the commanded velocity never varied (did the run end before the script moved?)".into()),
            (true, false) => Err("the leader's velocity never varied".into()),
        }
    }

    pub fn max_feedback_force_n(&self) -> f64 {
        self.max_feedback_force
    }

    /// Whether every UAV got beyond every obstacle along the pass axis: `Ok(true)` only when
    /// every UAV of the scenario ends beyond them (a UAV killed after passing counts as
    /// passed) and none ever went inside one. `Ok(false)` when a live UAV ends short of one or a
    /// clearance went negative; the reason instead when there are no obstacles, or when UAVs
    /// were killed before passing (the survivors' own verdict is in the reason).
    pub fn passed_obstacles(&self) -> (Figure<bool>, Option<String>) {
        if self.world.is_empty() {
            return (Err(NO_OBSTACLES.into()), None);
        }
        if self.min_clearance < 0.0 {
            let why = format!("a UAV went inside an obstacle (clearance {:.3} m)", self.min_clearance);
            return (Ok(false), Some(why));
        }
        let beyond = |p: &Vector3<f64>| self.obstacle_extent.iter().all(|e| p.dot(&self.pass_axis) > *e);
        let survivors: Vec<usize> = (0..self.ids.len()).filter(|&i| self.gone[i].is_none()).collect();
        if survivors.iter().any(|&i| !beyond(&self.positions[i])) {
            return (Ok(false), None);
        }
        let short: Vec<String> = (0..self.ids.len())
            .filter(|&i| self.gone[i].is_some() && self.passed_at[i].iter().any(Option::is_none))
            .map(|i| format!("uav{}", self.ids[i]))
            .collect();
        match (short.is_empty(), survivors.is_empty()) {
            (true, _) => (Ok(true), None),
            (false, true) => (Err(format!("every UAV was killed, {} before passing", short.join(", "))), None),
            (false, false) => (
                Err(format!(
                    "{} killed before passing every obstacle; the {} survivors passed",
                    short.join(", "),
                    survivors.len()
                )),
                None,
            ),
        }
    }

    pub fn final_positions(&self) -> impl Iterator<Item = (u16, Vector3<f64>)> + '_ {
        self.ids.iter().copied().zip(self.positions.iter().copied())
    }

    /// Every peer's radio ledger at its last observation.
    pub fn energy(&self) -> &BTreeMap<PeerId, EnergyLedger> {
        &self.energy
    }

    /// The time at which the last surviving UAV got beyond the last obstacle, if every survivor
    /// did; `None` without obstacles or survivors.
    pub fn time_all_passed(&self) -> Option<SimTime> {
        if self.world.is_empty() || self.gone.iter().all(Option::is_some) {
            return None;
        }
        self.passed_at
            .iter()
            .zip(&self.gone)
            .filter(|(_, g)| g.is_none())
            .flat_map(|(p, _)| p)
            .try_fold(SimTime::ZERO, |acc, t| t.map(|t| acc.max(t)))
    }
}

/// `index[id]` = the position of `id` in `ids`, `usize::MAX` for an id not in the run.
fn index_of_id(ids: &[u16]) -> Vec<usize> {
    let mut index = vec![usize::MAX; ids.iter().max().map_or(0, |&m| m as usize + 1)];
    for (i, &id) in ids.iter().enumerate() {
        index[id as usize] = i;
    }
    index
}
