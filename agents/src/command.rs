//! The leader's end of the master-leader channel (`operator.channel`): what it makes of the
//! operator's commands, and what it feeds back.
//!
//! - `local-damping`: the command is q_m, r_s = k_n q_m(t - T_m1) (eq. 14 as corrected), and the
//!   feedback is the leader's velocity v_1 (for eq. 18).
//! - `wave`: the command is the forward wave u; at each control instant the leader decodes its
//!   commanded velocity xdot_s = (sqrt(2b) u + k v_1)/(b + k) with k its tracking gain as flown
//!   (`leader_as_flown`), and feeds back the returned wave v = (b xdot_s - F_s)/sqrt(2b),
//!   F_s = k (xdot_s - v_1) (teleswarm_proto::wave).
//!
//! Failsafe, either way: a command sent longer ago than `failsafe.command_timeout_s` is no
//! command, and the leader holds still (r_s = 0; on the wave channel it returns the wave of
//! xdot_s = 0 and its braking force, and uses no forward wave).

use nalgebra::Vector3;
use teleswarm_config::{Channel, Scenario};
use teleswarm_proto::SimTime;
use teleswarm_proto::wave::{SlavePort, WaveImpedance};
use teleswarm_proto::wave_receiver::{WaveEnergy, WaveReceiver};

#[derive(Clone, Debug)]
pub enum LeaderChannel {
    LocalDamping {
        k_n: f64,
        /// The newest stylus position (by send time) and its send time.
        newest: Option<(SimTime, Vector3<f64>)>,
    },
    Wave {
        wave: WaveImpedance,
        /// The leader's tracking gain as flown (k_s + beta in the default variant).
        k: f64,
        /// The control period, s: each control instant uses the forward wave for this long.
        control_period_s: f64,
        inbox: WaveReceiver,
        /// The port at the last control instant, and whether a fresh command drove it.
        port: Option<(SlavePort, bool)>,
    },
}

impl LeaderChannel {
    pub fn new(s: &Scenario) -> Result<Self, String> {
        Ok(match s.operator.channel {
            Channel::LocalDamping => LeaderChannel::LocalDamping { k_n: s.gains.k_n, newest: None },
            Channel::Wave => LeaderChannel::Wave {
                wave: WaveImpedance::new(s.operator.wave.impedance_n_s_m)?,
                k: teleswarm_config::stability::leader_as_flown(s).0,
                control_period_s: 1.0 / s.time.control_rate_hz.max(1) as f64,
                inbox: WaveReceiver::new(1.0 / s.time.command_rate_hz.max(1) as f64, s.operator.wave.energy_reservoir),
                port: None,
            },
        })
    }

    /// A MasterCommand's payload sent at `sent_at` as message `seq`.
    pub fn offer(&mut self, sent_at: SimTime, seq: u64, payload: [f64; 3]) {
        match self {
            LeaderChannel::LocalDamping { newest, .. } => {
                // Keep the newest by send time: a reordered, older arrival is dropped.
                if newest.is_some_and(|(t, _)| t >= sent_at) {
                    return;
                }
                *newest = Some((sent_at, Vector3::from(payload)));
            }
            LeaderChannel::Wave { inbox, .. } => {
                inbox.offer(sent_at, seq, payload);
            }
        }
    }

    /// The send time of the newest command held.
    pub fn sent_at(&self) -> Option<SimTime> {
        match self {
            LeaderChannel::LocalDamping { newest, .. } => newest.map(|(t, _)| t),
            LeaderChannel::Wave { inbox, .. } => inbox.newest_sent_at(),
        }
    }

    /// This UAV has just taken the lead: nothing heard yet.
    pub fn reset(&mut self) {
        match self {
            LeaderChannel::LocalDamping { newest, .. } => *newest = None,
            LeaderChannel::Wave { inbox, port, .. } => {
                inbox.reset();
                *port = None;
            }
        }
    }

    /// At a control instant `now`, flying at `v_1`: the commanded velocity r_s, None when there
    /// is no command younger than `timeout` (the failsafe). On the wave channel this uses the
    /// forward wave for one control period and fixes the returned wave.
    pub fn control(&mut self, now: SimTime, timeout: SimTime, v_1: &Vector3<f64>) -> Option<Vector3<f64>> {
        let fresh = self.sent_at().is_some_and(|t| now.saturating_sub(t) <= timeout);
        let LeaderChannel::Wave { wave, k, control_period_s, inbox, port } = self else {
            return self.commanded(now, timeout);
        };
        let v_1: [f64; 3] = (*v_1).into();
        let p = if fresh { wave.slave(&inbox.take(*control_period_s), &v_1, *k) } else { wave.slave_held(&v_1, *k) };
        *port = Some((p, fresh));
        fresh.then(|| Vector3::from(p.velocity))
    }

