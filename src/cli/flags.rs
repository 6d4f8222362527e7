//! Every flag of the `teleswarm` command line, and nothing else: one `Args` struct per command,
//! which `main` hands whole to that command's module. Their doc comments are the help text.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use teleswarm::driver::Transport;
use teleswarm::launcher::Launcher;
use teleswarm_runner::{ClockArg, PeerProcessArgs, WindowArg};

#[derive(Parser)]
#[command(name = "teleswarm", version, about = "Emulator of a bilaterally teleoperated UAV formation")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Run a scenario and write its results to a run directory.
    Run(RunArgs),
    /// Serve a run already going (on any host) over the Foxglove WebSocket protocol, from its obs
    /// stream: it joins the run as an observer that only subscribes, and ends with the run.
    View(ViewArgs),
    /// Run one UAV as a Zenoh peer (what `teleswarm-agent` runs).
    Agent(AgentArgs),
    /// Run the operator as a Zenoh peer (what `teleswarm-operator` runs).
    Operator(PeerArgs),
    /// Run the network emulator and virtual-time conductor as a Zenoh peer (what `teleswarm-netem` runs).
    Netem(PeerArgs),
    /// Run the scenario under each topology (full, min-weighted, persistent) with the same seed, in
    /// process, and write the comparison table (DIR/compare.md), their overlaid report (DIR/report.html)
    /// and each run (DIR/<topology>/).
    Compare(CompareArgs),
    /// Run a grid of in-process runs: every combination of the `--set` lists, times N seeds, on all
    /// cores, into DIR/sweep.csv, one row per run (docs/experiments.md).
    Sweep(SweepArgs),
    /// Print the commands that start SCENARIO across several hosts, host by host, to copy and paste;
    /// with --launcher, write them as one launch script instead (docs/launchers.md).
    Plan(PlanArgs),
    /// Record a run whose peers were started elsewhere (`plan`'s commands, on other hosts): join it
    /// through netem's endpoint, follow it, collect every peer's files over Zenoh and write the
    /// same run directory as `run`. Fails, naming the peers and their hosts, when a peer is lost.
    Record(RecordArgs),
    /// Write the report (report.html: the summary's figures, then the paper's plots, one
    /// self-contained file) of a run directory, or of several overlaid in one plot per quantity.
    Report(ReportArgs),
    /// Steer a wall-time run whose scenario has `operator.input = "zenoh"` from a device on this
    /// host: it joins the run through one of its endpoints and publishes the stylus target.
    Input(InputArgs),
    /// Benchmarks.
    Bench(BenchArgs),
    /// Validate a scenario and check the conditions of Theorem 1 for its gains and delay bounds.
    Check(CheckArgs),
    /// The minimum-weight minimally rigid graph of some UAV positions and its persistent orientation.
    ///
    /// An arc `a hears b` (JSON: `{"from": a, "to": b}`) means a listens to b; a UAV's out-degree is
    /// how many UAVs it hears. Exit status 1 when the configuration admits no rigid graph, 2 on bad input.
    Topology(TopologyArgs),
}

// The structs below carry no doc comment of their own: a command's help is its variant's above.

// The scenario a command loads: a file or the default, then `--set` overrides.
#[derive(clap::Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML). Without it, the embedded default (config/scenarios/paper.toml).
    pub scenario: Option<PathBuf>,
    /// Override a scenario key before validation, e.g. --set obstacles.field=potential (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

