//! SIGINT and SIGTERM while a run is under way: every registered peer process is killed and
//! waited for (at most [`STOP_LIMIT`]), every registered staging directory is removed, one line
//! says what was done, and the process exits with 128 + the signal (130, 143).
//!
//! The handler acts from its own thread, not through the run's code: the in-process driver has no
//! point where it could look at a flag, and the Zenoh supervisor may be anywhere (starting peers,
//! reading their logs). Peers are registered by pidfd, so a peer that has already been reaped
//! cannot be confused with an unrelated process that got its pid. Two more layers stop peers the
//! handler cannot reach (a SIGKILLed supervisor, a launcher that forks): PR_SET_PDEATHSIG in each
//! child and the peers' liveliness watchdog (`--supervisor`, runner/src/watchdog.rs).

use std::io::{IsTerminal, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

/// How long the handler waits for the killed peers to be gone.
pub const STOP_LIMIT: Duration = Duration::from_secs(2);

/// The signal being handled, 0 when none.
static PENDING: AtomicI32 = AtomicI32::new(0);
static INSTALL: Once = Once::new();
static REGISTRY: Mutex<Registry> = Mutex::new(Registry { peers: Vec::new(), staging: Vec::new() });

struct Registry {
    /// (pid, pidfd): a pidfd keeps naming the same process even after its pid is reused.
    peers: Vec<(u32, Option<OwnedFd>)>,
    staging: Vec<PathBuf>,
}

fn registry() -> std::sync::MutexGuard<'static, Registry> {
    // A panic while holding it leaves valid data: go on with it.
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

/// Installs the SIGINT/SIGTERM handler (once per process; later calls do nothing). Called by
/// [`crate::run_dir::StagedRunDir::create`], so every command that stages a run has it.
pub fn install() {
    INSTALL.call_once(|| {
        let started = std::thread::Builder::new().name("signals".into()).spawn(|| {
            let Ok(rt) = tokio::runtime::Builder::new_current_thread().enable_io().build() else { return };
            let sig = rt.block_on(async {
                use tokio::signal::unix::{SignalKind, signal};
                let (Ok(mut int), Ok(mut term)) = (signal(SignalKind::interrupt()), signal(SignalKind::terminate()))
                else {
                    return None;
                };
                tokio::select! {
                    _ = int.recv() => Some(libc::SIGINT),
                    _ = term.recv() => Some(libc::SIGTERM),
                }
            });
            if let Some(sig) = sig {
                handle(sig);
            }
        });
        if let Err(e) = started {
            eprintln!("warning: no SIGINT/SIGTERM handler ({e}): an interrupted run may leave peers behind");
        }
    });
}

/// The signal being handled (`SIGINT`, `SIGTERM`), if one came: the handler is about to exit the
/// process, so the caller must not print a result or an error of its own (see [`defer`]).
pub fn pending() -> Option<i32> {
    match PENDING.load(Ordering::SeqCst) {
        0 => None,
        sig => Some(sig),
    }
}

/// When a signal is being handled, waits for the handler to exit the process (never returns);
/// otherwise returns at once. The peers the handler killed make the run fail, and that error must
/// not be printed over the handler's line, nor its exit status win.
pub fn defer() {
    if pending().is_some() {
        loop {
            std::thread::park();
        }
    }
}

/// Registers the child `pid` (just spawned, not yet waited for) as a peer the handler kills;
/// [`forget_peer`] when it has been waited for.
pub fn register_peer(pid: u32) {
    // SAFETY: pidfd_open takes a pid and flags and returns a new descriptor or -1.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid as libc::pid_t, 0) };
    // SAFETY: a non-negative result is a descriptor this process now owns.
    let fd = (fd >= 0).then(|| unsafe { OwnedFd::from_raw_fd(fd as i32) });
    registry().peers.push((pid, fd));
}

/// Unregisters a peer of [`register_peer`].
pub fn forget_peer(pid: u32) {
    registry().peers.retain(|(p, _)| *p != pid);
}

/// A staging directory the handler removes; unregistered when dropped.
pub struct StagingGuard(PathBuf);

/// Registers a staging directory to remove on a signal, until the guard is dropped.
pub fn register_staging(path: &Path) -> StagingGuard {
    registry().staging.push(path.to_path_buf());
    StagingGuard(path.to_path_buf())
}

impl Drop for StagingGuard {
    fn drop(&mut self) {
        registry().staging.retain(|p| *p != self.0);
    }
}

fn name(sig: i32) -> &'static str {
    if sig == libc::SIGINT { "SIGINT" } else { "SIGTERM" }
}

