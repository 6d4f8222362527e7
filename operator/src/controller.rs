//! The master controller (eq. 18), in world axes:
//!
//!   f_m = -k_m (k_n q_m - v_1(t - T_1m)) - alpha_m qdot_m,   saturated to |f_m| <= f_max.
//!
//! k_n q_m is the velocity the operator asks for (eq. 13, r_m = k_n q_m); v_1 is the newest leader
//! velocity heard, so the hand feels the leader lagging behind or being pushed back.
//! The controller is sampled: `update` runs at the haptic rate and its output is held in between.
//!
//! With `operator.feedback = "swarm-force"` the environment's force on the swarm, f_e
//! (swarm_force.rs), is added before the saturation (`update_with_environment`):
//!
//!   f_m = sat(-k_m (k_n q_m - v_1(t - T_1m)) - alpha_m qdot_m + f_e),   |f_m| <= f_max.

use crate::OperatorError;
use crate::error::{non_negative, positive};
use nalgebra::Vector3;
use teleswarm_config::Gains;
use teleswarm_proto::SimTime;

#[derive(Clone, Debug)]
pub struct MasterController {
    k_m: f64,
    k_n: f64,
    alpha_m: f64,
    max_force: f64,
    v1: Vector3<f64>,
    /// (sent_at, seq) of the feedback `v1` came from; None before the first arrives (v1 = 0).
    newest: Option<(SimTime, u64)>,
    force: Vector3<f64>,
}

impl MasterController {
    pub fn new(g: &Gains) -> Result<Self, OperatorError> {
        non_negative("gains.k_m", &[g.k_m])?;
        positive("gains.k_n", &[g.k_n])?;
        non_negative("gains.alpha_m", &[g.alpha_m])?;
        positive("gains.max_feedback_force_n", &[g.max_feedback_force_n])?;
        Ok(MasterController {
            k_m: g.k_m,
            k_n: g.k_n,
            alpha_m: g.alpha_m,
            max_force: g.max_feedback_force_n,
            v1: Vector3::zeros(),
            newest: None,
            force: Vector3::zeros(),
        })
    }

    /// Offers a leader velocity (world axes, m/s) sent at `sent_at`; keeps it only if it is newer
    /// than every one kept so far (delays vary, so arrivals overtake each other) and finite.
    /// Returns whether it was kept.
    pub fn offer_feedback(&mut self, sent_at: SimTime, seq: u64, velocity_m_s: [f64; 3]) -> bool {
        if !velocity_m_s.iter().all(|v| v.is_finite()) {
            return false;
        }
        if self.newest.is_some_and(|newest| (sent_at, seq) <= newest) {
            return false;
        }
        self.newest = Some((sent_at, seq));
        self.v1 = Vector3::from(velocity_m_s);
        true
    }

    /// The leader is gone: its last velocity no longer describes the swarm, so the feedback
    /// falls back to v1 = 0 until the new leader's first sample.
    pub fn forget_leader(&mut self) {
        self.v1 = Vector3::zeros();
    }

    /// Eq. (18) at a haptic instant from q_m (m) and qdot_m (m/s), world axes; returns and holds
    /// the saturated force, N.
    pub fn update(&mut self, q_m: &Vector3<f64>, q_m_dot: &Vector3<f64>) -> Vector3<f64> {
        let f = -self.k_m * (self.k_n * q_m - self.v1) - self.alpha_m * q_m_dot;
        self.force = saturate(f, self.max_force);
        self.force
    }

    /// Eq. (18) plus the swarm's environment force `f_env` (N, world axes), then the saturation:
    /// the `swarm-force` feedback. Returns and holds the force, N.
    pub fn update_with_environment(
        &mut self,
        q_m: &Vector3<f64>,
        q_m_dot: &Vector3<f64>,
        f_env: &Vector3<f64>,
    ) -> Vector3<f64> {
        let f = -self.k_m * (self.k_n * q_m - self.v1) - self.alpha_m * q_m_dot + f_env;
        self.force = saturate(f, self.max_force);
        self.force
    }

