//! The inner loop that realises the force the formation controller asks for: a geometric tracking
//! controller on SO(3) (Lee, Leok and McClamroch, "Geometric tracking control of a quadrotor UAV
//! on SE(3)", CDC 2010), run at every physics step.
//!
//! The formation controller's output f_des = f_i^s + f_i^e is gravity-compensated (section 2.3),
//! so the thrust vector wanted is F = m g e3 + f_des + C v: the C v term cancels the airframe's
//! linear air drag, so the net force on the vehicle, m qdd = R U1 e3 - m g e3 - C v, is f_des.
//!
//! * Tilt limit with altitude priority: the vertical part of F is kept and the horizontal part is
//!   shortened until F is within `max_tilt_rad` of vertical (a demand to fall faster than about
//!   g keeps a small positive vertical part). The desired body z axis is b3d = F / |F|.
//! * Heading: b1c = (cos psi, sin psi, 0), b2d = b3d x b1c / |.|, b1d = b2d x b3d, Rd = [b1d b2d b3d]
//!   (the tilt limit keeps b3d well away from b1c).
//! * Thrust: U1 = F . R e3, the projection on the current body z axis (the least-squares fit of
//!   U1 R e3 to F). When the tilt limit is active U1 = F_z / (R e3)_z instead (with (R e3)_z taken
//!   at least cos(max_tilt)): the horizontal request is out of reach, so the vertical one is kept.
//! * Torque: e_R = 1/2 vee(Rd^T R - R^T Rd), e_Omega = Omega - R^T Rd Omega_d, and
//!   tau = -k_R e_R - k_Omega e_Omega + Omega x J Omega, with k_R = J w^2 and k_Omega = 2 zeta w J per
//!   axis. Omega_d = 0 (and its derivative): the formation force changes slowly next to the
//!   attitude bandwidth, so feeding forward the desired rates buys little and would need the
//!   derivative of a sampled, delayed command.
//! * Allocation: mixer.rs (roll/pitch, then thrust, then yaw), and the squared-speed targets are
//!   turned into speed commands that linearise the motor lag (motor.rs).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use teleswarm_config::{Airframe, AttitudeLoop};

use crate::mixer::{Allocation, Mixer, Wrench};
use crate::motor::MotorModel;
use crate::quadrotor::QuadState;

/// What the attitude loop decided in one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeCommand {
    /// Rotor speed commands for [`crate::quadrotor::Quadrotor::step`].
    pub rotor_speed_cmd: [f64; 4],
    /// The wrench asked of the mixer: U1 and tau before saturation.
    pub requested: Wrench,
    /// The saturating allocation of that wrench.
    pub allocation: Allocation,
    /// The thrust vector aimed at after the tilt limit (inertial, N).
    pub thrust_vector_n: Vector3<f64>,
    /// Rd, the desired attitude.
    pub desired_attitude: UnitQuaternion<f64>,
    /// e_R.
    pub attitude_error: Vector3<f64>,
    /// True if the request was out of reach: the tilt limit shortened the horizontal force, or the
    /// vertical part was raised to its floor.
    pub tilt_limited: bool,
}

#[derive(Clone, Debug)]
pub struct AttitudeController {
    mass_kg: f64,
    gravity_m_s2: f64,
    inertia_kg_m2: Vector3<f64>,
    linear_drag_n_s_m: Vector3<f64>,
    k_r: Vector3<f64>,
    k_omega: Vector3<f64>,
    max_tilt_rad: f64,
    /// Smallest vertical thrust aimed at: below it the tilt limit has no meaning.
    min_vertical_n: f64,
    mixer: Mixer,
    motor: MotorModel,
}

