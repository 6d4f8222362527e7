//! `teleswarm sweep`: a grid of in-process runs on every core into one CSV (src/sweep.rs).

use super::flags::SweepArgs;
use super::progress::{Bar, Eta};
use anyhow::Result;
use std::path::PathBuf;
use teleswarm::sweep::{SweepOptions, parse_axis, plan, sweep};
use teleswarm_config::{DEFAULT_SCENARIO_LABEL, DEFAULT_SCENARIO_TOML};

pub fn run(args: &SweepArgs) -> Result<()> {
    let axes = args.sets.iter().map(|s| parse_axis(s)).collect::<Result<Vec<_>>>()?;
    // The scenario's text, not a loaded scenario: each grid point loads it with its own `--set`s.
    let (text, label) = match &args.scenario {
        Some(path) => (
            std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("{}: cannot read the scenario: {e}", path.display()))?,
            path.display().to_string(),
        ),
        None => (DEFAULT_SCENARIO_TOML.to_string(), DEFAULT_SCENARIO_LABEL.to_string()),
    };
    let base_dir = super::base_dir(args.scenario.as_deref());
    let plan = plan(&text, &label, &base_dir, axes, args.seeds, args.first_seed)?;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-sweep", plan.base.name)));
    let workers = |n: usize| if n == 1 { "1 worker".to_string() } else { format!("{n} workers") };
    eprintln!(
        "sweeping `{}` from {label}: {} runs ({} seeds from {}) on {}",
        plan.base.name,
        plan.points.len(),
        plan.seeds.len(),
        plan.seeds[0],
        workers(jobs.min(plan.points.len()))
    );
    let bar = Bar::new(plan.points.len() as u64, Eta::Shown);
    let outcome = sweep(&plan, &out, &SweepOptions { jobs, keep_runs: args.keep_runs }, &|p| {
        bar.show(p.fraction_runs, format!("{}/{} runs", p.done, p.total));
    });
    bar.clear();
    let outcome = outcome?;
    println!(
        "{} runs in {:.2} s of wall time on {}, {} columns",
        outcome.rows.len(),
        outcome.wall_time_s,
        workers(outcome.jobs),
        outcome.columns.len()
    );
    println!("results in {}", outcome.dir.join("sweep.csv").display());
    Ok(())
}
