//! The `teleswarm` command line.

use anyhow::Result;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use teleswarm::check;
use teleswarm::driver::Transport;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::summary::Summary;
use teleswarm::topology_cmd::{self, read_positions};
use teleswarm_config::{DEFAULT_SCENARIO_LABEL, DEFAULT_SCENARIO_TOML, Scenario, load_file_with, load_str_with};
use teleswarm_proto::driver::{ClockArg, PeerProcessArgs};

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
        /// zenoh: one OS process per peer on loopback; inproc: every peer in this process.
        #[arg(long, value_enum, default_value_t = Transport::Zenoh)]
        transport: Transport,
        /// virtual: reproducible, as fast as the machine allows; wall: real time (zenoh only).
        #[arg(long, value_enum, default_value_t = ClockArg::Virtual)]
        clock: ClockArg,
        /// zenoh: every peer also connects to this endpoint, where an observer listens (repeatable).
        #[arg(long = "observer", value_name = "ENDPOINT")]
        observers: Vec<String>,
    },
    /// Run one UAV as a Zenoh peer (what `teleswarm-agent` runs).
    Agent {
        /// The UAV's id in the scenario.
        #[arg(long)]
        id: u16,
        #[command(flatten)]
        peer: PeerProcessArgs,
    },
    /// Run the operator as a Zenoh peer (what `teleswarm-operator` runs).
    Operator {
        #[command(flatten)]
        peer: PeerProcessArgs,
    },
    /// Run the network emulator and virtual-time conductor as a Zenoh peer (what `teleswarm-netem` runs).
    Netem {
        #[command(flatten)]
        peer: PeerProcessArgs,
    },
    /// Validate a scenario and check the conditions of Theorem 1 for its gains and delay bounds.
    Check {
        #[command(flatten)]
        scenario: ScenarioArgs,
    },
    /// The minimum-weight minimally rigid graph of some UAV positions and its persistent orientation.
    ///
    /// An arc `a hears b` (JSON: `{"from": a, "to": b}`) means a listens to b; a UAV's out-degree is
    /// how many UAVs it hears. Exit status 1 when the configuration admits no rigid graph, 2 on bad input.
    Topology {
        /// CSV with the header `id,x,y,z`, or a JSON array of {"id", "x", "y", "z"} (metres).
        positions: PathBuf,
        /// Take the leader, the obstacles (line of sight) and `radio.range_m` from this scenario;
        /// without it the smallest id leads and every edge is usable.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Print a JSON object instead of the table.
        #[arg(long)]
        json: bool,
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
        Command::Run { scenario, out, seed, transport, clock, observers } => {
            run(&scenario, out, seed, RunMode { transport, clock: clock.into(), observers, peer_exe: None }).map(|()| 0)
        }
        Command::Agent { id, peer } => peer_exit(teleswarm_agents::process::run(&peer, id).map(|_| ())),
        Command::Operator { peer } => peer_exit(teleswarm_operator::process::run(&peer).map(|_| ())),
        Command::Netem { peer } => peer_exit(teleswarm_netem::process::run(&peer).map(|_| ())),
        Command::Check { scenario } => load(&scenario, None).map(|(s, source)| {
            let outcome = check::check(&s, &source);
            print!("{}", outcome.text);
            outcome.exit_code
        }),
        Command::Topology { positions, scenario, json } => topology(&positions, scenario.as_deref(), json),
    };
    match code {
        Ok(c) => std::process::exit(c),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}

fn topology(positions: &Path, scenario: Option<&Path>, json: bool) -> Result<i32> {
    let scenario = match scenario {
        Some(path) => Some(load_file_with(path, &[]).map_err(|e| anyhow::anyhow!("{e}"))?),
        None => None,
    };
    let uavs = read_positions(positions)?;
    let outcome = topology_cmd::topology(&uavs, scenario.as_ref(), json)
        .map_err(|e| anyhow::anyhow!("{}: {e:#}", positions.display()))?;
    if outcome.exit_code == 0 {
        print!("{}", outcome.text);
    } else {
        eprint!("error: {}: {}", positions.display(), outcome.text);
    }
    Ok(outcome.exit_code)
}

/// A peer process's exit: its one-line error on stderr (the supervisor shows its tail).
fn peer_exit(r: std::result::Result<(), String>) -> Result<i32> {
    match r {
        Ok(()) => Ok(0),
        Err(e) => {
            eprintln!("error: {e}");
            Ok(1)
        }
    }
}

fn run(args: &ScenarioArgs, out: Option<PathBuf>, seed: Option<u64>, mode: RunMode) -> Result<()> {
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
    let (summary, dir) = run_scenario(&scenario, &out, mode, |f| {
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
        (
            "radio energy (tx + rx)",
            format!("{:.6} J ({:.6} J tx + {:.6} J rx)", s.energy.total_j, s.energy.tx_j, s.energy.rx_j),
        ),
        ("trace sha256", s.trace_sha256.clone()),
    ];
    for (k, v) in rows {
        println!("  {k:<36} {v}");
    }
}
