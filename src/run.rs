//! `teleswarm run`: one scenario, start to finish, into a run directory (see docs/summary.md).

use crate::InProcessDriver;
use crate::driver::Transport;
use crate::driver::zenoh::ZenohRun;
use crate::run_dir::{Existing, StagedRunDir};
use crate::summary::Summary;
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use teleswarm_config::Scenario;
use teleswarm_netem::conductor::Window;
use teleswarm_proto::{PeerEvent, PeerId, SimTime};
use teleswarm_runner::ClockMode;

/// How to run: which transport and which clock.
#[derive(Clone, Debug)]
pub struct RunMode {
    pub transport: Transport,
    pub clock: ClockMode,
    /// Zenoh only: endpoints every peer also connects to (external observers).
    pub observers: Vec<String>,
    /// Zenoh only: the executable whose `netem|operator|agent` subcommands run the peers
    /// [default: this process's own executable, i.e. the `teleswarm` CLI].
    pub peer_exe: Option<PathBuf>,
    /// Zenoh only: a command prefix per peer (`ip netns exec h2`), see [`ZenohRun::launchers`].
    pub launchers: BTreeMap<PeerId, Vec<String>>,
    /// Zenoh only: where the recorder listens, see [`ZenohRun::recorder_listen`].
    pub recorder_listen: Option<String>,
    /// Virtual time: grants up to the lookahead, or one physics step each (the same traces).
    pub window: Window,
    /// Replace an existing, non-empty `out` once the run has succeeded (`--force`); without it
    /// such an `out` is refused before anything runs (see [`crate::run_dir::Existing`]).
    pub force: bool,
    /// Zenoh only: print the run's name, run id and endpoints on stderr before the peers start
    /// (`teleswarm run`); `out/endpoints.json` has them either way.
    pub announce: bool,
    /// Write `report.html` and `run.mcap` (teleswarm-report) into the run directory before it is
    /// moved into place; a sweep that deletes its runs' directories skips them.
    pub views: bool,
    /// Hand every observation to this live view as well (`--live`, teleswarm-live); it never
    /// waits, so the run and its traces are the same with or without it.
    pub live: Option<teleswarm_live::LiveSink>,
}

impl RunMode {
    pub const INPROC: RunMode = RunMode {
        transport: Transport::Inproc,
        clock: ClockMode::Virtual,
        observers: Vec::new(),
        peer_exe: None,
        launchers: BTreeMap::new(),
        recorder_listen: None,
        window: Window::Lookahead,
        force: false,
        announce: false,
        views: true,
        live: None,
    };

    pub fn zenoh(clock: ClockMode) -> Self {
        RunMode { transport: Transport::Zenoh, clock, ..RunMode::INPROC }
    }
}

/// Runs `scenario` and writes `out/` all or nothing (src/run_dir.rs): an existing non-empty `out`
/// is refused unless `mode.force`. `progress` gets the fraction done.
pub fn run_scenario(
    scenario: &Scenario,
    out: &Path,
    mode: RunMode,
    progress: impl FnMut(f64),
) -> Result<(Summary, PathBuf)> {
    if mode.transport == Transport::Inproc && mode.clock == ClockMode::Wall {
        bail!("--clock wall needs --transport zenoh (the in-process driver runs in virtual time)");
    }
    scenario.operator.input.check_clock(mode.clock == ClockMode::Wall).map_err(anyhow::Error::msg)?;
    let existing = if mode.force { Existing::Replace } else { Existing::Refuse };
    let staged = StagedRunDir::create_with(out, existing)?;
    std::fs::write(staged.path().join("scenario.toml"), scenario.to_toml()).context("cannot write scenario.toml")?;
    let started = Instant::now();
    let result = match mode.transport {
        Transport::Inproc => InProcessDriver::new(scenario)?
            .with_window(mode.window)
            .with_live(mode.live.clone())
            .run(&staged.trace_dir(), progress)?,
        Transport::Zenoh => {
            let z = ZenohRun {
                clock: mode.clock,
                scenario_file: staged.path().join("scenario.toml"),
                trace_dir: staged.trace_dir(),
                log_dir: staged.path().join("logs"),
                netem_report: staged.path().join("netem.json"),
                observers: mode.observers.clone(),
                peer_exe: mode.peer_exe.clone(),
                launchers: mode.launchers.clone(),
                recorder_listen: mode.recorder_listen.clone(),
                window: mode.window,
                endpoints_file: staged.path().join("endpoints.json"),
                announce: mode.announce,
                live: mode.live.clone(),
            };
            crate::driver::zenoh::run(scenario, &z, progress)?
        }
    };
    let labels = (mode.label_transport(), mode.label_clock());
    write_run_dir(scenario, staged, out, &result, labels, started.elapsed().as_secs_f64(), mode.views)
}

