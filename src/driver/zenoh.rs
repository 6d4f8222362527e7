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
//!
//! [`run`] goes through the parts in order, a file each: the [`endpoints`], [`spawn`] the peers,
//! join as the [`recorder`], [`supervise`] them (applying the [`faults`], naming a [`failure`]),
//! and [`collect`] the figures and the result.

mod collect;
mod endpoints;
mod failure;
mod faults;
mod record;
mod recorder;
mod spawn;
mod supervise;

pub use record::{RecordOptions, Recorded, record, recordable};

use crate::metrics::MetricsRecorder;
use crate::run_result::RunResult;
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use teleswarm_config::Scenario;
use teleswarm_proto::{Keys, PeerId};
use teleswarm_runner::{ClockMode, runtime};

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
    /// Where the run's name, run id and endpoints are written as soon as they are chosen
    /// (`endpoints.json` of the run directory, docs/summary.md), for observers to find the run.
    pub endpoints_file: PathBuf,
    /// Also print them on stderr, one line, before any peer starts (`teleswarm run` does).
    pub announce: bool,
    /// The live view the recorder hands every observation it hears to (`--live`).
    pub live: Option<teleswarm_live::LiveSink>,
}

/// The files through which a peer reports to the supervisor, in the run's log directory.
struct PeerFiles<'a>(&'a Path);

impl PeerFiles<'_> {
    /// Its stderr.
    fn stderr(&self, p: PeerId) -> PathBuf {
        self.0.join(format!("{p}.log"))
    }
    /// Its counters and events (for events.csv), written when it ends.
    fn report(&self, p: PeerId) -> PathBuf {
        self.0.join(format!("{p}.json"))
    }
    /// Every observation sample it publishes, for the figures.
    fn obs_log(&self, p: PeerId) -> PathBuf {
        self.0.join(format!("{p}.obs"))
    }
    /// Its events as they are raised: what a killed peer raised before the kill.
    fn events_log(&self, p: PeerId) -> PathBuf {
        self.0.join(format!("{p}.events"))
    }
}

/// Runs the scenario with one process per peer; `progress` gets the fraction of simulated time done.
pub fn run(s: &Scenario, z: &ZenohRun, mut progress: impl FnMut(f64)) -> Result<RunResult> {
    let command_start = std::time::SystemTime::now();
    let exe = match &z.peer_exe {
        Some(exe) => exe.clone(),
        None => std::env::current_exe().context("cannot find the teleswarm executable")?,
    };
    // The peers that publish observations (netem does not), in the order they are recorded.
    let peers: Vec<PeerId> =
        std::iter::once(PeerId::Operator).chain(s.uav_ids().into_iter().map(PeerId::Uav)).collect();
    for p in z.launchers.keys() {
        if *p != PeerId::Netem && !peers.contains(p) {
            bail!("a launcher names `{p}`, which is not a peer of scenario `{}`", s.name);
        }
    }
    let ep = endpoints::Endpoints::resolve(s, z.recorder_listen.as_deref())?;
    // The recorder's credentials are checked before any peer starts.
    let recorder_tls = s.checked_tls_identity(teleswarm_runner::acl::RECORDER).map_err(anyhow::Error::msg)?;
    let run_name = ep.run_name();
    endpoints::announce(&ep, &run_name, &z.observers, &z.endpoints_file, z.announce)?;
    let children = spawn::spawn_peers(s, z, &exe, &ep, &run_name)?;
    let keys = Keys::new(&run_name).map_err(anyhow::Error::msg)?;
    let mut faults = faults::FaultSchedule::new(s);
    let kills = faults.kills();
    let rt = runtime()?;
    let (metrics, rejected) = rt.block_on(async {
        let mut recorder =
            recorder::Recorder::join(&ep, &keys, &peers, !faults.is_empty(), z.live.clone(), recorder_tls).await?;
        let mut metrics = MetricsRecorder::new(s)?;
        for &(p, at) in &kills.0 {
            metrics.lose(p, at);
        }
        let watch = supervise::Watch { peers: &peers, kills: &kills, clock: z.clock, end: s.end_time() };
        let sim_now = supervise::supervise(children, &mut recorder, &mut faults, &watch, &mut progress).await?;
        collect::record_obs_logs(&mut metrics, &peers, &kills, &PeerFiles(&z.log_dir))?;
        faults.check_applied(sim_now)?;
        anyhow::Ok((metrics, recorder.close().await))
    })?;
    let sup = collect::Supervisor { metrics, events: faults.events, rejected, command_start };
    collect::result(s, (&z.log_dir, &z.netem_report), sup, &peers, &kills, &BTreeMap::new())
}
