//! summary.json: the run's figures. The schema is documented in docs/summary.md; a field is
//! only ever added, never renamed, without bumping `schema_version`.

use crate::run_result::RunResult;
pub use crate::run_result::{PeerClock, WallClock};
use serde::Serialize;
use std::collections::BTreeMap;
use teleswarm_config::Scenario;
use teleswarm_netem::LinkStats;
use teleswarm_proto::energy::{Direction, Tally};
use teleswarm_proto::reject::Rejects;
use teleswarm_proto::{EnergyLedger, PeerId};

pub const SCHEMA_VERSION: u32 = 1;

#[derive(Debug, Serialize)]
pub struct Summary {
    pub schema_version: u32,
    pub scenario: String,
    pub seed: u64,
    pub transport: &'static str,
    pub clock: &'static str,
    pub field: String,
    pub variant: String,
    pub law: String,
    /// `operator.channel`: `local-damping` or `wave`.
    pub channel: String,
    /// `operator.feedback`: `leader-velocity` or `swarm-force`.
    pub feedback: String,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// `null` (with the reason in `reasons`) when no pair of live UAVs was sampled in the final hover.
    pub formation_rms_error_m: Option<f64>,
    /// The first metrics sample at which the formation error was under 0.1 m; `null` (with the
    /// reason) if it never was.
    pub formation_gathered_at_s: Option<f64>,
    /// From `formation_gathered_at_s` to the end of the operator's script: RMS and peak formation
    /// error; `null` (with the reason) when the formation never gathered before the script ended.
    pub flight_formation_rms_error_m: Option<f64>,
    pub flight_formation_peak_error_m: Option<f64>,
    /// `null` (with the reason) when no pair of live UAVs was ever sampled.
    pub min_inter_uav_distance_m: Option<f64>,
    /// `null` (with the reason) when the scenario has no obstacles.
    pub min_obstacle_clearance_m: Option<f64>,
    /// `null` (with the reason) when undefined: fewer than two samples, or a constant velocity.
    pub leader_velocity_tracking_corr: Option<f64>,
    pub max_feedback_force_n: f64,
    /// `true` only when every UAV got beyond every obstacle and none went inside one; `null` (with
    /// the reason) without obstacles or when UAVs were killed before passing.
    pub passed_obstacles: Option<bool>,
    /// When the last surviving UAV got beyond the last obstacle; `null` if some survivor never
    /// did, without obstacles, or without survivors.
    pub all_passed_at_s: Option<f64>,
    /// The leader's path length over the run, from its trace (src/path_length.rs).
    pub leader_path_length_m: f64,
    /// The leader's path length from the start to `all_passed_at_s`; `null` (with the reason)
    /// when that is `null`.
    pub leader_path_to_pass_m: Option<f64>,
    /// Fig. 19, velocity: k_n q_m (operator's trace) against v_1 (leader's trace), src/tracking.rs;
    /// `null` (with the reason) when either never varied.
    pub velocity_tracking: Option<crate::tracking::VelocityTracking>,
    /// Fig. 19, force: f_m against the environment's force on the swarm, src/tracking.rs; `null`
    /// (with the reason) when the environment never pushed.
    pub force_tracking: Option<crate::tracking::ForceTracking>,
    /// Fig. 25, per obstacle name: RT and SN of the passage of its neighbourhood, src/passage.rs;
    /// `null` (with the reason under `obstacle_passages.<name>`) when no UAV came within it.
    pub obstacle_passages: BTreeMap<String, Option<crate::passage::Passage>>,
    /// Per figure that is `null`, why it could not be computed; for `passed_obstacles` also why it
    /// is `false` when the reason is not a UAV short of the obstacles. Left out when empty.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub reasons: BTreeMap<String, String>,
    pub final_positions_m: BTreeMap<String, [f64; 3]>,
    /// Directed UAV -> UAV links in use over the run (from the traces' `links_out`).
    pub uav_links_in_use: crate::link_usage::LinkUsage,
    /// Per directed link `src->dst`.
    pub links: BTreeMap<String, LinkStats>,
    /// Per directed link `src->dst` whose samples a controller used: their age at its instants,
    /// beside the link's delays (src/information_age.rs).
    pub information_age: BTreeMap<String, crate::information_age::LinkAge>,
    /// The radio energy ledgers (first-order radio model, ERRATA eqs 48-49).
    pub energy: EnergySummary,
    /// One entry per `[[faults]]` of the scenario (src/fault_report.rs); empty without faults.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<crate::fault_report::FaultReport>,
    /// Peers killed by a fault: their traces are not in `trace_sha256`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub killed: Vec<String>,
    /// What the receivers dropped from the wire (docs/wire.md, "Bad input"); all zero in process.
    pub rejected: RejectSummary,
    /// The topology negotiation's requests (prepare, commit) and replies (votes): over Zenoh, the
    /// queries netem's proxies carried; in process, the same bookkeeping without queries.
    pub negotiation_queries: teleswarm_netem::proxy::QueryCounts,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_clock: Option<WallClock>,
    /// Virtual time only: the conductor's rounds, grants, physics steps granted, deliveries and
    /// envelopes sent (docs/architecture.md, "Windows").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub windows: Option<teleswarm_netem::conductor::WindowStats>,
    pub trace_sha256: String,
}

