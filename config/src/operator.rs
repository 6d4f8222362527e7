//! The operator peer: PHANTOM Omni model (Appendix A), scripted hand, stylus script.

use serde::{Deserialize, Serialize};

/// PHANTOM Omni constants of Appendix A (eqs 51, 57, 60, 61) and joint limits.
///
/// The default home and limits are chosen so that the whole box `operator.workspace_half_m`
/// around the home point is reachable inside the limits, away from the singularities
/// (L1 cos th2 + L2 sin th3 = 0, cos(th2 - th3) = 0) and where M(theta) is positive definite;
/// `teleswarm-operator`'s tests survey it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OmniParams {
    /// L1, L2 of eq. (51), m.
    pub link_lengths_m: [f64; 2],
    /// k_y, k_z of eq. (51): offset from the first joint to the device origin, m.
    pub offsets_m: [f64; 2],
    /// k1..k7 of eq. (61), kg m^2.
    pub inertia_k: [f64; 7],
    /// k8..k10 of eq. (61), N m.
    pub gravity_k: [f64; 3],
    /// Lower joint limits theta_1..3 (hard stops), rad.
    pub joint_min_rad: [f64; 3],
    /// Upper joint limits theta_1..3 (hard stops), rad.
    pub joint_max_rad: [f64; 3],
    /// |theta_2 - theta_3| stays below this (hard stop), rad: M(theta) loses positive
    /// definiteness near 68 deg (ERRATA).
    pub max_joint_difference_rad: f64,
    /// Viscous friction at each joint, N m s/rad.
    pub joint_damping_n_m_s: [f64; 3],
    /// Joint angles at the workspace centre, where q_m = 0, rad.
    pub home_joint_rad: [f64; 3],
}

impl Default for OmniParams {
    fn default() -> Self {
        OmniParams {
            link_lengths_m: [0.13335, 0.13335],
            offsets_m: [0.02335, -0.16835],
            inertia_k: [1.798e-3, 0.865e-3, 0.487e-3, 2.767e-3, 0.309e-3, 2.526e-3, 0.653e-3],
            gravity_k: [0.164, 0.094, 0.117],
            // From this home the box +-(80, 60, 35) mm (world axes) needs theta_1 in +-0.63,
            // theta_2 in [0.14, 1.55], theta_3 in [-0.13, 1.33] and |theta_2 - theta_3| <= 0.94;
            // the stops leave >= 0.1 rad of margin, and everywhere inside them M stays positive
            // definite (min eigenvalue 4.7e-5 kg m^2) and the Jacobian regular. (The former home
            // [0, 0.35, 0.55] with theta_2, theta_3 <= 1.4 could not reach the back of the box.)
            joint_min_rad: [-1.0, -0.2, -0.4],
            joint_max_rad: [1.0, 1.7, 1.5],
            max_joint_difference_rad: 1.05,
            joint_damping_n_m_s: [2.0e-3, 2.0e-3, 2.0e-3],
            home_joint_rad: [0.0, 0.86, 0.60],
        }
    }
}

/// The scripted human: a spring-damper pulling the stylus toward the scripted point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HandParams {
    /// Spring from the scripted point to the stylus, N/m.
    pub stiffness_n_m: f64,
    /// Damper on the velocity error to the script, N s/m.
    pub damping_n_s_m: f64,
    /// A hand pushes no harder than this, N.
    pub max_force_n: f64,
}

