//! What every peer process shares: its command-line arguments and its runtime.

use super::ClockMode;
use std::path::PathBuf;
use std::time::Duration;
use teleswarm_config::{Timing, ZenohEndpoints};
use teleswarm_proto::PeerId;
use teleswarm_wire::handover::HandoverFile;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ClockArg {
    Virtual,
    Wall,
}

impl From<ClockArg> for ClockMode {
    fn from(c: ClockArg) -> Self {
        match c {
            ClockArg::Virtual => ClockMode::Virtual,
            ClockArg::Wall => ClockMode::Wall,
        }
    }
}

/// How long the virtual-time grants are (netem only): up to the lookahead, or one physics step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum WindowArg {
    #[default]
    Lookahead,
    Step,
}

/// Arguments common to `teleswarm-agent`, `teleswarm-operator` and `teleswarm-netem` (and to the
/// `teleswarm agent|operator|netem` subcommands).
#[derive(Clone, Debug, clap::Args)]
pub struct PeerProcessArgs {
    /// The scenario (normally the resolved `scenario.toml` of a run directory).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Name of the run: the key prefix is `teleswarm/<run>/`; letters, digits, `-`, `_`.
    #[arg(long, default_value = "teleswarm")]
    pub run: String,
    #[arg(long, value_enum, default_value_t = ClockArg::Virtual)]
    pub clock: ClockArg,
    /// Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable) [default: the scenario's
    /// `network.endpoints.<peer>.listen`].
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to, e.g. tcp/10.0.0.1:7447 (repeatable) [default: the scenario's
    /// `network.endpoints.<peer>.connect`, else netem's listen endpoints].
    #[arg(long)]
    pub connect: Vec<String>,
    /// Let Zenoh find peers by multicast on the LAN (off: endpoints are explicit).
    #[arg(long)]
    pub multicast_scouting: bool,
    /// Where this peer writes its trace, `<peer>.csv`.
    #[arg(long, default_value = "trace")]
    pub trace_dir: PathBuf,
    /// Give up when the other side has been silent this long, in seconds.
    #[arg(long, default_value_t = 30.0)]
    pub timeout_s: f64,
    /// netem only, virtual time: grant each peer time up to the lookahead (the default), or one
    /// physics step at a time (the lockstep; the same deliveries, for tests and benchmarks).
    #[arg(long, value_enum, default_value_t = WindowArg::Lookahead)]
    pub window: WindowArg,
    /// netem only: also wait for the recorder's liveliness token before starting the clock.
    #[arg(long)]
    pub await_recorder: bool,
    /// Write a JSON report of this peer's run here when it ends.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Also write every observation sample published on `obs` to this file, as it is published
    /// (each one a u32 little-endian length, then the sample's bytes as on the wire): the
    /// recorder of `teleswarm run` takes its figures from these files, not from the live stream.
    #[arg(long)]
    pub obs_log: Option<PathBuf>,
    /// Also write every event this peer raises to this file as it is raised, one JSON object per
    /// line (the report has them too, but a killed peer writes no report).
    #[arg(long)]
    pub events_log: Option<PathBuf>,
    /// The endpoint of the supervisor (`teleswarm run`, which passes it): this peer watches the
    /// supervisor's liveliness token there and exits as soon as it is gone, so that no peer
    /// outlives its run (runner/src/watchdog.rs). Without it, as for a peer started by
    /// hand (`teleswarm plan`), nothing is watched.
    #[arg(long, value_name = "ENDPOINT")]
    pub supervisor: Option<String>,
    /// Hand this peer's files over to `teleswarm record` when the run ends, and wait (up to
    /// `--timeout-s`) until it confirms it holds them (runner/src/handover.rs). Needs `--report`,
    /// and for agents and the operator also `--obs-log` and `--events-log`.
    #[arg(long)]
    pub hand_over: bool,
    /// The host name the recorder reports this peer's loss with [default: this host's name].
    #[arg(long, value_name = "NAME")]
    pub host_label: Option<String>,
}

impl PeerProcessArgs {
    /// The endpoints from the command line alone.
    pub fn endpoints(&self) -> ZenohEndpoints {
        self.endpoints_over(ZenohEndpoints::default())
    }

    /// The scenario's endpoints for this peer, each list replaced by `--listen`/`--connect` when
    /// those are given.
    pub fn endpoints_over(&self, scenario: ZenohEndpoints) -> ZenohEndpoints {
        let pick = |cli: &Vec<String>, file: Vec<String>| if cli.is_empty() { file } else { cli.clone() };
        ZenohEndpoints {
            listen: pick(&self.listen, scenario.listen),
            connect: pick(&self.connect, scenario.connect),
            multicast_scouting: self.multicast_scouting || scenario.multicast_scouting,
            tls: scenario.tls,
        }
    }

