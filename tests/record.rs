//! `teleswarm record --connect`: the recorder of a run started from `teleswarm plan`'s commands.
//!
//! On one machine over loopback, `plan --hosts 1 --address 127.0.0.1` plus `record` gives the
//! run directory `teleswarm run` gives: every figure of summary.json but the wall time, and the
//! trace hash, which is also the in-process run's. A host whose peers are killed mid-run makes
//! `record` fail, naming those peers and their host. In wall time it states the clock offset
//! each peer saw on `clock/start`, and each host's. Each "host" is a directory of its own here
//! (tests/netns_record.rs puts them in network namespaces).

mod common;

use common::Reaped;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Long enough to pass the first obstacle, short enough for CI.
const DURATION: &str = "duration_s=20";
/// How long a peer or the recorder waits for the others: a failed test ends within it.
const TIMEOUT_S: &str = "60";

/// Runs `teleswarm plan` for `hosts` hosts, all at 127.0.0.1, and returns each host's peer
/// commands (argv without the program) and the record command's words, from the printed plan.
fn plan(dir: &Path, hosts: usize, port: u16) -> (Vec<Vec<Vec<String>>>, Vec<String>) {
    plan_with(dir, hosts, port, &["--set", DURATION])
}

/// [`plan`] with `extra` arguments in place of the duration.
fn plan_with(dir: &Path, hosts: usize, port: u16, extra: &[&str]) -> (Vec<Vec<Vec<String>>>, Vec<String>) {
    let mut args = vec!["plan".to_string(), "--hosts".into(), hosts.to_string()];
    for _ in 0..hosts {
        args.extend(["--address".into(), "127.0.0.1".into()]);
    }
    args.extend(["--port".into(), port.to_string(), "--timeout-s".into(), TIMEOUT_S.into()]);
    args.extend(extra.iter().map(|a| a.to_string()));
    args.push("--write-scenario".into());
    args.push(dir.join("scenario.toml").display().to_string());
    let out = common::teleswarm().args(&args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let mut per_host: Vec<Vec<Vec<String>>> = Vec::new();
    let mut record = Vec::new();
    for line in text.lines() {
        if line.starts_with("## host ") {
            per_host.push(Vec::new());
        } else if let Some(cmd) = line.strip_prefix("teleswarm ") {
            let words = cmd.trim_end_matches(" &").split(' ').map(String::from).collect();
            per_host.last_mut().expect("a host section").push(words);
        } else if let Some(cmd) = line.strip_prefix("#   teleswarm record ") {
            record = cmd.split(' ').map(String::from).collect();
        }
    }
    assert_eq!(per_host.len(), hosts, "{text}");
    assert!(!record.is_empty(), "the plan says how to record: {text}");
    (per_host, record)
}

/// Starts one host's peers in `dir` (a copy of the scenario there), stderr to `dir/<n>.err`, all
/// in one process group (the first peer's), so that one signal takes the whole host at once.
fn start_host(dir: &Path, scenario: &Path, commands: &[Vec<String>]) -> Vec<Reaped> {
    use std::os::unix::process::CommandExt;
    std::fs::create_dir_all(dir).unwrap();
    std::fs::copy(scenario, dir.join("scenario.toml")).unwrap();
    let mut peers: Vec<Reaped> = Vec::new();
    for (i, argv) in commands.iter().enumerate() {
        let err = std::fs::File::create(dir.join(format!("{i}.err"))).unwrap();
        let group = peers.first().map_or(0, |p| p.0.id() as i32);
        let child = common::teleswarm()
            .args(argv)
            .current_dir(dir)
            .stdin(Stdio::null())
            .stderr(err)
            .process_group(group)
            .spawn()
            .unwrap();
        peers.push(Reaped(child));
    }
    peers
}

/// Every peer's stderr on the hosts `dirs` (`<dir>/<i>.err`), for a failure's message.
fn host_logs(dirs: &[PathBuf], hosts: &[Vec<Vec<String>>]) -> String {
    let mut logs = String::new();
    for (h, dir) in dirs.iter().enumerate() {
        for i in 0..hosts[h].len() {
            let e = std::fs::read_to_string(dir.join(format!("{i}.err"))).unwrap_or_default();
            logs.push_str(&format!("\n[host{} peer {i}] {}", h + 1, e.trim()));
        }
    }
    logs
}

fn record_command(dir: &Path, words: &[String], out: &Path) -> Command {
    let mut cmd = common::teleswarm();
    cmd.arg("record").args(words).arg("--out").arg(out).arg("--no-views").current_dir(dir);
    cmd
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn plan_on_one_host_and_record_give_the_run_directory_of_teleswarm_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (hosts, record) = plan(tmp.path(), 1, common::free_loopback_port_run(2));
    let scenario = tmp.path().join("scenario.toml");
    let host = tmp.path().join("host1");
    let mut peers = start_host(&host, &scenario, &hosts[0]);
    let recorded = tmp.path().join("recorded");
    let out = record_command(tmp.path(), &record, &recorded).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "record failed: {err}{}", host_logs(std::slice::from_ref(&host), &hosts));
    assert!(err.contains("collected the files of 7 peers"), "{err}");
    // Confirmed, every peer exits, successfully.
    for p in &mut peers {
        let status = p.0.wait().unwrap();
        assert!(status.success(), "a peer failed after the record: {status}");
    }
    // The same scenario, by `teleswarm run` (over Zenoh) and in process.
    for (transport, dir) in [("zenoh", "run"), ("inproc", "inproc")] {
        let status = common::teleswarm()
            .args(["run", scenario.to_str().unwrap(), "--no-views", "--transport", transport, "--out", dir])
            .current_dir(tmp.path())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(status.success(), "teleswarm run --transport {transport}");
    }
    let (mut by_record, mut by_run) = (summary(&recorded), summary(&tmp.path().join("run")));
    let inproc = summary(&tmp.path().join("inproc"));
    assert_eq!(by_record["trace_sha256"], inproc["trace_sha256"], "record and the in-process run disagree");
    for s in [&mut by_record, &mut by_run] {
        s.as_object_mut().unwrap().remove("wall_time_s");
    }
    assert_eq!(by_record, by_run, "every figure of summary.json but the wall time");
    for f in ["scenario.toml", "events.csv", "energy.csv", "netem.json", "trace/uav3.csv", "logs/uav3.json"] {
        assert!(recorded.join(f).is_file(), "{f} in the recorded run directory");
    }
    assert_eq!(
        std::fs::read(recorded.join("events.csv")).unwrap(),
        std::fs::read(tmp.path().join("run/events.csv")).unwrap(),
        "events.csv"
    );
    // The host keeps its own files: the handover copies, it never moves.
    for f in ["trace/uav3.csv", "logs/uav3.json", "logs/uav3.obs", "logs/uav3.events", "netem.json"] {
        assert!(host.join(f).is_file(), "{f} stays on the host");
    }
    assert_eq!(
        std::fs::read(host.join("trace/uav3.csv")).unwrap(),
        std::fs::read(recorded.join("trace/uav3.csv")).unwrap()
    );
}

