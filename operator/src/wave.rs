//! The master's end of the wave-variable channel (`operator.channel = "wave"`), in place of
//! eq. (18) (docs/scenario.md, "The wave-variable channel"):
//!
//!   xdot_m = k_n q_m                      the velocity the operator asks for (eq. 13)
//!   F_m    = b xdot_m - sqrt(2b) v        v the newest returned wave, through the reservoir
//!   f_m    = -F_m - alpha_m qdot_m,       saturated to |f_m| <= f_max
//!   u_m    = sqrt(2b) xdot_m - v          the forward wave sent at command instants
//!
//! At an instant where F_m and u_m are computed from the same v, u_m^2/2 - v^2/2 = F_m . xdot_m.

use crate::OperatorError;
use crate::controller::saturate;
use crate::error::{non_negative, positive};
use nalgebra::Vector3;
use teleswarm_config::Scenario;
use teleswarm_proto::SimTime;
use teleswarm_proto::wave::WaveImpedance;
use teleswarm_proto::wave_receiver::{WaveEnergy, WaveReceiver};

#[derive(Clone, Debug)]
pub struct WaveMaster {
    wave: WaveImpedance,
    k_n: f64,
    alpha_m: f64,
    max_force: f64,
    /// The haptic period, s: each haptic instant uses the returned wave for this long.
    haptic_period_s: f64,
    inbox: WaveReceiver,
    /// The returned wave used at the last haptic instant.
    v: Vector3<f64>,
    /// F_m at the last haptic instant, N.
    channel_force: Vector3<f64>,
    force: Vector3<f64>,
}

impl WaveMaster {
    pub fn new(s: &Scenario) -> Result<Self, OperatorError> {
        let (g, w) = (&s.gains, &s.operator.wave);
        positive("gains.k_n", &[g.k_n])?;
        non_negative("gains.alpha_m", &[g.alpha_m])?;
        positive("gains.max_feedback_force_n", &[g.max_feedback_force_n])?;
        let wave = WaveImpedance::new(w.impedance_n_s_m)
            .map_err(|e| OperatorError::invalid("operator.wave.impedance_n_s_m", e))?;
        for (key, r) in
            [("time.haptic_rate_hz", s.time.haptic_rate_hz), ("time.feedback_rate_hz", s.time.feedback_rate_hz)]
        {
            if r == 0 {
                return Err(OperatorError::invalid(key, "must be >= 1 Hz"));
            }
        }
        Ok(WaveMaster {
            wave,
            k_n: g.k_n,
            alpha_m: g.alpha_m,
            max_force: g.max_feedback_force_n,
            haptic_period_s: 1.0 / s.time.haptic_rate_hz as f64,
            inbox: WaveReceiver::new(1.0 / s.time.feedback_rate_hz as f64, w.energy_reservoir),
            v: Vector3::zeros(),
            channel_force: Vector3::zeros(),
            force: Vector3::zeros(),
        })
    }

    /// Offers a returned wave sent at `sent_at` as message `seq`; it is credited to the reservoir
    /// once and held if it is the newest. Returns whether it is now the held wave.
    pub fn offer_feedback(&mut self, sent_at: SimTime, seq: u64, wave: [f64; 3]) -> bool {
        self.inbox.offer(sent_at, seq, wave)
    }

    /// The leader is gone: no returned wave (v = 0) and no stored energy until the new leader's.
    pub fn forget_leader(&mut self) {
        self.inbox.reset();
    }

    /// At a haptic instant, from q_m (m) and qdot_m (m/s), world axes: F_m from the returned wave,
    /// and the force on the hand, -F_m - alpha_m qdot_m, saturated; returns and holds it, N.
    pub fn update(&mut self, q_m: &Vector3<f64>, q_m_dot: &Vector3<f64>) -> Vector3<f64> {
        self.v = Vector3::from(self.inbox.take(self.haptic_period_s));
        let xdot: [f64; 3] = (self.k_n * q_m).into();
        let port = self.wave.master(&xdot, &self.v.into());
        self.channel_force = Vector3::from(port.force);
        self.force = saturate(-self.channel_force - self.alpha_m * q_m_dot, self.max_force);
        self.force
    }

    /// The forward wave u_m = sqrt(2b) k_n q_m - v, with v the wave used at the last haptic instant.
    pub fn forward_wave(&self, q_m: &Vector3<f64>) -> [f64; 3] {
        self.wave.master(&(self.k_n * q_m).into(), &self.v.into()).u
    }

    /// The force held since the last `update`, world axes, N.
    pub fn force(&self) -> Vector3<f64> {
        self.force
    }
    /// F_m at the last haptic instant (before the damping and the saturation), N.
    pub fn channel_force(&self) -> Vector3<f64> {
        self.channel_force
    }
    /// The returned wave used at the last haptic instant.
    pub fn returned_wave(&self) -> Vector3<f64> {
        self.v
    }
    /// When the returned wave held was sent.
    pub fn feedback_sent_at(&self) -> Option<SimTime> {
        self.inbox.newest_sent_at()
    }
    /// The returned direction's energy books.
    pub fn energy(&self) -> WaveEnergy {
        self.inbox.energy()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario() -> Scenario {
        let mut s = teleswarm_config::default_scenario();
        s.operator.channel = teleswarm_config::Channel::Wave;
        s
    }

    /// Before any returned wave the master is a damper b on the velocity it asks for, plus
    /// alpha_m on the stylus; the wave it sends is sqrt(2b) k_n q_m.
    #[test]
    fn with_no_returned_wave_the_hand_feels_the_impedance() {
        let s = scenario();
        let b = s.operator.wave.impedance_n_s_m;
        let mut m = WaveMaster::new(&s).unwrap();
        let (q, qd) = (Vector3::new(0.01, 0.0, -0.005), Vector3::new(0.0, 0.02, 0.0));
        let f = m.update(&q, &qd);
        let expected = -b * s.gains.k_n * q - s.gains.alpha_m * qd;
        assert!((f - expected).norm() < 1e-15, "{f} vs {expected}");
        let u = Vector3::from(m.forward_wave(&q));
        assert!((u - (2.0 * b).sqrt() * s.gains.k_n * q).norm() < 1e-15);
    }

    /// A returned wave that matches the request, v = sqrt(b/2) k_n q_m (the leader flying at the
    /// commanded velocity with no tracking force), leaves no force from the channel.
    #[test]
    fn a_leader_at_the_commanded_velocity_leaves_no_channel_force() {
        let s = scenario();
        let b = s.operator.wave.impedance_n_s_m;
        let mut m = WaveMaster::new(&s).unwrap();
        let q = Vector3::new(0.03, -0.01, 0.0);
        let v = (b / 2.0).sqrt() * s.gains.k_n * q;
        // Enough wave energy in the reservoir for one haptic instant: a sample per haptic period.
        for k in 0..5 {
            m.offer_feedback(SimTime::from_millis(k), k, v.into());
        }
        m.update(&q, &Vector3::zeros());
        assert!(m.channel_force().norm() < 1e-14, "{}", m.channel_force());
        assert!(m.force().norm() < 1e-14);
        assert_eq!(m.feedback_sent_at(), Some(SimTime::from_millis(4)));
        m.forget_leader();
        assert_eq!(m.feedback_sent_at(), None);
    }
}