/// The rejects of every receiver and their sum: `total`, each cause, `by_key`, then `peers`.
#[derive(Debug, Default, PartialEq, Serialize)]
pub struct RejectSummary {
    #[serde(flatten)]
    pub all: Rejects,
    /// Per receiver: `netem`, `operator`, `uav<N>`, `recorder` (the supervisor, on `obs`).
    pub peers: BTreeMap<String, Rejects>,
}

impl RejectSummary {
    pub fn new(peers: &BTreeMap<String, Rejects>) -> Self {
        let mut all = Rejects::default();
        for r in peers.values() {
            all.add(r);
        }
        RejectSummary { all, peers: peers.clone() }
    }
}

#[derive(Debug, PartialEq, Serialize)]
pub struct EnergySummary {
    pub mode: String,
    /// `radio.message_bits`; `null`: every message cost its real encoded size.
    pub message_bits: Option<u64>,
    /// tx + rx over every peer, J.
    pub total_j: f64,
    pub tx_j: f64,
    pub rx_j: f64,
    /// Per peer (`operator`, `uav<N>`).
    pub peers: BTreeMap<String, PeerEnergy>,
}

#[derive(Debug, PartialEq, Serialize)]
pub struct PeerEnergy {
    pub tx_j: f64,
    pub rx_j: f64,
    pub tx_bits: u64,
    pub rx_bits: u64,
    pub tx_messages: u64,
    pub rx_messages: u64,
    /// Radio transmissions (fewer than `tx_messages` in broadcast mode).
    pub transmissions: u64,
    /// Messages sent before the destination's distance was known.
    pub unknown_distance_tx: u64,
    /// Per directed link `src->dst` this peer sent on (`<peer>->x`) or received on (`x-><peer>`).
    pub links: BTreeMap<String, Tally>,
}

impl EnergySummary {
    pub fn new(s: &Scenario, ledgers: &BTreeMap<PeerId, EnergyLedger>) -> Self {
        let peers: BTreeMap<String, PeerEnergy> = ledgers
            .iter()
            .map(|(&peer, l)| {
                let links = l
                    .links()
                    .map(|e| {
                        let key = match e.direction {
                            Direction::Tx => format!("{peer}->{}", e.peer),
                            Direction::Rx => format!("{}->{peer}", e.peer),
                        };
                        (key, e.tally)
                    })
                    .collect();
                let energy = PeerEnergy {
                    tx_j: l.tx.joules,
                    rx_j: l.rx.joules,
                    tx_bits: l.tx.bits,
                    rx_bits: l.rx.bits,
                    tx_messages: l.tx.messages,
                    rx_messages: l.rx.messages,
                    transmissions: l.transmissions,
                    unknown_distance_tx: l.unknown_distance,
                    links,
                };
                (peer.to_string(), energy)
            })
            .collect();
        // Summed in peer order (the map's), so that equal ledgers give bit-equal totals.
        let tx_j = ledgers.values().map(|l| l.tx.joules).sum();
        let rx_j = ledgers.values().map(|l| l.rx.joules).sum();
        EnergySummary {
            mode: label(&s.radio.mode),
            message_bits: s.radio.message_bits,
            total_j: tx_j + rx_j,
            tx_j,
            rx_j,
            peers,
        }
    }
}

