//! Several hosts as Linux network namespaces: netem (and the supervisor, the recorder) on host A,
//! the operator and the leader on host B, the followers on host C, joined by veth pairs to a bridge
//! in a fourth "switch" namespace (the root namespace's addressing is not touched). The run in
//! virtual time gives the in-process driver's trace hash.
//!
//! `teleswarm run` is started inside A with the scenario's `network.endpoints` and a launcher per
//! peer (`--peer-exec 'uav3=ip netns exec C'`): `ip netns exec` execs the peer, so the supervisor
//! still owns every peer as its child and keeps its guarantees (a dead peer is named, nothing is
//! left behind). The guard below kills whatever is still in the namespaces and deletes them, even
//! when the test fails. Without root or without `ip netns`, the test says why it skips and passes.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use teleswarm::run::{RunMode, run_scenario};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_file_with};

/// Long enough to cross the first obstacle's approach, short enough for CI.
const DURATION: &str = "duration_s=30";

fn ip(args: &[&str]) -> Result<String, String> {
    let out = Command::new("ip").args(args).stdin(Stdio::null()).output().map_err(|e| format!("ip: {e}"))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()))
    }
}

fn effective_uid() -> Option<u32> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Uid:"))?;
    line.split_whitespace().nth(2)?.parse().ok()
}

/// The namespaces of one test run; dropping it kills every process left in them and deletes them.
struct Namespaces {
    names: Vec<String>,
}

impl Namespaces {
    fn create(names: &[String]) -> Result<Self, String> {
        let mut made = Namespaces { names: Vec::new() };
        let existing = ip(&["netns", "list"])?;
        for n in names {
            // A namespace of a dead run whose pid this one reuses (killed before its guard ran).
            if existing.split_whitespace().any(|w| w == n) {
                Namespaces::clear(n);
            }
            ip(&["netns", "add", n])?;
            made.names.push(n.clone());
            ip(&["-n", n, "link", "set", "lo", "up"])?;
        }
        Ok(made)
    }

    fn pids(name: &str) -> Vec<u32> {
        ip(&["netns", "pids", name]).unwrap_or_default().split_whitespace().filter_map(|p| p.parse().ok()).collect()
    }

    /// Kills every process in namespace `name` (all started by this test, or by the dead run that
    /// had this pid) and deletes it.
    fn clear(name: &str) {
        for _ in 0..50 {
            let pids = Namespaces::pids(name);
            if pids.is_empty() {
                break;
            }
            for p in pids {
                let _ = Command::new("kill").args(["-9", &p.to_string()]).stderr(Stdio::null()).status();
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        if let Err(e) = ip(&["netns", "del", name]) {
            eprintln!("netns cleanup: {e}");
        }
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for n in &self.names {
            Namespaces::clear(n);
        }
    }
}

/// Hosts A, B, C at 10.77.0.1-3/24, each an `eth0` whose peer is a port of `br0` in the switch.
fn build_network(prefix: &str) -> Result<(Namespaces, [String; 3]), String> {
    let hosts = [format!("{prefix}a"), format!("{prefix}b"), format!("{prefix}c")];
    let switch = format!("{prefix}s");
    let mut all = hosts.to_vec();
    all.push(switch.clone());
    let ns = Namespaces::create(&all)?;
    ip(&["-n", &switch, "link", "add", "br0", "type", "bridge"])?;
    ip(&["-n", &switch, "link", "set", "br0", "up"])?;
    for (i, h) in hosts.iter().enumerate() {
        let port = format!("p{i}");
        ip(&["-n", &switch, "link", "add", &port, "type", "veth", "peer", "name", "eth0", "netns", h])?;
        ip(&["-n", &switch, "link", "set", &port, "master", "br0"])?;
        ip(&["-n", &switch, "link", "set", &port, "up"])?;
        ip(&["-n", h, "addr", "add", &format!("10.77.0.{}/24", i + 1), "dev", "eth0"])?;
        ip(&["-n", h, "link", "set", "eth0", "up"])?;
    }
    Ok((ns, hosts))
}

#[test]
fn three_hosts_in_network_namespaces_give_the_in_process_trace() {
    if effective_uid() != Some(0) {
        eprintln!(
            "SKIPPED three_hosts_in_network_namespaces_give_the_in_process_trace: not root (network namespaces need it)"
        );
        return;
    }
    let prefix = format!("ts{}", std::process::id());
    let (ns, [a, b, c]) = match build_network(&prefix) {
        Ok(x) => x,
        Err(e) if e.starts_with("ip: ") || e.contains("netns add") => {
            eprintln!("SKIPPED three_hosts_in_network_namespaces_give_the_in_process_trace: no `ip netns`: {e}");
            return;
        }
        Err(e) => panic!("cannot build the namespaces: {e}"),
    };

    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("three-hosts.toml");
    std::fs::write(
        &scenario,
        format!("{DEFAULT_SCENARIO_TOML}\n[network.endpoints.netem]\nlisten = [\"tcp/10.77.0.1:7447\"]\n"),
    )
    .unwrap();
    let s = load_file_with(&scenario, &[DURATION.to_string()]).unwrap();
    let (inproc, _) = run_scenario(&s, &tmp.path().join("inproc"), RunMode::INPROC, |_| {}).unwrap();

    let out = tmp.path().join("zenoh");
    let mut cmd = Command::new("ip");
    cmd.args(["netns", "exec", &a, env!("CARGO_BIN_EXE_teleswarm"), "run"])
        .arg(&scenario)
        .args(["--set", DURATION, "--out"])
        .arg(&out);
    for peer in ["operator", "uav1"] {
        cmd.args(["--peer-exec", &format!("{peer}=ip netns exec {b}")]);
    }
    for id in 2..=5 {
        cmd.args(["--peer-exec", &format!("uav{id}=ip netns exec {c}")]);
    }
    let stderr = tmp.path().join("run.stderr");
    let mut run =
        cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(std::fs::File::create(&stderr).unwrap()).spawn().unwrap();
    let started = Instant::now();
    let (mut most_b, mut most_c) = (0, 0);
    let status = loop {
        if let Some(st) = run.try_wait().unwrap() {
            break st;
        }
        most_b = most_b.max(Namespaces::pids(&b).len());
        most_c = most_c.max(Namespaces::pids(&c).len());
        if started.elapsed() > Duration::from_secs(600) {
            let _ = run.kill();
            let _ = run.wait();
            panic!("the run did not end in 10 min; stderr:\n{}", std::fs::read_to_string(&stderr).unwrap_or_default());
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let err = std::fs::read_to_string(&stderr).unwrap_or_default();
    assert!(status.success(), "the run across namespaces failed ({status}):\n{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["trace_sha256"].as_str(), Some(inproc.trace_sha256.as_str()), "the drivers disagree");
    assert!(summary["sim_time_s"].as_f64().is_some_and(|t| (t - 30.0).abs() < 1e-6), "{}", summary["sim_time_s"]);
    assert_eq!((most_b, most_c), (2, 4), "operator + leader on B, the four followers on C");
    for peer in ["netem", "operator", "uav1", "uav5"] {
        assert!(Path::new(&out.join(format!("logs/{peer}.log"))).exists());
    }
    eprintln!("three hosts: {:.1} s of wall time for the zenoh run", started.elapsed().as_secs_f64());
    drop(ns);
}
