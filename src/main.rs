//! The `teleswarm` command line.

use anyhow::Result;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use teleswarm::check;
use teleswarm::run::run_scenario;
use teleswarm::summary::Summary;
use teleswarm_config::{DEFAULT_SCENARIO_LABEL, DEFAULT_SCENARIO_TOML, Scenario, load_file_with, load_str_with};

#[derive(Parser)]
#[command(name = "teleswarm", version, about = "Emulator of a bilaterally teleoperated UAV formation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args)]
struct ScenarioArgs {
    /// Scenario file (TOML). Without it, the embedded default (config/scenarios/paper.toml).
    scenario: Option<PathBuf>,
    /// Override a scenario key before validation, e.g. --set obstacles.field=potential (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario and write its results to a run directory.
    Run {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Output directory [default: runs/<scenario name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Seed of every random stream (overrides the scenario's `seed`).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Validate a scenario and check the conditions of Theorem 1 for its gains and delay bounds.
    Check {
        #[command(flatten)]
        scenario: ScenarioArgs,
    },
}

fn load(args: &ScenarioArgs, seed: Option<u64>) -> Result<(Scenario, String)> {
    let mut overrides = args.overrides.clone();
    if let Some(seed) = seed {
        overrides.push(format!("seed={seed}"));
    }
    let loaded = match &args.scenario {
        Some(path) => load_file_with(path, &overrides).map(|s| (s, path.display().to_string())),
        None => load_str_with(DEFAULT_SCENARIO_TOML, DEFAULT_SCENARIO_LABEL, Path::new("."), &overrides)
            .map(|s| (s, DEFAULT_SCENARIO_LABEL.to_string())),
    };
    // One clear message, nothing else: a bad scenario never starts anything.
    loaded.map_err(|e| anyhow::anyhow!("{e}"))
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Run { scenario, out, seed } => run(&scenario, out, seed).map(|()| 0),
        Command::Check { scenario } => load(&scenario, None).map(|(s, source)| {
            let outcome = check::check(&s, &source);
            print!("{}", outcome.text);
            outcome.exit_code
        }),
    };
    match code {
        Ok(c) => std::process::exit(c),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}

fn run(args: &ScenarioArgs, out: Option<PathBuf>, seed: Option<u64>) -> Result<()> {
    let (scenario, source) = load(args, seed)?;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    eprintln!(
        "running `{}` from {source} (seed {}, {} s simulated)",
        scenario.name, scenario.seed, scenario.duration_s
    );
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% sim {msg} elapsed {elapsed_precise} eta {eta}")
            .expect("static template"),
    );
    let (summary, dir) = run_scenario(&scenario, &out, |f| {
        bar.set_position((f * 1000.0) as u64);
        bar.set_message(format!("{:.1} s", f * scenario.duration_s));
    })?;
    bar.finish_and_clear();
    print_table(&summary);
    println!("results in {}", dir.display());
    Ok(())
}

fn print_table(s: &Summary) {
    let clearance = s.min_obstacle_clearance_m.map_or("none".to_string(), |c| format!("{c:.3}"));
    let rows = [
        (
            "scenario",
            format!("{} (seed {}, {} field, {} variant, {} law)", s.scenario, s.seed, s.field, s.variant, s.law),
        ),
        ("sim time / wall time", format!("{:.1} s / {:.2} s", s.sim_time_s, s.wall_time_s)),
        ("formation rms error (final hover)", format!("{:.4} m", s.formation_rms_error_m)),
        ("min inter-UAV distance", format!("{:.3} m", s.min_inter_uav_distance_m)),
        ("min obstacle clearance", format!("{clearance} m")),
        ("leader velocity tracking corr", format!("{:.4}", s.leader_velocity_tracking_corr)),
        ("max feedback force", format!("{:.3} N", s.max_feedback_force_n)),
        ("passed obstacles", s.passed_obstacles.to_string()),
        ("trace sha256", s.trace_sha256.clone()),
    ];
    for (k, v) in rows {
        println!("  {k:<36} {v}");
    }
}
