//! Process faults declared in the scenario: a follower or the leader killed mid-run (in process
//! and over Zenoh, which must agree bit for bit), netem killed, a peer frozen and thawed.

use std::path::Path;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::summary::Summary;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, Scenario, load_str};
use teleswarm_runner::ClockMode;

/// The default scenario with `extra` (TOML: `key = value` lines and `[[faults]]` tables) appended.
fn scenario_with(overrides: &[(&str, &str)], extra: &str) -> Scenario {
    let mut text = DEFAULT_SCENARIO_TOML.to_string();
    for (from, to) in overrides {
        assert_eq!(text.matches(from).count(), 1, "`{from}` must occur once");
        text = text.replacen(from, to, 1);
    }
    text.push('\n');
    text.push_str(extra);
    load_str(&text, "faults.toml", Path::new(".")).unwrap()
}

fn run_inproc(s: &Scenario, dir: &Path) -> (Summary, String) {
    let (summary, out) = run_scenario(s, dir, RunMode::INPROC, |_| {}).unwrap();
    (summary, std::fs::read_to_string(out.join("events.csv")).unwrap())
}

fn zenoh(clock: ClockMode) -> RunMode {
    RunMode { peer_exe: Some(env!("CARGO_BIN_EXE_teleswarm").into()), ..RunMode::zenoh(clock) }
}

const KILL_UAV3: &str = "[[faults]]\nkind = \"kill\"\npeer = \"uav3\"\nat_s = 60.0\n";

#[test]
fn a_killed_follower_is_dropped_and_a_graph_of_3n_minus_9_links_is_committed_within_2_s_in_both_drivers() {
    let tmp = tempfile::tempdir().unwrap();
    let (s, events) = run_inproc(&scenario_with(&[], KILL_UAV3), tmp.path());
    // Every survivor hears of the loss from netem one physics step after the kill.
    for peer in ["operator", "uav1", "uav2", "uav4", "uav5"] {
        assert!(events.contains(&format!("60.001000000,{peer},peer_lost,peer=uav3")), "{peer}:\n{events}");
    }
    let f = &s.faults[0];
    assert_eq!(f.kind, "kill");
    assert_eq!(f.topology_links, Some(3 * 4 - 6), "a minimally persistent graph of the four left: {f:?}");
    let t = f.time_to_topology_s.unwrap();
    assert!(t > 0.0 && t < 2.0, "committed {t} s after the kill");
    assert!(f.detection_latency_s.unwrap() <= 0.001 + 1e-9);
    let recovery = f.recovery_time_s.expect("the formation of the four closes up under 0.1 m");
    let row = events.lines().find(|l| l.contains(",recorder,fault_recovered,fault=0 ")).expect("a fault_recovered row");
    let t: f64 = row.split(',').next().unwrap().parse().unwrap();
    assert!((t - (60.0 + recovery)).abs() < 1e-6, "{row} vs recovery {recovery}");
    assert!(s.formation_rms_error_m.unwrap() < 0.1, "final hover: {:?}", s.formation_rms_error_m);
    // uav3 died before the corner: no verdict for the swarm, but the survivors pass both obstacles.
    assert_eq!(s.passed_obstacles, None);
    assert!(s.reasons["passed_obstacles"].contains("uav3 killed before passing"), "{:?}", s.reasons);
    assert!(s.all_passed_at_s.is_some(), "the survivors pass both obstacles");
    assert!(s.min_inter_uav_distance_m.unwrap() > 0.6 && s.min_obstacle_clearance_m.unwrap() > 0.2);
    assert_eq!(s.killed, vec!["uav3".to_string()]);
    // The epoch committed after the kill is the peer-loss one, without uav3 in any arc.
    let epoch = events.lines().find(|l| l.contains("reason=peer-loss")).expect("a peer-loss epoch");
    let arcs = epoch.split("arcs=").nth(1).unwrap();
    assert_eq!(arcs.split_whitespace().count(), 6, "{epoch}");
    assert!(!arcs.contains('3'), "uav3 is out of the graph: {epoch}");
    // The same over Zenoh, with a real SIGKILL of the uav3 process mid-scenario: the others
    // finish it, and everything above holds because every figure is the in-process one.
    let (z, dir) =
        run_scenario(&scenario_with(&[], KILL_UAV3), &tmp.path().join("zenoh"), zenoh(ClockMode::Virtual), |_| {})
            .unwrap();
    assert_eq!((z.transport, z.killed.clone()), ("zenoh", vec!["uav3".to_string()]));
    assert_eq!(z.trace_sha256, s.trace_sha256, "the drivers disagree under a kill");
    assert_eq!(z.negotiation_queries, s.negotiation_queries, "the negotiation's queries");
    assert!(s.negotiation_queries.requests > 0, "{:?}", s.negotiation_queries);
    let json = |v: &Summary| serde_json::to_value(&v.faults).unwrap();
    assert_eq!(json(&z), json(&s), "per-fault figures");
    assert_eq!((z.formation_rms_error_m, z.passed_obstacles), (s.formation_rms_error_m, s.passed_obstacles));
    let z_events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    assert_eq!(z_events.replacen("transport zenoh", "transport inproc", 1), events, "events.csv");
}

