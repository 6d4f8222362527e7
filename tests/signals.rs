//! Signals to `teleswarm run` and to its peers: SIGINT and SIGTERM stop every peer, clean up and
//! exit 130 / 143 (both transports); after a SIGKILL of the supervisor the peers die with it, also
//! behind a launcher that forks (their liveliness watchdog); a SIGSTOPped peer is named first.
//!
//! Peers are found by their command line: every argument of a run's processes that names a file
//! names one under the test's own temporary directory, which no other process mentions.

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

mod common;

/// One run at a time: seven processes each on a 2-core machine.
static SERIAL: Mutex<()> = Mutex::new(());

/// How long a test waits for what must happen within 2 s.
const DEADLINE: Duration = Duration::from_secs(5);

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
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

/// `teleswarm run` of the default scenario, shortened, into `tmp/run`; stderr into `tmp/stderr`.
fn start_run(tmp: &Path, extra: &[&str]) -> Child {
    let err = std::fs::File::create(tmp.join("stderr")).unwrap();
    common::teleswarm()
        .arg("run")
        .arg("--out")
        .arg(tmp.join("run"))
        .args(["--set", "duration_s=150"])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .unwrap()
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
fn wait_until_running(tmp: &Path, run: &mut Child, peer_processes: usize) {
    let running = within(Duration::from_secs(60), || {
        let traced =
            staging(tmp).iter().any(|s| std::fs::metadata(s.join("trace/uav1.csv")).is_ok_and(|m| m.len() > 0));
        traced && peers(tmp).len() >= peer_processes
    });
    if running.is_none() {
        let _ = run.kill();
        panic!("the run did not get under way: {}", std::fs::read_to_string(tmp.join("stderr")).unwrap_or_default());
    }
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on a child of this test.
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0, "kill({pid}, {sig})");
}

/// The exit status code of `run`, which must end within `limit`.
fn exit_code(run: &mut Child, limit: Duration) -> Option<i32> {
    let mut status = None;
    within(limit, || {
        status = run.try_wait().unwrap();
        status.is_some()
    });
    match status {
        Some(s) => s.code(),
        None => {
            let _ = run.kill();
            panic!("the supervisor did not exit within {limit:?}");
        }
    }
}

/// Asserts that no process of the run is left within [`DEADLINE`] of `since` (the signal) and
/// returns how long after `since` they were all gone.
fn assert_all_gone(tmp: &Path, what: &str, since: Instant) -> Duration {
    let took = within(DEADLINE.saturating_sub(since.elapsed()), || processes_mentioning(tmp).is_empty())
        .map(|_| since.elapsed());
    let left = processes_mentioning(tmp);
    for (pid, _) in &left {
        signal(*pid, libc::SIGKILL); // do not leave them to the next test
    }
    let took = took.unwrap_or_else(|| panic!("{what}: processes still alive after {DEADLINE:?}: {left:?}"));
    println!("{what}: every process of the run gone {:.3} s after the signal", took.as_secs_f64());
    took
}

fn stderr_of(tmp: &Path) -> String {
    std::fs::read_to_string(tmp.join("stderr")).unwrap().replace('\r', "\n")
}

fn interrupt_zenoh_run(sig: i32, code: i32, name: &str) {
    let _one = serial();
    let tmp = tempfile::tempdir().unwrap();
    let mut run = start_run(tmp.path(), &[]);
    wait_until_running(tmp.path(), &mut run, 7);
    let sent = Instant::now();
    signal(run.id(), sig);
    assert_eq!(exit_code(&mut run, DEADLINE), Some(code), "{}", stderr_of(tmp.path()));
    let exited = sent.elapsed();
    println!("{name}: the supervisor exited {:.3} s after the signal", exited.as_secs_f64());
    assert_all_gone(tmp.path(), name, sent);
    let err = stderr_of(tmp.path());
    let said: Vec<&str> = err.lines().filter(|l| l.contains("interrupted by")).collect();
    assert_eq!(said.len(), 1, "one line says what was done: {err}");
    assert!(said[0].contains(name) && said[0].contains("stopped 7 peer processes"), "{err}");
    assert!(!err.contains("error:"), "the peers it killed are not reported as a failure: {err}");
    assert!(staging(tmp.path()).is_empty() && !tmp.path().join("run").exists(), "nothing is left: {err}");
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
    for (sig, code, name) in [(libc::SIGINT, 130, "SIGINT"), (libc::SIGTERM, 143, "SIGTERM")] {
        let tmp = tempfile::tempdir().unwrap();
        let mut run = start_run(tmp.path(), &["--transport", "inproc", "--set", "duration_s=2000"]);
        wait_until_running(tmp.path(), &mut run, 0);
        signal(run.id(), sig);
        assert_eq!(exit_code(&mut run, DEADLINE), Some(code), "{}", stderr_of(tmp.path()));
        let err = stderr_of(tmp.path());
        assert!(err.lines().any(|l| l.contains(&format!("interrupted by {name}"))), "{err}");
        assert!(staging(tmp.path()).is_empty() && !tmp.path().join("run").exists(), "{name} left {err}");
    }
}

