//! The X-layout mixer: collective thrust and body torques <-> squared rotor speeds (eqs 65-68).
//!
//! The paper's (67-68) is written for a "+" layout; the AR.Drone frame is an "X" (ERRATA), so this
//! module uses the X layout below. Body frame: x forward, y left, z up (the inertial frame is z up
//! too, so a level, zero-yaw vehicle has its body axes aligned with the inertial ones). Rotors are
//! numbered clockwise seen from above, as in the paper, starting front right; each sits at distance
//! l (`arm_length_m`) from the centre of gravity on a diagonal, so its moment arm about the body x
//! and y axes is a = l / sqrt(2).
//!
//! ```text
//!                 x (forward)
//!                 ^
//!        4 (CCW)  |  1 (CW)          seen from above, z out of the page
//!            \    |    /
//!             \   |   /
//!   y <---------- + ----------
//!             /       \
//!            /         \
//!        3 (CW)        2 (CCW)
//! ```
//!
//! 1 front right (+a, -a), 2 rear right (-a, -a), 3 rear left (-a, +a), 4 front left (+a, +a).
//! Diagonal pairs spin the same way: 1 and 3 clockwise, 2 and 4 counter-clockwise. A rotor's drag
//! torque on the body opposes its spin, so a clockwise rotor pushes the body's yaw positive; this
//! keeps the paper's yaw row d(w1^2 - w2^2 + w3^2 - w4^2). With F_j = b w_j^2 (eq. 66):
//!
//! ```text
//!   U1    = b   ( w1^2 + w2^2 + w3^2 + w4^2)        (eq. 65)
//!   tau_x = b a (-w1^2 - w2^2 + w3^2 + w4^2)        roll: the left rotors lift the left side
//!   tau_y = b a (-w1^2 + w2^2 + w3^2 - w4^2)        pitch: the rear rotors pitch the nose down (+y)
//!   tau_z = d   ( w1^2 - w2^2 + w3^2 - w4^2)
//! ```
//!
//! The sign rows are mutually orthogonal, so the inverse is exact and in closed form:
//! w_j^2 = U1/(4b) + s_x,j tau_x/(4ba) + s_y,j tau_y/(4ba) + s_z,j tau_z/(4d).

use nalgebra::Vector3;
use teleswarm_config::Airframe;

/// Sign of each rotor's contribution to the roll torque tau_x.
pub const ROLL_SIGNS: [f64; 4] = [-1.0, -1.0, 1.0, 1.0];
/// Sign of each rotor's contribution to the pitch torque tau_y.
pub const PITCH_SIGNS: [f64; 4] = [-1.0, 1.0, 1.0, -1.0];
/// Sign of each rotor's contribution to the yaw torque tau_z (+1: the rotor spins clockwise).
pub const YAW_SIGNS: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

/// Collective thrust along body z and torque about the body axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wrench {
    /// U1 (eq. 65), along body +z.
    pub thrust_n: f64,
    /// (tau_x, tau_y, tau_z) in the body frame.
    pub torque_n_m: Vector3<f64>,
}

impl Wrench {
    pub fn new(thrust_n: f64, torque_n_m: Vector3<f64>) -> Self {
        Wrench { thrust_n, torque_n_m }
    }
}

/// The result of a saturating allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Allocation {
    /// Squared rotor speeds, each within [rotor_speed_min^2, rotor_speed_max^2].
    pub speed_sq: [f64; 4],
    /// The wrench those squared speeds produce (differs from the request when saturated).
    pub achieved: Wrench,
    /// True if any part of the request had to be given up.
    pub saturated: bool,
}

