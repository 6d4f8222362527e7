//! A run to look at: `report.html` (the paper's figures as inline SVG, one self-contained file
//! that works offline) and `run.mcap` (the run in Foxglove's well-known schemas, simulated time as
//! log time). Both are made from a run directory alone (docs/summary.md), so `teleswarm report`
//! works on any run directory; `teleswarm run` writes both into its staging directory before the
//! run directory is moved into place.

pub mod clearance;
pub mod derived;
pub mod figures;
pub mod foxglove;
pub mod html;
pub mod markers;
pub mod network_figures;
pub mod paths;
pub mod plot;
pub mod recording;
pub mod run_data;
pub mod scene;
pub mod time_figures;
pub mod topics;

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

pub use figures::FIGURE_IDS;
pub use recording::write_mcap;
pub use run_data::RunData;

/// The report's file name in a run directory.
pub const REPORT_HTML: &str = "report.html";
/// The recording's file name in a run directory.
pub const RUN_MCAP: &str = "run.mcap";

/// The report of one run, or several overlaid, as HTML text.
pub fn report_html(runs: &[RunData]) -> Result<String> {
    if runs.is_empty() {
        bail!("a report needs at least one run directory");
    }
    let prepared = figures::Prepared::all(runs)?;
    let figs = figures::all(&prepared)?;
    Ok(html::page(runs, &figs))
}

/// Writes `text` to `out` through a temporary file beside it, so that `out` is never half written.
pub fn write_whole(out: &Path, text: &str) -> Result<()> {
    let tmp = out.with_extension("html.partial");
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, out).with_context(|| format!("cannot write {}", out.display()))
}

/// Reads the run directories `dirs` and writes their report to `out`.
pub fn write_report(dirs: &[PathBuf], out: &Path) -> Result<()> {
    let runs: Vec<RunData> = dirs.iter().map(|d| RunData::load(d)).collect::<Result<_>>()?;
    write_whole(out, &report_html(&runs)?)
}

/// Writes `report.html` and `run.mcap` into the run directory `dir`. `final_dir` is where the
/// directory will be (`dir` may still be a staging directory): the report names the run by it.
pub fn write_run_outputs(dir: &Path, final_dir: &Path) -> Result<()> {
    let mut run = RunData::load(dir)?;
    run.label =
        final_dir.file_name().map_or_else(|| final_dir.display().to_string(), |n| n.to_string_lossy().into_owned());
    run.dir = final_dir.to_path_buf();
    write_views(&run, &dir.join(REPORT_HTML), &dir.join(RUN_MCAP))
}

/// Writes the report of `run` to `html` and its recording to `mcap`, side by side on the pool's
/// threads (the recording is most of the work: docs/performance.md).
pub fn write_views(run: &RunData, html: &Path, mcap: &Path) -> Result<()> {
    let (page, recording) = rayon::join(
        || report_html(std::slice::from_ref(run)).and_then(|text| write_whole(html, &text)),
        || write_mcap(run, mcap),
    );
    page.and(recording)
}
