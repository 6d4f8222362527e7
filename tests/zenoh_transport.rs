//! One OS process per peer over Zenoh on loopback: the same traces as the in-process driver, and a
//! supervisor that notices a dead peer, names it and leaves nothing behind.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use teleswarm::run::{RunMode, run_scenario};
use teleswarm_config::default_scenario;
use teleswarm_runner::ClockMode;

mod common;

/// Determinism pin: the trace hash of the default scenario (seed 1, 170 s), the one README.md
/// shows. Both drivers must give it, in every build: the other determinism tests compare two runs
/// of one build. It moves with any change to the physics, the controllers, the topology, the
/// network model, the random streams (pinned in proto/ and netem/tests/determinism_pins.rs) or the
/// trace format. Update it deliberately, with README.md, saying why in the commit; never to make
/// this test pass. (Seed 2 gives
/// e1eb75be66182118331b96a44af38d96e9e04af65422048c08d4a8c438fec474, run but not pinned by
/// tests/end_to_end.rs.)
const DEFAULT_TRACE_SHA256: &str = "b4527b4dcc2ab294473e8e1618ab77ab8322538f3cb7b45990b5d4046b9520aa";

#[test]
fn zenoh_virtual_time_gives_the_in_process_traces_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let s = default_scenario();
    let (inproc, _) = run_scenario(&s, &tmp.path().join("inproc"), RunMode::INPROC, |_| {}).unwrap();
    assert_eq!(inproc.trace_sha256, DEFAULT_TRACE_SHA256, "determinism pin: the default trace moved (see above)");
    // The peers are the CLI's subcommands (this test binary has none).
    let mode = RunMode { peer_exe: Some(env!("CARGO_BIN_EXE_teleswarm").into()), ..RunMode::zenoh(ClockMode::Virtual) };
    let (zenoh, dir) = run_scenario(&s, &tmp.path().join("zenoh"), mode, |_| {}).unwrap();
    assert_eq!(zenoh.transport, "zenoh");
    assert_eq!(inproc.trace_sha256, zenoh.trace_sha256, "the drivers disagree");
    // The figures come from the obs stream in one case and from the peers in memory in the other.
    assert_eq!(inproc.formation_rms_error_m, zenoh.formation_rms_error_m);
    assert_eq!(inproc.min_obstacle_clearance_m, zenoh.min_obstacle_clearance_m);
    assert_eq!(inproc.leader_velocity_tracking_corr, zenoh.leader_velocity_tracking_corr);
    assert_eq!(inproc.links, zenoh.links, "netem's counters equal the in-process relay's");
    assert_eq!(inproc.energy, zenoh.energy, "the radio ledgers on the obs stream equal the in-memory ones");
    assert_eq!(inproc.information_age, zenoh.information_age, "the peers' reports carry the same ages");
    // The command, the feedback, and every UAV link of the complete bootstrap graph steered someone.
    assert_eq!(zenoh.information_age.len(), 2 + 5 * 4, "{:?}", zenoh.information_age.keys());
    assert!(zenoh.energy.total_j > 0.0 && zenoh.energy.peers.len() == 6);
    // Nothing on the wire of a clean run is dropped; every receiver is listed, as in process.
    assert_eq!(zenoh.rejected.all.total, 0, "a clean run rejected: {:?}", zenoh.rejected);
    assert_eq!(inproc.rejected, zenoh.rejected);
    // The negotiation went over netem's query proxies: 2 epochs, each a prepare and a commit to
    // each of the 4 members; every prepare was answered by its vote, no commit has a reply.
    let q = teleswarm_netem::proxy::QueryCounts { requests: 16, forwarded: 16, replied: 8, unanswered: 8, dropped: 0 };
    assert_eq!(zenoh.negotiation_queries, q);
    assert_eq!(inproc.negotiation_queries, q, "the in-process bookkeeping counts the same");
    assert!(dir.join("logs/netem.log").exists());
}