#[derive(clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory [default: runs/<scenario name>]. An existing, non-empty one is refused
    /// unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing --out that holds an earlier run (scenario.toml and summary.json):
    /// it is deleted once the new run has succeeded. Any other non-empty --out is still refused.
    #[arg(long)]
    pub force: bool,
    /// Seed of every random stream (overrides the scenario's `seed`), 0..=9223372036854775807.
    #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// zenoh: one OS process per peer on loopback; inproc: every peer in this process.
    #[arg(long, value_enum, default_value_t = Transport::Zenoh)]
    pub transport: Transport,
    /// virtual: reproducible, as fast as the machine allows; wall: real time (zenoh only).
    #[arg(long, value_enum, default_value_t = ClockArg::Virtual)]
    pub clock: ClockArg,
    /// virtual time: grant each peer time up to the lookahead, or one physics step at a time
    /// (the lockstep: the same traces, slower; docs/architecture.md).
    #[arg(long, value_enum, default_value_t = WindowArg::Lookahead)]
    pub window: WindowArg,
    /// zenoh: every peer also connects to this endpoint, where an observer listens (repeatable).
    #[arg(long = "observer", value_name = "ENDPOINT")]
    pub observers: Vec<String>,
    /// zenoh: start PEER through this command prefix, e.g. --peer-exec 'uav2=ip netns exec h3'
    /// (the prefix must exec the peer); for runs across hosts with `network.endpoints` (repeatable).
    #[arg(long = "peer-exec", value_name = "PEER=COMMAND")]
    pub peer_exec: Vec<String>,
    /// zenoh: where the recorder (this process) listens [default: loopback, or with
    /// `network.endpoints` a free port on netem's address].
    #[arg(long, value_name = "ENDPOINT")]
    pub recorder_listen: Option<String>,
    /// Do not write report.html and run.mcap (`teleswarm report DIR` writes the report later).
    #[arg(long)]
    pub no_views: bool,
    /// Serve the run as it goes over the Foxglove WebSocket protocol on ADDR [default:
    /// 127.0.0.1:8765]; in Foxglove: Open connection, Foxglove WebSocket, ws://ADDR
    /// (docs/viewing.md). A scenario file goes before --live, or use --live=ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = teleswarm_live::DEFAULT_LISTEN,
          value_parser = parse_listen)]
    pub live: Option<String>,
}

#[derive(clap::Args)]
pub struct ViewArgs {
    /// A Zenoh endpoint of the run to view, e.g. netem's as `teleswarm run` prints it
    /// (tcp/127.0.0.1:PORT, also in the run directory's endpoints.json).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// Where the Foxglove WebSocket server listens.
    #[arg(long, value_name = "ADDR", default_value = teleswarm_live::DEFAULT_LISTEN, value_parser = parse_listen)]
    pub listen: String,
    /// The run to view, by name (teleswarm/<run>/...) [default: the first one heard].
    #[arg(long, value_name = "NAME")]
    pub run: Option<String>,
    /// The run's scenario file: the obstacles, and every peer's channels from the start. In an
    /// `mtls` run it is required: the view authenticates as `observer` with the certificate in
    /// its `security.credentials`.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// The view's instants: every 1/HZ s of simulated time [default: the scenario's trace rate,
    /// without --scenario 50, the default scenario's].
    #[arg(long, value_name = "HZ", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub rate_hz: Option<u32>,
}

#[derive(clap::Args)]
pub struct AgentArgs {
    /// The UAV's id in the scenario.
    #[arg(long)]
    pub id: u16,
    #[command(flatten)]
    pub peer: PeerProcessArgs,
}

// The operator's and netem's flags: those of every peer process.
#[derive(clap::Args)]
pub struct PeerArgs {
    #[command(flatten)]
    pub peer: PeerProcessArgs,
}

#[derive(clap::Args)]
pub struct CompareArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory [default: runs/<scenario name>-compare].
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: Option<u64>,
}

#[derive(clap::Args)]
pub struct SweepArgs {
    /// Scenario file (TOML). Without it, the embedded default (config/scenarios/paper.toml).
    pub scenario: Option<PathBuf>,
    /// A swept key and its values, e.g. --set gains.k_c=0.05,0.08; commas inside [...], {...}
    /// and quotes do not split, e.g. --set 'uavs[1].initial_position_m=[0,0,1],[1,0,1]' (repeatable).
    #[arg(long = "set", value_name = "KEY=V1,V2,...")]
    pub sets: Vec<String>,
    /// How many seeds per grid point: the first seed, the first seed + 1, ...
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// The first seed [default: the scenario's `seed`].
    #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
    pub first_seed: Option<u64>,
    /// Output directory (must not exist or be empty) [default: runs/<scenario name>-sweep].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Keep each run's directory as DIR/runs/<index>/.
    #[arg(long)]
    pub keep_runs: bool,
    /// Worker threads [default: the available parallelism].
    #[arg(long)]
    pub jobs: Option<usize>,
}

