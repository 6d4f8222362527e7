//! The formation controller (eqs 18-19 as corrected in ERRATA) and its gains.

use serde::{Deserialize, Serialize};

/// How a follower turns neighbour positions into a force (ERRATA, eq. 19).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FormationLaw {
    /// `-k_c sum_j (q_i - q_j(t - T_ji) - d_ij)`, d_ij a relative-position vector.
    Displacement,
    /// `-k_d sum_j (|q_i - q_j|^2 - |d_ij|^2)(q_i - q_j)`, the gradient law on squared distances.
    Distance,
}

/// Which form of eq. (19) runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerVariant {
    /// Eq. (19) with the ERRATA sign fix, absolute damping `-beta v_i`.
    Paper,
    /// Damping relative to the formation's reference velocity, `-beta (v_i - r_hat)`.
    Default,
}

/// Who hears whom (section 4; DESIGN.md "Topology").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TopologyMode {
    /// Every UAV hears every other UAV; nothing is negotiated.
    Full,
    /// The minimum-weight minimally rigid graph, each edge heard both ways.
    MinWeighted,
    /// Its minimally persistent orientation: a follower hears only its out-neighbours.
    Persistent,
}

impl TopologyMode {
    pub fn name(self) -> &'static str {
        match self {
            TopologyMode::Full => "full",
            TopologyMode::MinWeighted => "min-weighted",
            TopologyMode::Persistent => "persistent",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Formation {
    /// Id of the leader UAV (b_i = 1 in eq. 19 for it only).
    #[serde(default = "default_leader")]
    pub leader: u16,
    pub law: FormationLaw,
    pub variant: ControllerVariant,
    #[serde(default = "default_topology")]
    pub topology: TopologyMode,
    /// Desired positions in the formation frame, one per UAV in increasing id order;
    /// d_ij = template[i] - template[j].
    pub template_m: Vec<[f64; 3]>,
}

fn default_leader() -> u16 {
    1
}
fn default_topology() -> TopologyMode {
    TopologyMode::Full
}

/// Gains of eqs (14), (18) and (19). Units as in ERRATA (k_c is a position gain).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// Position-to-velocity scale of the workspace mapping (eq. 13-14), 1/s.
    pub k_n: f64,
    /// Leader velocity tracking, N s/m.
    pub k_s: f64,
    /// Master force from the velocity mismatch (eq. 18), N s/m.
    pub k_m: f64,
    /// Velocity consensus between UAVs, N s/m.
    pub k_v: f64,
    /// Position consensus (displacement law), N/m.
    pub k_c: f64,
    /// Squared-distance gradient law, N/m^3.
    pub k_d: f64,
    /// Master damping (eq. 18), N s/m.
    pub alpha_m: f64,
    /// Leader's added virtual mass, kg: it solves (m + alpha_s) dv/dt = ... (ERRATA).
    pub alpha_s: f64,
    /// Follower damping beta_i (eq. 19), N s/m.
    pub beta: f64,
    /// Saturation of the feedback force on the stylus (the Omni's 3.3 N).
    pub max_feedback_force_n: f64,
}

/// The free parameters of Theorem 1: P = p I, Q = q I, delta_i = delta, eps_i = epsilon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StabilityParams {
    pub p: f64,
    pub q: f64,
    pub delta: f64,
    pub epsilon: f64,
    /// A scenario meant to violate Theorem 1: `teleswarm check` then exits 0 on failure.
    pub expect_unstable: bool,
}

impl Default for StabilityParams {
    fn default() -> Self {
        StabilityParams { p: 1.0, q: 1.0, delta: 1.0, epsilon: 1.0, expect_unstable: false }
    }
}
