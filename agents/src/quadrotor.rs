//! The rigid-body quadrotor (Appendix B, eqs 3-8 and 65-69), integrated with classical RK4.
//!
//! State: position q and velocity (inertial frame, z up), attitude as a unit quaternion (body to
//! inertial, so R maps body vectors to the inertial frame), body angular rates Omega and the four
//! rotor speeds. The paper writes the rotational dynamics in Euler angles (eqs 4-6); this uses the
//! equivalent singularity-free body-frame form with J a 3x3 (diagonal, principal-axes) inertia:
//!
//! ```text
//!   m qdd       = R [0, 0, U1]^T - m g e3 - C qd     (eq. 69 with f_i = R F_i^t, ERRATA; C = diag(c))
//!   J Omega_dot = tau - Omega x J Omega                (tau from the X-layout mixer, mixer.rs)
//!   q_dot       = 1/2 q (x) (0, Omega)                 (quaternion kinematics, body rates)
//!   w_j_dot     = (clamp(w_j,cmd) - w_j) / tau_m       (motor.rs)
//! ```
//!
//! Rotor gyroscopic torques and blade flapping are not modelled.

use nalgebra::{Quaternion, SVector, UnitQuaternion, Vector3, Vector4};
use teleswarm_config::Airframe;

use crate::mixer::{Mixer, Wrench};
use crate::motor::MotorModel;

/// Everything that evolves in time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadState {
    /// Inertial position (m), z up.
    pub position: Vector3<f64>,
    /// Inertial velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Body to inertial rotation.
    pub attitude: UnitQuaternion<f64>,
    /// Body angular rates Omega (rad/s), body frame.
    pub body_rates: Vector3<f64>,
    /// Rotor speeds w_1..w_4 (rad/s), numbered as in mixer.rs.
    pub rotor_speeds: [f64; 4],
}

impl QuadState {
    /// At rest and level at `position`, yaw zero, every rotor at `rotor_speed`.
    pub fn at_rest(position: Vector3<f64>, rotor_speed: f64) -> Self {
        QuadState {
            position,
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            body_rates: Vector3::zeros(),
            rotor_speeds: [rotor_speed; 4],
        }
    }
}

/// The rotor speed at which four rotors carry the weight: sqrt(m g / 4b) (eqs 65-66).
pub fn hover_rotor_speed(airframe: &Airframe) -> f64 {
    (airframe.mass_kg * airframe.gravity_m_s2 / (4.0 * airframe.thrust_coeff_n_s2)).sqrt()
}

/// Flat RK4 state: position 3, velocity 3, quaternion 4 (i, j, k, w), body rates 3, rotors 4.
type Flat = SVector<f64, 17>;

#[derive(Clone, Debug)]
pub struct Quadrotor {
    mass_kg: f64,
    gravity_m_s2: f64,
    /// Principal moments (diagonal of J).
    inertia_kg_m2: Vector3<f64>,
    linear_drag_n_s_m: Vector3<f64>,
    hover_rotor_speed_rad_s: f64,
    mixer: Mixer,
    motor: MotorModel,
    state: QuadState,
    acceleration: Vector3<f64>,
}

impl Quadrotor {
    /// At rest and level at `position`, rotors at the hover speed (clamped to their limits).
    pub fn new(airframe: &Airframe, position: Vector3<f64>) -> Self {
        let motor = MotorModel::new(airframe);
        let hover = motor.clamp(hover_rotor_speed(airframe));
        Self::with_state(airframe, QuadState::at_rest(position, hover))
    }

    /// Starts from any state; rotor speeds are clamped to their limits and the quaternion is taken
    /// as given (it is already unit).
    pub fn with_state(airframe: &Airframe, state: QuadState) -> Self {
        let motor = MotorModel::new(airframe);
        let mut state = state;
        state.rotor_speeds = state.rotor_speeds.map(|w| motor.clamp(w));
        Quadrotor {
            mass_kg: airframe.mass_kg,
            gravity_m_s2: airframe.gravity_m_s2,
            inertia_kg_m2: Vector3::from(airframe.inertia_kg_m2),
            linear_drag_n_s_m: Vector3::from(airframe.linear_drag_n_s_m),
            hover_rotor_speed_rad_s: hover_rotor_speed(airframe),
            mixer: Mixer::new(airframe),
            motor,
            state,
            acceleration: Vector3::zeros(),
        }
    }