#[derive(clap::Args)]
pub struct ReportArgs {
    /// Run directories (what `teleswarm run` wrote); two or more are overlaid.
    #[arg(required = true, value_name = "RUN_DIR")]
    pub dirs: Vec<PathBuf>,
    /// Where to write the report [default: RUN_DIR/report.html for one run; for several,
    /// report.html in the directory that holds them all].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Also write RUN_DIR/run.mcap again (one run directory only), e.g. for a run made with
    /// --no-views.
    #[arg(long)]
    pub mcap: bool,
}

#[derive(clap::Args)]
pub struct PlanArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// How many hosts: netem on host 1, the operator and the leader on host 2, the followers on the rest.
    #[arg(long)]
    pub hosts: usize,
    /// Each host's IP address, in host order (repeat once per host) [default: 10.0.0.1, 10.0.0.2, ...].
    #[arg(long = "address", value_name = "IP")]
    pub addresses: Vec<std::net::IpAddr>,
    /// The TCP port netem listens on, on host 1; `teleswarm record` listens on the next one.
    #[arg(long, default_value_t = 7447)]
    pub port: u16,
    /// The IP address `teleswarm record` listens on, which every peer connects to as well as
    /// to netem [default: host 1's].
    #[arg(long, value_name = "IP")]
    pub recorder_address: Option<std::net::IpAddr>,
    /// The run's name (the key prefix) [default: the scenario's name].
    #[arg(long)]
    pub run: Option<String>,
    #[arg(long, value_enum, default_value_t = ClockArg::Virtual)]
    pub clock: ClockArg,
    /// How long each peer waits for the others, s (they are started by hand).
    #[arg(long, default_value_t = 600.0)]
    pub timeout_s: f64,
    /// Write the resolved scenario, with netem's endpoint in `network.endpoints`, to this file.
    #[arg(long, value_name = "FILE")]
    pub write_scenario: Option<PathBuf>,
    /// Make the run mutual TLS with access control: write a CA and a certificate and key for
    /// every participant to this new directory, and `[security] mode = "mtls"` to the scenario.
    #[arg(long, value_name = "DIR")]
    pub secure: Option<PathBuf>,
    /// Instead of printing the plan, write one launch script (docs/launchers.md): shell (run it on
    /// each host with the host's number), ssh (run it here: scp, then one ssh per host; needs
    /// --address), slurm (a batch script for sbatch: one srun step per peer).
    #[arg(long, value_enum)]
    pub launcher: Option<Launcher>,
    /// Write the launch script to this new file, executable (an existing one is refused)
    /// [default: standard output].
    #[arg(long, value_name = "FILE", requires = "launcher")]
    pub out: Option<PathBuf>,
    /// --launcher ssh: each host's directory for scenario.toml, its credentials, the peers' logs/ and
    /// trace/; relative to the remote home, or absolute [default: teleswarm-<run>].
    #[arg(long, value_name = "DIR", requires = "launcher")]
    pub remote_dir: Option<String>,
}

#[derive(clap::Args)]
pub struct RecordArgs {
    /// The scenario the peers run: the scenario.toml `plan --write-scenario` wrote.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Netem's endpoint, e.g. tcp/10.0.0.1:7447 (the plan prints it).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// The endpoint to listen on, which the plan's peers connect to (the plan prints it). Without
    /// it the recorder joins through netem as a client: it records the same run, but a lost
    /// peer's token reaches it only through netem, which may stop first.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Option<String>,
    /// The run's name, as `plan --run` gave it [default: the scenario's name, as `plan`'s default].
    #[arg(long)]
    pub run: Option<String>,
    /// The clock the peers run in, as `plan --clock` gave it.
    #[arg(long, value_enum, default_value_t = ClockArg::Virtual)]
    pub clock: ClockArg,
    /// The run directory to write [default: runs/<scenario name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing, non-empty --out once the run is recorded.
    #[arg(long)]
    pub force: bool,
    /// Give up when nothing has come from the run for this long, s; also how long each peer is
    /// given to answer.
    #[arg(long, default_value_t = 600.0)]
    pub timeout_s: f64,
    /// Write no report.html and run.mcap.
    #[arg(long)]
    pub no_views: bool,
}

#[derive(clap::Args)]
pub struct InputArgs {
    #[command(subcommand)]
    pub device: InputDevice,
}

#[derive(Subcommand)]
pub enum InputDevice {
    /// The terminal: arrow keys or WASD move the target forward/back/left/right, R/F up/down,
    /// space recentres it, Q or Esc quits (docs/viewing.md, "Steering a live run").
    Keyboard(KeyboardArgs),
}

