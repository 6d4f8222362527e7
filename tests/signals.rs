//! Signals to `teleswarm run` and to its peers: SIGINT and SIGTERM stop every peer, clean up and
//! exit 130 / 143 (both transports); after a SIGKILL of the supervisor the peers die with it, also
//! behind a launcher that forks (their liveliness watchdog); a SIGSTOPped peer is named first.
//!
//! No check here bounds how long anything takes. Each test asserts an outcome and the order of
//! events: the exit status, what is left at the moment the supervisor has exited, how each peer
//! ended. The only time limit is [`HANG_GUARD`], whose expiry means a test is stuck, and every
//! run is [`LONG_RUN`] simulated seconds long, so that nothing a test waits for can come from
//! the run ending by itself within the guard.
//!
//! The test process is a child subreaper (PR_SET_CHILD_SUBREAPER): the peers a dead supervisor
//! (or a dead launcher shell) leaves behind become its children, and it reaps each one and sees
//! how it ended: SIGKILL (the interrupt handler's, or PR_SET_PDEATHSIG's) or the exit status 1 of
//! its watchdog.
//!
//! Peers are found by their command line: every argument of a run's processes that names a file
//! names one under the test's own temporary directory, which no other process mentions.

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

mod common;

use common::Reaped;

/// One run at a time: seven processes each on a 2-core machine.
static SERIAL: Mutex<()> = Mutex::new(());

/// The hang guard of every wait: its expiry means the test is stuck, not slow. What is waited
/// for takes seconds; nothing is asserted about how many.
const HANG_GUARD: Duration = Duration::from_secs(120);

/// The simulated length of every run, `duration_s` at its limit (1e6 s, 11.6 days): about 23 h
/// of wall time over Zenoh (~12x real time) and 8 h in process (~35x). Neither can end by itself
/// within [`HANG_GUARD`], even 100 times faster: a peer gone or a supervisor's exit within the
/// guard is the signal's doing (or a failure's), never the run's normal end.
const LONG_RUN: f64 = teleswarm_config::limits::MAX_DURATION_S;
const _: () = assert!(LONG_RUN / (35.0 * 100.0) > 120.0);

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Makes this process the reaper of its descendants' orphans (once; it stays so).
fn subreaper() {
    static ONCE: Once = Once::new();
    // SAFETY: prctl(PR_SET_CHILD_SUBREAPER, 1) takes no pointer.
    ONCE.call_once(|| assert_eq!(unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1) }, 0, "PR_SET_CHILD_SUBREAPER"));
}

/// The processes (pid, argv) with an argument that mentions `marker`, this one excepted.
fn processes_mentioning(marker: &Path) -> Vec<(u32, Vec<String>)> {
    let marker = marker.to_string_lossy().into_owned();
    let me = std::process::id();
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = entry.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else { continue };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let argv: Vec<String> =
            raw.split(|&b| b == 0).filter(|a| !a.is_empty()).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        if pid != me && argv.iter().any(|a| a.contains(&marker)) {
            found.push((pid, argv));
        }
    }
    found
}

/// The run's peer processes: those given a `--scenario` under `marker` (launcher wrappers too).
fn peers(marker: &Path) -> Vec<(u32, Vec<String>)> {
    processes_mentioning(marker).into_iter().filter(|(_, argv)| argv.iter().any(|a| a == "--scenario")).collect()
}

/// The run's janitor (`sh ... teleswarm-janitor STAGING`, src/run_dir.rs).
fn janitor(marker: &Path) -> u32 {
    let found =
        processes_mentioning(marker).into_iter().find(|(_, argv)| argv.iter().any(|a| a == "teleswarm-janitor"));
    found.expect("the run's janitor").0
}