#[test]
fn a_killed_leader_hands_the_operator_over_and_the_formation_keeps_following() {
    let tmp = tempfile::tempdir().unwrap();
    let kill = "[[faults]]\nkind = \"kill\"\npeer = \"uav1\"\nat_s = 60.0\n";
    let (s, events) = run_inproc(&scenario_with(&[], kill), tmp.path());
    assert!(events.contains(",uav2,handover_start,leader=uav2"), "{events}");
    assert!(events.contains(",operator,handover_accept,from=uav1 to=uav2"), "{events}");
    let f = &s.faults[0];
    let handover = f.handover_s.expect("the hand-over completes");
    assert!(handover < 2.0, "hand-over took {handover} s");
    assert_eq!(f.topology_links, Some(6), "the new leader rebuilds the graph around itself: {f:?}");
    let epoch = events.lines().find(|l| l.contains("reason=peer-loss")).expect("a peer-loss epoch");
    assert!(epoch.contains(",uav2,topology_epoch,"), "uav2 coordinates now: {epoch}");
    // uav2 leads: the tracking figure pools uav1 before the kill and uav2 after it.
    assert!(s.leader_velocity_tracking_corr.unwrap() > 0.9, "tracking {:?}", s.leader_velocity_tracking_corr);
    // The leader died before the corner: no verdict for the swarm; the survivors pass.
    assert!(s.passed_obstacles.is_none() && s.all_passed_at_s.is_some(), "{s:?}");
    assert!(s.formation_rms_error_m.unwrap() < 0.1, "{s:?}");
    // Over Zenoh (the first 75 s: the kill and the hand-over), the SIGKILLed leader's hand-over
    // is the in-process one, trace for trace and event for event.
    let short = [("duration_s = 170.0", "duration_s = 75.0")];
    let (inproc, in_events) = run_inproc(&scenario_with(&short, kill), &tmp.path().join("short"));
    let (z, dir) =
        run_scenario(&scenario_with(&short, kill), &tmp.path().join("zenoh"), zenoh(ClockMode::Virtual), |_| {})
            .unwrap();
    assert_eq!(z.killed, vec!["uav1".to_string()]);
    assert_eq!(z.trace_sha256, inproc.trace_sha256, "the drivers disagree on a leader kill");
    assert_eq!(z.negotiation_queries, inproc.negotiation_queries, "the negotiation's queries");
    let z_events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    assert_eq!(z_events.replacen("transport zenoh", "transport inproc", 1), in_events, "events.csv");
    assert!(z_events.contains(",operator,handover_accept,from=uav1 to=uav2"), "{z_events}");
}

#[test]
fn in_process_refuses_faults_it_cannot_apply() {
    let tmp = tempfile::tempdir().unwrap();
    for fault in [
        "[[faults]]\nkind = \"freeze\"\npeer = \"uav2\"\nat_s = 5.0\nuntil_s = 6.0\n",
        "[[faults]]\nkind = \"kill\"\npeer = \"netem\"\nat_s = 5.0\n",
    ] {
        let s = scenario_with(&[], fault);
        let err = run_scenario(&s, &tmp.path().join("x"), RunMode::INPROC, |_| {}).unwrap_err().to_string();
        assert!(err.contains("--transport zenoh"), "{err}");
        assert!(!tmp.path().join("x").exists(), "nothing written");
    }
}

#[test]
fn over_zenoh_a_kill_and_a_freeze_give_the_in_process_traces() {
    // Shortened: 50 s, the kill at 30 s. The freeze (1.5 s of wall time) only stalls the
    // virtual clock, so the in-process run without it must give the same traces.
    let short = [("duration_s = 170.0", "duration_s = 50.0")];
    let kill = "[[faults]]\nkind = \"kill\"\npeer = \"uav3\"\nat_s = 30.0\n";
    let freeze = "[[faults]]\nkind = \"freeze\"\npeer = \"uav4\"\nat_s = 10.0\nuntil_s = 11.5\n";
    let tmp = tempfile::tempdir().unwrap();
    let (inproc, in_events) = run_inproc(&scenario_with(&short, kill), &tmp.path().join("inproc"));
    let s = scenario_with(&short, &format!("{kill}\n{freeze}"));
    let (z, dir) = run_scenario(&s, &tmp.path().join("zenoh"), zenoh(ClockMode::Virtual), |_| {}).unwrap();
    assert_eq!(z.killed, vec!["uav3".to_string()]);
    assert_eq!(inproc.trace_sha256, z.trace_sha256, "the drivers disagree under a kill");
    assert_eq!(inproc.formation_rms_error_m, z.formation_rms_error_m);
    assert_eq!(inproc.energy, z.energy);
    assert_eq!(inproc.links, z.links);
    let z_events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let strip = |e: &str| -> Vec<String> {
        e.lines().filter(|l| !l.contains("run_start") && !l.contains("freeze")).map(String::from).collect()
    };
    assert_eq!(strip(&in_events), strip(&z_events), "events.csv");
    assert!(z_events.contains("fault_end,freeze uav4"), "{z_events}");
    assert_eq!(inproc.faults[0].time_to_topology_s, z.faults[1].time_to_topology_s.or(z.faults[0].time_to_topology_s));
}

