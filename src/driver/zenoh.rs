//! `teleswarm run --transport zenoh`: every peer as its own OS process on loopback.
//!
//! The supervisor starts netem (listening on a free loopback port), the operator and every agent
//! (connecting to it) as child processes of this same executable (`teleswarm netem|operator|agent`),
//! shows the progress from the live `obs` stream, takes the figures from each peer's observation
//! log (`--obs-log`: the same ground truth the in-process driver records, which a stream could
//! lose under load), and watches the children: a peer that dies is reported with its exit status and the tail of its
//! stderr, the others are stopped, and no process is left behind.
//!
//! With `network.endpoints` in the scenario the peers use those endpoints instead of loopback, and
//! a launcher per peer (`--peer-exec uav2='ip netns exec h3'`, or `ssh h3`) starts each one where it
//! belongs: the supervisor still owns every peer as its child process, so a dead peer is still
//! named and nothing is left behind (as long as the launcher execs the peer or passes its fate on).
//! Peers die with the supervisor however it ends: SIGINT/SIGTERM (src/interrupt.rs kills them),
//! SIGKILL (PR_SET_PDEATHSIG), and behind a launcher that forks, their watchdog (`--supervisor`).

use crate::driver::inproc::RunResult;
use crate::metrics::MetricsRecorder;
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use teleswarm_config::Scenario;
use teleswarm_netem::process::NetemReport;
use teleswarm_proto::clock::decode_obs_sample;
use teleswarm_proto::driver::{ClockMode, ZenohEndpoints, open_session, parse_endpoint, runtime};
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter, Rejects};
use teleswarm_proto::{Keys, Observation, PeerId, SimTime};

pub struct ZenohRun {
    pub clock: ClockMode,
    /// The scenario file the children load (the staged, resolved `scenario.toml`).
    pub scenario_file: PathBuf,
    pub trace_dir: PathBuf,
    pub log_dir: PathBuf,
    pub netem_report: PathBuf,
    /// Extra endpoints every peer connects to: observers (recorders, viewers, tests) listening there
    /// get every peer's publications directly.
    pub observers: Vec<String>,
    /// The executable with the `netem|operator|agent` subcommands; `None`: this one.
    pub peer_exe: Option<PathBuf>,
    /// A command prefix per peer, e.g. `ip netns exec h2` or `ssh h2`: the peer runs as
    /// `PREFIX... EXE ROLE ARGS...`. The prefix must end in the peer's process (exec, not fork)
    /// or pass its exit status and signals through, so that the supervisor still sees it.
    pub launchers: BTreeMap<PeerId, Vec<String>>,
    /// Where the recorder (this supervisor) listens [default: a free loopback port; with
    /// `network.endpoints`, a free port on netem's address].
    pub recorder_listen: Option<String>,
    /// Virtual time: netem's grants, up to the lookahead or one step each.
    pub window: teleswarm_netem::conductor::Window,
}

/// The part of a peer's `--report` JSON the supervisor reads.
#[derive(serde::Deserialize)]
struct PeerProcessReport {
    events: Vec<teleswarm_proto::PeerEvent>,
    /// Samples the peer published on `obs`.
    #[serde(default)]
    observed: u64,
    #[serde(default)]
    rejected: Rejects,
    /// Wall time: how the peer kept to the clock.
    #[serde(flatten)]
    clock: crate::summary::PeerClock,
}