impl AttitudeController {
    pub fn new(airframe: &Airframe, gains: &AttitudeLoop) -> Self {
        let inertia = Vector3::from(airframe.inertia_kg_m2);
        let bw =
            Vector3::new(gains.roll_pitch_bandwidth_rad_s, gains.roll_pitch_bandwidth_rad_s, gains.yaw_bandwidth_rad_s);
        let mixer = Mixer::new(airframe);
        let weight = airframe.mass_kg * airframe.gravity_m_s2;
        AttitudeController {
            mass_kg: airframe.mass_kg,
            gravity_m_s2: airframe.gravity_m_s2,
            inertia_kg_m2: inertia,
            linear_drag_n_s_m: Vector3::from(airframe.linear_drag_n_s_m),
            k_r: inertia.component_mul(&bw.component_mul(&bw)),
            k_omega: inertia.component_mul(&bw) * (2.0 * gains.damping_ratio),
            max_tilt_rad: gains.max_tilt_rad,
            min_vertical_n: mixer.thrust_range_n().0.max(0.05 * weight),
            mixer,
            motor: MotorModel::new(airframe),
        }
    }

    /// Rotor speed commands that make the airframe feel `f_des` (inertial, N, gravity-compensated)
    /// while holding the heading `yaw_ref_rad`.
    pub fn control(&self, state: &QuadState, f_des: &Vector3<f64>, yaw_ref_rad: f64) -> AttitudeCommand {
        let weight = Vector3::new(0.0, 0.0, self.mass_kg * self.gravity_m_s2);
        let wanted = weight + f_des + self.linear_drag_n_s_m.component_mul(&state.velocity);
        let (force, tilt_limited) = self.limit_tilt(&wanted);

        let b3d = force.normalize();
        let b1c = Vector3::new(yaw_ref_rad.cos(), yaw_ref_rad.sin(), 0.0);
        let b2d = b3d.cross(&b1c).normalize();
        let b1d = b2d.cross(&b3d);
        let rd = Matrix3::from_columns(&[b1d, b2d, b3d]);

        let r = state.attitude.to_rotation_matrix().into_inner();
        let e_r = vee(&(rd.transpose() * r - r.transpose() * rd)) * 0.5;
        let e_omega = state.body_rates;
        let omega = state.body_rates;
        let j_omega = self.inertia_kg_m2.component_mul(&omega);
        let torque = -self.k_r.component_mul(&e_r) - self.k_omega.component_mul(&e_omega) + omega.cross(&j_omega);
        let b3 = r * Vector3::z();
        let thrust = if tilt_limited {
            // The horizontal demand cannot be met anyway: hold the vertical part exactly, so a
            // saturated request does not also climb while the vehicle tilts over.
            force.z / b3.z.max(self.max_tilt_rad.cos())
        } else {
            force.dot(&b3)
        };

        let requested = Wrench::new(thrust, torque);
        let allocation = self.mixer.allocate(&requested);
        let rotor_speed_cmd = self.motor.commands_for_speed_sq(&state.rotor_speeds, &allocation.speed_sq);
        AttitudeCommand {
            rotor_speed_cmd,
            requested,
            allocation,
            thrust_vector_n: force,
            desired_attitude: UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rd)),
            attitude_error: e_r,
            tilt_limited,
        }
    }

    /// Keeps the vertical part (at least `min_vertical_n`) and shortens the horizontal part to
    /// within `max_tilt_rad` of vertical.
    fn limit_tilt(&self, wanted: &Vector3<f64>) -> (Vector3<f64>, bool) {
        let vertical = wanted.z.max(self.min_vertical_n);
        let horizontal = Vector3::new(wanted.x, wanted.y, 0.0);
        let max_horizontal = vertical * self.max_tilt_rad.tan();
        let h = horizontal.norm();
        if h > max_horizontal {
            (horizontal * (max_horizontal / h) + Vector3::new(0.0, 0.0, vertical), true)
        } else {
            (horizontal + Vector3::new(0.0, 0.0, vertical), wanted.z < vertical)
        }
    }
}

/// The inverse of the hat map, for a skew-symmetric matrix.
fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}
