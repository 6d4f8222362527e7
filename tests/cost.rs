//! `check`'s cost against what a run carries: the envelopes per simulated second it counts from the
//! scenario (src/check/cost.rs, `Cost`) against the envelopes a short in-process run sent on its links
//! (summary.json `links[*].sent`), and the in-process driver's progress reports.

use teleswarm::InProcessDriver;
use teleswarm::bench::grid_scenario;
use teleswarm::check::Cost;
use teleswarm::run_result::RunResult;
use teleswarm_config::{Feedback, Scenario, TopologyMode};

fn run(s: &Scenario) -> (RunResult, Vec<f64>) {
    let tmp = tempfile::tempdir().unwrap();
    let mut reports = Vec::new();
    let r = InProcessDriver::new(s).unwrap().run(tmp.path(), |f| reports.push(f)).unwrap();
    (r, reports)
}

/// Envelopes sent on every link of the run (what summary.json's `links` sums to).
fn carried(r: &RunResult) -> u64 {
    r.link_stats.iter().map(|(_, _, l)| l.sent).sum()
}

/// 12 UAVs on the bench's grid, lifted off its plane so that a rigid graph exists (a flat grid
/// renegotiates as it drifts off the plane).
fn lifted_grid(sim_s: f64) -> Scenario {
    let mut s = grid_scenario(12, sim_s);
    for (k, u) in s.uavs.iter_mut().enumerate() {
        u.initial_position_m[2] = [0.0, 1.5, 0.7][k % 3];
    }
    s
}

/// With `full` nothing is negotiated: every periodic stream (the state on each of the N (N - 1)
/// links, the commands, the feedback; with `operator.feedback = "swarm-force"` each UAV's
/// environment reports) sends at its rate from t = 0 to the end inclusive, so a run of T seconds
/// carries `envelopes_per_s * T` plus at most one envelope per stream.
#[test]
fn a_full_graph_carries_the_envelopes_check_counts() {
    for (n, feedback) in [(5, Feedback::LeaderVelocity), (12, Feedback::LeaderVelocity), (5, Feedback::SwarmForce)] {
        let mut s = grid_scenario(n, 1.0);
        s.formation.topology = TopologyMode::Full;
        s.operator.feedback = feedback;
        let cost = Cost::of(&s);
        let (r, _) = run(&s);
        let reporters = if feedback == Feedback::SwarmForce { n } else { 0 };
        let streams = (n * (n - 1) + 2 + reporters) as f64;
        let got = carried(&r) as f64;
        let expected = cost.envelopes_per_s * s.duration_s;
        assert_eq!(got, expected + streams, "n {n}: carried {got}, counted {expected} over {streams} streams");
    }
}

/// Negotiated: the bootstrap graph's state, the commands, the feedback and the members' reports,
/// each with its boundary sample, plus the first switch's prepares and commits (the queries) and
/// votes (their replies), which `check` leaves out of its rate. Before the first switch (at 3.8 s)
/// nothing else is sent.
#[test]
fn the_bootstrap_phase_carries_the_envelopes_check_counts() {
    let s = lifted_grid(2.0);
    assert_eq!(s.formation.topology, TopologyMode::Persistent);
    let cost = Cost::of(&s);
    let arcs = teleswarm_config::bootstrap_arcs(&s).len();
    assert_eq!(cost.links, arcs, "the bootstrap is the most links flown at once");
    let (r, _) = run(&s);
    let n = s.uavs.len() as f64;
    // One boundary sample per stream: the links, the commands, the feedback, each member's reports.
    let streams = arcs as f64 + 2.0 + (n - 1.0);
    let got = carried(&r) as f64;
    let expected = cost.envelopes_per_s * s.duration_s;
    let q = &r.queries;
    assert!(q.requests > 0, "the first switch was negotiated: {q:?}");
    assert!(q.requests + q.replied <= 3 * (s.uavs.len() as u64 - 1), "one switch at most: {q:?}");
    let switch = (q.requests + q.replied) as f64;
    assert_eq!(got, expected + streams + switch, "carried {got}, counted {expected}, {streams} streams, {q:?}");
}

/// Progress starts at 0 once the peers are built, never goes back, ends at 1, and comes far more
/// often than once per hundredth of the run (one report per round that advanced the time).
#[test]
fn the_in_process_driver_reports_progress_every_round() {
    // Long enough for more rounds than the hundred reports the driver used to make.
    let s = lifted_grid(3.0);
    let (r, reports) = run(&s);
    assert_eq!(reports.first(), Some(&0.0));
    assert_eq!(reports.last(), Some(&1.0));
    assert!(reports.windows(2).all(|w| w[0] < w[1]), "{reports:?}");
    let rounds = r.windows.expect("window counts").rounds as usize;
    assert!(reports.len() > 101, "{} reports for {rounds} rounds", reports.len());
    assert!(reports.len() <= rounds + 2, "{} reports for {rounds} rounds", reports.len());
}