impl Summary {
    pub fn new(
        s: &Scenario,
        r: &RunResult,
        transport: &'static str,
        clock: &'static str,
        wall_time_s: f64,
        trace_sha256: String,
        evaluation: crate::evaluation::Evaluation,
    ) -> Self {
        let m = &r.metrics;
        let mut reasons = BTreeMap::new();
        let velocity_tracking =
            evaluation.velocity_tracking.map_err(|why| reasons.insert("velocity_tracking".into(), why)).ok();
        let force_tracking = evaluation.force_tracking.map_err(|why| reasons.insert("force_tracking".into(), why)).ok();
        let obstacle_passages = evaluation
            .passages
            .into_iter()
            .map(|(name, p)| {
                let p = p.map_err(|why| reasons.insert(format!("obstacle_passages.{name}"), why)).ok();
                (name, p)
            })
            .collect();
        let mut figure =
            |name: &str, f: crate::metrics::Figure<f64>| f.map_err(|why| reasons.insert(name.to_string(), why)).ok();
        let formation_rms_error_m = figure("formation_rms_error_m", m.formation_rms_error_m());
        let flight = m.flight_formation();
        let formation_gathered_at_s =
            figure("formation_gathered_at_s", m.formation_gathered_at().map(|t| t.as_secs_f64()));
        let flight_formation_rms_error_m =
            figure("flight_formation_rms_error_m", flight.clone().map(|f| f.rms_error_m));
        let flight_formation_peak_error_m = figure("flight_formation_peak_error_m", flight.map(|f| f.peak_error_m));
        let min_inter_uav_distance_m = figure("min_inter_uav_distance_m", m.min_inter_uav_distance_m());
        let min_obstacle_clearance_m = figure("min_obstacle_clearance_m", m.min_obstacle_clearance_m());
        let leader_velocity_tracking_corr = figure("leader_velocity_tracking_corr", m.leader_velocity_tracking_corr());
        let all_passed_at_s = m.time_all_passed().map(|t| t.as_secs_f64());
        let leader_path_to_pass_m = figure(
            "leader_path_to_pass_m",
            all_passed_at_s.map(|t| evaluation.leader_path.until_m(t)).ok_or_else(|| {
                if s.obstacles.list.is_empty() {
                    "the scenario has no obstacles".into()
                } else {
                    "not every surviving UAV got beyond every obstacle (all_passed_at_s is null)".into()
                }
            }),
        );
        let (passed, note) = m.passed_obstacles();
        let passed_obstacles = passed.map_err(|why| reasons.insert("passed_obstacles".into(), why)).ok();
        if let Some(why) = note {
            reasons.insert("passed_obstacles".into(), why);
        }
        Summary {
            schema_version: SCHEMA_VERSION,
            scenario: s.name.clone(),
            seed: s.seed,
            transport,
            clock,
            field: label(&s.obstacles.field),
            variant: label(&s.formation.variant),
            law: label(&s.formation.law),
            channel: s.operator.channel.name().to_string(),
            feedback: s.operator.feedback.name().to_string(),
            sim_time_s: r.sim_time.as_secs_f64(),
            wall_time_s,
            formation_rms_error_m,
            formation_gathered_at_s,
            flight_formation_rms_error_m,
            flight_formation_peak_error_m,
            min_inter_uav_distance_m,
            min_obstacle_clearance_m,
            leader_velocity_tracking_corr,
            max_feedback_force_n: m.max_feedback_force_n(),
            passed_obstacles,
            all_passed_at_s,
            leader_path_length_m: evaluation.leader_path.total_m(),
            leader_path_to_pass_m,
            velocity_tracking,
            force_tracking,
            obstacle_passages,
            reasons,
            final_positions_m: m.final_positions().map(|(id, p)| (format!("uav{id}"), [p.x, p.y, p.z])).collect(),
            uav_links_in_use: evaluation.uav_links_in_use,
            // Only links that carried a message (netem's `Relay::stats`).
            links: r.link_stats.iter().map(|(a, b, st)| (format!("{a}->{b}"), st.clone())).collect(),
            information_age: crate::information_age::link_ages(&r.information_age, &r.link_stats),
            energy: EnergySummary::new(s, m.energy()),
            faults: crate::fault_report::fault_reports(s, r),
            killed: r.killed.iter().map(|(p, _)| p.to_string()).collect(),
            rejected: RejectSummary::new(&r.rejected),
            negotiation_queries: r.queries,
            wall_clock: r.wall_clock.clone(),
            windows: r.windows,
            trace_sha256,
        }
    }
}

impl Summary {
    /// A figure as the printed table shows it: the value with `unit` in `precision` digits, or
    /// `n/a (reason)` when it is `null`.
    pub fn show(&self, name: &str, value: Option<f64>, precision: usize, unit: &str) -> String {
        match value {
            Some(v) => format!("{v:.precision$}{unit}"),
            None => self.not_available(name),
        }
    }

    /// `n/a (reason)` for a `null` figure.
    pub fn not_available(&self, name: &str) -> String {
        format!("n/a ({})", self.reasons.get(name).map_or("not computed", String::as_str))
    }

    /// The figure rows of the table `teleswarm run` prints, label and value, `null` figures as
    /// `n/a (reason)`.
    pub fn figure_rows(&self) -> Vec<(&'static str, String)> {
        let passed = match self.passed_obstacles {
            Some(p) => match self.reasons.get("passed_obstacles") {
                Some(why) => format!("{p} ({why})"),
                None => p.to_string(),
            },
            None => self.not_available("passed_obstacles"),
        };
        vec![
            (
                "formation rms error (final hover)",
                self.show("formation_rms_error_m", self.formation_rms_error_m, 4, " m"),
            ),
            ("formation gathered at", self.show("formation_gathered_at_s", self.formation_gathered_at_s, 2, " s")),
            (
                "formation rms error (flight)",
                self.show("flight_formation_rms_error_m", self.flight_formation_rms_error_m, 4, " m"),
            ),
            (
                "formation peak error (flight)",
                self.show("flight_formation_peak_error_m", self.flight_formation_peak_error_m, 4, " m"),
            ),
            ("min inter-UAV distance", self.show("min_inter_uav_distance_m", self.min_inter_uav_distance_m, 3, " m")),
            ("min obstacle clearance", self.show("min_obstacle_clearance_m", self.min_obstacle_clearance_m, 3, " m")),
            (
                "leader velocity tracking corr",
                self.show("leader_velocity_tracking_corr", self.leader_velocity_tracking_corr, 4, ""),
            ),
            ("max feedback force", format!("{:.3} N", self.max_feedback_force_n)),
            ("passed obstacles", passed),
        ]
    }
}

/// The kebab-case name serde gives a unit enum variant, for the summary's labels.
pub fn label<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        other => format!("{other:?}"),
    }
}