    /// Advances by `h` seconds with the rotor speed commands held (zero-order hold) over the step:
    /// one classical RK4 step of the whole state, then the quaternion is renormalised and the rotor
    /// speeds are clamped to their limits (the clamp only removes round-off: the lag towards a
    /// clamped command stays inside them).
    pub fn step(&mut self, h: f64, rotor_speed_cmd: [f64; 4]) {
        debug_assert!(h > 0.0 && h.is_finite(), "step must be positive, got {h}");
        let cmd = rotor_speed_cmd.map(|w| self.motor.clamp(w));
        let x0 = self.flatten();
        let k1 = self.derivative(&x0, &cmd);
        let k2 = self.derivative(&(x0 + k1 * (0.5 * h)), &cmd);
        let k3 = self.derivative(&(x0 + k2 * (0.5 * h)), &cmd);
        let k4 = self.derivative(&(x0 + k3 * h), &cmd);
        let x1 = x0 + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let v0 = self.state.velocity;
        self.unflatten(&x1);
        self.acceleration = (self.state.velocity - v0) / h;
    }

    pub fn state(&self) -> &QuadState {
        &self.state
    }
    pub fn position(&self) -> Vector3<f64> {
        self.state.position
    }
    pub fn velocity(&self) -> Vector3<f64> {
        self.state.velocity
    }
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        self.state.attitude
    }
    pub fn body_rates(&self) -> Vector3<f64> {
        self.state.body_rates
    }
    pub fn rotor_speeds(&self) -> [f64; 4] {
        self.state.rotor_speeds
    }
    /// Mean inertial acceleration over the last step, (v(t+h) - v(t)) / h; zero before any step.
    /// Summed over steps it telescopes to the exact change of momentum / m.
    pub fn acceleration(&self) -> Vector3<f64> {
        self.acceleration
    }
    /// sqrt(m g / 4b), not clamped.
    pub fn hover_rotor_speed(&self) -> f64 {
        self.hover_rotor_speed_rad_s
    }
    /// Collective thrust U1 and body torques of the current rotor speeds.
    pub fn rotor_wrench(&self) -> Wrench {
        self.mixer.wrench(&self.state.rotor_speeds.map(|w| w * w))
    }
    /// Angle between the body z axis and the inertial vertical (rad).
    pub fn tilt_rad(&self) -> f64 {
        let b3 = self.state.attitude * Vector3::z();
        b3.z.clamp(-1.0, 1.0).acos()
    }
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }
    /// Principal moments of inertia (the diagonal of J).
    pub fn inertia_kg_m2(&self) -> Vector3<f64> {
        self.inertia_kg_m2
    }

    fn flatten(&self) -> Flat {
        let s = &self.state;
        let mut x = Flat::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&s.position);
        x.fixed_rows_mut::<3>(3).copy_from(&s.velocity);
        x.fixed_rows_mut::<4>(6).copy_from(&s.attitude.coords);
        x.fixed_rows_mut::<3>(10).copy_from(&s.body_rates);
        x.fixed_rows_mut::<4>(13).copy_from(&Vector4::from(s.rotor_speeds));
        x
    }

    fn unflatten(&mut self, x: &Flat) {
        let s = &mut self.state;
        s.position = x.fixed_rows::<3>(0).into_owned();
        s.velocity = x.fixed_rows::<3>(3).into_owned();
        s.attitude = UnitQuaternion::from_quaternion(Quaternion::from(x.fixed_rows::<4>(6).into_owned()));
        s.body_rates = x.fixed_rows::<3>(10).into_owned();
        s.rotor_speeds = std::array::from_fn(|j| self.motor.clamp(x[13 + j]));
    }

    fn derivative(&self, x: &Flat, cmd: &[f64; 4]) -> Flat {
        let v: Vector3<f64> = x.fixed_rows::<3>(3).into_owned();
        let q = Quaternion::from(x.fixed_rows::<4>(6).into_owned());
        let omega: Vector3<f64> = x.fixed_rows::<3>(10).into_owned();
        let speeds: [f64; 4] = std::array::from_fn(|j| x[13 + j]);

        let wrench = self.mixer.wrench(&speeds.map(|w| w * w));
        // RK4 stages carry a slightly non-unit quaternion; the rotation uses its normalised copy.
        let rotation = UnitQuaternion::new_normalize(q);
        let thrust = rotation * Vector3::new(0.0, 0.0, wrench.thrust_n);
        let accel = (thrust - self.linear_drag_n_s_m.component_mul(&v)) / self.mass_kg
            - Vector3::new(0.0, 0.0, self.gravity_m_s2);
        let q_dot = q * Quaternion::from_imag(omega) * 0.5;
        let j_omega = self.inertia_kg_m2.component_mul(&omega);
        let omega_dot = (wrench.torque_n_m - omega.cross(&j_omega)).component_div(&self.inertia_kg_m2);

        let mut dx = Flat::zeros();
        dx.fixed_rows_mut::<3>(0).copy_from(&v);
        dx.fixed_rows_mut::<3>(3).copy_from(&accel);
        dx.fixed_rows_mut::<4>(6).copy_from(&q_dot.coords);
        dx.fixed_rows_mut::<3>(10).copy_from(&omega_dot);
        for j in 0..4 {
            dx[13 + j] = self.motor.speed_rate(speeds[j], cmd[j]);
        }
        dx
    }
}
