//! What a run costs, from the scenario alone: the envelopes per simulated second on the most
//! links it can fly at once, the physics steps, and an estimate of its wall time in process, for
//! `check`'s cost lines (docs/scenario.md, "Limits").

use teleswarm_config::{Scenario, TopologyMode};

/// Above this many envelopes over a run, `check` warns: about 28 times the default scenario's
/// 0.72 million (docs/scenario.md, "Limits"; its wall time is in README.md).
pub const COST_WARN_ENVELOPES: f64 = 2e7;

/// Wall time per envelope of an in-process run of a generated grid of 50 UAVs (rows of 8, 2 m
/// apart, 4 s simulated), in microseconds: `timed s` x 1e6 / envelopes sent, the `us/env` column of
/// `teleswarm bench virtual`'s row `grid50 inproc lookahead` on the project's 2-core machine
/// (docs/performance.md, "Per-envelope cost"). Every cost of the run is charged to its
/// envelopes, physics included.
pub const INPROC_US_PER_ENVELOPE: f64 = 1.8;

/// What a run costs, from the number of UAVs and links alone: an upper bound, taking the most
/// links the run can fly at once for its whole duration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cost {
    pub uavs: usize,
    /// The most directed UAV -> UAV links flown at once: N (N - 1) with topology `full`; else the
    /// larger of the bootstrap graph's arcs (config's bootstrap.rs) and a minimally rigid graph's
    /// (3N - 6 edges, both ways for `min-weighted`, one way for `persistent`).
    pub links: usize,
    /// Envelopes per simulated second with that many links: links x control rate, plus the
    /// operator's commands, the leader's feedback and, when the topology is negotiated, every
    /// member's report to the leader (N - 1 per `negotiation.report_period_s`). A switch of graph
    /// adds a prepare, a vote and a commit per member, which this leaves out.
    pub envelopes_per_s: f64,
    /// Physics steps of the run (every peer takes each).
    pub steps: f64,
    /// Envelopes over the whole run at that rate.
    pub envelopes: f64,
}

impl Cost {
    pub fn of(s: &Scenario) -> Cost {
        let n = s.uavs.len();
        let t = &s.time;
        let rigid_edges = if n <= 3 { n * n.saturating_sub(1) / 2 } else { 3 * n - 6 };
        let bootstrap = || teleswarm_config::bootstrap_arcs(s).len();
        let links = match s.formation.topology {
            TopologyMode::Full => n * n.saturating_sub(1),
            TopologyMode::MinWeighted => bootstrap().max(2 * rigid_edges),
            TopologyMode::Persistent => bootstrap().max(rigid_edges),
        };
        let reports = match s.formation.topology {
            TopologyMode::Full => 0.0,
            _ => n.saturating_sub(1) as f64 / s.negotiation.report_period_s,
        };
        // `operator.feedback = "swarm-force"`: every UAV reports its environment force to the operator.
        let environment = match s.operator.feedback {
            teleswarm_config::Feedback::LeaderVelocity => 0.0,
            teleswarm_config::Feedback::SwarmForce => (n as u64 * s.operator.swarm_force.report_rate_hz as u64) as f64,
        };
        let envelopes_per_s = (links as f64) * t.control_rate_hz as f64
            + (t.command_rate_hz + t.feedback_rate_hz) as f64
            + reports
            + environment;
        Cost {
            uavs: n,
            links,
            envelopes_per_s,
            steps: (s.duration_s * 1000.0 / t.physics_step_ms as f64).ceil(),
            envelopes: envelopes_per_s * s.duration_s,
        }
    }

    /// The one-line count `check` prints.
    pub fn line(&self) -> String {
        format!(
            "cost: {} UAVs; with at most {} directed UAV links at once, {:.0} envelopes per simulated second; {:.0} physics steps x {} peers; {:.3e} envelopes in all (at most)",
            self.uavs,
            self.links,
            self.envelopes_per_s,
            self.steps,
            self.uavs + 2,
            self.envelopes
        )
    }

    /// In-process wall time at [`INPROC_US_PER_ENVELOPE`], s.
    pub fn estimated_inproc_wall_s(&self) -> f64 {
        self.envelopes * INPROC_US_PER_ENVELOPE * 1e-6
    }

    /// The estimated wall time line.
    pub fn estimate(&self) -> String {
        let per_sim_s = self.envelopes_per_s * INPROC_US_PER_ENVELOPE * 1e-6;
        format!(
            "estimated wall time in process: about {:.0} s ({:.2} s per simulated second) = the envelopes above x {INPROC_US_PER_ENVELOPE} us, the wall time per envelope `teleswarm bench virtual` measured for 50 UAVs in process on a 2-core machine (docs/performance.md); an estimate, not a bound: the cost per envelope moves with the machine, its load and the swarm's size (about 3 us at 200 UAVs and 6-8 us at 1,000 in `teleswarm bench scale`), and a run over Zenoh is slower",
            self.estimated_inproc_wall_s(),
            per_sim_s
        )
    }

    /// A warning when the run is large (over [`COST_WARN_ENVELOPES`]).
    pub fn warning(&self) -> Option<String> {
        (self.envelopes > COST_WARN_ENVELOPES).then(|| {
            format!(
                "warning: a large run: {:.3e} envelopes, over {COST_WARN_ENVELOPES:.0e} (the default scenario sends 7.2e5); expect about {:.0}x its wall time",
                self.envelopes,
                self.envelopes / 7.2e5
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleswarm_config::Bootstrap;

    #[test]
    fn the_cost_counts_the_most_links_the_run_can_fly_at_once() {
        let mut s = crate::bench::grid_scenario(50, 1.0);
        assert_eq!(s.formation.topology, TopologyMode::Persistent);
        let nearest = teleswarm_config::bootstrap_arcs(&s).len();
        // Each UAV hears at least its 6 nearest; the symmetric closure at most doubles that.
        assert!((6 * 50..=2 * 6 * 50).contains(&nearest), "{nearest}");
        let cost = Cost::of(&s);
        assert_eq!(cost.links, nearest);
        assert_eq!(cost.estimated_inproc_wall_s(), cost.envelopes * INPROC_US_PER_ENVELOPE * 1e-6);
        assert!(cost.estimate().contains("an estimate, not a bound"), "{}", cost.estimate());
        // The state on every link, the commands, the feedback, 49 members' reports at 1 Hz.
        assert_eq!(cost.envelopes_per_s, (nearest * 200 + 30 + 200 + 49) as f64);
        s.negotiation.bootstrap = Bootstrap::Full;
        assert_eq!(Cost::of(&s).links, 50 * 49);
        // A sparser bootstrap than the rigid graph: the rigid graph bounds it.
        s.negotiation.bootstrap = Bootstrap::Nearest;
        s.negotiation.bootstrap_neighbours = 1;
        assert!(teleswarm_config::bootstrap_arcs(&s).len() < 3 * 50 - 6);
        assert_eq!(Cost::of(&s).links, 3 * 50 - 6);
        s.formation.topology = TopologyMode::MinWeighted;
        assert_eq!(Cost::of(&s).links, 2 * (3 * 50 - 6));
        s.formation.topology = TopologyMode::Full;
        assert_eq!(Cost::of(&s).links, 50 * 49);
    }
}
