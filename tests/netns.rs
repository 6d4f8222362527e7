//! Several hosts as Linux network namespaces: netem (and the supervisor, the recorder) on host A,
//! the operator and the leader on host B, the followers on host C, joined by veth pairs to a bridge
//! in a fourth "switch" namespace (the root namespace's addressing is not touched). The run in
//! virtual time gives the in-process driver's trace hash.
//!
//! `teleswarm run` is started inside A with the scenario's `network.endpoints` and a launcher per
//! peer (`--peer-exec 'uav3=ip netns exec C'`): `ip netns exec` execs the peer, so the supervisor
//! still owns every peer as its child and keeps its guarantees (a dead peer is named, nothing is
//! left behind). The guard (`tests/common/netns.rs`, shared with tests/netns_security.rs) kills whatever is still in the namespaces and deletes them, even
//! when the test fails. Without root or without `ip netns`, the test says why it skips (in `cargo
//! test`'s output) and passes, or fails when `TELESWARM_REQUIRE_ALL_TESTS` is set, as `.ci/run` sets
//! it (`tests/common/skip.rs`).
//!
//! The outage tests take host C's `eth0` down in the middle of such a run and bring it back up:
//! shorter than the Zenoh lease (the default 10 s, proto's session config does not change it), the
//! TCP connections survive, the lockstep waits, and the trace is the in-process one; longer than
//! the lease, Zenoh declares the followers' sessions dead and the run ends with an error.

mod common;
use common::netns::{Namespaces, hosts_or_skip, ip, start_run};

use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::summary::Summary;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_file_with};

/// Long enough to cross the first obstacle's approach, short enough for CI.
const DURATION: &str = "duration_s=30";

/// The tests here run one at a time: each is seven processes on what may be a 2-core machine, and
/// the outage tests measure a stall that a parallel run would blur. Their namespace names differ
/// anyway (a prefix per test), so that a killed run never collides with another test's namespaces.
static SERIAL: Mutex<()> = Mutex::new(());

/// The default scenario with netem listening on host A, and its in-process run (the reference).
fn scenario_and_reference(tmp: &Path) -> (PathBuf, Summary) {
    let scenario = tmp.join("three-hosts.toml");
    std::fs::write(
        &scenario,
        format!("{DEFAULT_SCENARIO_TOML}\n[network.endpoints.netem]\nlisten = [\"tcp/10.77.0.1:7447\"]\n"),
    )
    .unwrap();
    let s = load_file_with(&scenario, &[DURATION.to_string()]).unwrap();
    let (inproc, _) = run_scenario(&s, &tmp.join("inproc"), RunMode::INPROC, |_| {}).unwrap();
    (scenario, inproc)
}

/// How far the run has got: the simulated time of the last complete row of the operator's trace,
/// in the run's staging directory under `parent` (it is moved to `--out` only at the end). The
/// trace is buffered, so this advances in steps of a few tenths of a simulated second.
fn sim_progress(parent: &Path) -> Option<f64> {
    let staging = std::fs::read_dir(parent)
        .ok()?
        .filter_map(|e| e.ok())
        .find(|e| e.file_name().to_string_lossy().starts_with(".zenoh.partial-"))?;
    let mut f = std::fs::File::open(staging.path().join("trace/operator.csv")).ok()?;
    let len = f.metadata().ok()?.len();
    f.seek(SeekFrom::Start(len.saturating_sub(8192))).ok()?;
    let mut tail = String::new();
    f.read_to_string(&mut tail).ok()?;
    let complete = &tail[..tail.rfind('\n')?];
    complete.rsplit('\n').next()?.split(',').next()?.parse().ok()
}

/// When (wall time since the start) the run's progress advanced, and to which simulated time.
type Advance = (Duration, f64);

/// The moments at which the run's progress advanced.
#[derive(Default)]
struct Progress {
    advances: Vec<Advance>,
}

impl Progress {
    fn sample(&mut self, at: Duration, parent: &Path) {
        if let Some(t) = sim_progress(parent)
            && self.advances.last().is_none_or(|&(_, last)| t > last)
        {
            self.advances.push((at, t));
        }
    }

    fn latest(&self) -> f64 {
        self.advances.last().map_or(0.0, |&(_, t)| t)
    }

    /// The longest wall interval without an advance, and when it began.
    fn longest_standstill(&self) -> (Duration, Duration) {
        self.advances.windows(2).map(|w| (w[1].0 - w[0].0, w[0].0)).max().unwrap_or_default()
    }

    /// The last advance at or before `at` and the first after it.
    fn around(&self, at: Duration) -> (Option<Advance>, Option<Advance>) {
        let i = self.advances.partition_point(|&(w, _)| w <= at);
        (i.checked_sub(1).map(|i| self.advances[i]), self.advances.get(i).copied())
    }
}

