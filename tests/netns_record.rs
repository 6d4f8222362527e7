//! A multi-host run as a user makes one, across four network namespaces: `teleswarm plan
//! --launcher shell` writes the launch script; host A runs netem, host B the operator and the
//! leader, host C the followers, each `bash launch.sh N` in a directory of its own, and `teleswarm
//! record` runs on host D (`--recorder-address`). The recorded run directory has the in-process
//! run's trace hash and every figure of its summary.json; killing host C's peers mid-run makes
//! `record` fail, naming them and their host. The namespaces are built and removed as in
//! tests/netns.rs (tests/common/netns.rs); without root or `ip netns` the tests skip, which
//! `TELESWARM_REQUIRE_ALL_TESTS` (set by `.ci/run`) turns into a failure.

mod common;
use common::netns::{Namespaces, n_hosts_or_skip};

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const DURATION: &str = "duration_s=30";
/// How long a peer or the recorder waits for the others: a failed test ends within it.
const TIMEOUT_S: &str = "120";
static SERIAL: Mutex<()> = Mutex::new(());

/// Writes the plan's scenario and launch script into `tmp`, and returns the record command's
/// arguments (after `record`).
fn plan(tmp: &Path) -> Vec<String> {
    let mut args: Vec<String> = ["plan", "--hosts", "3"].map(String::from).to_vec();
    for i in 1..=3 {
        args.extend(["--address".into(), format!("10.77.0.{i}")]);
    }
    args.extend(["--recorder-address", "10.77.0.4", "--timeout-s", TIMEOUT_S, "--set", DURATION].map(String::from));
    args.extend(["--launcher", "shell", "--out", "launch.sh", "--write-scenario", "scenario.toml"].map(String::from));
    let out = common::teleswarm().args(&args).current_dir(tmp).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The same plan, printed: its record line.
    args.truncate(args.len() - 6);
    let printed = common::teleswarm().args(&args).current_dir(tmp).output().unwrap();
    let text = String::from_utf8(printed.stdout).unwrap();
    let line = text.lines().find_map(|l| l.strip_prefix("#   teleswarm record ")).expect("a record line");
    line.split(' ').map(String::from).collect()
}

/// `bash launch.sh N` inside `ns`, in `dir` (with the scenario and the script), `teleswarm` on PATH.
fn launch(tmp: &Path, ns: &str, n: usize) -> (PathBuf, Child) {
    let dir = tmp.join(format!("host{n}"));
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["scenario.toml", "launch.sh"] {
        std::fs::copy(tmp.join(f), dir.join(f)).unwrap();
    }
    let bin = tmp.join("bin");
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    use std::os::unix::process::CommandExt;
    // Its own process group: `ip netns exec` execs bash, whose peers stay in its group.
    let child = Command::new("ip")
        .process_group(0)
        .args(["netns", "exec", ns, "bash", "launch.sh", &n.to_string()])
        .current_dir(&dir)
        .env("PATH", path)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join("launch.err")).unwrap())
        .spawn()
        .unwrap();
    (dir, child)
}

fn record(tmp: &Path, ns: &str, words: &[String]) -> Child {
    Command::new("ip")
        .args(["netns", "exec", ns, env!("CARGO_BIN_EXE_teleswarm"), "record"])
        .args(words)
        .args(["--out", "recorded", "--no-views"])
        .current_dir(tmp)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(tmp.join("record.err")).unwrap())
        .spawn()
        .unwrap()
}

fn setup(tmp: &Path) -> Vec<String> {
    let bin = tmp.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_teleswarm"), bin.join("teleswarm")).unwrap();
    plan(tmp)
}

/// The plan, each of hosts A-C running `bash launch.sh N`, and the recorder on D.
fn start(tmp: &Path, hosts: &[String]) -> (Vec<(PathBuf, Child)>, Child) {
    let words = setup(tmp);
    let launched = (0..3).map(|i| launch(tmp, &hosts[i], i + 1)).collect();
    (launched, record(tmp, &hosts[3], &words))
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn plan_launch_and_record_across_four_hosts_give_the_in_process_run() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let test = "plan_launch_and_record_across_four_hosts_give_the_in_process_run";
    let Some((ns, hosts)) = n_hosts_or_skip(test, "tr", 4) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (mut launched, mut rec) = start(tmp.path(), &hosts);
    let status = rec.wait().unwrap();
    let err = std::fs::read_to_string(tmp.path().join("record.err")).unwrap_or_default();
    assert!(status.success(), "record failed: {err}");
    for (dir, child) in &mut launched {
        let s = child.wait().unwrap();
        assert!(s.success(), "{}: {s}: {}", dir.display(), std::fs::read_to_string(dir.join("launch.err")).unwrap());
    }
    let inproc = tmp.path().join("inproc");
    let ran = common::teleswarm()
        .args(["run", "scenario.toml", "--transport", "inproc", "--no-views", "--out", "inproc"])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(ran.status.success());
    let (mut recorded, mut reference) = (summary(&tmp.path().join("recorded")), summary(&inproc));
    assert_eq!(recorded["trace_sha256"], reference["trace_sha256"], "the trace hash");
    for s in [&mut recorded, &mut reference] {
        let o = s.as_object_mut().unwrap();
        o.remove("wall_time_s");
        o.remove("transport");
        common::summary_json::without_rounds(s);
    }
    assert_eq!(recorded, reference, "every figure of summary.json");
    // Each peer ran on its own host, and said so.
    for (peer, host) in [("netem", 1), ("operator", 2), ("uav1", 2), ("uav5", 3)] {
        assert!(err.contains(&format!("{peer}@host{host}")), "{peer} on host {host}: {err}");
    }
    drop(ns);
}

#[test]
fn a_host_killed_mid_run_makes_record_fail_naming_its_peers() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let test = "a_host_killed_mid_run_makes_record_fail_naming_its_peers";
    let Some((ns, hosts)) = n_hosts_or_skip(test, "tk", 4) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (mut launched, mut rec) = start(tmp.path(), &hosts);
    let trace = launched[1].0.join("trace/operator.csv");
    let guard = Instant::now();
    while std::fs::metadata(&trace).map_or(0, |m| m.len()) < 20_000 {
        assert!(guard.elapsed() < Duration::from_secs(120), "the run never got under way");
        assert!(rec.try_wait().unwrap().is_none(), "record ended early");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Host C goes: every process of its launch, by one kill of their process group (a follower
    // that outlived its neighbours would see netem stop first, and be reported as stopped).
    assert!(!Namespaces::pids(&hosts[2]).is_empty(), "host C runs its peers");
    // SAFETY: a signal to a process group this test made.
    assert_eq!(unsafe { libc::kill(-(launched[2].1.id() as i32), libc::SIGKILL) }, 0);
    let status = rec.wait().unwrap();
    let err = std::fs::read_to_string(tmp.path().join("record.err")).unwrap_or_default();
    assert!(!status.success(), "record succeeded without host C: {err}");
    for id in 2..=5 {
        assert!(err.contains(&format!("uav{id} (host host3) disappeared")), "uav{id} named with its host: {err}");
    }
    assert!(!tmp.path().join("recorded").exists(), "no run directory: {err}");
    for (_, child) in &mut launched {
        let _ = child.wait();
    }
    drop(ns);
}