/// Writes the files of a run directory from `result` (the traces are already in
/// `staged.trace_dir()`, scenario.toml in `staged`), then moves it to `out`: the summary,
/// events.csv, energy.csv and, with `views`, report.html and run.mcap. `labels` are the
/// transport and clock summary.json names; `wall` the run's wall time in seconds.
pub fn write_run_dir(
    scenario: &Scenario,
    staged: StagedRunDir,
    out: &Path,
    result: &crate::RunResult,
    (transport, clock): (&'static str, &'static str),
    wall: f64,
    views: bool,
) -> Result<(Summary, PathBuf)> {
    let killed: Vec<_> = result.killed.iter().map(|&(p, _)| p).collect();
    // A killed process dies mid-write: keep its trace up to the last whole row.
    for p in &killed {
        let path = staged.trace_dir().join(format!("{p}.csv"));
        if let Ok(bytes) = std::fs::read(&path) {
            let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            std::fs::write(&path, &bytes[..whole]).with_context(|| format!("cannot trim {}", path.display()))?;
        }
    }
    let hash = crate::run_dir::trace_sha256_except(&staged.trace_dir(), &killed)?;

    let evaluation = crate::evaluation::evaluate(scenario, &staged.trace_dir())?;
    let summary = Summary::new(scenario, result, transport, clock, wall, hash, evaluation);

    // The run's events, and the instant each fault's formation error got back under 0.1 m
    // (source `recorder`, after everything else at that instant).
    let mut rows: Vec<(String, PeerEvent)> = result.events.clone();
    for f in &summary.faults {
        if let Some(r) = f.recovery_time_s {
            rows.push((
                "recorder".to_string(),
                PeerEvent {
                    time: SimTime::from_secs_f64(f.at_s + r),
                    kind: "fault_recovered".to_string(),
                    detail: format!(
                        "fault={} recovery_time_s={r:.3} peak_formation_error_m={:.4}",
                        f.index, f.peak_formation_error_m
                    ),
                },
            ));
        }
    }
    rows.sort_by_key(|(_, e)| e.time);
    let mut events = std::io::BufWriter::new(std::fs::File::create(staged.path().join("events.csv"))?);
    writeln!(events, "t_s,source,kind,detail")?;
    writeln!(
        events,
        "0.000000000,driver,run_start,scenario {} seed {} transport {transport} clock {clock}",
        scenario.name, scenario.seed
    )?;
    for (src, e) in &rows {
        writeln!(events, "{},{},{},{}", e.time, src, e.kind, e.detail.replace(',', ";"))?;
    }
    writeln!(events, "{},driver,run_end,", result.sim_time)?;
    events.flush()?;

    std::fs::write(staged.path().join("summary.json"), serde_json::to_string_pretty(&summary)? + "\n")?;
    write_energy(&staged.path().join("energy.csv"), result, scenario)?;
    if views {
        teleswarm_report::write_run_outputs(staged.path(), out)
            .context("cannot write the run's report.html and run.mcap")?;
    }
    let dir = staged.commit()?;
    Ok((summary, dir))
}

/// `energy.csv`: `t_s,radio_energy_j`, the radio energy every peer had spent so far (the metrics'
/// samples, at the trace instants), for the report's cumulative energy. Not a trace: not hashed.
fn write_energy(path: &Path, result: &crate::RunResult, scenario: &Scenario) -> Result<()> {
    let period = SimTime::NANOS_PER_SEC / u64::from(scenario.time.trace_rate_hz.max(1));
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?,
    );
    writeln!(w, "t_s,radio_energy_j")?;
    for s in result.metrics.series().iter().filter(|s| s.t.as_nanos() % period == 0) {
        writeln!(w, "{},{}", s.t, s.energy_j)?;
    }
    w.flush().with_context(|| format!("cannot write {}", path.display()))
}

impl RunMode {
    fn label_transport(&self) -> &'static str {
        match self.transport {
            Transport::Inproc => "inproc",
            Transport::Zenoh => "zenoh",
        }
    }
    fn label_clock(&self) -> &'static str {
        match self.clock {
            ClockMode::Virtual => "virtual",
            ClockMode::Wall => "wall",
        }
    }
}
