//! The scenario's kills of peer processes, as the conductor schedules them.

use teleswarm_proto::{PeerId, SimTime};

/// A scheduled kill of a peer process, on the physics grid.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Kill {
    pub at: SimTime,
    pub peer: PeerId,
    /// The fault as the scenario states it (for events.csv).
    pub what: String,
}

impl Kill {
    /// The scenario's kills of peers other than netem, each on the first physics instant at or
    /// after its time, in time order.
    pub fn of_scenario(scenario: &teleswarm_config::Scenario) -> Vec<Kill> {
        let h = scenario.physics_step().as_nanos();
        let mut kills: Vec<Kill> = scenario
            .faults
            .iter()
            .filter_map(|f| match f {
                teleswarm_config::Fault::Kill { peer, at_s } => {
                    let peer: PeerId = peer.parse().ok()?;
                    let at = SimTime::from_nanos(SimTime::from_secs_f64(*at_s).as_nanos().div_ceil(h) * h);
                    (peer != PeerId::Netem).then(|| Kill { at, peer, what: f.describe() })
                }
                _ => None,
            })
            .collect();
        kills.sort();
        kills
    }
}