/// The followers' host (3 of 3) is killed once the run is under way: `record` fails, naming them
/// and their host, and writes no run directory; the other hosts keep their files.
#[test]
fn a_host_killed_mid_run_fails_the_record_naming_its_peers_and_host() {
    let tmp = tempfile::tempdir().unwrap();
    let (hosts, record) = plan(tmp.path(), 3, common::free_loopback_port_run(2));
    let scenario = tmp.path().join("scenario.toml");
    let dirs: Vec<PathBuf> = (1..=3).map(|h| tmp.path().join(format!("host{h}"))).collect();
    let mut started: Vec<Vec<Reaped>> = Vec::new();
    for (dir, commands) in dirs.iter().zip(&hosts) {
        started.push(start_host(dir, &scenario, commands));
    }
    assert_eq!(started[2].len(), 4, "the four followers on host 3");
    let recorded = tmp.path().join("recorded");
    let stderr = tmp.path().join("record.err");
    let mut rec = record_command(tmp.path(), &record, &recorded);
    let mut rec = Reaped(rec.stderr(std::fs::File::create(&stderr).unwrap()).spawn().unwrap());
    // Under way: the operator's trace (buffered) has grown past its first rows.
    let trace = dirs[1].join("trace/operator.csv");
    let guard = Instant::now();
    while std::fs::metadata(&trace).map_or(0, |m| m.len()) < 20_000 {
        assert!(guard.elapsed() < Duration::from_secs(120), "the run never got under way");
        assert!(
            rec.0.try_wait().unwrap().is_none(),
            "record ended early: {}",
            std::fs::read_to_string(&stderr).unwrap()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // The whole host at once (one kill of its process group): a follower that outlived the others
    // would see netem stop first, and rightly be reported as stopped, not lost.
    // SAFETY: a signal to a process group this test made.
    assert_eq!(unsafe { libc::kill(-(started[2][0].0.id() as i32), libc::SIGKILL) }, 0);
    let status = rec.0.wait().unwrap();
    let err = std::fs::read_to_string(&stderr).unwrap() + &host_logs(&dirs, &hosts);
    assert!(!status.success(), "record succeeded without host 3: {err}");
    for id in 2..=5 {
        assert!(
            err.lines().any(|l| l.contains(&format!("uav{id} (host host3) disappeared while the run went on"))),
            "uav{id} is named with its host: {err}"
        );
    }
    for peer in ["netem (host host1)", "operator (host host2)", "uav1 (host host2)"] {
        assert!(!err.contains(&format!("{peer} disappeared")), "{peer} was not lost: {err}");
        assert!(err.contains(&format!("then {peer} stopped")), "{peer} stopped on an error: {err}");
    }
    assert!(!recorded.exists(), "no run directory from a run that was not recorded");
    assert!(dirs[1].join("trace/uav1.csv").is_file(), "host 2 keeps its files");
}

#[test]
fn record_refuses_a_scenario_with_process_faults_and_a_bad_endpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let out = common::teleswarm()
        .args(["record", "--connect", "tcp/127.0.0.1:1", "--set", "faults=[{kind=\"kill\",peer=\"uav3\",at_s=5.0}]"])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("has process faults"), "{err}");
    let out = common::teleswarm().args(["record", "--connect", "udp/x"]).current_dir(tmp.path()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--connect"), "{err}");
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0, "nothing written: {err}");
}