    pub fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.timeout_s.clamp(0.1, 86_400.0))
    }

    /// What `--hand-over` hands over for `me`, each file with where it is; errors, naming the
    /// missing flags, when one of them is not given.
    pub fn handover_files(&self, me: PeerId) -> Result<Vec<(HandoverFile, PathBuf)>, String> {
        let mut files = Vec::new();
        let mut missing = Vec::new();
        if me != PeerId::Netem {
            files.push((HandoverFile::Trace, self.trace_dir.join(format!("{me}.csv"))));
        }
        let wanted: &[(HandoverFile, &Option<PathBuf>, &str)] = if me == PeerId::Netem {
            &[(HandoverFile::Report, &self.report, "--report")]
        } else {
            &[
                (HandoverFile::Report, &self.report, "--report"),
                (HandoverFile::ObsLog, &self.obs_log, "--obs-log"),
                (HandoverFile::EventsLog, &self.events_log, "--events-log"),
            ]
        };
        for (file, path, flag) in wanted {
            match path {
                Some(p) => files.push((*file, p.clone())),
                None => missing.push(*flag),
            }
        }
        if !missing.is_empty() {
            return Err(format!("--hand-over needs {} (the files the recorder collects)", missing.join(", ")));
        }
        Ok(files)
    }

    /// The host name a recorder reports this peer with.
    pub fn host(&self) -> String {
        self.host_label.clone().unwrap_or_else(super::handover::this_host)
    }

    /// The envelope run id: a hash of the run name alone, so that strangers' runs are told apart.
    pub fn run_id(&self) -> u64 {
        teleswarm_proto::run_id(&self.run)
    }
}

/// The multi-thread runtime every Zenoh session is opened in.
pub fn runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()
}

/// Runs one peer process to the end of the run: a multi-thread runtime, a session with the given
/// endpoints, the peer behind [`super::run_peer`]. `build` loads the scenario and makes the peer;
/// it also returns the scenario's endpoints for it, which `--listen`/`--connect` override.
/// Returns a one-line error for the supervisor to show.
pub fn run_peer_process(
    args: &PeerProcessArgs,
    build: impl FnOnce() -> Result<(Box<dyn teleswarm_proto::Peer + Send>, Timing, ZenohEndpoints), String>,
) -> Result<super::PeerReport, String> {
    let (peer, timing, from_scenario) = build()?;
    let endpoints = args.endpoints_over(from_scenario);
    let me = peer.id();
    super::watchdog::arm(args, &me.to_string(), endpoints.tls.clone())?;
    let keys = teleswarm_proto::Keys::new(&args.run)?;
    std::fs::create_dir_all(&args.trace_dir).map_err(|e| format!("{}: {e}", args.trace_dir.display()))?;
    let opts = super::PeerRunOptions {
        clock: args.clock.into(),
        run_id: args.run_id(),
        step: timing.step,
        end: timing.end,
        control_rate_hz: timing.control_rate_hz,
        trace_rate_hz: timing.trace_rate_hz,
        trace_dir: args.trace_dir.clone(),
        obs_log: args.obs_log.clone(),
        events_log: args.events_log.clone(),
        netem_timeout: args.timeout(),
    };
    let handover = if args.hand_over { Some(args.handover_files(me)?) } else { None };
    for path in [&args.report, &args.obs_log, &args.events_log].into_iter().flatten() {
        create_parent(path)?;
    }
    let rt = runtime().map_err(|e| format!("cannot start the runtime: {e}"))?;
    rt.block_on(async {
        let session = super::open_session(&endpoints).await.map_err(|e| e.to_string())?;
        let result = run_and_hand_over(&session, &keys, peer, &opts, args, handover.as_deref()).await;
        let _ = session.close().await;
        result
    })
}

/// Runs the peer, writes its `--report`, then hands its files over when asked.
async fn run_and_hand_over(
    session: &zenoh::Session,
    keys: &teleswarm_proto::Keys,
    peer: Box<dyn teleswarm_proto::Peer + Send>,
    opts: &super::PeerRunOptions,
    args: &PeerProcessArgs,
    handover: Option<&[(HandoverFile, PathBuf)]>,
) -> Result<super::PeerReport, String> {
    let me = peer.id();
    let promise = match handover {
        Some(_) => Some(super::handover::Handover::announce(session, keys, me, &args.host(), args.timeout()).await?),
        None => None,
    };
    let report = match super::run_peer(session, keys, peer, opts).await {
        Ok(report) => report,
        Err(e) => {
            if let Some(promise) = promise {
                promise.fail(session, &e.to_string()).await;
            }
            return Err(e.to_string());
        }
    };
    if let Some(path) = &args.report {
        write_report(path, me, &report)?;
    }
    if let (Some(promise), Some(files)) = (promise, handover) {
        promise.serve(session, files).await?;
    }
    Ok(report)
}

/// Creates the directory a file of the peer goes into.
pub fn create_parent(path: &std::path::Path) -> Result<(), String> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))
        }
        _ => Ok(()),
    }
}

/// The peer's `--report` JSON (what `teleswarm run`'s and `teleswarm record`'s collect.rs read).
fn write_report(path: &std::path::Path, me: PeerId, report: &super::PeerReport) -> Result<(), String> {
    let json = serde_json::json!({
        "peer": me.to_string(),
        "ticks": report.ticks,
        "sent": report.sent,
        "received": report.received,
        "observed": report.observed,
        "late_steps": report.late_steps,
        "max_step_lag_ms": report.max_step_lag.as_secs_f64() * 1e3,
        "rejected": report.rejected,
        "events": report.events,
        "information_age": report.information_age,
        "start_heard_unix_ns": report.start_heard_unix_ns,
        "live_input": report.live_input,
    })
    .to_string();
    std::fs::write(path, json).map_err(|e| format!("{}: {e}", path.display()))
}