/// Polls `done` until it holds or `limit` has passed; returns how long it took, or None.
fn within(limit: Duration, mut done: impl FnMut() -> bool) -> Option<Duration> {
    let start = Instant::now();
    loop {
        if done() {
            return Some(start.elapsed());
        }
        if start.elapsed() > limit {
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits for `done` under the [`HANG_GUARD`], whose expiry fails the test as stuck.
fn wait_for(what: &str, done: impl FnMut() -> bool) -> Duration {
    within(HANG_GUARD, done).unwrap_or_else(|| panic!("hang guard ({HANG_GUARD:?}) expired waiting for {what}: stuck"))
}

/// Kills whatever of the run is left when a test ends, passed or failed (for the next test).
struct Sweep<'a>(&'a Path);

impl Drop for Sweep<'_> {
    fn drop(&mut self) {
        for (pid, _) in processes_mentioning(self.0) {
            // SAFETY: kill(2) with a pid and a signal.
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
    }
}

/// `teleswarm run` of the default scenario, [`LONG_RUN`] long, into `tmp/run`; stderr into
/// `tmp/stderr`.
fn start_run(tmp: &Path, extra: &[&str]) -> Reaped {
    let err = std::fs::File::create(tmp.join("stderr")).unwrap();
    let child = common::teleswarm()
        .arg("run")
        .arg("--out")
        .arg(tmp.join("run"))
        .args(["--set", &format!("duration_s={LONG_RUN}")])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .unwrap();
    Reaped(child)
}

/// The staging directories (`.run.partial-<pid>`) in `tmp`.
fn staging(tmp: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(tmp)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().contains(".partial"))
        .collect()
}

/// Waits until the run is under way: `peers` processes up and uav1's trace being written.
fn wait_until_running(tmp: &Path, run: &mut Reaped, peer_processes: usize) {
    let running = within(HANG_GUARD, || {
        let traced =
            staging(tmp).iter().any(|s| std::fs::metadata(s.join("trace/uav1.csv")).is_ok_and(|m| m.len() > 0));
        traced && peers(tmp).len() >= peer_processes || run.0.try_wait().unwrap().is_some()
    });
    if running.is_none() || run.0.try_wait().unwrap().is_some() {
        panic!("the run did not get under way: {}", stderr_of(tmp));
    }
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on a process of this test's run.
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0, "kill({pid}, {sig})");
}

/// How the supervisor `run` ended (under the hang guard).
fn exit_status(run: &mut Reaped) -> ExitStatus {
    let mut status = None;
    wait_for("the supervisor to exit", || {
        status = run.0.try_wait().unwrap();
        status.is_some()
    });
    status.unwrap()
}

/// Reaps `pid`, a child of this test or an orphan it inherited as the subreaper (a peer whose
/// launcher shell is dying may not be one yet), and says how it ended (under the hang guard).
fn reap(pid: u32) -> ExitStatus {
    let mut status = None;
    wait_for(&format!("the process {pid} to end"), || {
        let mut raw = 0;
        // SAFETY: waitpid on one pid, no wait.
        let r = unsafe { libc::waitpid(pid as i32, &mut raw, libc::WNOHANG) };
        if r == pid as i32 {
            status = Some(ExitStatus::from_raw(raw));
        }
        status.is_some()
    });
    status.unwrap()
}

fn stderr_of(tmp: &Path) -> String {
    std::fs::read_to_string(tmp.join("stderr")).unwrap_or_default().replace('\r', "\n")
}

fn interrupt_zenoh_run(sig: i32, code: i32, name: &str) {
    let _one = serial();
    subreaper();
    let tmp = tempfile::tempdir().unwrap();
    let _sweep = Sweep(tmp.path());
    let mut run = start_run(tmp.path(), &[]);
    wait_until_running(tmp.path(), &mut run, 7);
    // The janitor held still: a staging gone when the supervisor has exited is the handler's doing.
    let janitor = janitor(tmp.path());
    signal(janitor, libc::SIGSTOP);
    let sent = Instant::now();
    signal(run.0.id(), sig);
    let status = exit_status(&mut run);
    // What is left the moment the supervisor has exited.
    let (left, staged) = (peers(tmp.path()), staging(tmp.path()));
    println!("{name}: the supervisor exited {:.3} s after the signal", sent.elapsed().as_secs_f64());
    signal(janitor, libc::SIGCONT);
    let err = stderr_of(tmp.path());
    assert_eq!(status.code(), Some(code), "{status}: {err}");
    assert!(left.is_empty(), "{name}: peers still running when the supervisor had exited: {left:?}\n{err}");
    assert!(staged.is_empty(), "{name}: the staging was still there when the supervisor had exited: {err}");
    assert!(!tmp.path().join("run").exists(), "{name}: an interrupted run writes no results: {err}");
    assert!(reap(janitor).success(), "the janitor, its pipe closed, removes nothing and exits");
    let said: Vec<&str> = err.lines().filter(|l| l.contains("interrupted by")).collect();
    assert_eq!(said.len(), 1, "one line says what was done: {err}");
    assert!(said[0].contains(name) && said[0].contains("stopped 7 peer processes"), "{err}");
    assert!(said[0].contains("removed the staging directory"), "{err}");
    assert!(!err.contains("error:"), "the peers it killed are not reported as a failure: {err}");
    assert!(processes_mentioning(tmp.path()).is_empty() && staging(tmp.path()).is_empty(), "nothing is left: {err}");
}