/// In wall time the recorder states each peer's clock offset as seen from `clock/start`: on one
/// machine every clock is the same, so each offset is the announcement's delay, never negative,
/// and each host's offset is the smallest of its peers'.
#[test]
fn in_wall_time_record_states_the_start_offsets_of_every_peer_and_host() {
    let tmp = tempfile::tempdir().unwrap();
    let extra = ["--clock", "wall", "--set", "duration_s=4", "--set", "metrics.final_hover_s=1"];
    let (hosts, record) = plan_with(tmp.path(), 3, common::free_loopback_port_run(2), &extra);
    assert!(record.windows(2).any(|w| w == ["--clock", "wall"]), "{record:?}");
    let scenario = tmp.path().join("scenario.toml");
    let _started: Vec<Vec<Reaped>> =
        (0..3).map(|h| start_host(&tmp.path().join(format!("host{}", h + 1)), &scenario, &hosts[h])).collect();
    let recorded = tmp.path().join("recorded");
    let out = record_command(tmp.path(), &record, &recorded).output().unwrap();
    let dirs: Vec<PathBuf> = (1..=3).map(|h| tmp.path().join(format!("host{h}"))).collect();
    assert!(out.status.success(), "{}{}", String::from_utf8_lossy(&out.stderr), host_logs(&dirs, &hosts));
    let clock = &summary(&recorded)["wall_clock"];
    let offsets = clock["start_offset_s"].as_object().expect("start_offset_s");
    assert_eq!(offsets.len(), 6, "the operator and every UAV: {clock}");
    assert!(offsets.values().all(|o| o.as_f64().unwrap() >= 0.0), "one clock: heard after published: {clock}");
    let hosts = clock["host_offset_s"].as_object().expect("host_offset_s");
    for (h, peers) in [("host2", &["operator", "uav1"][..]), ("host3", &["uav2", "uav3", "uav4", "uav5"][..])] {
        let least = peers.iter().map(|p| offsets[*p].as_f64().unwrap()).fold(f64::INFINITY, f64::min);
        assert_eq!(hosts[h].as_f64(), Some(least), "{h}: {clock}");
    }
    assert!(!hosts.contains_key("host1"), "netem's own host hears nothing: {clock}");
}

/// `plan --secure`: the run is mutual TLS with access control, and `record` joins it as
/// `recorder`, collects every peer's files (the grants of docs/wire.md) and flies the in-process
/// trace.
#[test]
fn a_secure_plan_is_recorded_as_recorder_with_the_in_process_trace() {
    let tmp = tempfile::tempdir().unwrap();
    let creds = tmp.path().join("creds");
    let creds_arg = creds.display().to_string();
    let (hosts, record) =
        plan_with(tmp.path(), 1, common::free_loopback_port_run(2), &["--set", DURATION, "--secure", &creds_arg]);
    let scenario = tmp.path().join("scenario.toml");
    // Each side keeps `credentials/` beside its scenario.toml, without the CA's key.
    for dir in [tmp.path().to_path_buf(), tmp.path().join("host1")] {
        std::fs::create_dir_all(dir.join("credentials")).unwrap();
        for f in std::fs::read_dir(&creds).unwrap() {
            let f = f.unwrap().path();
            if f.file_name().unwrap() != "ca.key" {
                std::fs::copy(&f, dir.join("credentials").join(f.file_name().unwrap())).unwrap();
            }
        }
    }
    let _peers = start_host(&tmp.path().join("host1"), &scenario, &hosts[0]);
    let recorded = tmp.path().join("recorded");
    let out = record_command(tmp.path(), &record, &recorded).output().unwrap();
    let logs = host_logs(&[tmp.path().join("host1")], &hosts);
    assert!(out.status.success(), "record failed: {}{logs}", String::from_utf8_lossy(&out.stderr));
    let status = common::teleswarm()
        .args(["run", "scenario.toml", "--no-views", "--transport", "inproc", "--out", "inproc"])
        .current_dir(tmp.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    assert_eq!(summary(&recorded)["trace_sha256"], summary(&tmp.path().join("inproc"))["trace_sha256"]);
}
