//! `teleswarm report`: a run directory's report.html again, or several runs overlaid
//! (teleswarm-report, report/).

use super::flags::ReportArgs;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

pub fn run(args: &ReportArgs) -> Result<()> {
    let out = match (&args.out, args.dirs.as_slice()) {
        (Some(out), _) => out.clone(),
        (None, [one]) => one.join(teleswarm_report::REPORT_HTML),
        (None, dirs) => common_parent(dirs)?.join(teleswarm_report::REPORT_HTML),
    };
    if args.mcap {
        let [dir] = args.dirs.as_slice() else {
            bail!("--mcap writes one run directory's run.mcap: give one RUN_DIR, not {}", args.dirs.len());
        };
        let run = teleswarm_report::RunData::load(dir)?;
        teleswarm_report::write_views(&run, &out, &dir.join(teleswarm_report::RUN_MCAP))?;
        println!("report in {}, recording in {}", out.display(), dir.join(teleswarm_report::RUN_MCAP).display());
        return Ok(());
    }
    teleswarm_report::write_report(&args.dirs, &out)?;
    println!("report of {} run(s) in {}", args.dirs.len(), out.display());
    Ok(())
}

/// The deepest directory that holds every one of `dirs`.
fn common_parent(dirs: &[PathBuf]) -> Result<PathBuf> {
    let full: Vec<PathBuf> = dirs
        .iter()
        .map(|d| d.canonicalize().with_context(|| format!("{}: no such run directory", d.display())))
        .collect::<Result<_>>()?;
    let mut common: PathBuf = full[0].parent().unwrap_or(Path::new("/")).to_path_buf();
    while !full.iter().all(|d| d.starts_with(&common)) {
        common = common.parent().unwrap_or(Path::new("/")).to_path_buf();
    }
    Ok(common)
}