impl Default for HandParams {
    fn default() -> Self {
        HandParams { stiffness_n_m: 250.0, damping_n_s_m: 6.0, max_force_n: 10.0 }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Interpolation {
    Linear,
    /// Quintic (minimum-jerk) blend between waypoints: zero velocity and acceleration at each.
    MinJerk,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time of the waypoint, s.
    pub t_s: f64,
    /// Stylus position relative to the workspace centre (q_m), in world axes (x forward, y left,
    /// z up; see `teleswarm_operator::stylus_to_world`), m.
    pub position_m: [f64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StylusScript {
    #[serde(default = "default_interpolation")]
    pub interpolation: Interpolation,
    /// Strictly increasing times; the stylus holds the last point afterwards.
    pub waypoints: Vec<Waypoint>,
}

fn default_interpolation() -> Interpolation {
    Interpolation::MinJerk
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorConfig {
    #[serde(default)]
    pub device: OmniParams,
    #[serde(default)]
    pub hand: HandParams,
    /// Half-size of the usable stylus workspace around the centre, in world axes (x forward, y left,
    /// z up), m. Section 5.1 quotes 160 x 120 x 70 mm; here 160 mm is the forward range.
    #[serde(default = "default_workspace")]
    pub workspace_half_m: [f64; 3],
    /// Where the hand's target comes from: the script, or a live device over Zenoh (wall time only).
    #[serde(default)]
    pub input: OperatorInput,
    /// The live input's timeout and the feedback's rate (used with `input = "zenoh"`).
    #[serde(default)]
    pub live: LiveInput,
    /// What the master-leader channel carries: `local-damping` (the paper's, the default) or
    /// `wave` (config/src/channel.rs).
    #[serde(default)]
    pub channel: crate::Channel,
    /// The wave channel's impedance and passivity remedy (used with `channel = "wave"`).
    #[serde(default)]
    pub wave: crate::WaveChannel,
    /// What the feedback force is built from: `leader-velocity` (eq. 18, the default) or
    /// `swarm-force` (eq. 18 plus the swarm's reported environment force; config/src/feedback.rs).
    #[serde(default)]
    pub feedback: crate::Feedback,
    /// The swarm-force term's gain, report rate and age limit (used with `feedback = "swarm-force"`).
    #[serde(default)]
    pub swarm_force: crate::SwarmForceFeedback,
    pub script: StylusScript,
}

/// The source of the hand's target (`operator.input`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OperatorInput {
    /// `operator.script`: the same run every time.
    #[default]
    Script,
    /// Samples on `teleswarm/<run>/input/operator` (docs/wire.md, "Live operator input"); wall
    /// time only, since a live device cannot be replayed in virtual time.
    Zenoh,
}

impl OperatorInput {
    /// The clocks this input runs in: `zenoh` needs the wall clock. `wall` is whether the run's
    /// clock is the wall clock; the error says why and what is allowed.
    pub fn check_clock(self, wall: bool) -> Result<(), String> {
        match (self, wall) {
            (OperatorInput::Zenoh, false) => Err("operator.input = \"zenoh\" needs `--clock wall`: a live \
                 device's samples arrive in wall time and cannot be replayed in virtual time; use \
                 operator.input = \"script\" in virtual time (and in-process runs)"
                .to_string()),
            _ => Ok(()),
        }
    }
}

/// The live input's timing (`[operator.live]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveInput {
    /// With no valid sample for longer than this the target goes home (q_m = 0), s. Must be
    /// below `failsafe.command_timeout_s`, so that the operator holds the leader still before the
    /// leader's own failsafe would.
    pub timeout_s: f64,
    /// How often the force to feel is published on `teleswarm/<run>/feedback/operator`, Hz; at
    /// most `time.haptic_rate_hz` (f_m changes no faster).
    pub feedback_rate_hz: u32,
}

impl Default for LiveInput {
    fn default() -> Self {
        LiveInput { timeout_s: 0.25, feedback_rate_hz: 100 }
    }
}

fn default_workspace() -> [f64; 3] {
    [0.08, 0.06, 0.035]
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::load::default_with as load;

    #[test]
    fn a_live_input_runs_in_wall_time_only() {
        assert!(OperatorInput::Script.check_clock(false).is_ok() && OperatorInput::Script.check_clock(true).is_ok());
        assert!(OperatorInput::Zenoh.check_clock(true).is_ok());
        let e = OperatorInput::Zenoh.check_clock(false).unwrap_err();
        assert!(e.contains("needs `--clock wall`") && e.contains("operator.input = \"script\""), "{e}");
        assert_eq!(load(&[]).unwrap().operator.input, OperatorInput::Script, "the default is the script");
        assert_eq!(load(&["operator.input=\"zenoh\""]).unwrap().operator.input, OperatorInput::Zenoh);
    }

    #[test]
    fn the_live_timeout_and_feedback_rate_are_checked() {
        for (set, allowed) in [
            ("operator.live.timeout_s=1.0", "below failsafe.command_timeout_s = 1 s"),
            ("operator.live.timeout_s=0", "must be > 0"),
            ("operator.live.feedback_rate_hz=0", "1 ..= time.haptic_rate_hz = 1000 Hz"),
            ("operator.live.feedback_rate_hz=1001", "1 ..= time.haptic_rate_hz = 1000 Hz"),
            ("operator.input=\"joystick\"", "operator.input"),
        ] {
            let e = load(&[set]).unwrap_err();
            let key = set.split('=').next().unwrap();
            assert!(e.contains(key) && e.contains(allowed), "{set}: {e}");
        }
        assert!(load(&["operator.live.timeout_s=0.99", "operator.live.feedback_rate_hz=1000"]).is_ok());
    }
}