/// Processes whose parent is `pid`, with their command lines.
fn children_of(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else { continue };
        // Field 4 (after the parenthesised command) is the parent pid.
        let after = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
        let ppid: u32 = after.split_whitespace().nth(1).and_then(|p| p.parse().ok()).unwrap_or(0);
        if ppid == pid {
            let cmd = std::fs::read(format!("/proc/{child}/cmdline")).unwrap_or_default();
            out.push((child, String::from_utf8_lossy(&cmd).replace('\0', " ")));
        }
    }
    out
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| !s.rsplit_once(')').is_some_and(|(_, r)| r.trim_start().starts_with('Z')))
        .unwrap_or(false)
}

#[test]
fn a_peer_killed_mid_run_ends_the_run_naming_it_and_no_process_is_left() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("run");
    let mut run = common::teleswarm()
        .args(["run", "--transport", "zenoh", "--set", "duration_s=120", "--out"])
        .arg(&out_dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until all seven children (netem, operator, five agents) are up, then a little more.
    let started = Instant::now();
    let kids = loop {
        // The peers, not the run directory's janitor (src/run_dir.rs), which is a child too.
        let kids: Vec<(u32, String)> =
            children_of(run.id()).into_iter().filter(|(_, cmd)| !cmd.starts_with("sh ")).collect();
        if kids.len() == 7 || started.elapsed() > Duration::from_secs(60) {
            break kids;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(kids.len(), 7, "children: {kids:?}");
    std::thread::sleep(Duration::from_secs(2));
    let (victim, _) =
        kids.iter().find(|(_, cmd)| cmd.contains("agent") && cmd.contains("--id 3")).expect("uav3's process");
    Command::new("kill").args(["-9", &victim.to_string()]).status().unwrap();

    let status = run.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(run.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!status.success(), "the run must fail when a peer dies");
    assert!(err.contains("peer uav3 was killed by signal 9"), "the message names the dead peer first: {err}");
    for (pid, cmd) in &kids {
        assert!(!alive(*pid), "left behind: {pid} {cmd}");
    }
    assert!(!out_dir.exists(), "a failed run writes no results");
}

/// Wall time: the same peers on the monotonic clock. Nothing here is timed (the figures of a
/// wall-time run depend on the machine); what must hold is the protocol: the first topology is
/// negotiated over netem's query proxies, every link reports its measured delays, and nothing is
/// rejected.
#[test]
fn wall_time_negotiates_over_the_proxies_and_measures_every_link() {
    let tmp = tempfile::tempdir().unwrap();
    let mut s = default_scenario();
    s.duration_s = 8.0;
    s.metrics.final_hover_s = 2.0;
    let mode = RunMode { peer_exe: Some(env!("CARGO_BIN_EXE_teleswarm").into()), ..RunMode::zenoh(ClockMode::Wall) };
    let (summary, dir) = run_scenario(&s, &tmp.path().join("wall"), mode, |_| {}).unwrap();
    assert_eq!((summary.transport, summary.clock), ("zenoh", "wall"));
    // Epoch 1: a prepare and a commit to each of the 4 members, every prepare answered.
    let q = teleswarm_netem::proxy::QueryCounts { requests: 8, forwarded: 8, replied: 4, unanswered: 4, dropped: 0 };
    assert_eq!(summary.negotiation_queries, q);
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    assert!(events.contains(",uav1,topology_epoch,epoch=1 reason=initial links=9 weight_m=45.934"), "{events}");
    assert_eq!(summary.rejected.all.total, 0, "{:?}", summary.rejected);
    assert_eq!(summary.links.len(), 22);
    let clock = summary.wall_clock.as_ref().expect("a wall-time run says how it kept to the clock");
    assert!(clock.start_after_s > 0.0, "{clock:?}");
    assert_eq!(clock.peers.len(), 6, "{clock:?}");
    for (link, stats) in &summary.links {
        let e = stats.wall_delay_error_ms.as_ref().unwrap_or_else(|| panic!("{link}: no measured delays"));
        assert_eq!(e.count, stats.delivered, "{link}: every delivery measured");
    }
}
