//! summary.json: the run's figures. The schema is documented in docs/summary.md; a field is
//! only ever added, never renamed, without bumping `schema_version`.

use crate::RunResult;
use serde::Serialize;
use std::collections::BTreeMap;
use teleswarm_config::Scenario;
use teleswarm_netem::LinkStats;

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
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub formation_rms_error_m: f64,
    pub min_inter_uav_distance_m: f64,
    /// `null` when the scenario has no obstacles.
    pub min_obstacle_clearance_m: Option<f64>,
    pub leader_velocity_tracking_corr: f64,
    pub max_feedback_force_n: f64,
    pub passed_obstacles: bool,
    /// When the last UAV got beyond the last obstacle; `null` if some never did.
    pub all_passed_at_s: Option<f64>,
    pub final_positions_m: BTreeMap<String, [f64; 3]>,
    /// Directed UAV -> UAV links in use over the run (from the traces' `links_out`).
    pub uav_links_in_use: crate::link_usage::LinkUsage,
    /// Per directed link `src->dst`.
    pub links: BTreeMap<String, LinkStats>,
    pub trace_sha256: String,
}

impl Summary {
    pub fn new(
        s: &Scenario,
        r: &RunResult,
        transport: &'static str,
        clock: &'static str,
        wall_time_s: f64,
        trace_sha256: String,
        uav_links_in_use: crate::link_usage::LinkUsage,
    ) -> Self {
        let m = &r.metrics;
        Summary {
            schema_version: SCHEMA_VERSION,
            scenario: s.name.clone(),
            seed: s.seed,
            transport,
            clock,
            field: label(&s.obstacles.field),
            variant: label(&s.formation.variant),
            law: label(&s.formation.law),
            sim_time_s: r.sim_time.as_secs_f64(),
            wall_time_s,
            formation_rms_error_m: m.formation_rms_error_m(),
            min_inter_uav_distance_m: m.min_inter_uav_distance_m(),
            min_obstacle_clearance_m: Some(m.min_obstacle_clearance_m()).filter(|c| c.is_finite()),
            leader_velocity_tracking_corr: m.leader_velocity_tracking_corr(),
            max_feedback_force_n: m.max_feedback_force_n(),
            passed_obstacles: m.passed_obstacles(),
            all_passed_at_s: m.time_all_passed().map(|t| t.as_secs_f64()),
            final_positions_m: m.final_positions().map(|(id, p)| (format!("uav{id}"), [p.x, p.y, p.z])).collect(),
            uav_links_in_use,
            links: r.link_stats.iter().map(|(a, b, st)| (format!("{a}->{b}"), st.clone())).collect(),
            trace_sha256,
        }
    }
}

/// The kebab-case name serde gives a unit enum variant, for the summary's labels.
pub fn label<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        other => format!("{other:?}"),
    }
}