#[test]
fn sigint_stops_every_peer_of_a_zenoh_run_cleans_up_and_exits_130() {
    interrupt_zenoh_run(libc::SIGINT, 130, "SIGINT");
}

#[test]
fn sigterm_stops_every_peer_of_a_zenoh_run_cleans_up_and_exits_143() {
    interrupt_zenoh_run(libc::SIGTERM, 143, "SIGTERM");
}

#[test]
fn sigint_and_sigterm_to_an_in_process_run_clean_up_and_exit_130_and_143() {
    let _one = serial();
    subreaper();
    for (sig, code, name) in [(libc::SIGINT, 130, "SIGINT"), (libc::SIGTERM, 143, "SIGTERM")] {
        let tmp = tempfile::tempdir().unwrap();
        let _sweep = Sweep(tmp.path());
        let mut run = start_run(tmp.path(), &["--transport", "inproc"]);
        wait_until_running(tmp.path(), &mut run, 0);
        // As over Zenoh: the janitor held still, the handler alone can remove the staging.
        let janitor = janitor(tmp.path());
        signal(janitor, libc::SIGSTOP);
        signal(run.0.id(), sig);
        let status = exit_status(&mut run);
        let staged = staging(tmp.path());
        signal(janitor, libc::SIGCONT);
        let err = stderr_of(tmp.path());
        assert_eq!(status.code(), Some(code), "{status}: {err}");
        assert!(err.lines().any(|l| l.contains(&format!("interrupted by {name}"))), "{err}");
        assert!(staged.is_empty(), "{name}: the staging was still there when the supervisor had exited: {err}");
        assert!(!tmp.path().join("run").exists(), "{name} left {err}");
        assert!(reap(janitor).success(), "the janitor exits");
    }
}

#[test]
fn after_a_sigkill_of_the_supervisor_no_peer_and_no_staging_is_left() {
    let _one = serial();
    subreaper();
    let tmp = tempfile::tempdir().unwrap();
    let _sweep = Sweep(tmp.path());
    let mut run = start_run(tmp.path(), &[]);
    wait_until_running(tmp.path(), &mut run, 7);
    let running = peers(tmp.path());
    let janitor = janitor(tmp.path());
    let sent = Instant::now();
    signal(run.0.id(), libc::SIGKILL);
    let _ = run.0.wait();
    // Each peer is killed by its PR_SET_PDEATHSIG (SIGKILL), or by its watchdog (exit status 1),
    // long before the run's end (LONG_RUN away). Both can win: Linux sends the death signal when
    // the spawning thread exits but closes the sockets (the watchdog's cue) when the last thread
    // does, and which of the supervisor's threads exits last is the scheduler's choice; CI saw
    // one peer of seven exit 1. All seven get the signal at one instant, so without
    // PR_SET_PDEATHSIG none would die of SIGKILL.
    let ended: Vec<(u32, ExitStatus)> = running.iter().map(|(pid, _)| (*pid, reap(*pid))).collect();
    println!("SIGKILL: every peer gone {:.3} s after the signal: {ended:?}", sent.elapsed().as_secs_f64());
    assert!(
        ended.iter().all(|(_, s)| s.signal() == Some(libc::SIGKILL) || s.code() == Some(1)),
        "every peer dies of the supervisor's death (PR_SET_PDEATHSIG or its watchdog): {ended:?}"
    );
    assert!(
        ended.iter().any(|(_, s)| s.signal() == Some(libc::SIGKILL)),
        "PR_SET_PDEATHSIG killed at least one peer: {ended:?}"
    );
    // The janitor removes the staging, then exits; no result was ever written.
    assert!(reap(janitor).success(), "the janitor");
    assert!(staging(tmp.path()).is_empty(), "{:?}", staging(tmp.path()));
    assert!(!tmp.path().join("run").exists());
    assert!(processes_mentioning(tmp.path()).is_empty(), "{:?}", processes_mentioning(tmp.path()));
}

