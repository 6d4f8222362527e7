//! Several hosts as Linux network namespaces, for the tests that need them (tests/netns.rs,
//! tests/netns_security.rs): hosts A, B, C joined by veth pairs to a bridge in a fourth "switch"
//! namespace, a guard that kills whatever is left in them and deletes them, and the skip when the
//! machine has no root or no `ip netns`.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

pub fn ip(args: &[&str]) -> Result<String, String> {
    let out = Command::new("ip").args(args).stdin(Stdio::null()).output().map_err(|e| format!("ip: {e}"))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()))
    }
}

pub fn effective_uid() -> Option<u32> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Uid:"))?;
    line.split_whitespace().nth(2)?.parse().ok()
}

/// The namespaces of one test run; dropping it kills every process left in them and deletes them.
pub struct Namespaces {
    names: Vec<String>,
}

impl Namespaces {
    pub fn create(names: &[String]) -> Result<Self, String> {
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

    pub fn pids(name: &str) -> Vec<u32> {
        ip(&["netns", "pids", name]).unwrap_or_default().split_whitespace().filter_map(|p| p.parse().ok()).collect()
    }

    /// Kills every process in namespace `name` (all started by this test, or by the dead run that
    /// had this pid) and deletes it.
    pub fn clear(name: &str) {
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
pub fn build_network(prefix: &str) -> Result<(Namespaces, [String; 3]), String> {
    let (ns, hosts) = build_hosts(prefix, 3)?;
    Ok((ns, [hosts[0].clone(), hosts[1].clone(), hosts[2].clone()]))
}

/// `n` hosts (a, b, c, ...) at 10.77.0.1.. /24 on one switch, as [`build_network`].
pub fn build_hosts(prefix: &str, n: usize) -> Result<(Namespaces, Vec<String>), String> {
    let hosts: Vec<String> = (0..n).map(|i| format!("{prefix}{}", (b'a' + i as u8) as char)).collect();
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

/// The three hosts, or `None` after saying why `test` skips (a failure with
/// `TELESWARM_REQUIRE_ALL_TESTS` set, as in CI: see `tests/common/skip.rs`).
pub fn hosts_or_skip(test: &str, prefix: &str) -> Option<(Namespaces, [String; 3])> {
    let (ns, h) = n_hosts_or_skip(test, prefix, 3)?;
    Some((ns, [h[0].clone(), h[1].clone(), h[2].clone()]))
}

/// `n` hosts, or `None` after saying why `test` skips, as [`hosts_or_skip`].
pub fn n_hosts_or_skip(test: &str, prefix: &str, n: usize) -> Option<(Namespaces, Vec<String>)> {
    if effective_uid() != Some(0) {
        super::skip::skip(test, "not root (network namespaces need it)");
        return None;
    }
    match build_hosts(&format!("{prefix}{}", std::process::id()), n) {
        Ok(x) => Some(x),
        Err(e) if e.starts_with("ip: ") || e.contains("netns add") => {
            super::skip::skip(test, &format!("no `ip netns`: {e}"));
            None
        }
        Err(e) => panic!("cannot build the namespaces: {e}"),
    }
}

/// `teleswarm run SCENARIO ARGS..` inside A: netem and the supervisor on A, the operator and the
/// leader on B, the followers on C; its stderr goes to `stderr`.
pub fn start_run(scenario: &Path, out: &Path, stderr: &Path, [a, b, c]: &[String; 3], args: &[&str]) -> Child {
    let mut cmd = Command::new("ip");
    cmd.args(["netns", "exec", a, env!("CARGO_BIN_EXE_teleswarm"), "run"])
        .arg(scenario)
        .args(args)
        .arg("--out")
        .arg(out);
    for peer in ["operator", "uav1"] {
        cmd.args(["--peer-exec", &format!("{peer}=ip netns exec {b}")]);
    }
    for id in 2..=5 {
        cmd.args(["--peer-exec", &format!("uav{id}=ip netns exec {c}")]);
    }
    cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(std::fs::File::create(stderr).unwrap()).spawn().unwrap()
}

/// Runs `f` on a new thread inside namespace `ns`: a thread's network namespace is its own, and
/// the threads it starts (a runtime's workers, Zenoh's) inherit it, so every socket they open is
/// in `ns`. Only for a test binary whose first Zenoh session is opened here.
pub fn in_namespace<T: Send + 'static>(ns: &str, f: impl FnOnce() -> T + Send + 'static) -> std::thread::JoinHandle<T> {
    use std::os::fd::AsRawFd;
    let path = format!("/var/run/netns/{ns}");
    std::thread::spawn(move || {
        let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        // SAFETY: setns on this thread only, with a namespace file it holds open.
        let rc = unsafe { libc::setns(file.as_raw_fd(), libc::CLONE_NEWNET) };
        assert_eq!(rc, 0, "setns {path}: {}", std::io::Error::last_os_error());
        f()
    })
}
