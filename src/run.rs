//! `teleswarm run`: one scenario, start to finish, into a run directory (see docs/summary.md).

use crate::InProcessDriver;
use crate::run_dir::{StagedRunDir, trace_sha256};
use crate::summary::Summary;
use anyhow::{Context, Result, bail};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use teleswarm_config::Scenario;

/// Runs `scenario` in process and writes `out/` all or nothing. `progress` gets the fraction done.
pub fn run_scenario(scenario: &Scenario, out: &Path, progress: impl FnMut(f64)) -> Result<(Summary, PathBuf)> {
    if out.exists() && !out.is_dir() {
        bail!("--out {}: exists and is not a directory", out.display());
    }
    let staged = StagedRunDir::create(out)?;
    std::fs::write(staged.path().join("scenario.toml"), scenario.to_toml()).context("cannot write scenario.toml")?;
    let started = Instant::now();
    let driver = InProcessDriver::new(scenario)?;
    let result = driver.run(&staged.trace_dir(), progress)?;
    let wall = started.elapsed().as_secs_f64();
    let hash = trace_sha256(&staged.trace_dir())?;

    let mut events = std::io::BufWriter::new(std::fs::File::create(staged.path().join("events.csv"))?);
    writeln!(events, "t_s,source,kind,detail")?;
    writeln!(
        events,
        "0.000000000,driver,run_start,scenario {} seed {} transport inproc clock virtual",
        scenario.name, scenario.seed
    )?;
    for (src, e) in &result.events {
        writeln!(events, "{},{},{},{}", e.time, src, e.kind, e.detail.replace(',', ";"))?;
    }
    writeln!(events, "{},driver,run_end,", result.sim_time)?;
    events.flush()?;

    let summary = Summary::new(scenario, &result, wall, hash);
    std::fs::write(staged.path().join("summary.json"), serde_json::to_string_pretty(&summary)? + "\n")?;
    let dir = staged.commit()?;
    Ok((summary, dir))
}