/// No clock in the assertions: the bound is the supervisor's. It gives the peers Zenoh's lease
/// and a margin (`NETEM_LOSS_LIMIT` in src/driver/zenoh.rs) to notice on their own, then stops
/// whoever is left and says "not every peer stopped"; the test asserts the other verdict, that
/// every peer exited by itself after reporting the loss, and what each said.
#[test]
fn killing_netem_ends_the_run_with_an_error_naming_netem_within_the_lease() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario_with(
        &[("duration_s = 170.0", "duration_s = 30.0")],
        "[[faults]]\nkind = \"kill\"\npeer = \"netem\"\nat_s = 10.0\n",
    );
    let out = tmp.path().join("run");
    // The progress reports (the slowest peer's simulated time over the run's) until the error.
    let mut progress = Vec::new();
    let err = run_scenario(&s, &out, zenoh(ClockMode::Virtual), |f| progress.push(f)).unwrap_err();
    let msg = format!("{err:#}");
    println!("{msg}");
    // First the progress moved, and never reached the end (the kill came a third of the way).
    // In virtual time it is netem's `clock/passed`: one message every 50 ms of wall time, so it
    // moves whether or not every peer's `obs` samples got through.
    let furthest = progress.iter().copied().fold(0.0, f64::max);
    assert!(furthest > 0.0 && furthest < 1.0, "progress reported up to {furthest}: {msg}");
    // Then the supervisor's verdict, once every other peer had exited: named netem and the fault.
    let (verdict, peers) = msg.split_once(":\n").unwrap_or_else(|| panic!("no per-peer lines: {msg}"));
    let expected = "netem is gone (the scenario's fault `kill netem at 10 s`); every peer stopped within ";
    assert!(verdict.starts_with(expected), "the peers did not all stop by themselves: {msg}");
    // And each peer's own account: it exited with an error, and its last word was netem's loss.
    let lines: Vec<&str> = peers.lines().collect();
    let names = ["operator", "uav1", "uav2", "uav3", "uav4", "uav5"];
    assert_eq!(lines.len(), names.len(), "one line per peer but netem: {msg}");
    for (line, peer) in lines.iter().zip(names) {
        let (status, said) = line
            .strip_prefix(&format!("  {peer} exited with exit status: "))
            .and_then(|rest| rest.split_once(": "))
            .unwrap_or_else(|| panic!("{peer} did not exit by itself: {line}"));
        assert_ne!(status, "0", "{peer} exited as if the run had ended: {line}");
        // Its liveliness token gone, or (a race) noticed while waiting inside a grant.
        let lost = format!("error: netem is gone: {peer} lost netem");
        assert!(said.starts_with(&lost), "{peer}'s last word is not netem's loss: {line}");
    }
    assert!(!out.exists(), "a failed run writes no results");
}

#[test]
fn a_partition_that_heals_ends_in_one_topology_again() {
    let tmp = tempfile::tempdir().unwrap();
    let partition = "[[faults]]\nkind = \"partition\"\nside_a = [\"operator\", \"uav1\", \"uav2\"]\n\
                     side_b = [\"uav3\", \"uav4\", \"uav5\"]\nat_s = 60.0\nuntil_s = 70.0\n";
    let (s, events) = run_inproc(&scenario_with(&[], partition), tmp.path());
    let f = &s.faults[0];
    assert_eq!(f.kind, "partition");
    // Noticed at the first report after the silent-link timeout (1.5 s; reports every 1 s).
    assert!(f.detection_latency_s.is_some_and(|d| (1.5..=2.5).contains(&d)), "the cut links go silent: {f:?}");
    // After the heal the leader takes the far side back: one graph of all five, 3n - 6 links.
    let rejoined = events
        .lines()
        .filter(|l| l.contains(",uav1,topology_epoch,"))
        .filter(|l| l.split(',').next().unwrap().parse::<f64>().unwrap() >= 70.0)
        .find(|l| l.contains("links=9"))
        .unwrap_or_else(|| panic!("no 9-link epoch after the heal:\n{events}"));
    let arcs = rejoined.split("arcs=").nth(1).unwrap();
    for id in 1..=5 {
        assert!(arcs.contains(&id.to_string()), "uav{id} is back in the graph: {rejoined}");
    }
    assert!(f.recovery_time_s.is_some(), "{f:?}");
    assert!(s.passed_obstacles == Some(true) && s.formation_rms_error_m.unwrap() < 0.1, "{s:?}");
    assert!(s.links["uav3->uav1"].dropped_by_fault > 0 && s.links["uav4->uav5"].dropped_by_fault == 0);
}
