//! Timing of the topology negotiation (DESIGN.md "Topology"): reports, votes, switch times.

use crate::Bootstrap;
use serde::{Deserialize, Serialize};

/// How the coordinator (the leader) keeps the graph current. Used by the `min-weighted` and
/// `persistent` topologies; `full` has nothing to negotiate. The defaults fit the paper's delay
/// bounds (1.2 s on UAV links); validation checks every timeout against the scenario's bounds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Negotiation {
    /// Every member reports its position and silent links to the coordinator this often, s; the
    /// coordinator decides on the graph at the same period.
    #[serde(default = "default_report_period")]
    pub report_period_s: f64,
    /// A member whose newest report is older than this is lost, s. Must exceed the report period
    /// plus the delay bound of the member's link to the coordinator.
    #[serde(default = "default_member_timeout")]
    pub member_timeout_s: f64,
    /// A member that has not voted within this time after a prepare is treated as failed and the
    /// graph is recomputed without it, s. Must exceed the round-trip delay bound.
    #[serde(default = "default_vote_timeout")]
    pub vote_timeout_s: f64,
    /// A member whose vote has not come back within `vote_timeout_s` is sent the prepare again
    /// (with a switch time `switch_delay_s` from then) up to this many times before it is treated
    /// as failed: on a lossy link a lost prepare or vote is not a failed member. With loss-free
    /// links every vote is back within the vote timeout, so no retry is ever sent. 0..=10.
    #[serde(default = "default_vote_retries")]
    pub vote_retries: u32,
    /// A committed graph takes effect this long after its prepare was sent, s: the votes and the
    /// commit must have crossed their links by then (vote timeout plus one delay bound).
    #[serde(default = "default_switch_delay")]
    pub switch_delay_s: f64,
    /// Re-optimization switches only when the new graph is lighter than the current one by more
    /// than this fraction of the current weight (hysteresis against flapping), in [0, 1).
    #[serde(default = "default_hysteresis")]
    pub hysteresis: f64,
    /// A member reports a source it should hear as silent after this long without a newer sample,
    /// s. Must exceed the delay bound of that link (a delay jump looks like silence otherwise).
    #[serde(default = "default_silent_link_timeout")]
    pub silent_link_timeout_s: f64,
    /// The graph flown before the first commit (bootstrap.rs): `"nearest"` (each UAV hears its
    /// `bootstrap_neighbours` nearest and is heard by them) or `"full"` (every UAV hears every other).
    #[serde(default)]
    pub bootstrap: Bootstrap,
    /// k of the `"nearest"` bootstrap graph, 1..=1024; with k >= N - 1 it is the complete graph.
    #[serde(default = "default_bootstrap_neighbours")]
    pub bootstrap_neighbours: u32,
}

impl Default for Negotiation {
    fn default() -> Self {
        Negotiation {
            report_period_s: default_report_period(),
            member_timeout_s: default_member_timeout(),
            vote_timeout_s: default_vote_timeout(),
            vote_retries: default_vote_retries(),
            switch_delay_s: default_switch_delay(),
            hysteresis: default_hysteresis(),
            silent_link_timeout_s: default_silent_link_timeout(),
            bootstrap: Bootstrap::default(),
            bootstrap_neighbours: default_bootstrap_neighbours(),
        }
    }
}

fn default_report_period() -> f64 {
    1.0
}
fn default_member_timeout() -> f64 {
    2.5
}
fn default_vote_timeout() -> f64 {
    2.5
}
fn default_vote_retries() -> u32 {
    2
}
fn default_switch_delay() -> f64 {
    3.8
}
fn default_hysteresis() -> f64 {
    0.1
}
fn default_silent_link_timeout() -> f64 {
    1.5
}
/// Six: up to seven UAVs (the paper flies five) the bootstrap is the complete graph.
fn default_bootstrap_neighbours() -> u32 {
    6
}