/// Kills the registered peers, waits for them, removes the staging, says so, exits 128 + `sig`.
fn handle(sig: i32) -> ! {
    PENDING.store(sig, Ordering::SeqCst);
    let started = Instant::now();
    // Held to the end: nothing registers or unregisters while the run is being taken down.
    let reg = registry();
    for (pid, fd) in &reg.peers {
        kill(*pid, fd.as_ref());
    }
    let left = wait_gone(&reg.peers, started + STOP_LIMIT);
    let stopped = match (reg.peers.len(), left) {
        (0, _) => "no peer process to stop".to_string(),
        (n, 0) => format!("stopped {n} peer processes in {:.3} s", started.elapsed().as_secs_f64()),
        (n, left) => format!("killed {n} peer processes, {left} still there after {:.1} s", STOP_LIMIT.as_secs_f64()),
    };
    let mut removed = Vec::new();
    for dir in &reg.staging {
        if std::fs::remove_dir_all(dir).is_ok() || !dir.exists() {
            removed.push(dir.display().to_string());
        }
    }
    let removed = match removed.len() {
        0 => "no staging directory to remove".to_string(),
        _ => format!("removed the staging directory {} (an interrupted run writes no results)", removed.join(", ")),
    };
    let mut err = std::io::stderr().lock();
    // The progress bar may hold the line.
    let newline = if std::io::stderr().is_terminal() { "\n" } else { "" };
    let _ = writeln!(err, "{newline}teleswarm: interrupted by {}: {stopped}; {removed}", name(sig));
    let _ = err.flush();
    // SAFETY: _exit ends the process at once; no destructor runs while other threads still work
    // on what this thread just removed.
    unsafe { libc::_exit(128 + sig) }
}

fn kill(pid: u32, fd: Option<&OwnedFd>) {
    match fd {
        // SAFETY: pidfd_send_signal(fd, sig, info = NULL, flags = 0).
        Some(fd) => unsafe {
            libc::syscall(libc::SYS_pidfd_send_signal, fd.as_raw_fd(), libc::SIGKILL, std::ptr::null::<u8>(), 0);
        },
        // No pidfd (a kernel before 5.3): the pid, still unreaped while it is registered.
        // SAFETY: kill(2) with a pid and a signal.
        None => unsafe {
            libc::kill(pid as libc::pid_t, libc::SIGKILL);
        },
    }
}

/// Polls the peers until each has exited (its pidfd readable) or `deadline`; returns how many
/// are still there.
fn wait_gone(peers: &[(u32, Option<OwnedFd>)], deadline: Instant) -> usize {
    loop {
        let left = peers.iter().filter(|(pid, fd)| alive(*pid, fd.as_ref())).count();
        if left == 0 || Instant::now() >= deadline {
            return left;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn alive(pid: u32, fd: Option<&OwnedFd>) -> bool {
    match fd {
        Some(fd) => {
            let mut p = libc::pollfd { fd: fd.as_raw_fd(), events: libc::POLLIN, revents: 0 };
            // SAFETY: one valid pollfd, no wait.
            let n = unsafe { libc::poll(&mut p, 1, 0) };
            n == 0
        }
        // A zombie (exited, not reaped) counts as gone.
        None => std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map(|s| s.rsplit_once(')').is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z')))
            .unwrap_or(false),
    }
}