    /// The force held since the last `update`, world axes, N.
    pub fn force(&self) -> Vector3<f64> {
        self.force
    }
    /// v_1 in use, world axes, m/s.
    pub fn leader_velocity(&self) -> Vector3<f64> {
        self.v1
    }
    /// When the feedback in use was sent.
    pub fn feedback_sent_at(&self) -> Option<SimTime> {
        self.newest.map(|(t, _)| t)
    }
}

/// Scales `f` down to norm `max` if longer (direction kept); a non-finite input gives zero force.
pub fn saturate(f: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = f.norm();
    if !n.is_finite() {
        Vector3::zeros()
    } else if n > max {
        f * (max / n)
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> Gains {
        teleswarm_config::default_scenario().gains
    }

    #[test]
    fn older_feedback_is_ignored() {
        let mut c = MasterController::new(&gains()).unwrap();
        assert!(c.offer_feedback(SimTime::from_millis(50), 10, [1.0, 0.0, 0.0]));
        assert!(!c.offer_feedback(SimTime::from_millis(40), 11, [2.0, 0.0, 0.0]));
        assert!(!c.offer_feedback(SimTime::from_millis(60), 12, [f64::NAN, 0.0, 0.0]));
        assert_eq!(c.leader_velocity(), Vector3::new(1.0, 0.0, 0.0));
        assert!(c.offer_feedback(SimTime::from_millis(60), 12, [3.0, 0.0, 0.0]));
        assert_eq!(c.leader_velocity(), Vector3::new(3.0, 0.0, 0.0));
    }

    #[test]
    fn eq18_below_saturation() {
        let g = gains();
        let mut c = MasterController::new(&g).unwrap();
        c.offer_feedback(SimTime::ZERO, 0, [0.1, 0.0, 0.0]);
        let f = c.update(&Vector3::new(0.02, 0.0, 0.0), &Vector3::new(0.0, 0.05, 0.0));
        let expected = Vector3::new(-g.k_m * (g.k_n * 0.02 - 0.1), -g.alpha_m * 0.05, 0.0);
        assert!((f - expected).norm() < 1e-15, "{f} vs {expected}");
    }

    /// One environment force of known size, the stylus at rest at the centre and v_1 = 0: f_m is
    /// that force, until the sum would pass f_max, where it is cut to f_max in its direction.
    #[test]
    fn the_environment_force_adds_to_eq18_and_saturates_at_the_limit() {
        let g = gains();
        let mut c = MasterController::new(&g).unwrap();
        let (zero, f_env) = (Vector3::zeros(), Vector3::new(-1.2, 0.5, 0.0));
        assert_eq!(c.update_with_environment(&zero, &zero, &f_env), f_env);
        c.offer_feedback(SimTime::ZERO, 0, [0.1, 0.0, 0.0]);
        let q = Vector3::new(0.02, 0.0, 0.0);
        let f = c.update_with_environment(&q, &zero, &f_env);
        let expected = Vector3::new(-g.k_m * (g.k_n * 0.02 - 0.1), 0.0, 0.0) + f_env;
        assert!((f - expected).norm() < 1e-15, "{f} vs {expected}");
        // With v_1 = 0.1 m/s still held, eq. (18) at the centre is k_m v_1 along x.
        let big = Vector3::new(-30.0, 40.0, 0.0);
        let f = c.update_with_environment(&zero, &zero, &big);
        let sum = Vector3::new(g.k_m * 0.1 - 30.0, 40.0, 0.0);
        assert!((f.norm() - g.max_feedback_force_n).abs() < 1e-12, "{f}");
        assert!((f - g.max_feedback_force_n * sum / sum.norm()).norm() < 1e-12, "direction kept: {f}");
        assert_eq!(c.force(), f, "held until the next update");
    }
}