/// Polls the run until it exits (10 min at most), sampling its progress; `each` is called at
/// every poll with the wall time since the start and the progress so far.
fn supervise(
    run: &mut Child,
    parent: &Path,
    stderr: &Path,
    mut each: impl FnMut(Duration, &Progress),
) -> (ExitStatus, Progress, Duration) {
    let started = Instant::now();
    let mut progress = Progress::default();
    loop {
        if let Some(st) = run.try_wait().unwrap() {
            return (st, progress, started.elapsed());
        }
        progress.sample(started.elapsed(), parent);
        each(started.elapsed(), &progress);
        if started.elapsed() > Duration::from_secs(600) {
            let _ = run.kill();
            let _ = run.wait();
            panic!("the run did not end in 10 min; stderr:\n{}", std::fs::read_to_string(stderr).unwrap_or_default());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn summary_of(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn three_hosts_in_network_namespaces_give_the_in_process_trace() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some((ns, hosts)) = hosts_or_skip("three_hosts_in_network_namespaces_give_the_in_process_trace", "ts") else {
        return;
    };
    let [_, b, c] = &hosts;
    let tmp = tempfile::tempdir().unwrap();
    let (scenario, inproc) = scenario_and_reference(tmp.path());
    let out = tmp.path().join("zenoh");
    let stderr = tmp.path().join("run.stderr");
    let mut run = start_run(&scenario, &out, &stderr, &hosts, &["--set", DURATION]);
    let (mut most_b, mut most_c) = (0, 0);
    let (status, progress, wall) = supervise(&mut run, tmp.path(), &stderr, |_, _| {
        most_b = most_b.max(Namespaces::pids(b).len());
        most_c = most_c.max(Namespaces::pids(c).len());
    });
    let err = std::fs::read_to_string(&stderr).unwrap_or_default();
    assert!(status.success(), "the run across namespaces failed ({status}):\n{err}");
    let summary = summary_of(&out);
    assert_eq!(summary["trace_sha256"].as_str(), Some(inproc.trace_sha256.as_str()), "the drivers disagree");
    assert!(summary["sim_time_s"].as_f64().is_some_and(|t| (t - 30.0).abs() < 1e-6), "{}", summary["sim_time_s"]);
    assert_eq!((most_b, most_c), (2, 4), "operator + leader on B, the four followers on C");
    for peer in ["netem", "operator", "uav1", "uav5"] {
        assert!(Path::new(&out.join(format!("logs/{peer}.log"))).exists());
    }
    let (still, at) = progress.longest_standstill();
    eprintln!(
        "three hosts: {:.1} s of wall time for the zenoh run; longest wall interval without trace progress {:.2} s \
         (from {:.2} s)",
        wall.as_secs_f64(),
        still.as_secs_f64(),
        at.as_secs_f64()
    );
    drop(ns);
}

/// Where the outage begins: a third of the way through the 30 s run.
const OUTAGE_AT_SIM_S: f64 = 10.0;

/// A run across the three hosts during which host C's (the followers') `eth0` went down.
struct OutageRun {
    status: ExitStatus,
    progress: Progress,
    /// Wall time since the start when the link went down, and when it came back up (`None`: the
    /// run ended first).
    down_at: Duration,
    up_at: Option<Duration>,
    wall: Duration,
    stderr: String,
    out: PathBuf,
    inproc: Summary,
    /// What happened after the link went down, for the test's output: when each peer's log got
    /// its first line and when the number of processes on each host changed.
    timeline: Vec<String>,
}

/// Runs across the three hosts and takes host C's `eth0` down once the run has reached
/// `OUTAGE_AT_SIM_S`, for `outage` of wall time or until the run ends.
fn run_with_follower_outage(tmp: &Path, hosts: &[String; 3], outage: Duration) -> OutageRun {
    let c = &hosts[2];
    let (scenario, inproc) = scenario_and_reference(tmp);
    let out = tmp.join("zenoh");
    let stderr = tmp.join("run.stderr");
    let mut run = start_run(&scenario, &out, &stderr, hosts, &["--set", DURATION]);
    let (mut down_at, mut up_at) = (None, None);
    let mut timeline = Vec::new();
    let mut logged = std::collections::BTreeSet::new();
    let mut processes = Vec::new();
    let (status, progress, wall) = supervise(&mut run, tmp, &stderr, |now, p| {
        if down_at.is_none() && p.latest() >= OUTAGE_AT_SIM_S {
            ip(&["-n", c, "link", "set", "eth0", "down"]).unwrap();
            down_at = Some(now);
            eprintln!("t = {:.2} s wall, {:.2} s simulated: {c} eth0 down", now.as_secs_f64(), p.latest());
        }
        let Some(d) = down_at else { return };
        if up_at.is_none() && now >= d + outage {
            ip(&["-n", c, "link", "set", "eth0", "up"]).unwrap();
            up_at = Some(now);
            eprintln!("t = {:.2} s wall, {:.2} s simulated: {c} eth0 up", now.as_secs_f64(), p.latest());
        }
        let since = (now - d).as_secs_f64();
        let counts: Vec<usize> = hosts.iter().map(|h| Namespaces::pids(h).len()).collect();
        if processes != counts {
            timeline.push(format!("+{since:.2} s: processes on A, B, C: {counts:?}"));
            processes = counts;
        }
        let logs = std::fs::read_dir(tmp).into_iter().flatten().filter_map(|e| e.ok()).map(|e| e.path().join("logs"));
        for log in logs.flat_map(|l| std::fs::read_dir(l).into_iter().flatten().filter_map(|e| e.ok())) {
            let name = log.file_name().to_string_lossy().into_owned();
            if name.ends_with(".log") && !logged.contains(&name) && log.metadata().is_ok_and(|m| m.len() > 0) {
                let first = std::fs::read_to_string(log.path()).unwrap_or_default();
                timeline.push(format!("+{since:.2} s: {name}: {}", first.lines().next().unwrap_or_default()));
                logged.insert(name);
            }
        }
    });
    let stderr = std::fs::read_to_string(&stderr).unwrap_or_default();
    let Some(down_at) = down_at else {
        panic!("the run ended ({status}) before the link went down; stderr:\n{stderr}");
    };
    OutageRun { status, progress, down_at, up_at, wall, stderr, out, inproc, timeline }
}

#[test]
fn a_follower_host_outage_shorter_than_the_lease_leaves_the_trace_unchanged() {
    let test = "a_follower_host_outage_shorter_than_the_lease_leaves_the_trace_unchanged";
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some((ns, hosts)) = hosts_or_skip(test, "tso") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    // 3 s: well inside the 10 s lease even with TCP's retransmission back-off after the link returns.
    let r = run_with_follower_outage(tmp.path(), &hosts, Duration::from_secs(3));
    assert!(r.status.success(), "the run with a 3 s outage failed ({}):\n{}", r.status, r.stderr);
    let up_at = r.up_at.expect("the run was still under way when the link came back");
    let summary = summary_of(&r.out);
    assert_eq!(
        summary["trace_sha256"].as_str(),
        Some(r.inproc.trace_sha256.as_str()),
        "virtual time hides the stall from the physics"
    );
    assert!(summary["sim_time_s"].as_f64().is_some_and(|t| (t - 30.0).abs() < 1e-6), "{}", summary["sim_time_s"]);
    // The outage really cut the followers off: the lockstep could not advance while it lasted
    // (beyond what was already buffered in the trace when the link went down).
    let (before, _) = r.progress.around(r.down_at);
    let (during, after) = r.progress.around(up_at);
    let (before, during) = (before.unwrap(), during.unwrap());
    assert!(
        during.1 - before.1 < 1.0,
        "the run went on from {} s to {} s simulated while host C was cut off",
        before.1,
        during.1
    );
    let after = after.expect("the run advanced after the link came back");
    let (still, at) = r.progress.longest_standstill();
    eprintln!(
        "outage of host C: {:.2} s (wall, link down to link up); the run stood still from {:.2} s to {:.2} s wall \
         ({:.2} s; at {:.2} s simulated), {:.2} s after the link came back; longest standstill of the run {:.2} s \
         (from {:.2} s); {:.1} s of wall time in all",
        (up_at - r.down_at).as_secs_f64(),
        during.0.as_secs_f64(),
        after.0.as_secs_f64(),
        (after.0 - during.0).as_secs_f64(),
        during.1,
        (after.0 - up_at).as_secs_f64(),
        still.as_secs_f64(),
        at.as_secs_f64(),
        r.wall.as_secs_f64()
    );
    drop(ns);
}

/// Longer than the lease, Zenoh gives up on the sessions across the cut and every peer ends with
/// an error. The supervisor's message does not single out the cut-off host, though: the followers
/// report that they lost netem's liveliness token or the supervisor's, the peers on host B that
/// they lost netem's (within about 0.1 s of C's), and which of them is named first is a race, so
/// only the failure and its kind are asserted; the output shows the timeline.
#[test]
fn a_follower_host_outage_longer_than_the_lease_fails_the_run() {
    let test = "a_follower_host_outage_longer_than_the_lease_fails_the_run";
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some((ns, hosts)) = hosts_or_skip(test, "tsl") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    // Up to 25 s: past the 10 s lease, short of the peers' 30 s silence timeout (`--timeout-s`), so
    // it is Zenoh that gives up. The link stays down until the run has ended (or 25 s have passed).
    let r = run_with_follower_outage(tmp.path(), &hosts, Duration::from_secs(25));
    eprintln!(
        "host C cut off for {}; the run ended {:.2} s after the link went down ({}); after the cut:\n  {}\nits stderr:\n{}",
        r.up_at.map_or("the whole rest of the run".to_string(), |u| format!("{:.2} s", (u - r.down_at).as_secs_f64())),
        (r.wall - r.down_at).as_secs_f64(),
        r.status,
        r.timeline.join("\n  "),
        r.stderr.trim_end()
    );
    assert_eq!(r.status.code(), Some(2), "the run fails: {}", r.stderr);
    assert!(!r.out.exists(), "a failed run writes no results");
    assert!(r.stderr.contains("error: peer "), "the supervisor names the peer that failed first: {}", r.stderr);
    // The cut-off peers lose netem's token and the supervisor's (their watchdog,
    // runner/src/watchdog.rs) alike; whichever they notice first is named.
    let causes = ["lost netem", "left the run", "the supervisor is gone"];
    assert!(causes.iter().any(|c| r.stderr.contains(c)), "{}", r.stderr);
    drop(ns);
}
