//! What the root crate's integration tests share, in the way quinn-proto's tests share one
//! harness: the `teleswarm` binary, free loopback ports, child processes that are always reaped,
//! and skipping where it shows. Each test file takes it with `mod common;`; not every file uses
//! every item, hence the `dead_code` allowance.
#![allow(dead_code)]

pub mod intruders;
pub mod netns;
pub mod skip;
pub mod summary_json;

use std::process::{Child, Command};

/// The `teleswarm` binary this test run built.
pub fn teleswarm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teleswarm"))
}

/// A TCP port on 127.0.0.1 that was free a moment ago (the OS picked it), for a Zenoh endpoint.
pub fn free_loopback_port() -> u16 {
    free_loopback_ports::<1>()[0]
}

/// The first of `k` consecutive TCP ports on 127.0.0.1, all free a moment ago, for
/// `teleswarm plan --port`, which gives netem the first and the recorder the next. They lie below
/// the kernel's ephemeral range: the kernel gives outgoing connections even ephemeral ports (and
/// `bind` to port 0 odd ones), so an even port taken from that range could be some peer's
/// connection by the time the recorder binds it.
pub fn free_loopback_port_run(k: u16) -> u16 {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let ephemeral_low = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|r| r.split_whitespace().next()?.parse::<u32>().ok())
        .unwrap_or(32768);
    let (low, span) = (ephemeral_low.saturating_sub(12_000).max(1024), 12_000.min(ephemeral_low.saturating_sub(1024)));
    assert!(span > 2 * u32::from(k), "no room below the ephemeral range ({ephemeral_low})");
    // Each test binary starts somewhere else, and its tests never probe the same ports.
    let start = (std::process::id() * 7919) % span;
    let bind = |port: u32| std::net::TcpListener::bind(("127.0.0.1", port as u16));
    loop {
        let first = low + (start + NEXT.fetch_add(u32::from(k), Ordering::Relaxed)) % (span - u32::from(k));
        let held: Result<Vec<_>, _> = (first..first + u32::from(k)).map(bind).collect();
        if held.is_ok() {
            return first as u16;
        }
    }
}

/// `N` distinct TCP ports on 127.0.0.1 that were free a moment ago. The listeners are held until
/// all are picked: a port just released can be handed out again at once.
pub fn free_loopback_ports<const N: usize>() -> [u16; N] {
    let held: [std::net::TcpListener; N] = std::array::from_fn(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap());
    held.map(|l| l.local_addr().unwrap().port())
}

/// A child process that is killed and reaped whatever happens to the test.
pub struct Reaped(pub Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Whether `python3` here can `import zenoh` (the eclipse-zenoh package `.ci/run` installs).
pub fn python_has_zenoh() -> bool {
    Command::new("python3")
        .args(["-c", "import zenoh"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}