/// The samples of an `--obs-log` file, in order. A cut-off last record is what a SIGKILL in the
/// middle of a write leaves: accepted (and dropped) only when the peer was killed.
fn read_obs_log(path: &Path, killed: bool) -> anyhow::Result<Vec<(SimTime, Observation)>> {
    let bytes = std::fs::read(path).with_context(|| format!("no observation log at {}", path.display()))?;
    let mut out = Vec::new();
    let mut rest = &bytes[..];
    while !rest.is_empty() {
        let whole = rest.len() >= 4 && {
            let n = u32::from_le_bytes(rest[..4].try_into().expect("4 bytes")) as usize;
            rest.len() >= 4 + n
        };
        if !whole {
            if killed {
                break;
            }
            bail!("{}: the last record is cut off", path.display());
        }
        let n = u32::from_le_bytes(rest[..4].try_into().expect("4 bytes")) as usize;
        let sample = decode_obs_sample(&zenoh::bytes::ZBytes::from(rest[4..4 + n].to_vec()))
            .with_context(|| format!("{}: record {} does not decode", path.display(), out.len()))?;
        out.push(sample);
        rest = &rest[4 + n..];
    }
    Ok(out)
}

fn read_report(path: &Path) -> anyhow::Result<PeerProcessReport> {
    let text = std::fs::read_to_string(path).with_context(|| format!("no report at {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a valid report", path.display()))
}

struct Supervised {
    peer: PeerId,
    child: Child,
    log: PathBuf,
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        crate::interrupt::forget_peer(self.child.id());
    }
}

fn free_loopback_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("no free loopback port")?;
    Ok(l.local_addr()?.port())
}

fn tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

/// A free TCP port on `host` (an address of this machine), as an endpoint.
fn free_endpoint_on(host: &str) -> Result<String> {
    let ip: std::net::IpAddr = host.parse().with_context(|| format!("`{host}` is not an IP address"))?;
    let l = std::net::TcpListener::bind((ip, 0)).with_context(|| format!("no free port on {host}"))?;
    let port = l.local_addr()?.port();
    Ok(if ip.is_ipv6() { format!("tcp/[{ip}]:{port}") } else { format!("tcp/{ip}:{port}") })
}

fn spawn(
    launcher: Option<&Vec<String>>,
    exe: &Path,
    role: &str,
    extra: &[String],
    common: &[String],
    log: &Path,
) -> Result<Child> {
    let err = std::fs::File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
    let mut cmd = match launcher.and_then(|l| l.split_first()) {
        Some((first, rest)) => {
            let mut c = Command::new(first);
            c.args(rest).arg(exe);
            c
        }
        None => Command::new(exe),
    };
    die_with_parent(&mut cmd);
    let child = cmd
        .arg(role)
        .args(extra)
        .args(common)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .with_context(|| format!("cannot start `{} {role}`", exe.display()))?;
    // SIGINT/SIGTERM kill it (src/interrupt.rs).
    crate::interrupt::register_peer(child.id());
    Ok(child)
}

/// Makes the child get SIGKILL when its parent dies, however it dies (PR_SET_PDEATHSIG). Linux
/// ties it to the thread that spawned the child, which here is the one that runs the whole
/// supervision. A launcher that forks instead of exec'ing is not covered: the peer's watchdog
/// (`--supervisor`) is.
fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: getpid before the fork; prctl and getppid are async-signal-safe, as pre_exec needs.
    let parent = unsafe { libc::getpid() };
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent died before the prctl: the signal will never come.
            if libc::getppid() != parent {
                return Err(std::io::Error::other("the supervisor is gone"));
            }
            Ok(())
        });
    }
}

fn flags(flag: &str, values: &[String]) -> Vec<String> {
    values.iter().flat_map(|v| [flag.to_string(), v.clone()]).collect()
}

/// How long the peers have to notice that netem was killed (Zenoh's default lease, 10 s, plus margin).
const NETEM_LOSS_LIMIT: Duration = Duration::from_secs(15);

/// How long the supervisor waits, after the first failed exit, for the others that fall with it.
const FAILURE_GRACE: Duration = Duration::from_millis(1500);

/// Whether `pid` is stopped (SIGSTOP, SIGTSTP, a debugger): state `T` or `t` in /proc/<pid>/stat.
fn is_stopped(pid: u32) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // The state follows the command name, which is in parentheses and may hold anything.
    stat.rsplit_once(')').is_some_and(|(_, rest)| matches!(rest.trim_start().chars().next(), Some('T' | 't')))
}

