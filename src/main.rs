//! The `teleswarm` command line.

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use teleswarm::check;
use teleswarm::driver::Transport;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::run_dir::Existing;
use teleswarm::summary::Summary;
use teleswarm::topology_cmd::{self, read_positions};
use teleswarm_config::{DEFAULT_SCENARIO_LABEL, DEFAULT_SCENARIO_TOML, Scenario, load_file_with, load_str_with};
use teleswarm_proto::PeerId;
use teleswarm_proto::driver::{ClockArg, PeerProcessArgs, WindowArg};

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
        /// Output directory [default: runs/<scenario name>]. An existing, non-empty one is refused
        /// unless --force.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing --out that holds an earlier run (scenario.toml and summary.json):
        /// it is deleted once the new run has succeeded. Any other non-empty --out is still refused.
        #[arg(long)]
        force: bool,
        /// Seed of every random stream (overrides the scenario's `seed`), 0..=9223372036854775807.
        #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
        seed: Option<u64>,
        /// zenoh: one OS process per peer on loopback; inproc: every peer in this process.
        #[arg(long, value_enum, default_value_t = Transport::Zenoh)]
        transport: Transport,
        /// virtual: reproducible, as fast as the machine allows; wall: real time (zenoh only).
        #[arg(long, value_enum, default_value_t = ClockArg::Virtual)]
        clock: ClockArg,
        /// virtual time: grant each peer time up to the lookahead, or one physics step at a time
        /// (the lockstep: the same traces, slower; docs/architecture.md).
        #[arg(long, value_enum, default_value_t = WindowArg::Lookahead)]
        window: WindowArg,
        /// zenoh: every peer also connects to this endpoint, where an observer listens (repeatable).
        #[arg(long = "observer", value_name = "ENDPOINT")]
        observers: Vec<String>,
        /// zenoh: start PEER through this command prefix, e.g. --peer-exec 'uav2=ip netns exec h3'
        /// (the prefix must exec the peer); for runs across hosts with `network.endpoints` (repeatable).
        #[arg(long = "peer-exec", value_name = "PEER=COMMAND")]
        peer_exec: Vec<String>,
        /// zenoh: where the recorder (this process) listens [default: loopback, or with
        /// `network.endpoints` a free port on netem's address].
        #[arg(long, value_name = "ENDPOINT")]
        recorder_listen: Option<String>,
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
    /// Run the scenario under each topology (full, min-weighted, persistent) with the same seed, in
    /// process, and write the comparison table (DIR/compare.md) and each run (DIR/<topology>/).
    Compare {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Output directory [default: runs/<scenario name>-compare].
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
        seed: Option<u64>,
    },
    /// Run a grid of in-process runs: every combination of the `--set` lists, times N seeds, on all
    /// cores, into DIR/sweep.csv, one row per run (docs/experiments.md).
    Sweep {
        /// Scenario file (TOML). Without it, the embedded default (config/scenarios/paper.toml).
        scenario: Option<PathBuf>,
        /// A swept key and its values, e.g. --set gains.k_c=0.05,0.08; commas inside [...], {...}
        /// and quotes do not split, e.g. --set 'uavs[1].initial_position_m=[0,0,1],[1,0,1]' (repeatable).
        #[arg(long = "set", value_name = "KEY=V1,V2,...")]
        sets: Vec<String>,
        /// How many seeds per grid point: the first seed, the first seed + 1, ...
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// The first seed [default: the scenario's `seed`].
        #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
        first_seed: Option<u64>,
        /// Output directory (must not exist or be empty) [default: runs/<scenario name>-sweep].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Keep each run's directory as DIR/runs/<index>/.
        #[arg(long)]
        keep_runs: bool,
        /// Worker threads [default: the available parallelism].
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Print the commands that start SCENARIO across several hosts, host by host, to copy and paste.
    Plan {
        #[command(flatten)]
        scenario: ScenarioArgs,
        #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
        seed: Option<u64>,
        /// How many hosts: netem on host 1, the operator and the leader on host 2, the followers on the rest.
        #[arg(long)]
        hosts: usize,
        /// Each host's IP address, in host order (repeat once per host) [default: 10.0.0.1, 10.0.0.2, ...].
        #[arg(long = "address", value_name = "IP")]
        addresses: Vec<std::net::IpAddr>,
        /// The TCP port netem listens on, on host 1.
        #[arg(long, default_value_t = 7447)]
        port: u16,
        /// The run's name (the key prefix) [default: the scenario's name].
        #[arg(long)]
        run: Option<String>,
        #[arg(long, value_enum, default_value_t = ClockArg::Virtual)]
        clock: ClockArg,
        /// How long each peer waits for the others, s (they are started by hand).
        #[arg(long, default_value_t = 600.0)]
        timeout_s: f64,
        /// Write the resolved scenario, with netem's endpoint in `network.endpoints`, to this file.
        #[arg(long, value_name = "FILE")]
        write_scenario: Option<PathBuf>,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: Bench,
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

#[derive(Subcommand)]
enum Bench {
    /// The raw Zenoh round trip against the conducted virtual-time run with N agents, windowed
    /// and in lockstep, and the default scenario in process (docs/performance.md).
    #[command(alias = "lockstep")]
    Virtual {
        /// Ping-pong round trips of the raw Zenoh measurement.
        #[arg(long, default_value_t = 2000)]
        round_trips: usize,
        /// Agent counts (a generated grid formation each).
        #[arg(long, value_delimiter = ',', default_value = "5,20,50")]
        agents: Vec<usize>,
        /// Simulated seconds of each grid run [default: 50 / N, in 1..=10].
        #[arg(long)]
        sim_s: Option<f64>,
        /// Simulated seconds of the default scenario's run (its real-time factor).
        #[arg(long, default_value_t = 20.0)]
        default_sim_s: f64,
        /// Write the figures as JSON here.
        #[arg(long)]
        out: Option<PathBuf>,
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
    // One clear message, nothing else: a bad scenario never starts anything. The peers are
    // built once here (and dropped), so what they would refuse is refused with its key too.
    let (s, source) = loaded.map_err(|e| anyhow::anyhow!("{e}"))?;
    check::preflight(&s, &source).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok((s, source))
}

/// A `--seed`: a whole number in 0..=i64::MAX. The seed is written into the resolved
/// scenario.toml, and a TOML integer is a signed 64-bit one.
fn parse_seed(arg: &str) -> std::result::Result<u64, String> {
    match arg.trim().parse::<i128>() {
        Ok(v) if (0..=i64::MAX as i128).contains(&v) => Ok(v as u64),
        _ => Err(format!("`{arg}` is not a seed: a seed is a whole number in 0..={}", i64::MAX)),
    }
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Run {
            scenario,
            out,
            force,
            seed,
            transport,
            clock,
            window,
            observers,
            peer_exec,
            recorder_listen,
        } => launchers(&peer_exec).and_then(|launchers| {
            let mode = RunMode {
                transport,
                clock: clock.into(),
                observers,
                peer_exe: None,
                launchers,
                recorder_listen,
                force,
                window: window.into(),
            };
            run(&scenario, out, seed, mode).map(|()| 0)
        }),
        Command::Agent { id, peer } => peer_exit(teleswarm_agents::process::run(&peer, id).map(|_| ())),
        Command::Operator { peer } => peer_exit(teleswarm_operator::process::run(&peer).map(|_| ())),
        Command::Netem { peer } => peer_exit(teleswarm_netem::process::run(&peer).map(|_| ())),
        Command::Compare { scenario, out, seed } => compare(&scenario, out, seed).map(|()| 0),
        Command::Sweep { scenario, sets, seeds, first_seed, out, keep_runs, jobs } => {
            sweep(scenario, &sets, seeds, first_seed, out, keep_runs, jobs).map(|()| 0)
        }
        Command::Plan { scenario, seed, hosts, addresses, port, run, clock, timeout_s, write_scenario } => {
            plan(&scenario, seed, hosts, addresses, port, run, clock, timeout_s, write_scenario).map(|()| 0)
        }
        Command::Bench { what: Bench::Virtual { round_trips, agents, sim_s, default_sim_s, out } } => {
            bench_lockstep(round_trips, agents, sim_s, default_sim_s, out).map(|()| 0)
        }
        Command::Check { scenario } => load(&scenario, None).map(|(s, source)| {
            let outcome = check::check(&s, &source);
            print!("{}", outcome.text);
            outcome.exit_code
        }),
        Command::Topology { positions, scenario, json } => topology(&positions, scenario.as_deref(), json),
    };
    // A SIGINT/SIGTERM being handled decides the exit (130/143) and says what happened; the
    // failure it causes on the way (killed peers) is not this command's result.
    teleswarm::interrupt::defer();
    match code {
        Ok(c) => std::process::exit(c),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}

fn bench_lockstep(
    round_trips: usize,
    agents: Vec<usize>,
    sim_s: Option<f64>,
    default_sim_s: f64,
    out: Option<PathBuf>,
) -> Result<()> {
    if round_trips == 0 || agents.contains(&0) || agents.iter().any(|&n| n > u16::MAX as usize) {
        bail!("--round-trips and every --agents count must be at least 1 (and agents at most 65535)");
    }
    let peer_exe = std::env::current_exe()?;
    let opts = teleswarm::bench::LockstepOptions { round_trips, agents, sim_s, default_sim_s, peer_exe };
    let report = teleswarm::bench::lockstep(&opts, |what| eprintln!("bench: {what}"))?;
    print!("{}", teleswarm::bench::table(&report));
    if let Some(path) = out {
        std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        println!("figures in {}", path.display());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn plan(
    args: &ScenarioArgs,
    seed: Option<u64>,
    hosts: usize,
    addresses: Vec<std::net::IpAddr>,
    port: u16,
    run: Option<String>,
    clock: ClockArg,
    timeout_s: f64,
    write_scenario: Option<PathBuf>,
) -> Result<()> {
    let (scenario, source) = load(args, seed)?;
    let run = run.unwrap_or_else(|| {
        scenario.name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
    });
    teleswarm_proto::Keys::new(&run).map_err(|e| anyhow::anyhow!("--run {run}: {e}"))?;
    let opts = teleswarm::plan::PlanOptions { hosts, addresses, port, run, clock: clock.into(), timeout_s };
    let p = teleswarm::plan::plan(&scenario, &opts)?;
    // The command that writes scenario.toml: this one, with --write-scenario.
    let mut argv: Vec<String> = std::env::args().collect();
    argv[0] = "teleswarm".into();
    if let Some(i) = argv.iter().position(|a| a == "--write-scenario") {
        argv.drain(i..(i + 2).min(argv.len()));
    }
    argv.retain(|a| !a.starts_with("--write-scenario="));
    argv.extend(["--write-scenario".into(), "scenario.toml".into()]);
    let quoted: Vec<String> = argv.iter().map(|a| teleswarm::plan::shell_word(a)).collect();
    print!("{}", teleswarm::plan::render(&p, &opts, &source, &quoted.join(" ")));
    if let Some(path) = write_scenario {
        std::fs::write(&path, p.scenario.to_toml())
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// `--peer-exec PEER=COMMAND` options: the command split on whitespace.
fn launchers(specs: &[String]) -> Result<BTreeMap<PeerId, Vec<String>>> {
    let mut out = BTreeMap::new();
    for spec in specs {
        let (peer, cmd) = spec.split_once('=').ok_or_else(|| {
            anyhow::anyhow!("--peer-exec {spec}: expected PEER=COMMAND, e.g. uav2='ip netns exec h3'")
        })?;
        let peer: PeerId = peer
            .trim()
            .parse()
            .map_err(|_| anyhow::anyhow!("--peer-exec {spec}: `{peer}` is not a peer (netem, operator, uav<N>)"))?;
        let words: Vec<String> = cmd.split_whitespace().map(String::from).collect();
        if words.is_empty() {
            bail!("--peer-exec {spec}: empty command");
        }
        if out.insert(peer, words).is_some() {
            bail!("--peer-exec: `{peer}` is given twice");
        }
    }
    Ok(out)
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
    let existing = if mode.force { Existing::Replace } else { Existing::Refuse };
    teleswarm::run_dir::check_target(&out, existing)?;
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

fn compare(args: &ScenarioArgs, out: Option<PathBuf>, seed: Option<u64>) -> Result<()> {
    let (scenario, source) = load(args, seed)?;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-compare", scenario.name)));
    if out.exists() && std::fs::read_dir(&out).map(|mut d| d.next().is_some()).unwrap_or(true) {
        anyhow::bail!("--out {}: exists and is not empty; nothing was run", out.display());
    }
    let base_dir = args.scenario.as_ref().and_then(|p| p.parent()).map_or(PathBuf::from("."), Path::to_path_buf);
    eprintln!("comparing the topologies of `{}` from {source} (seed {})", scenario.name, scenario.seed);
    let bar = ProgressBar::new(3000);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} elapsed {elapsed_precise}").expect("static"),
    );
    let runs = teleswarm::compare::compare(&scenario, &source, &base_dir, &out, |mode, f| {
        let k = teleswarm::compare::MODES.iter().position(|m| *m == mode).unwrap_or(0) as f64;
        bar.set_position(((k + f) * 1000.0) as u64);
        bar.set_message(mode.name());
    })?;
    bar.finish_and_clear();
    let table = teleswarm::compare::table(&runs);
    let doc = format!(
        "# Topologies compared: `{}`, seed {}\n\nMade by `teleswarm compare` ({source}).\n\n{table}",
        scenario.name, scenario.seed
    );
    std::fs::write(out.join("compare.md"), &doc)?;
    print!("{table}");
    println!("results in {}", out.display());
    Ok(())
}

fn sweep(
    scenario: Option<PathBuf>,
    sets: &[String],
    seeds: u64,
    first_seed: Option<u64>,
    out: Option<PathBuf>,
    keep_runs: bool,
    jobs: Option<usize>,
) -> Result<()> {
    use teleswarm::sweep;
    let axes = sets.iter().map(|s| sweep::parse_axis(s)).collect::<Result<Vec<_>>>()?;
    let (text, label, base_dir) = match &scenario {
        Some(path) => (
            std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("{}: cannot read the scenario: {e}", path.display()))?,
            path.display().to_string(),
            path.parent().map_or(PathBuf::from("."), Path::to_path_buf),
        ),
        None => (DEFAULT_SCENARIO_TOML.to_string(), DEFAULT_SCENARIO_LABEL.to_string(), PathBuf::from(".")),
    };
    let plan = sweep::plan(&text, &label, &base_dir, axes, seeds, first_seed)?;
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-sweep", plan.base.name)));
    let workers = |n: usize| if n == 1 { "1 worker".to_string() } else { format!("{n} workers") };
    eprintln!(
        "sweeping `{}` from {label}: {} runs ({} seeds from {}) on {}",
        plan.base.name,
        plan.points.len(),
        plan.seeds.len(),
        plan.seeds[0],
        workers(jobs.min(plan.points.len()))
    );
    let bar = ProgressBar::new(plan.points.len() as u64 * 1000);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} elapsed {elapsed_precise} eta {eta}")
            .expect("static template"),
    );
    let outcome = sweep::sweep(&plan, &out, &sweep::SweepOptions { jobs, keep_runs }, &|p| {
        bar.set_position((p.fraction_runs * 1000.0) as u64);
        bar.set_message(format!("{}/{} runs", p.done, p.total));
    });
    bar.finish_and_clear();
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

fn print_table(s: &Summary) {
    let mut rows = vec![
        (
            "scenario",
            format!("{} (seed {}, {} field, {} variant, {} law)", s.scenario, s.seed, s.field, s.variant, s.law),
        ),
        ("sim time / wall time", format!("{:.1} s / {:.2} s", s.sim_time_s, s.wall_time_s)),
    ];
    // The figures, `null` ones as `n/a (reason)` (src/summary.rs).
    rows.extend(s.figure_rows());
    rows.extend([
        (
            "radio energy (tx + rx)",
            format!("{:.6} J ({:.6} J tx + {:.6} J rx)", s.energy.total_j, s.energy.tx_j, s.energy.rx_j),
        ),
        ("trace sha256", s.trace_sha256.clone()),
    ]);
    for (k, v) in rows {
        println!("  {k:<36} {v}");
    }
    // Wall time: how far the delivered delays were from the model's, on the worst link.
    let worst = s
        .links
        .iter()
        .filter_map(|(name, l)| l.wall_delay_error_ms.as_ref().map(|e| (name, e)))
        .max_by(|a, b| a.1.p99_ms.total_cmp(&b.1.p99_ms));
    if let Some((name, e)) = worst {
        let v = format!("{:.3} / {:.3} / {:.3} ms ({name})", e.p50_ms, e.p99_ms, e.max_ms);
        println!("  {:<36} {v}", "delay error p50 / p99 / max, worst");
    }
    if let Some(c) = &s.wall_clock {
        let late: u64 = c.peers.values().map(|p| p.late_steps).sum();
        let lag = c.peers.values().map(|p| p.max_step_lag_ms).fold(0.0, f64::max);
        let v = format!("{:.2} s after the command; {late} late steps, max step lag {lag:.3} ms", c.start_after_s);
        println!("  {:<36} {v}", "clock start, steps behind the clock");
    }
}
