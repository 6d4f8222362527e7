//! `teleswarm-netem` / `teleswarm netem`: the network emulator (and, in virtual time, the
//! conductor of the clock) as its own Zenoh peer process.

use crate::shuttle::{self, ConductorOptions};
use crate::wall;
use serde::Serialize;
use std::collections::BTreeMap;
use teleswarm_netem::conductor::{Kill, Window, WindowStats};
use teleswarm_netem::{LinkStats, Relay};
use teleswarm_proto::reject::Rejects;
use teleswarm_proto::{Keys, PeerId};
use teleswarm_runner::handover::Handover;
use teleswarm_runner::{ClockMode, PeerProcessArgs, open_session, runtime};
use teleswarm_wire::handover::HandoverFile;

/// The conductor's window mode for the `--window` flag.
pub fn window_of(w: teleswarm_runner::WindowArg) -> Window {
    match w {
        teleswarm_runner::WindowArg::Lookahead => Window::Lookahead,
        teleswarm_runner::WindowArg::Step => Window::Step,
    }
}

/// What netem writes to `--report` at the end of a run (read by `teleswarm run`).
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct NetemReport {
    /// Rounds of grants (virtual time).
    pub ticks: u64,
    /// Envelopes the relay delivered.
    pub relayed: u64,
    /// Virtual time: the conductor's rounds, grants, physics steps granted and deliveries.
    #[serde(default)]
    pub windows: Option<WindowStats>,
    /// Messages dropped from the wire: `rejects.total`.
    pub rejected: u64,
    /// What netem dropped from the wire, by key family and cause (docs/wire.md, "Bad input").
    #[serde(default)]
    pub rejects: Rejects,
    /// Per directed link (`src->dst`): what was sent, lost and delivered, and the delays.
    pub links: BTreeMap<String, LinkStats>,
    /// The link faults' `fault_start` / `fault_end` events (the supervisor adds them to events.csv).
    #[serde(default)]
    pub events: Vec<teleswarm_proto::PeerEvent>,
    /// Per fault, in scenario order: the messages sent in its window and their fates.
    #[serde(default)]
    pub fault_messages: Vec<teleswarm_netem::WindowMessages>,
    /// What the negotiation's queries did on netem's proxies.
    #[serde(default)]
    pub queries: teleswarm_netem::proxy::QueryCounts,
    /// Wall time only: lateness of deliveries against their due instants, in seconds.
    pub delivery_lateness_p50_s: Option<f64>,
    /// Wall time only: the 99th percentile of the same.
    pub delivery_lateness_p99_s: Option<f64>,
    /// Wall time only: the largest of the same.
    pub delivery_lateness_max_s: Option<f64>,
    /// Wall time only: whether the delivery thread ran under SCHED_FIFO (netem-peer/src/realtime.rs).
    #[serde(default)]
    pub delivery_realtime: Option<bool>,
    /// Wall time only: the instant of simulated time 0, ns since the UNIX epoch.
    #[serde(default)]
    pub clock_start_unix_ns: Option<u64>,
    /// Wall time only: when netem published that instant on `clock/start`, by its clock.
    #[serde(default)]
    pub clock_start_published_unix_ns: Option<u64>,
}