#[derive(clap::Args)]
pub struct KeyboardArgs {
    /// A Zenoh endpoint of the run, e.g. netem's as `teleswarm run` prints it (tcp/127.0.0.1:PORT,
    /// also in the run directory's endpoints.json).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// The run to steer, by name (teleswarm/<run>/...), as `teleswarm run` prints it.
    #[arg(long, value_name = "NAME")]
    pub run: String,
    /// How far one key press moves the target, mm.
    #[arg(long, value_name = "MM", default_value_t = 5.0)]
    pub step_mm: f64,
    /// How often the target is published, Hz: faster than 1 / operator.live.timeout_s, or the
    /// operator counts the input as lost between samples.
    #[arg(long, value_name = "HZ", default_value_t = 50, value_parser = clap::value_parser!(u32).range(10..=1000))]
    pub rate_hz: u32,
    /// The run's scenario file, for its workspace box (operator.workspace_half_m) [default: the
    /// default scenario's]. In an `mtls` run it is required: the keyboard authenticates as
    /// `input` with the certificate in its `security.credentials`.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: Bench,
}

#[derive(Subcommand)]
pub enum Bench {
    /// The raw Zenoh round trip against the conducted virtual-time run with N agents, windowed
    /// and in lockstep, and the default scenario in process (docs/performance.md).
    #[command(alias = "lockstep")]
    Virtual(BenchVirtualArgs),
    /// What an in-process run costs as the swarm grows: a generated lattice of N UAVs per run,
    /// wall time, envelopes and peak memory, and the growth exponent (docs/performance.md).
    Scale(BenchScaleArgs),
}

#[derive(clap::Args)]
pub struct BenchScaleArgs {
    /// Agent counts (a generated lattice formation each).
    #[arg(long, value_delimiter = ',', default_value = "5,20,50,200,1000")]
    pub agents: Vec<usize>,
    /// Simulated seconds of every run [default: 200 / N, in 1..=10].
    #[arg(long)]
    pub sim_s: Option<f64>,
    /// Override a key of every generated scenario, as `run --set` does, e.g.
    /// --set obstacles.flux_field.far_field_tolerance_n=1e-4 (repeatable)
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Write the figures as JSON here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct BenchVirtualArgs {
    /// Ping-pong round trips of the raw Zenoh measurement.
    #[arg(long, default_value_t = 2000)]
    pub round_trips: usize,
    /// Agent counts (a generated grid formation each).
    #[arg(long, value_delimiter = ',', default_value = "5,20,50")]
    pub agents: Vec<usize>,
    /// Simulated seconds of each grid run [default: 200 / N, in 2..=10].
    #[arg(long)]
    pub sim_s: Option<f64>,
    /// Simulated seconds of the default scenario's run (its real-time factor).
    #[arg(long, default_value_t = 20.0)]
    pub default_sim_s: f64,
    /// Write the figures as JSON here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct CheckArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

#[derive(clap::Args)]
pub struct TopologyArgs {
    /// CSV with the header `id,x,y,z`, or a JSON array of {"id", "x", "y", "z"} (metres).
    pub positions: PathBuf,
    /// Take the leader, the obstacles (line of sight) and `radio.range_m` from this scenario;
    /// without it the smallest id leads and every edge is usable.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Print a JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// A `--seed`: a whole number in 0..=i64::MAX. The seed is written into the resolved
/// scenario.toml, and a TOML integer is a signed 64-bit one.
/// A live view's listening address: HOST:PORT (port 0: any free one).
fn parse_listen(arg: &str) -> Result<String, String> {
    use std::net::ToSocketAddrs;
    match arg.to_socket_addrs().map(|mut a| a.next()) {
        Ok(Some(_)) => Ok(arg.to_string()),
        _ => Err(format!(
            "`{arg}` is not an address to listen on: expected HOST:PORT, e.g. 127.0.0.1:8765 (a scenario file goes before --live)"
        )),
    }
}

fn parse_seed(arg: &str) -> Result<u64, String> {
    match arg.trim().parse::<i128>() {
        Ok(v) if (0..=i64::MAX as i128).contains(&v) => Ok(v as u64),
        _ => Err(format!("`{arg}` is not a seed: a seed is a whole number in 0..={}", i64::MAX)),
    }
}