    /// The commanded velocity in force at `now` (for observation; uses nothing): eq. (14)'s
    /// k_n q_m, or the wave channel's xdot_s of the last control instant.
    pub fn commanded(&self, now: SimTime, timeout: SimTime) -> Option<Vector3<f64>> {
        match self {
            LeaderChannel::LocalDamping { k_n, newest } => {
                newest.filter(|(t, _)| now.saturating_sub(*t) <= timeout).map(|(_, q_m)| *k_n * q_m)
            }
            LeaderChannel::Wave { port, .. } => {
                port.filter(|(_, fresh)| *fresh).map(|(p, _)| Vector3::from(p.velocity))
            }
        }
    }

    /// What a LeaderFeedback carries: v_1, or the returned wave of the last control instant
    /// (zero before the first).
    pub fn feedback(&self, v_1: &Vector3<f64>) -> [f64; 3] {
        match self {
            LeaderChannel::LocalDamping { .. } => (*v_1).into(),
            LeaderChannel::Wave { port, .. } => port.map_or([0.0; 3], |(p, _)| p.v),
        }
    }

    /// The forward direction's energy books (None on the local-damping channel).
    pub fn energy(&self) -> Option<WaveEnergy> {
        match self {
            LeaderChannel::LocalDamping { .. } => None,
            LeaderChannel::Wave { inbox, .. } => Some(inbox.energy()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wave_scenario() -> Scenario {
        let mut s = teleswarm_config::default_scenario();
        s.operator.channel = Channel::Wave;
        s
    }

    /// A forward wave that asks for xdot with no force, u = sqrt(b/2) xdot, decodes to xdot for a
    /// leader already flying at it, and the leader returns the same wave (no tracking force).
    #[test]
    fn a_leader_at_the_requested_velocity_returns_the_wave_it_heard() {
        let s = wave_scenario();
        let b = s.operator.wave.impedance_n_s_m;
        let mut c = LeaderChannel::new(&s).unwrap();
        let xdot = Vector3::new(0.5, -0.1, 0.0);
        let u = (b / 2.0).sqrt() * xdot;
        c.offer(SimTime::ZERO, 0, u.into());
        let timeout = SimTime::from_secs_f64(1.0);
        let r = c.control(SimTime::from_millis(5), timeout, &xdot).unwrap();
        assert!((r - xdot).norm() < 1e-14, "{r}");
        assert!((Vector3::from(c.feedback(&xdot)) - u).norm() < 1e-14);
        assert_eq!(c.commanded(SimTime::from_millis(5), timeout), Some(r));
        // Older than the timeout: no command, the leader holds still and returns its braking wave.
        assert_eq!(c.control(SimTime::from_millis(1005), timeout, &xdot), None);
        let k = teleswarm_config::stability::leader_as_flown(&s).0;
        assert!((Vector3::from(c.feedback(&xdot)) - k * xdot / (2.0 * b).sqrt()).norm() < 1e-14);
    }

    /// Local damping is eq. (14): r_s = k_n q_m of the newest command by send time; the
    /// feedback is v_1 itself.
    #[test]
    fn local_damping_commands_k_n_q_m_and_feeds_back_v_1() {
        let s = teleswarm_config::default_scenario();
        let mut c = LeaderChannel::new(&s).unwrap();
        c.offer(SimTime::from_millis(30), 3, [0.05, 0.0, 0.0]);
        c.offer(SimTime::from_millis(20), 4, [0.01, 0.0, 0.0]);
        let timeout = SimTime::from_secs_f64(1.0);
        let r = c.control(SimTime::from_millis(40), timeout, &Vector3::zeros()).unwrap();
        assert_eq!(r, s.gains.k_n * Vector3::new(0.05, 0.0, 0.0));
        assert_eq!(c.feedback(&Vector3::new(0.1, 0.2, 0.3)), [0.1, 0.2, 0.3]);
        assert!(c.energy().is_none());
    }
}
