//! The swarm-force term of the feedback (`operator.feedback = "swarm-force"`):
//!
//!   f_e(t) = k_e * sum_i f_i^e(t - T_im),   over the UAVs i whose newest report is fresh,
//!
//! f_i^e the avoidance field's force on UAV i as its EnvironmentReport carried it, T_im that
//! report's age (its delay on the UAV -> operator link plus the time since). This is Fig. 18(d)'s
//! f_s as the hand can know it: the environment's push on the whole swarm, delayed. f_m adds it
//! to eq. (18) before the saturation (controller.rs).
//!
//! Per UAV the newest report by send time is kept (delays vary, so arrivals overtake each other);
//! one older than `max_age` at the haptic instant adds nothing, so a UAV whose reports stop
//! (loss, a dead link, a crash) stops pushing on the hand `max_age` after its last report.

use crate::OperatorError;
use crate::error::non_negative;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use teleswarm_config::SwarmForceFeedback;
use teleswarm_proto::SimTime;

#[derive(Clone, Debug)]
pub struct SwarmForce {
    gain: f64,
    max_age: SimTime,
    /// Per UAV id: (sent_at, seq, f_i^e) of its newest report.
    reports: BTreeMap<u16, (SimTime, u64, Vector3<f64>)>,
}

impl SwarmForce {
    pub fn new(cfg: &SwarmForceFeedback) -> Result<Self, OperatorError> {
        non_negative("operator.swarm_force.gain", &[cfg.gain])?;
        if !(cfg.max_age_s > 0.0 && cfg.max_age_s.is_finite()) {
            return Err(OperatorError::invalid("operator.swarm_force.max_age_s", "must be > 0 and finite"));
        }
        Ok(SwarmForce { gain: cfg.gain, max_age: SimTime::from_secs_f64(cfg.max_age_s), reports: BTreeMap::new() })
    }

    /// Offers UAV `uav`'s report of `force_n` (N, world axes) sent at `sent_at` as its message
    /// `seq`; keeps it only if finite and newer than the one kept. Returns whether it was kept.
    pub fn offer(&mut self, uav: u16, sent_at: SimTime, seq: u64, force_n: [f64; 3]) -> bool {
        if !force_n.iter().all(|f| f.is_finite()) {
            return false;
        }
        if self.reports.get(&uav).is_some_and(|&(t, s, _)| (sent_at, seq) <= (t, s)) {
            return false;
        }
        self.reports.insert(uav, (sent_at, seq, Vector3::from(force_n)));
        true
    }

    /// UAV `uav` is gone (netem reported it lost): its last report no longer describes it.
    pub fn forget(&mut self, uav: u16) {
        self.reports.remove(&uav);
    }

    /// f_e at `now`: k_e times the sum, in id order, of the reports no older than `max_age`, N.
    pub fn term(&self, now: SimTime) -> Vector3<f64> {
        self.gain * self.fresh(now).fold(Vector3::zeros(), |sum, f| sum + f)
    }

    /// How many UAVs' reports count at `now`.
    pub fn fresh_count(&self, now: SimTime) -> usize {
        self.fresh(now).count()
    }

    fn fresh(&self, now: SimTime) -> impl Iterator<Item = Vector3<f64>> + '_ {
        self.reports.values().filter(move |(t, _, _)| now.saturating_sub(*t) <= self.max_age).map(|(_, _, f)| *f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(gain: f64) -> SwarmForceFeedback {
        SwarmForceFeedback { gain, report_rate_hz: 50, max_age_s: 0.5 }
    }

    #[test]
    fn the_term_is_the_gain_times_the_sum_of_the_fresh_reports() {
        let mut s = SwarmForce::new(&cfg(0.5)).unwrap();
        assert_eq!(s.term(SimTime::ZERO), Vector3::zeros(), "nothing heard: no force");
        assert!(s.offer(2, SimTime::from_millis(100), 0, [-1.0, 0.5, 0.0]));
        assert!(s.offer(5, SimTime::from_millis(120), 0, [-0.5, -0.5, 0.25]));
        let now = SimTime::from_millis(300);
        assert_eq!(s.term(now), 0.5 * Vector3::new(-1.5, 0.0, 0.25));
        assert_eq!(s.fresh_count(now), 2);
    }

    #[test]
    fn older_and_non_finite_reports_are_refused() {
        let mut s = SwarmForce::new(&cfg(1.0)).unwrap();
        assert!(s.offer(3, SimTime::from_millis(200), 4, [1.0, 0.0, 0.0]));
        // Sent earlier but arriving later (reordered by the delays): dropped.
        assert!(!s.offer(3, SimTime::from_millis(180), 5, [9.0, 0.0, 0.0]));
        assert!(!s.offer(3, SimTime::from_millis(200), 4, [9.0, 0.0, 0.0]), "the same message twice");
        assert!(!s.offer(3, SimTime::from_millis(220), 6, [f64::NAN, 0.0, 0.0]));
        assert_eq!(s.term(SimTime::from_millis(250)), Vector3::new(1.0, 0.0, 0.0));
        assert!(s.offer(3, SimTime::from_millis(220), 6, [2.0, 0.0, 0.0]));
        assert_eq!(s.term(SimTime::from_millis(250)), Vector3::new(2.0, 0.0, 0.0));
    }

    #[test]
    fn a_stale_or_lost_uav_stops_pushing() {
        let mut s = SwarmForce::new(&cfg(1.0)).unwrap();
        s.offer(1, SimTime::from_millis(1000), 0, [0.0, 1.0, 0.0]);
        s.offer(2, SimTime::from_millis(1200), 0, [0.0, 0.0, 1.0]);
        // max_age 0.5 s: uav1's report counts up to 1.5 s inclusive, not after.
        assert_eq!(s.term(SimTime::from_millis(1500)), Vector3::new(0.0, 1.0, 1.0));
        assert_eq!(s.term(SimTime::from_millis(1501)), Vector3::new(0.0, 0.0, 1.0));
        assert_eq!(s.fresh_count(SimTime::from_millis(1501)), 1);
        s.forget(2);
        assert_eq!(s.term(SimTime::from_millis(1501)), Vector3::zeros());
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(SwarmForce::new(&cfg(-0.1)).is_err());
        assert!(SwarmForce::new(&SwarmForceFeedback { max_age_s: 0.0, ..cfg(1.0) }).is_err());
    }
}