/// Each peer behind `sh -c '"$@";:' sh`, which forks: a death signal of the supervisor's child
/// reaches the shell only, the peer itself must notice the supervisor's liveliness token go.
#[test]
fn peers_behind_a_forking_launcher_exit_when_the_supervisor_is_sigkilled() {
    let _one = serial();
    subreaper();
    let tmp = tempfile::tempdir().unwrap();
    let _sweep = Sweep(tmp.path());
    let names = ["netem", "operator", "uav1", "uav2", "uav3", "uav4", "uav5"];
    let specs: Vec<String> = names.iter().map(|p| format!("{p}=sh -c \"$@\";: sh")).collect();
    let args: Vec<&str> = specs.iter().flat_map(|s| ["--peer-exec", s.as_str()]).collect();
    let mut run = start_run(tmp.path(), &args);
    // Seven shells and seven peers.
    wait_until_running(tmp.path(), &mut run, 14);
    let (shells, running): (Vec<_>, Vec<_>) = peers(tmp.path()).into_iter().partition(|(_, argv)| argv[0] == "sh");
    assert_eq!((shells.len(), running.len()), (7, 7), "{shells:?} {running:?}");
    // Each peer's stderr, held open: the janitor removes the staging with the supervisor gone.
    let logs = staging(tmp.path())[0].join("logs");
    let mut held: Vec<(&str, std::fs::File)> =
        names.iter().map(|p| (*p, std::fs::File::open(logs.join(format!("{p}.log"))).unwrap())).collect();
    let janitor = janitor(tmp.path());
    let sent = Instant::now();
    signal(run.0.id(), libc::SIGKILL);
    let _ = run.0.wait();
    let shells_ended: Vec<(u32, ExitStatus)> = shells.iter().map(|(pid, _)| (*pid, reap(*pid))).collect();
    let ended: Vec<(u32, ExitStatus)> = running.iter().map(|(pid, _)| (*pid, reap(*pid))).collect();
    println!("SIGKILL, forking launchers: every peer gone {:.3} s after the signal", sent.elapsed().as_secs_f64());
    assert!(shells_ended.iter().all(|(_, s)| s.signal() == Some(libc::SIGKILL)), "the shells: {shells_ended:?}");
    // Out of reach of the death signal, each peer ends by its watchdog: status 1, and says why.
    assert!(ended.iter().all(|(_, s)| s.code() == Some(1)), "the peers: {ended:?}");
    // netem watches the supervisor only; every other peer watches both, and whichever token it sees
    // go first (the supervisor's, or netem's as netem ends on the supervisor's loss) is its reason.
    for (peer, log) in &mut held {
        let mut said = String::new();
        std::io::Read::read_to_string(log, &mut said).unwrap();
        let supervisor = said.contains(&format!("{peer}: the supervisor is gone"));
        let netem = *peer != "netem" && said.contains(&format!("netem is gone: {peer} lost netem"));
        assert!(supervisor || netem, "{peer}: {said}");
    }
    assert!(reap(janitor).success(), "the janitor");
    assert!(staging(tmp.path()).is_empty() && !tmp.path().join("run").exists());
    assert!(processes_mentioning(tmp.path()).is_empty(), "{:?}", processes_mentioning(tmp.path()));
}

