//! `teleswarm run`: one scenario into a run directory (src/run.rs), with a progress bar, then
//! the summary's table.

use super::flags::RunArgs;
use super::progress::{Bar, Eta};
use anyhow::{Result, bail};
use std::collections::BTreeMap;
use std::path::PathBuf;
use teleswarm::driver::Transport;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::run_dir::{Existing, check_target};
use teleswarm::summary::Summary;
use teleswarm_live::{LiveOptions, LiveServer};
use teleswarm_proto::PeerId;

pub fn run(args: &RunArgs) -> Result<()> {
    let mode = RunMode {
        transport: args.transport,
        clock: args.clock.into(),
        observers: args.observers.clone(),
        peer_exe: None,
        launchers: launchers(&args.peer_exec)?,
        recorder_listen: args.recorder_listen.clone(),
        force: args.force,
        window: teleswarm_netem_peer::process::window_of(args.window),
        announce: true,
        views: !args.no_views,
        live: None,
    };
    // The bar is up before the scenario is loaded: loading builds every peer once (preflight),
    // which takes seconds for a few hundred UAVs.
    let bar = Bar::new(1, Eta::Shown);
    bar.show(0.0, "checking the scenario");
    let prepared = prepare(args, &bar);
    let (scenario, out, live) = match prepared {
        Ok(p) => p,
        Err(e) => {
            bar.clear();
            return Err(e);
        }
    };
    let mut mode = mode;
    mode.live = live.as_ref().map(LiveServer::sink);
    bar.show(0.0, starting(&scenario, mode.transport));
    let outcome = run_scenario(&scenario, &out, mode, |f| {
        let msg = if f >= 1.0 {
            format!("sim {:.1} s; writing the run directory", scenario.duration_s)
        } else {
            format!("sim {:.1} s", f * scenario.duration_s)
        };
        bar.show(f, msg);
    });
    bar.clear();
    if let Some(live) = live {
        super::view::report_live(live.finish(std::time::Duration::from_secs(2)));
    }
    let (summary, dir) = outcome?;
    print_table(&summary);
    println!("results in {}", dir.display());
    Ok(())
}

/// The scenario loaded and checked, its run directory refused now if it must be (not after the
/// run), and the live view started if asked for.
fn prepare(args: &RunArgs, bar: &Bar) -> Result<(teleswarm_config::Scenario, PathBuf, Option<LiveServer>)> {
    let (scenario, source) = super::load(&args.scenario, args.seed)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    check_target(&out, if args.force { Existing::Replace } else { Existing::Refuse })?;
    bar.println(format!(
        "running `{}` from {source} (seed {}, {} s simulated)",
        scenario.name, scenario.seed, scenario.duration_s
    ));
    let live = match &args.live {
        Some(addr) => Some(start_live(addr, &scenario, bar)?),
        None => None,
    };
    Ok((scenario, out, live))
}

/// What the run does before its first simulated instant.
fn starting(s: &teleswarm_config::Scenario, transport: Transport) -> String {
    match transport {
        Transport::Inproc => format!("building {} UAV peers, the operator and netem", s.uavs.len()),
        Transport::Zenoh => format!("starting {} peer processes", s.uavs.len() + 2),
    }
}

/// The live view of `--live`: the scenario's channels, at its trace instants (as run.mcap).
fn start_live(addr: &str, s: &teleswarm_config::Scenario, bar: &Bar) -> Result<LiveServer> {
    let mut metadata = serde_json::Map::new();
    metadata.insert("scenario".into(), s.name.clone().into());
    metadata.insert("seed".into(), s.seed.to_string().into());
    let live = LiveServer::start(LiveOptions {
        listen: addr,
        scenario: Some(s),
        period_ns: teleswarm_proto::SimTime::NANOS_PER_SEC / u64::from(s.time.trace_rate_hz.max(1)),
        metadata,
    })?;
    bar.println(format!(
        "live view: ws://{} (Foxglove: Open connection, Foxglove WebSocket, ws://{})",
        live.addr(),
        live.addr()
    ));
    Ok(live)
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

/// The summary as a table on stdout: the figures, the energy, the trace's hash, and in wall time
/// how well the run kept to the clock.
pub(super) fn print_table(s: &Summary) {
    let mut rows = vec![
        (
            "scenario",
            format!(
                "{} (seed {}, {} field, {} variant, {} law{})",
                s.scenario,
                s.seed,
                s.field,
                s.variant,
                s.law,
                // Named only when it is not the paper's (the default's line stays as README shows it).
                if s.channel == "local-damping" { String::new() } else { format!(", {} channel", s.channel) }
            ),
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
