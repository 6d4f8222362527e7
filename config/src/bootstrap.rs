//! The bootstrap graph: what the UAVs hear before the first negotiated graph is committed.
//!
//! Every UAV computes it alone, from the scenario's initial positions, so it needs no message.
//! With `negotiation.bootstrap = "nearest"` (the default) each UAV hears its
//! `negotiation.bootstrap_neighbours` nearest UAVs (distance, then id, breaking ties) and is
//! heard by them: the graph is the symmetric closure of the k-nearest-neighbour relation, with at
//! most 2 k N arcs, so its traffic grows linearly in N. When k >= N - 1 (the paper's 5 UAVs
//! under the default k = 6) it is the complete graph. `"full"` is always the complete graph,
//! N (N - 1) arcs.
//!
//! The nearest graph is not guaranteed to be rigid: it is flown only until the first commit
//! (`negotiation.switch_delay_s` after t = 0 on healthy links), while the UAVs hold their
//! initial positions, and the distance law then steers only by the pairs it holds.

use crate::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use teleswarm_proto::Arc;

/// Which graph the UAVs fly before the first commit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Bootstrap {
    /// Each UAV hears its k nearest and is heard by them (`bootstrap_neighbours` = k).
    #[default]
    Nearest,
    /// Every UAV hears every other.
    Full,
}

/// The arcs of the bootstrap graph (epoch 0) of `s`: `listener` hears `source`.
pub fn bootstrap_arcs(s: &Scenario) -> BTreeSet<Arc> {
    let k = match s.negotiation.bootstrap {
        Bootstrap::Full => usize::MAX,
        Bootstrap::Nearest => s.negotiation.bootstrap_neighbours as usize,
    };
    let mut uavs: Vec<(u16, [f64; 3])> = s.uavs.iter().map(|u| (u.id, u.initial_position_m)).collect();
    uavs.sort_by_key(|u| u.0);
    let mut arcs = BTreeSet::new();
    for &(l, at) in &uavs {
        let mut others: Vec<(f64, u16)> =
            uavs.iter().filter(|u| u.0 != l).map(|&(s, p)| (squared_distance(at, p), s)).collect();
        others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(_, s) in others.iter().take(k) {
            arcs.insert(Arc { listener: l, source: s });
            arcs.insert(Arc { listener: s, source: l });
        }
    }
    arcs
}

fn squared_distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]) * (a[i] - b[i])).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::UavSpec;

    fn line(n: u16, k: u32) -> Scenario {
        let mut s = crate::default_scenario();
        s.uavs = (1..=n)
            .map(|id| UavSpec { id, initial_position_m: [3.0 * id as f64, 0.0, 0.0], initial_yaw_rad: 0.0 })
            .collect();
        s.negotiation.bootstrap_neighbours = k;
        s
    }

    /// Brute force: the symmetric closure of "one of my k nearest", ties by id.
    fn brute(s: &Scenario, k: usize) -> BTreeSet<(u16, u16)> {
        let mut pairs = BTreeSet::new();
        for a in &s.uavs {
            for b in &s.uavs {
                if a.id == b.id {
                    continue;
                }
                let d = squared_distance(a.initial_position_m, b.initial_position_m);
                let closer = s
                    .uavs
                    .iter()
                    .filter(|c| c.id != a.id)
                    .filter(|c| {
                        let dc = squared_distance(a.initial_position_m, c.initial_position_m);
                        dc < d || (dc == d && c.id < b.id)
                    })
                    .count();
                if closer < k {
                    pairs.insert((a.id, b.id));
                    pairs.insert((b.id, a.id));
                }
            }
        }
        pairs
    }

    #[test]
    fn the_paper_swarm_boots_on_the_complete_graph() {
        let s = crate::default_scenario();
        assert_eq!(s.negotiation.bootstrap, Bootstrap::Nearest);
        assert_eq!(bootstrap_arcs(&s).len(), 5 * 4);
    }

    #[test]
    fn nearest_is_the_symmetric_k_nearest_graph() {
        // On a line 3 m apart, with k = 2: i hears i-2..i+2 where they exist, ties by id.
        let s = line(12, 2);
        let got: BTreeSet<(u16, u16)> = bootstrap_arcs(&s).iter().map(|a| (a.listener, a.source)).collect();
        assert_eq!(got, brute(&s, 2));
        assert!(got.contains(&(1, 3)) && got.contains(&(3, 1)) && !got.contains(&(1, 4)));
        // A random cloud, every k.
        let mut s = crate::default_scenario();
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 40.0
        };
        s.uavs = (1..=30)
            .map(|id| UavSpec { id, initial_position_m: [next(), next(), next()], initial_yaw_rad: 0.0 })
            .collect();
        for k in 1..=8 {
            s.negotiation.bootstrap_neighbours = k as u32;
            let got: BTreeSet<(u16, u16)> = bootstrap_arcs(&s).iter().map(|a| (a.listener, a.source)).collect();
            assert_eq!(got, brute(&s, k), "k = {k}");
            assert!(got.len() <= 2 * k * 30, "at most 2 k N arcs");
        }
    }

    #[test]
    fn full_is_complete_whatever_k() {
        let mut s = line(12, 1);
        s.negotiation.bootstrap = Bootstrap::Full;
        assert_eq!(bootstrap_arcs(&s).len(), 12 * 11);
        s.negotiation.bootstrap = Bootstrap::Nearest;
        s.negotiation.bootstrap_neighbours = 11;
        assert_eq!(bootstrap_arcs(&s).len(), 12 * 11);
    }
}
