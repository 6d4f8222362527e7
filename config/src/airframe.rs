//! The UAV airframe and its inner attitude loop (Appendix B, eqs 3-8 and 65-69).

use serde::{Deserialize, Serialize};

/// A quadrotor in X layout (rotor numbering and spin directions: agents/src/mixer.rs).
///
/// Defaults are AR.Drone-2.0-class. Only the mass is the paper's (436 g, section 5.1); the others
/// are of the order published for the AR.Drone 2.0 in system-identification work and in its
/// open-source Gazebo models, rounded, not measured here and not taken from one source. What they
/// give together (checked by agents/tests/quadrotor.rs): hover at w = sqrt(m g / 4b) = 312 rad/s,
/// 0.60 of the top rotor speed (0.36 of the top thrust); 11.9 N of thrust at full speed, i.e.
/// 1.78 g of climb authority beyond hovering; a yaw authority of about 0.056 N m at hover.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Airframe {
    /// Paper, section 5.1: net weight 436 g.
    pub mass_kg: f64,
    /// Principal moments of inertia about body x, y, z (J is diagonal in the body axes).
    pub inertia_kg_m2: [f64; 3],
    /// Distance from each motor to the centre of gravity (l in eq. 67); in the X layout each rotor
    /// sits on a diagonal, so its moment arm about body x and y is l / sqrt(2).
    pub arm_length_m: f64,
    /// b in eq. (66): thrust = b w^2 per rotor.
    pub thrust_coeff_n_s2: f64,
    /// d in eq. (67): reaction torque = d w^2 per rotor.
    pub drag_torque_coeff_n_m_s2: f64,
    /// First-order lag of each motor's speed behind its command.
    pub motor_time_constant_s: f64,
    pub rotor_speed_min_rad_s: f64,
    pub rotor_speed_max_rad_s: f64,
    /// Linear air drag -c v in the inertial frame, per axis.
    pub linear_drag_n_s_m: [f64; 3],
    pub gravity_m_s2: f64,
}

impl Default for Airframe {
    fn default() -> Self {
        Airframe {
            mass_kg: 0.436,
            inertia_kg_m2: [2.2e-3, 2.9e-3, 4.8e-3],
            arm_length_m: 0.18,
            thrust_coeff_n_s2: 1.1e-5,
            drag_torque_coeff_n_m_s2: 1.5e-7,
            motor_time_constant_s: 0.015,
            rotor_speed_min_rad_s: 60.0,
            rotor_speed_max_rad_s: 520.0,
            linear_drag_n_s_m: [0.08, 0.08, 0.12],
            gravity_m_s2: 9.81,
        }
    }
}

/// Gains of the geometric SO(3) attitude loop, given as closed-loop bandwidths so that they
/// scale with the inertia: k_R = J w^2 and k_Omega = 2 zeta w J per axis.
///
/// Tuned against the motor lag tau (0.015 s by default, a small brushless motor with its propeller).
/// The rotor commands make each rotor's w^2, hence thrust and torque, lag its target at first
/// order (agents/src/motor.rs), so per axis the linearised loop is
/// tau s^3 + s^2 + 2 zeta w s + w^2 = 0. With w = 15 rad/s and zeta = 0.8 its poles are a real one
/// at 30 1/s and a pair at 22 rad/s with damping 0.82. The formation controller's velocity loop,
/// (beta + sum k_v)/m, must stay several times slower than this (about 5 rad/s in paper.toml):
/// a force command the attitude loop cannot follow costs thrust and makes the formation sink.
/// With tau = 0.03 s, w = 8 rad/s and zeta = 0.8 are the fastest well-damped choice.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AttitudeLoop {
    pub roll_pitch_bandwidth_rad_s: f64,
    pub yaw_bandwidth_rad_s: f64,
    pub damping_ratio: f64,
    /// The thrust direction is kept within this angle of vertical.
    pub max_tilt_rad: f64,
    /// psi_L, the leader's yaw reference, rad in [-pi, pi]: the Omni's rotational part is
    /// unilateral (section 5.1, its rotations are ignored), so the operator commands no yaw and
    /// the leader holds this one; the followers' references follow by the yaw consensus
    /// (`[yaw]`, agents/src/yaw.rs).
    pub yaw_reference_rad: f64,
}

impl Default for AttitudeLoop {
    fn default() -> Self {
        AttitudeLoop {
            roll_pitch_bandwidth_rad_s: 15.0,
            yaw_bandwidth_rad_s: 4.0,
            damping_ratio: 0.8,
            max_tilt_rad: 0.6,
            yaw_reference_rad: 0.0,
        }
    }
}