#[test]
fn after_a_sigkill_of_the_supervisor_no_peer_and_no_staging_is_left() {
    let _one = serial();
    let tmp = tempfile::tempdir().unwrap();
    let mut run = start_run(tmp.path(), &[]);
    wait_until_running(tmp.path(), &mut run, 7);
    let sent = Instant::now();
    signal(run.id(), libc::SIGKILL);
    let _ = run.wait();
    assert_all_gone(tmp.path(), "SIGKILL", sent);
    // The janitor removes the staging.
    assert!(within(DEADLINE, || staging(tmp.path()).is_empty()).is_some(), "{:?}", staging(tmp.path()));
    assert!(!tmp.path().join("run").exists());
}

/// Each peer behind `sh -c '"$@";:' sh`, which forks: a death signal of the supervisor's child
/// reaches the shell only, the peer itself must notice the supervisor's liveliness token go.
#[test]
fn peers_behind_a_forking_launcher_exit_when_the_supervisor_is_sigkilled() {
    let _one = serial();
    let tmp = tempfile::tempdir().unwrap();
    let specs: Vec<String> = ["netem", "operator", "uav1", "uav2", "uav3", "uav4", "uav5"]
        .iter()
        .map(|p| format!("{p}=sh -c \"$@\";: sh"))
        .collect();
    let args: Vec<&str> = specs.iter().flat_map(|s| ["--peer-exec", s.as_str()]).collect();
    let mut run = start_run(tmp.path(), &args);
    // Seven shells and seven peers.
    wait_until_running(tmp.path(), &mut run, 14);
    let sent = Instant::now();
    signal(run.id(), libc::SIGKILL);
    let _ = run.wait();
    assert_all_gone(tmp.path(), "SIGKILL, forking launchers", sent);
}

#[test]
fn a_sigstopped_peer_is_named_first_when_the_run_fails() {
    let _one = serial();
    let tmp = tempfile::tempdir().unwrap();
    let mut run = start_run(tmp.path(), &[]);
    wait_until_running(tmp.path(), &mut run, 7);
    let is_uav3 = |argv: &Vec<String>| argv.windows(3).any(|w| w == ["agent", "--id", "3"]);
    let (uav3, _) = peers(tmp.path()).into_iter().find(|(_, argv)| is_uav3(argv)).expect("uav3's process");
    let stopped = Instant::now();
    signal(uav3, libc::SIGSTOP);
    // The others give up on it within Zenoh's lease (10 s) or the peers' timeout (30 s).
    let code = exit_code(&mut run, Duration::from_secs(90));
    println!("SIGSTOP: the run failed {:.3} s after uav3 was stopped", stopped.elapsed().as_secs_f64());
    let err = stderr_of(tmp.path());
    assert_eq!(code, Some(2), "{err}");
    let first = err.lines().find(|l| l.starts_with("error:")).unwrap_or_else(|| panic!("no error: {err}"));
    assert!(first.contains("peer uav3 is frozen"), "the first line names the frozen peer: {err}");
    assert_all_gone(tmp.path(), "SIGSTOP (after the supervisor exited)", Instant::now());
    assert!(staging(tmp.path()).is_empty(), "{err}");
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
    let free = || {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        format!("tcp/127.0.0.1:{}", l.local_addr().unwrap().port())
    };
    let (supervisor, nobody) = (free(), free());
    let rt = runtime().unwrap();
    let session =
        rt.block_on(open_session(&ZenohEndpoints { listen: vec![supervisor.clone()], ..Default::default() })).unwrap();
    let key = teleswarm_proto::Keys::new("teleswarm").unwrap().recorder_alive();
    let token = rt.block_on(async { session.liveliness().declare_token(key).await }).unwrap();
    let agent = |id: &str, extra: &[&str]| {
        common::teleswarm()
            .args(["agent", "--id", id, "--timeout-s", "60", "--connect", &nobody])
            .arg("--scenario")
            .arg(&scenario)
            .arg("--trace-dir")
            .arg(tmp.path().join("trace"))
            .args(extra)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut alone = agent("2", &[]);
    let mut watched = agent("3", &["--supervisor", &supervisor]);
    // Time to start and, for the watched one, to see the token.
    std::thread::sleep(Duration::from_secs(3));
    let both_up = alone.try_wait().unwrap().is_none() && watched.try_wait().unwrap().is_none();
    rt.block_on(async { token.undeclare().await }).unwrap();
    let exited = within(DEADLINE, || watched.try_wait().unwrap().is_some());
    let alone_running = alone.try_wait().unwrap().is_none();
    for c in [&mut alone, &mut watched] {
        let _ = c.kill();
        let _ = c.wait();
    }
    let mut err = String::new();
    std::io::Read::read_to_string(&mut watched.stderr.take().unwrap(), &mut err).unwrap();
    assert!(both_up, "both peers wait for netem while the supervisor is there: {err}");
    let exited = exited.unwrap_or_else(|| panic!("the watched peer outlived its supervisor's token: {err}"));
    println!("the watched peer exited {:.3} s after the token was withdrawn", exited.as_secs_f64());
    assert!(err.contains("uav3: the supervisor is gone"), "{err}");
    assert!(alone_running, "a peer without --supervisor keeps waiting for netem");
}