/// Names the peer that failed first and what followed. One death brings down others within
/// milliseconds (netem sees the peer go and stops, then the peers see netem go), faster than the
/// poll, so the cause is chosen by evidence, not by poll order: a peer that is stopped (frozen)
/// when the others fail is the cause, since they fail for want of it; then a peer killed by a
/// signal, hit from outside; otherwise the first failed exit seen.
async fn failure_report(children: &mut [Supervised]) -> String {
    use std::os::unix::process::ExitStatusExt;
    // Before the grace period: the frozen peer is still there, stopped, while the others fail.
    let frozen: Vec<PeerId> = children.iter().filter(|c| is_stopped(c.child.id())).map(|c| c.peer).collect();
    let mut failed: Vec<(usize, std::process::ExitStatus)> = Vec::new();
    let since = Instant::now();
    loop {
        for (i, c) in children.iter_mut().enumerate() {
            if failed.iter().any(|(j, _)| *j == i) {
                continue;
            }
            if let Ok(Some(status)) = c.child.try_wait()
                && !status.success()
            {
                failed.push((i, status));
            }
        }
        let all_exited = children.iter_mut().all(|c| !matches!(c.child.try_wait(), Ok(None)));
        if all_exited || since.elapsed() > FAILURE_GRACE {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // Stable: among equals the first seen stays first.
    failed.sort_by_key(|(_, status)| status.signal().is_none());
    let describe = |status: &std::process::ExitStatus| match status.signal() {
        Some(9) => "was killed by signal 9 (SIGKILL)".to_string(),
        Some(sig) => format!("was killed by signal {sig}"),
        None => format!("exited with {status}"),
    };
    if let Some(first) = frozen.first() {
        let then: Vec<String> =
            failed.iter().map(|(i, st)| format!("{} {}", children[*i].peer, describe(st))).collect();
        let mut msg = format!(
            "peer {first} is frozen (stopped by SIGSTOP or a debugger, never resumed), and the run cannot go on without it"
        );
        if frozen.len() > 1 {
            let others: Vec<String> = frozen[1..].iter().map(|p| p.to_string()).collect();
            msg.push_str(&format!("\nalso frozen: {}", others.join(", ")));
        }
        msg.push_str(&format!("\nthen: {}", then.join(", ")));
        if let Some((i, _)) = failed.first() {
            let c = &children[*i];
            msg.push_str(&format!("\nthe last lines of {}'s stderr:\n{}", c.peer, tail(&c.log, 12)));
        }
        return msg;
    }
    let Some((cause, status)) = failed.first() else {
        return "a peer failed but its exit status could not be read".to_string();
    };
    let c = &children[*cause];
    let mut msg = format!("peer {} {}; the last lines of its stderr:\n{}", c.peer, describe(status), tail(&c.log, 12));
    if failed.len() > 1 {
        let then: Vec<String> =
            failed[1..].iter().map(|(i, st)| format!("{} {}", children[*i].peer, describe(st))).collect();
        msg.push_str(&format!("\nthen: {}", then.join(", ")));
    }
    msg
}

/// A process fault of the scenario, as the supervisor applies it.
struct ProcessFault {
    /// On the tick grid (the first tick at or after `at_s`), as netem's conductor places it.
    at: SimTime,
    peer: PeerId,
    /// `Some(duration)` for a freeze (SIGSTOP, then SIGCONT after that long), `None` for a kill.
    freeze_for: Option<Duration>,
    what: String,
    state: FaultState,
}

#[derive(Clone, Copy, PartialEq)]
enum FaultState {
    Pending,
    Frozen(Instant),
    Done,
}

fn process_faults(s: &Scenario) -> Vec<ProcessFault> {
    let h = s.physics_step().as_nanos();
    let on_grid = |t: f64| SimTime::from_nanos(SimTime::from_secs_f64(t).as_nanos().div_ceil(h) * h);
    let mut faults: Vec<ProcessFault> = s
        .faults
        .iter()
        .filter_map(|f| {
            let peer: PeerId = f.process_peer()?.parse().ok()?;
            let freeze_for = match f {
                teleswarm_config::Fault::Freeze { at_s, until_s, .. } => {
                    Some(Duration::from_secs_f64(until_s.unwrap_or(s.duration_s) - at_s))
                }
                _ => None,
            };
            Some(ProcessFault {
                at: on_grid(f.at_s()),
                peer,
                freeze_for,
                what: f.describe(),
                state: FaultState::Pending,
            })
        })
        .collect();
    faults.sort_by_key(|f| f.at);
    faults
}

/// Sends `signal` (`STOP`, `CONT`) to a child through kill(1): std has no portable call for it.
fn signal(child: &Child, signal: &str) -> Result<()> {
    let status = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .with_context(|| format!("cannot run `kill -{signal}`"))?;
    if !status.success() {
        bail!("`kill -{signal} {}` failed: {status}", child.id());
    }
    Ok(())
}

/// Runs the scenario with one process per peer; `progress` gets the fraction of simulated time done.
pub fn run(s: &Scenario, z: &ZenohRun, mut progress: impl FnMut(f64)) -> Result<RunResult> {
    let command_start = std::time::SystemTime::now();
    let exe = match &z.peer_exe {
        Some(exe) => exe.clone(),
        None => std::env::current_exe().context("cannot find the teleswarm executable")?,
    };
    let peers: Vec<PeerId> =
        std::iter::once(PeerId::Operator).chain(s.uav_ids().into_iter().map(PeerId::Uav)).collect();
    for p in z.launchers.keys() {
        if *p != PeerId::Netem && !peers.contains(p) {
            bail!("a launcher names `{p}`, which is not a peer of scenario `{}`", s.name);
        }
    }
    // Endpoints: the scenario's (`network.endpoints`, several hosts), or free loopback ports.
    let on_hosts = !s.network.endpoints.is_empty();
    let (netem_listen, netem_at) = if on_hosts {
        (s.peer_endpoints("netem").listen, s.netem_connect_endpoints())
    } else {
        let ep = format!("tcp/127.0.0.1:{}", free_loopback_port()?);
        (vec![ep.clone()], vec![ep])
    };
    // The recorder listens too, and every peer connects to it: ground truth goes straight to it
    // instead of relying on netem to broker between peers.
    let recorder_endpoint = match &z.recorder_listen {
        Some(ep) => {
            parse_endpoint(ep).map_err(|e| anyhow::anyhow!("the recorder's endpoint: {e}"))?;
            ep.clone()
        }
        None if on_hosts => {
            let (host, _) = parse_endpoint(&netem_at[0]).map_err(anyhow::Error::msg)?;
            free_endpoint_on(&host).with_context(|| {
                format!("the recorder listens on netem's address {host} unless told where (--recorder-listen)")
            })?
        }
        None => format!("tcp/127.0.0.1:{}", free_loopback_port()?),
    };
    let (_, recorder_port) = parse_endpoint(&recorder_endpoint).map_err(anyhow::Error::msg)?;
    let run_name = format!("run{}x{recorder_port}", std::process::id());
    let clock = match z.clock {
        ClockMode::Virtual => "virtual",
        ClockMode::Wall => "wall",
    };
    std::fs::create_dir_all(&z.log_dir)?;
    let common: Vec<String> = vec![
        "--scenario".into(),
        z.scenario_file.display().to_string(),
        "--run".into(),
        run_name.clone(),
        "--clock".into(),
        clock.into(),
        "--trace-dir".into(),
        z.trace_dir.display().to_string(),
        // Every peer exits when this process's liveliness token goes (proto/src/driver/watchdog.rs).
        "--supervisor".into(),
        recorder_endpoint.clone(),
    ];
    // Every peer's endpoints are passed explicitly (they override the scenario's): its own, then
    // the recorder and the observers.
    let endpoint_args = |listen: &[String], connect: &[String]| {
        let mut connect = connect.to_vec();
        connect.push(recorder_endpoint.clone());
        connect.extend(z.observers.iter().cloned());
        let mut a = flags("--listen", listen);
        a.extend(flags("--connect", &connect));
        a
    };
    let mut children = Vec::new();
    let netem_log = z.log_dir.join("netem.log");
    let mut netem_args = vec!["--report".into(), z.netem_report.display().to_string(), "--await-recorder".into()];
    if z.window == teleswarm_netem::conductor::Window::Step {
        netem_args.extend(["--window".to_string(), "step".to_string()]);
    }
    let netem_own = if on_hosts { s.peer_endpoints("netem").connect } else { Vec::new() };
    netem_args.extend(endpoint_args(&netem_listen, &netem_own));
    children.push(Supervised {
        peer: PeerId::Netem,
        child: spawn(z.launchers.get(&PeerId::Netem), &exe, "netem", &netem_args, &common, &netem_log)?,
        log: netem_log,
    });
    let peer_args = |peer: PeerId| {
        if on_hosts {
            let e = s.peer_endpoints(&peer.to_string());
            endpoint_args(&e.listen, &e.connect)
        } else {
            endpoint_args(&[], &netem_at)
        }
    };
    // Each peer reports its counters and events (for events.csv) here when it ends.
    let report_of = |p: PeerId| z.log_dir.join(format!("{p}.json"));
    // And every observation sample it publishes here, for the figures.
    let obs_log_of = |p: PeerId| z.log_dir.join(format!("{p}.obs"));
    // And its events as they are raised: what a killed peer raised before the kill.
    let events_log_of = |p: PeerId| z.log_dir.join(format!("{p}.events"));
    let report_arg = |p: PeerId| {
        [
            "--report".to_string(),
            report_of(p).display().to_string(),
            "--obs-log".to_string(),
            obs_log_of(p).display().to_string(),
            "--events-log".to_string(),
            events_log_of(p).display().to_string(),
        ]
    };
    let op_log = z.log_dir.join("operator.log");
    children.push(Supervised {
        peer: PeerId::Operator,
        child: spawn(
            z.launchers.get(&PeerId::Operator),
            &exe,
            "operator",
            &[peer_args(PeerId::Operator), report_arg(PeerId::Operator).to_vec()].concat(),
            &common,
            &op_log,
        )?,
        log: op_log,
    });
    for id in s.uav_ids() {
        let peer = PeerId::Uav(id);
        let log = z.log_dir.join(format!("uav{id}.log"));
        let mut args = vec!["--id".to_string(), id.to_string()];
        args.extend(peer_args(peer));
        args.extend(report_arg(peer));
        let child = spawn(z.launchers.get(&peer), &exe, "agent", &args, &common, &log)?;
        children.push(Supervised { peer, child, log });
    }

    let keys = Keys::new(&run_name).map_err(anyhow::Error::msg)?;
    let mut faults = process_faults(s);
    // Killed peers and when: the recorder drops them from then on, their exits are expected.
    let killed: Vec<(PeerId, SimTime)> =
        faults.iter().filter(|f| f.freeze_for.is_none()).map(|f| (f.peer, f.at)).collect();
    let mut driver_events: Vec<teleswarm_proto::PeerEvent> = Vec::new();
    let recorder_rejects = std::sync::Arc::new(RejectCounter::default());
    let rt = runtime()?;
    let metrics = rt.block_on(async {
        let session = open_session(&ZenohEndpoints {
            listen: vec![recorder_endpoint.clone()],
            connect: netem_at.clone(),
            ..Default::default()
        })
        .await
        .map_err(|e| anyhow::anyhow!("the supervisor cannot join the run: {e}"))?;
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
        // What the recorder drops from obs/* (docs/wire.md, "Bad input"); the callback only counts.
        let counter = std::sync::Arc::clone(&recorder_rejects);
        let observed = peers.clone();
        let _obs = session
            .declare_subscriber(keys.obs_all())
            .callback(move |sample| {
                let peer = Keys::last_peer(sample.key_expr().as_str()).filter(|p| observed.contains(p));
                match (peer, decode_obs_sample(sample.payload())) {
                    (Some(peer), Ok((t, obs))) if obs.peer() == peer => {
                        let _ = tx.send((peer, t));
                    }
                    (_, Err(e)) => counter.count(KeyFamily::Obs, Cause::of(&e)),
                    (_, Ok(_)) => counter.count(KeyFamily::Obs, Cause::WrongKey),
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot subscribe to obs: {e}"))?;
        // The simulated time, for the process faults: the ends of netem's grants in virtual time (the clock
        // waits at a kill's tick until the victim is gone), the samples' times in wall time.
        let (tick_tx, mut tick_rx) = tokio::sync::mpsc::unbounded_channel();
        let tick_key = keys.tick(PeerId::Operator).replace("/clock/tick/operator", "/clock/tick/*");
        let _ticks = if faults.is_empty() {
            None
        } else {
            Some(
                session
                    .declare_subscriber(tick_key)
                    .callback(move |sample| {
                        if let Ok(g) = teleswarm_proto::clock::decode_grant(sample.payload()) {
                            let _ = tick_tx.send(g.to);
                        }
                    })
                    .await
                    .map_err(|e| anyhow::anyhow!("cannot subscribe to the clock: {e}"))?,
            )
        };
        // Netem starts the clock only once this token is seen: no sample is published unheard.
        let _token = session
            .liveliness()
            .declare_token(keys.recorder_alive())
            .await
            .map_err(|e| anyhow::anyhow!("cannot declare the recorder: {e}"))?;
        let mut recorder = MetricsRecorder::new(s)?;
        for &(p, at) in &killed {
            recorder.lose(p, at);
        }
        let alive_at = |p: &PeerId, t: SimTime| !killed.iter().any(|(k, at)| k == p && t >= *at);
        let expected_at = |t: SimTime| peers.iter().filter(|p| alive_at(p, t)).count();
        let mut sim_now = SimTime::ZERO;
        let mut netem_killed: Option<(String, Instant)> = None;
        let end = s.end_time().as_secs_f64().max(1e-9);
        let started = Instant::now();
        // Progress is the slowest peer's latest sample, not the last complete instant: the obs
        // stream drops samples under load (Drop congestion control), and one lost sample must not
        // freeze the progress until the end.
        let mut latest: BTreeMap<PeerId, SimTime> = BTreeMap::new();
        let mut shown = SimTime::ZERO;
        loop {
            while let Ok((peer, t)) = rx.try_recv() {
                if !alive_at(&peer, t) {
                    continue; // a killed peer's samples from its last instants
                }
                let l = latest.entry(peer).or_insert(t);
                *l = (*l).max(t);
                if z.clock == ClockMode::Wall {
                    sim_now = sim_now.max(t);
                }
            }
            while let Ok(t) = tick_rx.try_recv() {
                sim_now = sim_now.max(t);
            }
            for f in faults.iter_mut() {
                let Some(c) = children.iter_mut().find(|c| c.peer == f.peer) else { continue };
                match f.state {
                    FaultState::Pending if sim_now >= f.at => {
                        match f.freeze_for {
                            None => {
                                let _ = c.child.kill(); // SIGKILL
                                if f.peer == PeerId::Netem {
                                    netem_killed = Some((f.what.clone(), Instant::now()));
                                }
                                f.state = FaultState::Done;
                            }
                            Some(_) => {
                                signal(&c.child, "STOP")?;
                                f.state = FaultState::Frozen(Instant::now());
                            }
                        }
                        driver_events.push(teleswarm_proto::PeerEvent {
                            time: f.at,
                            kind: "fault_start".into(),
                            detail: f.what.clone(),
                        });
                    }
                    FaultState::Frozen(since) if since.elapsed() >= f.freeze_for.unwrap_or_default() => {
                        signal(&c.child, "CONT")?;
                        f.state = FaultState::Done;
                        driver_events.push(teleswarm_proto::PeerEvent {
                            time: sim_now,
                            kind: "fault_end".into(),
                            detail: format!(
                                "{} (thawed after {:.3} s of wall time)",
                                f.what,
                                since.elapsed().as_secs_f64()
                            ),
                        });
                    }
                    _ => {}
                }
            }
            let alive_latest: Vec<SimTime> = latest.iter().filter(|(p, t)| alive_at(p, **t)).map(|(_, &t)| t).collect();
            if latest.len() >= expected_at(shown)
                && let Some(&slowest) = alive_latest.iter().min()
                && slowest > shown
            {
                shown = slowest;
                progress(slowest.as_secs_f64() / end);
            }
            // Children: all done, or one failed.
            let mut all_done = true;
            let mut failed = false;
            for c in children.iter_mut() {
                let expected_death = killed.iter().any(|(p, _)| *p == c.peer)
                    && faults.iter().any(|f| f.peer == c.peer && f.state == FaultState::Done);
                match c.child.try_wait()? {
                    None => all_done = false,
                    Some(status) if status.success() => {}
                    Some(_) if expected_death && c.peer != PeerId::Netem => {}
                    Some(_) => failed = true,
                }
            }
            if let Some((what, at)) = &netem_killed {
                // netem is gone: every peer must notice (its liveliness token) and stop on its
                // own, within the lease; the run then ends naming netem.
                let others_done = children
                    .iter_mut()
                    .filter(|c| c.peer != PeerId::Netem)
                    .all(|c| !matches!(c.child.try_wait(), Ok(None)));
                if others_done || at.elapsed() > NETEM_LOSS_LIMIT {
                    let stopped = at.elapsed().as_secs_f64();
                    let mut lines = Vec::new();
                    for c in children.iter_mut().filter(|c| c.peer != PeerId::Netem) {
                        let last = tail(&c.log, 1);
                        match c.child.try_wait() {
                            Ok(Some(status)) => lines.push(format!("  {} exited with {status}: {last}", c.peer)),
                            _ => lines.push(format!("  {} was still running and is stopped now", c.peer)),
                        }
                    }
                    drop(children);
                    let verdict = if others_done {
                        format!("every peer stopped within {stopped:.3} s of the kill")
                    } else {
                        format!("not every peer stopped within {stopped:.3} s of the kill")
                    };
                    bail!("netem is gone (the scenario's fault `{what}`); {verdict}:\n{}", lines.join("\n"));
                }
            } else if failed {
                let report = failure_report(&mut children).await;
                drop(children);
                bail!("{report}");
            }
            if all_done {
                break;
            }
            if started.elapsed() > Duration::from_secs(24 * 3600) {
                bail!("the run did not end within a day");
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        // The figures come from the peers' observation logs (`--obs-log`), not from the live
        // stream, which is for the progress bar and for observers: a sample the stream loses (a
        // link closed under load, a peer's death rerouting the mesh) must not change a figure.
        // Samples of one instant are recorded in peer order, as the in-process driver does; a
        // killed peer's log holds what it published before the kill (each sample is written
        // before it is published), its last instants are dropped as in process.
        let mut pending: BTreeMap<SimTime, BTreeMap<PeerId, Observation>> = BTreeMap::new();
        for &p in &peers {
            let was_killed = killed.iter().any(|(k, _)| *k == p);
            let samples = read_obs_log(&obs_log_of(p), was_killed)?;
            if !was_killed {
                let published = read_report(&report_of(p)).with_context(|| format!("{p}'s report"))?.observed;
                if published != samples.len() as u64 {
                    bail!(
                        "{p} published {published} observation samples but its log {} holds {}",
                        obs_log_of(p).display(),
                        samples.len()
                    );
                }
            }
            for (t, obs) in samples.into_iter().filter(|(t, _)| alive_at(&p, *t)) {
                pending.entry(t).or_default().insert(p, obs);
            }
            // Read: an intermediate file (one sample per control step of the peer).
            let _ = std::fs::remove_file(obs_log_of(p));
        }
        for (t, by_peer) in pending {
            recorder.record(t, peers.iter().filter_map(|p| by_peer.get(p).cloned()));
        }
        for f in &faults {
            if f.state != FaultState::Done {
                bail!("the fault `{}` was never applied: the run ended at {sim_now} s", f.what);
            }
        }
        let _ = session.close().await;
        anyhow::Ok(recorder)
    })?;
    let netem_report: NetemReport = serde_json::from_str(
        &std::fs::read_to_string(&z.netem_report)
            .with_context(|| format!("netem wrote no report ({})", z.netem_report.display()))?,
    )?;
    let mut metrics = metrics;
    // As the in-process driver orders them: by time, and within one instant by peer, then netem's link-fault events, then the recorder.
    let mut events: Vec<(String, teleswarm_proto::PeerEvent)> =
        driver_events.into_iter().map(|e| ("driver".to_string(), e)).collect();
    let mut clocks = BTreeMap::new();
    let mut rejected = BTreeMap::from([
        ("netem".to_string(), netem_report.rejects.clone()),
        ("recorder".to_string(), recorder_rejects.snapshot()),
    ]);
    for &p in &peers {
        if let Some(&(_, at)) = killed.iter().find(|(k, _)| *k == p) {
            // Killed: no report, but its events log holds what it raised before the kill (a
            // line cut off by the SIGKILL is dropped).
            let text = std::fs::read_to_string(events_log_of(p)).unwrap_or_default();
            let whole = text.rfind('\n').map_or("", |i| &text[..i]);
            for line in whole.lines() {
                let e: teleswarm_proto::PeerEvent = serde_json::from_str(line)
                    .with_context(|| format!("{p}'s events log {}", events_log_of(p).display()))?;
                if e.time < at {
                    events.push((p.to_string(), e));
                }
            }
            continue;
        }
        let path = report_of(p);
        let report = read_report(&path).with_context(|| format!("{p}'s report"))?;
        events.extend(report.events.into_iter().map(|e| (p.to_string(), e)));
        rejected.insert(p.to_string(), report.rejected);
        clocks.insert(p.to_string(), report.clock);
    }
    let wall_clock = netem_report.clock_start_unix_ns.map(|start| {
        let since_epoch = command_start.duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        let start_after_s = (start as f64 - since_epoch.as_nanos() as f64) / 1e9;
        crate::summary::WallClock { start_after_s, peers: clocks }
    });
    events.extend(netem_report.events.into_iter().map(|e| ("netem".to_string(), e)));
    events.extend(metrics.take_events().into_iter().map(|e| ("recorder".to_string(), e)));
    events.sort_by_key(|(_, e)| e.time);
    Ok(RunResult {
        metrics,
        link_stats: netem_report
            .links
            .into_iter()
            .filter_map(|(k, v)| {
                let (a, b) = k.split_once("->")?;
                Some((a.parse().ok()?, b.parse().ok()?, v))
            })
            .collect(),
        fault_messages: netem_report.fault_messages,
        events,
        sim_time: s.end_time(),
        killed,
        rejected,
        queries: netem_report.queries,
        wall_clock,
        windows: netem_report.windows,
    })
}