#[test]
fn a_sigstopped_peer_is_named_first_when_the_run_fails() {
    let _one = serial();
    let tmp = tempfile::tempdir().unwrap();
    let _sweep = Sweep(tmp.path());
    let mut run = start_run(tmp.path(), &[]);
    wait_until_running(tmp.path(), &mut run, 7);
    let is_uav3 = |argv: &Vec<String>| argv.windows(3).any(|w| w == ["agent", "--id", "3"]);
    let (uav3, _) = peers(tmp.path()).into_iter().find(|(_, argv)| is_uav3(argv)).expect("uav3's process");
    let stopped = Instant::now();
    signal(uav3, libc::SIGSTOP);
    // The others give up on it (Zenoh's lease, the peers' timeout); the run, LONG_RUN long and
    // stalled on uav3 anyway, cannot end by itself.
    let status = exit_status(&mut run);
    // What is left the moment the supervisor has exited: it stops and waits for every peer, and
    // kills its janitor and removes the staging itself, before it reports.
    let (left, staged) = (processes_mentioning(tmp.path()), staging(tmp.path()));
    println!("SIGSTOP: the run failed {:.3} s after uav3 was stopped", stopped.elapsed().as_secs_f64());
    let err = stderr_of(tmp.path());
    assert_eq!(status.code(), Some(2), "{status}: {err}");
    let first = err.lines().find(|l| l.starts_with("error:")).unwrap_or_else(|| panic!("no error: {err}"));
    assert!(first.contains("peer uav3 is frozen"), "the first line names the frozen peer: {err}");
    assert!(left.is_empty(), "processes still there when the supervisor had exited: {left:?}\n{err}");
    assert!(staged.is_empty(), "the staging was still there when the supervisor had exited: {err}");
}

/// A peer given `--supervisor` exits when the supervisor's liveliness token goes away (here the
/// test plays the supervisor); the same peer started by hand, as `teleswarm plan` prints it, arms
/// no watchdog and keeps waiting for netem as long as it is told to.
#[test]
fn a_peer_exits_when_its_supervisors_token_goes_and_only_then() {
    use teleswarm_runner::{ZenohEndpoints, open_session, runtime};
    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("scenario.toml");
    std::fs::write(&scenario, teleswarm_config::DEFAULT_SCENARIO_TOML).unwrap();
    let [supervisor, nobody] = common::free_loopback_ports::<2>().map(|p| format!("tcp/127.0.0.1:{p}"));
    let rt = runtime().unwrap();
    let session =
        rt.block_on(open_session(&ZenohEndpoints { listen: vec![supervisor.clone()], ..Default::default() })).unwrap();
    let key = teleswarm_proto::Keys::new("teleswarm").unwrap().recorder_alive();
    let token = rt.block_on(async { session.liveliness().declare_token(key).await }).unwrap();
    // Both wait for netem far longer than the hang guard: within it, only the token's going can
    // end the watched one.
    let patience = (10 * HANG_GUARD.as_secs()).to_string();
    let agent = |id: &str, extra: &[&str]| {
        common::teleswarm()
            .args(["agent", "--id", id, "--timeout-s", &patience, "--connect", &nobody])
            .arg("--scenario")
            .arg(&scenario)
            .arg("--trace-dir")
            .arg(tmp.path().join("trace"))
            .args(extra)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut alone = Reaped(agent("2", &[]));
    let mut watched = Reaped(agent("3", &["--supervisor", &supervisor]));
    // Time to start and, for the watched one, to see the token.
    std::thread::sleep(Duration::from_secs(3));
    let both_up = alone.0.try_wait().unwrap().is_none() && watched.0.try_wait().unwrap().is_none();
    rt.block_on(async { token.undeclare().await }).unwrap();
    let exited = within(HANG_GUARD, || watched.0.try_wait().unwrap().is_some());
    // The moment the watched one has exited, the other is still waiting.
    let alone_running = alone.0.try_wait().unwrap().is_none();
    let _ = watched.0.kill();
    let _ = watched.0.wait();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut watched.0.stderr.take().unwrap(), &mut err).unwrap();
    assert!(both_up, "both peers wait for netem while the supervisor is there: {err}");
    let exited =
        exited.unwrap_or_else(|| panic!("hang guard: the watched peer outlived its supervisor's token: {err}"));
    println!("the watched peer exited {:.3} s after the token was withdrawn", exited.as_secs_f64());
    assert!(err.contains("uav3: the supervisor is gone"), "{err}");
    assert!(alone_running, "a peer without --supervisor keeps waiting for netem");
}