/// Runs netem as a Zenoh peer until the end of the run (or an error, named), in the clock
/// `args` gives, and writes its report to `--report` when asked.
pub fn run(args: &PeerProcessArgs) -> Result<NetemReport, String> {
    let scenario = teleswarm_config::load_file(&args.scenario).map_err(|e| e.to_string())?;
    let endpoints = args.endpoints_over(scenario.zenoh_endpoints("netem"));
    // Agents and the operator arm theirs in run_peer_process; netem's runner is its own.
    teleswarm_runner::watchdog::arm(args, "netem", endpoints.tls.clone())?;
    let relay = Relay::new(&scenario).map_err(|e| e.to_string())?;
    let peers: Vec<PeerId> =
        std::iter::once(PeerId::Operator).chain(scenario.uav_ids().into_iter().map(PeerId::Uav)).collect();
    let keys = Keys::new(&args.run)?;
    let opts = ConductorOptions {
        step: scenario.physics_step(),
        end: scenario.end_time(),
        peer_timeout: args.timeout(),
        await_recorder: args.await_recorder,
        kills: Kill::of_scenario(&scenario),
        window: window_of(args.window),
    };
    if ClockMode::from(args.clock) == ClockMode::Wall
        && let Err(e) = crate::realtime::renice_current_thread(wall::NETEM_NICE)
    {
        eprintln!("netem: keeps its normal priority (nice {} refused: {e})", wall::NETEM_NICE);
    }
    let handover = if args.hand_over { Some(args.handover_files(PeerId::Netem)?) } else { None };
    if let Some(path) = &args.report {
        teleswarm_runner::process::create_parent(path)?;
    }
    let rt = runtime().map_err(|e| format!("cannot start the runtime: {e}"))?;
    rt.block_on(async {
        let session = open_session(&endpoints).await.map_err(|e| e.to_string())?;
        let result = conduct_and_hand_over(&session, &keys, relay, &peers, args, &opts, handover.as_deref()).await;
        let _ = session.close().await;
        result
    })
}

/// Conducts the run in `args`'s clock, writes the report to `--report`, then hands it over when
/// asked (runner's handover.rs).
async fn conduct_and_hand_over(
    session: &zenoh::Session,
    keys: &Keys,
    relay: Relay,
    peers: &[PeerId],
    args: &PeerProcessArgs,
    opts: &ConductorOptions,
    handover: Option<&[(HandoverFile, std::path::PathBuf)]>,
) -> Result<NetemReport, String> {
    let promise = match handover {
        Some(_) => Some(Handover::announce(session, keys, PeerId::Netem, &args.host(), args.timeout()).await?),
        None => None,
    };
    let forgeries = crate::forgery::ForgeryWatch::declare(session, keys).await?;
    let result = match ClockMode::from(args.clock) {
        ClockMode::Virtual => {
            shuttle::run_virtual(session, keys, relay, peers, args.run_id(), opts).await.map(|c| (c, None))
        }
        ClockMode::Wall => wall::run_wall(session, keys, relay, peers, args.run_id(), opts)
            .await
            .map(|w| (w.conductor, Some((w.lateness, w.realtime, (w.start_unix_ns, w.start_published_unix_ns))))),
    };
    let forged = forgeries.counted();
    drop(forgeries);
    let (mut c, lateness) = match result {
        Ok(r) => r,
        Err(e) => {
            if let Some(promise) = promise {
                promise.fail(session, &e.to_string()).await;
            }
            return Err(e.to_string());
        }
    };
    if let Some(line) = crate::forgery::warning(&forged) {
        eprintln!("{line}");
    }
    c.rejects.add(&forged);
    c.rejected = c.rejects.total;
    let report = NetemReport {
        ticks: c.ticks,
        relayed: c.relayed,
        windows: c.windows,
        rejected: c.rejected,
        rejects: c.rejects,
        links: c.links.into_iter().map(|(a, b, s)| (format!("{a}->{b}"), s)).collect(),
        events: c.events,
        fault_messages: c.fault_messages,
        queries: c.queries,
        delivery_lateness_p50_s: lateness.map(|(l, _, _)| l.p50.as_secs_f64()),
        delivery_lateness_p99_s: lateness.map(|(l, _, _)| l.p99.as_secs_f64()),
        delivery_lateness_max_s: lateness.map(|(l, _, _)| l.max.as_secs_f64()),
        delivery_realtime: lateness.map(|(_, rt, _)| rt),
        clock_start_unix_ns: lateness.map(|(_, _, (start, _))| start),
        clock_start_published_unix_ns: lateness.map(|(_, _, (_, published))| published),
    };
    if let Some(path) = &args.report {
        let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        std::fs::write(path, json + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let (Some(promise), Some(files)) = (promise, handover) {
        promise.serve(session, files).await?;
    }
    Ok(report)
}
