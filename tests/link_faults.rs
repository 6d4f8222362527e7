//! Link faults end to end: netem's relay applies them in the in-process driver and over Zenoh in
//! virtual time alike, counts their drops apart from random loss, and reports their start and end
//! in events.csv; a scenario without faults runs as before.

use std::path::Path;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::summary::Summary;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, Fault, Scenario, default_scenario, load_str};
use teleswarm_runner::ClockMode;

fn run(s: &Scenario, dir: &Path) -> Summary {
    run_scenario(s, dir, RunMode::INPROC, |_| {}).expect("the run succeeds").0
}

/// The default scenario, `duration_s` long, with `faults`.
fn short(duration_s: f64, faults: Vec<Fault>) -> Scenario {
    let mut s = default_scenario();
    s.duration_s = duration_s;
    s.metrics.final_hover_s = 2.0;
    s.faults = faults;
    s
}

fn netem_events(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    text.lines().filter(|l| l.contains(",netem,")).map(str::to_string).collect()
}

#[test]
fn a_link_down_window_drops_the_leaders_states_sent_in_it_and_nothing_else() {
    let tmp = tempfile::tempdir().unwrap();
    // After the switch to the persistent graph (3.8 s) uav2 hears uav1: 200 Hz states on uav1 -> uav2.
    // Half a second is shorter than the silent-link timeout (1.5 s minus the 0.8 s delay), so the
    // graph is not renegotiated and nothing else is sent on that link in the window.
    let down = Fault::LinkDown { from: "uav1".into(), to: "uav2".into(), at_s: 5.0, until_s: Some(5.5) };
    let s = short(10.0, vec![down]);
    let dir = tmp.path().join("down");
    let a = run(&s, &dir);
    for (link, st) in &a.links {
        let expected = if link == "uav1->uav2" { 100 } else { 0 };
        assert_eq!(st.dropped_by_fault, expected, "{link}: 200 Hz over [5.0, 5.5) s on uav1->uav2 only");
        assert_eq!(st.lost, 0, "{link}: no random loss in the paper's network");
        assert_eq!(st.sent, st.delivered + st.dropped_by_fault + st.in_flight, "{link}");
    }
    assert_eq!(
        netem_events(&dir),
        [
            "5.000000000,netem,fault_start,fault=0 link-down uav1->uav2 5 s .. 5.5 s",
            "5.500000000,netem,fault_end,fault=0 link-down uav1->uav2 5 s .. 5.5 s",
        ]
    );
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    assert!(!events.contains("link-failure"), "no renegotiation: {events}");
    // Same seed, same faults: same trace; the fault changed the run.
    assert_eq!(run(&s, &tmp.path().join("again")).trace_sha256, a.trace_sha256);
    assert_ne!(run(&short(10.0, vec![]), &tmp.path().join("clean")).trace_sha256, a.trace_sha256);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["links"]["uav1->uav2"]["dropped_by_fault"], 100, "summary.json carries the count");
}

#[test]
fn without_faults_the_run_is_the_one_before_faults_existed() {
    let tmp = tempfile::tempdir().unwrap();
    // `faults = []` is the absent key.
    let explicit = load_str(&format!("faults = []\n{DEFAULT_SCENARIO_TOML}"), "empty.toml", Path::new(".")).unwrap();
    assert_eq!(explicit, default_scenario());
    let clean = run(&short(8.0, vec![]), &tmp.path().join("clean"));
    // Faults that act on no message: a chain that never leaves the good state on the leader's
    // links over the whole run, and an outage of operator -> uav3, which carries nothing here (the
    // operator commands the leader). The relay steps the chain and checks the windows for every
    // message on those links, and the run stays the same.
    let idle = vec![
        Fault::BurstLoss {
            from: Some("uav1".into()),
            to: None,
            p_good_to_bad: 0.0,
            p_bad_to_good: 0.5,
            loss_good: 0.0,
            loss_bad: 1.0,
            at_s: 0.0,
            until_s: None,
        },
        Fault::LinkDown { from: "operator".into(), to: "uav3".into(), at_s: 1.0, until_s: Some(7.0) },
    ];
    let dir = tmp.path().join("idle");
    let idle_run = run(&short(8.0, idle), &dir);
    assert_eq!(idle_run.trace_sha256, clean.trace_sha256);
    assert_eq!(idle_run.links, clean.links);
    assert!(clean.links.values().all(|l| l.dropped_by_fault == 0));
    // The events are still there: the faults were declared.
    assert_eq!(netem_events(&dir).len(), 3);
}

#[test]
fn zenoh_virtual_time_applies_the_faults_as_the_in_process_driver_does() {
    let tmp = tempfile::tempdir().unwrap();
    let s = short(
        8.0,
        vec![
            Fault::Partition {
                side_a: vec!["operator".into(), "uav1".into()],
                side_b: vec!["uav4".into(), "uav5".into()],
                at_s: 4.0,
                until_s: Some(4.4),
            },
            Fault::BurstLoss {
                from: None,
                to: Some("uav3".into()),
                p_good_to_bad: 0.05,
                p_bad_to_good: 0.3,
                loss_good: 0.0,
                loss_bad: 1.0,
                at_s: 2.0,
                until_s: Some(6.0),
            },
            Fault::DelaySpike { from: Some("uav2".into()), to: None, extra_s: 0.3, at_s: 5.0, until_s: Some(5.2) },
            Fault::PairDown { a: "uav2".into(), b: "uav5".into(), at_s: 6.5, until_s: None },
        ],
    );
    let (inproc, idir) = run_scenario(&s, &tmp.path().join("inproc"), RunMode::INPROC, |_| {}).unwrap();
    let mode = RunMode { peer_exe: Some(env!("CARGO_BIN_EXE_teleswarm").into()), ..RunMode::zenoh(ClockMode::Virtual) };
    let (zenoh, zdir) = run_scenario(&s, &tmp.path().join("zenoh"), mode, |_| {}).unwrap();
    assert_eq!(inproc.trace_sha256, zenoh.trace_sha256, "the drivers disagree under faults");
    assert_eq!(inproc.links, zenoh.links, "netem's counters equal the in-process relay's");
    assert!(inproc.links["uav1->uav4"].dropped_by_fault > 0 && inproc.links["uav1->uav3"].dropped_by_fault > 0);
    // events.csv: the same rows, netem's included, but for the transport named in run_start.
    let rows = |dir: &Path| -> Vec<String> {
        let text = std::fs::read_to_string(dir.join("events.csv")).unwrap();
        text.lines().filter(|l| !l.contains(",run_start,")).map(str::to_string).collect()
    };
    assert_eq!(rows(&idir), rows(&zdir));
    assert_eq!(netem_events(&zdir).len(), 7, "{:?}", netem_events(&zdir));
}