impl Allocation {
    /// Rotor speeds (rad/s) for the allocated squared speeds.
    pub fn speeds(&self) -> [f64; 4] {
        self.speed_sq.map(f64::sqrt)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mixer {
    thrust_coeff: f64,
    drag_torque_coeff: f64,
    /// Moment arm about body x and y: l / sqrt(2).
    arm_xy_m: f64,
    speed_sq_min: f64,
    speed_sq_max: f64,
}

impl Mixer {
    pub fn new(airframe: &Airframe) -> Self {
        Mixer {
            thrust_coeff: airframe.thrust_coeff_n_s2,
            drag_torque_coeff: airframe.drag_torque_coeff_n_m_s2,
            arm_xy_m: airframe.arm_length_m * std::f64::consts::FRAC_1_SQRT_2,
            speed_sq_min: airframe.rotor_speed_min_rad_s.powi(2),
            speed_sq_max: airframe.rotor_speed_max_rad_s.powi(2),
        }
    }

    /// The wrench produced by the given squared rotor speeds (eqs 65-68, X layout).
    pub fn wrench(&self, speed_sq: &[f64; 4]) -> Wrench {
        let dot = |signs: &[f64; 4]| signs.iter().zip(speed_sq).map(|(s, w2)| s * w2).sum::<f64>();
        let bl = self.thrust_coeff * self.arm_xy_m;
        Wrench {
            thrust_n: self.thrust_coeff * speed_sq.iter().sum::<f64>(),
            torque_n_m: Vector3::new(
                bl * dot(&ROLL_SIGNS),
                bl * dot(&PITCH_SIGNS),
                self.drag_torque_coeff * dot(&YAW_SIGNS),
            ),
        }
    }

    /// The exact, unconstrained inverse of [`Mixer::wrench`]; entries may be negative or above
    /// the limits.
    pub fn inverse(&self, wrench: &Wrench) -> [f64; 4] {
        let collective = self.collective_sq(wrench.thrust_n);
        let rp = self.roll_pitch_sq(&wrench.torque_n_m);
        let yaw = self.yaw_sq(wrench.torque_n_m.z);
        std::array::from_fn(|j| collective + rp[j] + yaw[j])
    }

    /// Squared speeds realising as much of `wrench` as the rotor limits allow, in priority order:
    /// roll and pitch torque (attitude keeps the vehicle flying), then collective thrust, then yaw
    /// torque. Thrust is clamped to what four rotors can give; roll/pitch moves the collective only
    /// as far as needed to fit and is scaled down only if even the full speed range cannot hold it;
    /// yaw is scaled down to fit what is left and never changes the thrust.
    pub fn allocate(&self, wrench: &Wrench) -> Allocation {
        let (lo, hi) = (self.speed_sq_min, self.speed_sq_max);
        let collective_wanted = self.collective_sq(wrench.thrust_n);
        let mut collective = collective_wanted.clamp(lo, hi);

        let mut rp = self.roll_pitch_sq(&wrench.torque_n_m);
        let rp_min = rp.iter().copied().fold(f64::INFINITY, f64::min);
        let rp_max = rp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut rp_scaled = false;
        if rp_max - rp_min <= hi - lo {
            // The differential fits: shift the collective the least needed.
            collective = collective.clamp(lo - rp_min, hi - rp_max);
        } else {
            let s = (hi - lo) / (rp_max - rp_min);
            rp = rp.map(|x| s * x);
            collective = lo - s * rp_min;
            rp_scaled = true;
        }

        let base: [f64; 4] = std::array::from_fn(|j| collective + rp[j]);
        let yaw = self.yaw_sq(wrench.torque_n_m.z);
        let mut s_yaw: f64 = 1.0;
        for j in 0..4 {
            if yaw[j] > 0.0 {
                s_yaw = s_yaw.min((hi - base[j]) / yaw[j]);
            } else if yaw[j] < 0.0 {
                s_yaw = s_yaw.min((lo - base[j]) / yaw[j]);
            }
        }
        let s_yaw = s_yaw.max(0.0);
        // The clamp only removes round-off: every entry is inside the box by construction.
        let speed_sq: [f64; 4] = std::array::from_fn(|j| (base[j] + s_yaw * yaw[j]).clamp(lo, hi));
        Allocation {
            speed_sq,
            achieved: self.wrench(&speed_sq),
            saturated: collective != collective_wanted || rp_scaled || s_yaw < 1.0,
        }
    }

    /// (smallest, largest) collective thrust the rotors can give (N).
    pub fn thrust_range_n(&self) -> (f64, f64) {
        (4.0 * self.thrust_coeff * self.speed_sq_min, 4.0 * self.thrust_coeff * self.speed_sq_max)
    }

    fn collective_sq(&self, thrust_n: f64) -> f64 {
        thrust_n / (4.0 * self.thrust_coeff)
    }

    fn roll_pitch_sq(&self, torque: &Vector3<f64>) -> [f64; 4] {
        let k = 1.0 / (4.0 * self.thrust_coeff * self.arm_xy_m);
        std::array::from_fn(|j| k * (ROLL_SIGNS[j] * torque.x + PITCH_SIGNS[j] * torque.y))
    }

    fn yaw_sq(&self, tau_z: f64) -> [f64; 4] {
        let k = tau_z / (4.0 * self.drag_torque_coeff);
        YAW_SIGNS.map(|s| s * k)
    }
}
