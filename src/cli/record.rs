//! `teleswarm record --connect EP`: the recorder of a run started elsewhere
//! (src/driver/zenoh/record.rs), into a run directory written as `run` writes one.

use super::flags::RecordArgs;
use super::progress::{Bar, Eta};
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use teleswarm::driver::zenoh::{RecordOptions, record, recordable};
use teleswarm::plan::default_run_name;
use teleswarm::run::write_run_dir;
use teleswarm::run_dir::{Existing, StagedRunDir, check_target};
use teleswarm_runner::ClockMode;

pub fn run(args: &RecordArgs) -> Result<()> {
    let (scenario, source) = super::load(&args.scenario, None)?;
    recordable(&scenario)?;
    teleswarm_runner::parse_endpoint(&args.connect).map_err(|e| anyhow::anyhow!("--connect: {e}"))?;
    if let Some(listen) = &args.listen {
        teleswarm_runner::parse_endpoint(listen).map_err(|e| anyhow::anyhow!("--listen: {e}"))?;
    }
    let run = args.run.clone().unwrap_or_else(|| default_run_name(&scenario));
    teleswarm_proto::Keys::new(&run).map_err(|e| anyhow::anyhow!("--run {run}: {e}"))?;
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        anyhow::bail!("--timeout-s {}: give a positive number of seconds", args.timeout_s);
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    let existing = if args.force { Existing::Replace } else { Existing::Refuse };
    check_target(&out, existing)?;
    let staged = StagedRunDir::create_with(&out, existing)?;
    std::fs::write(staged.path().join("scenario.toml"), scenario.to_toml()).context("cannot write scenario.toml")?;
    let clock: ClockMode = args.clock.into();
    let o = RecordOptions {
        connect: args.connect.clone(),
        listen: args.listen.clone(),
        run: run.clone(),
        clock,
        patience: Duration::from_secs_f64(args.timeout_s.min(86_400.0)),
        trace_dir: staged.trace_dir(),
        log_dir: staged.path().join("logs"),
        netem_report: staged.path().join("netem.json"),
    };
    eprintln!(
        "recording run `{run}` of `{}` from {source} (seed {}, {} s simulated) through {}",
        scenario.name, scenario.seed, scenario.duration_s, args.connect
    );
    let started = Instant::now();
    let bar = Bar::new(1, Eta::Shown);
    let recorded = record(&scenario, &o, |f| bar.show(f, format!("sim {:.1} s", f * scenario.duration_s)));
    bar.clear();
    let recorded = recorded?;
    let labels = ("zenoh", if clock == ClockMode::Wall { "wall" } else { "virtual" });
    let wall = started.elapsed().as_secs_f64();
    let (summary, dir) = write_run_dir(&scenario, staged, &out, &recorded.result, labels, wall, !args.no_views)?;
    let hosts: Vec<String> = recorded.hosts.iter().map(|(p, h)| format!("{p}@{h}")).collect();
    eprintln!("collected the files of {} peers: {}", hosts.len(), hosts.join(" "));
    for line in recorded.confirm() {
        eprintln!("warning: {line} (it keeps its files and stops after its own timeout)");
    }
    super::run::print_table(&summary);
    println!("results in {}", dir.display());
    Ok(())
}
