//! The UAV airframe and its inner attitude loop (Appendix B, eqs 3-8 and 65-69).

use serde::{Deserialize, Serialize};

/// A quadrotor in X layout. Defaults are AR.Drone-2.0-class values; the paper gives only the
/// mass (436 g, section 5.1). The others are of the order published for the AR.Drone 2.0 in
/// system-identification work and in its open-source Gazebo models; they are not measured here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Airframe {
    /// Paper, section 5.1: net weight 436 g.
    pub mass_kg: f64,
    /// Principal moments of inertia about body x, y, z.
    pub inertia_kg_m2: [f64; 3],
    /// Distance from each motor to the centre of gravity (l in eq. 67).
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
            motor_time_constant_s: 0.03,
            rotor_speed_min_rad_s: 60.0,
            rotor_speed_max_rad_s: 520.0,
            linear_drag_n_s_m: [0.08, 0.08, 0.12],
            gravity_m_s2: 9.81,
        }
    }
}

/// Gains of the geometric SO(3) attitude loop, given as closed-loop bandwidths so that they
/// scale with the inertia: k_R = J w^2 and k_Omega = 2 zeta w J per axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AttitudeLoop {
    pub roll_pitch_bandwidth_rad_s: f64,
    pub yaw_bandwidth_rad_s: f64,
    pub damping_ratio: f64,
    /// The thrust direction is kept within this angle of vertical.
    pub max_tilt_rad: f64,
    /// Yaw reference held by every UAV.
    pub yaw_reference_rad: f64,
}

impl Default for AttitudeLoop {
    fn default() -> Self {
        AttitudeLoop {
            roll_pitch_bandwidth_rad_s: 18.0,
            yaw_bandwidth_rad_s: 4.0,
            damping_ratio: 0.9,
            max_tilt_rad: 0.6,
            yaw_reference_rad: 0.0,
        }
    }
}
