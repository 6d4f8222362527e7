//! The in-process driver steps the peers of a round on rayon's threads: the run must not depend
//! on how many there are. Oracle: the same scenario on one thread, where the peers step one by one
//! in grant order, gives the same traces, byte for byte, and the same conductor counts.

use teleswarm::InProcessDriver;
use teleswarm::run_dir::trace_sha256;
use teleswarm_config::Scenario;

/// The trace hash, the envelopes sent and the negotiation's queries of a run on `threads` threads.
fn run_on(s: &Scenario, threads: usize) -> (String, u64, String) {
    let tmp = tempfile::tempdir().unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let r = pool.install(|| InProcessDriver::new(s).unwrap().run(tmp.path(), |_| {}).unwrap());
    let sent = r.windows.as_ref().expect("the conductor's counts").sent;
    (trace_sha256(tmp.path()).unwrap(), sent, format!("{:?}", r.queries))
}

#[test]
fn the_default_scenario_is_the_same_on_one_thread_and_on_three() {
    // 6 s: past the first negotiated switch (3.8 s), so queries, votes and replies are in it.
    let mut s = teleswarm_config::default_scenario();
    s.duration_s = 6.0;
    s.metrics.final_hover_s = 1.0;
    let one = run_on(&s, 1);
    let three = run_on(&s, 3);
    assert!(one.1 > 0, "the run sent envelopes");
    assert_eq!(one, three);
}

#[test]
fn a_swarm_of_forty_is_the_same_on_one_thread_and_on_two() {
    let s = teleswarm::scale_bench::lattice_scenario(40, 0.5);
    assert_eq!(run_on(&s, 1), run_on(&s, 2));
}
