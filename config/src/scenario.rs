//! The scenario file: the top-level schema.

use crate::{
    Airframe, AttitudeLoop, Formation, Gains, Negotiation, Network, Obstacles, OperatorConfig, RadioConfig,
    StabilityParams,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Seeds every random stream (one per link); the same seed gives the same trace.
    pub seed: u64,
    pub duration_s: f64,
    #[serde(default)]
    pub time: Rates,
    #[serde(default)]
    pub airframe: Airframe,
    #[serde(default)]
    pub attitude: AttitudeLoop,
    /// The yaw consensus (eqs 20-21 as corrected in ERRATA).
    #[serde(default)]
    pub yaw: crate::YawConsensus,
    pub uavs: Vec<UavSpec>,
    pub formation: Formation,
    #[serde(default)]
    pub negotiation: Negotiation,
    #[serde(default)]
    pub failsafe: crate::Failsafe,
    /// The short-range repulsion between UAVs (beyond the paper).
    #[serde(default)]
    pub avoidance: crate::Avoidance,
    pub gains: Gains,
    #[serde(default)]
    pub stability: StabilityParams,
    #[serde(default)]
    pub obstacles: Obstacles,
    pub operator: OperatorConfig,
    pub network: Network,
    /// The radio model of the energy ledger.
    #[serde(default)]
    pub radio: RadioConfig,
    #[serde(default)]
    pub metrics: MetricsConfig,
    /// Link events and process faults (config/src/faults.rs), in any order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<crate::Fault>,
    /// Mutual TLS and access control between the run's sessions; none by default.
    #[serde(default, skip_serializing_if = "crate::Security::is_default")]
    pub security: crate::Security,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavSpec {
    /// 1-based, as in the paper (UAV1 .. UAVn); ids must be exactly 1..=n.
    pub id: u16,
    pub initial_position_m: [f64; 3],
    /// The yaw the UAV starts with (level, at rest), rad in [-pi, pi]; its yaw reference starts
    /// there too (agents/src/yaw.rs).
    #[serde(default)]
    pub initial_yaw_rad: f64,
}

/// The physics step h and every rate, as integers (DESIGN.md, "Time").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rates {
    /// RK4 step of every UAV and of the Omni.
    pub physics_step_ms: u32,
    /// Formation controller and UAV state broadcast.
    pub control_rate_hz: u32,
    /// Operator -> leader commands.
    pub command_rate_hz: u32,
    /// Leader -> operator feedback.
    pub feedback_rate_hz: u32,
    /// Master controller (eq. 18) update rate.
    pub haptic_rate_hz: u32,
    /// Rows per second in trace/<peer>.csv.
    pub trace_rate_hz: u32,
}

impl Default for Rates {
    fn default() -> Self {
        Rates {
            physics_step_ms: 1,
            control_rate_hz: 200,
            command_rate_hz: 30,
            feedback_rate_hz: 200,
            haptic_rate_hz: 1000,
            trace_rate_hz: 50,
        }
    }
}

impl Rates {
    pub fn physics_rate_hz(&self) -> u32 {
        1000 / self.physics_step_ms.max(1)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsConfig {
    /// A UAV has passed an obstacle when its final position lies beyond the obstacle's farthest
    /// point along this direction.
    pub pass_axis: [f64; 3],
    /// The final hover over which `formation_rms_error_m` is measured.
    pub final_hover_s: f64,
    /// An obstacle's neighbourhood for the passage figures (`obstacle_passages` in summary.json):
    /// the points whose clearance to it is at most this, m. The default, 3 m, is about the
    /// formation's width (a square of side 2 m, diagonal 2.8 m): an obstacle the formation swerves
    /// around, such as the default corner (closest approach 2.64 m), counts as passed around.
    pub neighbourhood_m: f64,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        MetricsConfig { pass_axis: [1.0, 0.0, 0.0], final_hover_s: 20.0, neighbourhood_m: 3.0 }
    }
}

impl Scenario {
    /// UAV ids in increasing order (validated to be 1..=n).
    pub fn uav_ids(&self) -> Vec<u16> {
        let mut ids: Vec<u16> = self.uavs.iter().map(|u| u.id).collect();
        ids.sort_unstable();
        ids
    }

    /// d_ij = p_i - p_j of the formation template, for 1-based ids.
    pub fn desired_offset(&self, i: u16, j: u16) -> [f64; 3] {
        let a = self.formation.template_m[(i - 1) as usize];
        let b = self.formation.template_m[(j - 1) as usize];
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }

    /// |d_ij| of the formation template.
    pub fn desired_distance(&self, i: u16, j: u16) -> f64 {
        let d = self.desired_offset(i, j);
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }

    /// The resolved scenario as TOML, every default written out.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a validated scenario always serialises")
    }
}

impl Scenario {
    /// The impairment of the directed link `from -> to`: a per-link override, or the class default
    /// (operator -> leader, leader -> operator, UAV -> UAV).
    pub fn link_spec(&self, from: teleswarm_proto::PeerId, to: teleswarm_proto::PeerId) -> crate::LinkSpec {
        use teleswarm_proto::PeerId;
        let (f, t) = (from.to_string(), to.to_string());
        if let Some(o) = self.network.links.iter().find(|l| l.from == f && l.to == t) {
            return crate::LinkSpec { delay: o.delay.clone(), delay_bound_s: o.delay_bound_s, loss: o.loss.clone() };
        }
        match (from, to) {
            (PeerId::Operator, _) => self.network.master_to_leader.clone(),
            (_, PeerId::Operator) => self.network.leader_to_master.clone(),
            _ => self.network.uav_to_uav.clone(),
        }
    }
}
