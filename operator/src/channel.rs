//! The master's side of the channel the scenario flies (`operator.channel`): eq. (18) on the
//! leader's velocity, or the wave variables (wave.rs). Both have one interface for the peer.

use crate::{MasterController, OperatorError, WaveMaster};
use nalgebra::Vector3;
use teleswarm_config::{Channel, Scenario};
use teleswarm_proto::SimTime;

#[derive(Clone, Debug)]
pub enum MasterChannel {
    /// Eq. (18): the command is q_m, the feedback v_1.
    LocalDamping(MasterController),
    /// Wave variables: the command is u_m, the feedback the returned wave v.
    Wave(WaveMaster),
}

impl MasterChannel {
    pub fn new(s: &Scenario) -> Result<Self, OperatorError> {
        Ok(match s.operator.channel {
            Channel::LocalDamping => MasterChannel::LocalDamping(MasterController::new(&s.gains)?),
            Channel::Wave => MasterChannel::Wave(WaveMaster::new(s)?),
        })
    }

    /// Offers the leader's feedback (v_1, or the returned wave) sent at `sent_at` as message
    /// `seq`; returns whether it is now the one in use.
    pub fn offer_feedback(&mut self, sent_at: SimTime, seq: u64, payload: [f64; 3]) -> bool {
        match self {
            MasterChannel::LocalDamping(c) => c.offer_feedback(sent_at, seq, payload),
            MasterChannel::Wave(w) => w.offer_feedback(sent_at, seq, payload),
        }
    }

    pub fn forget_leader(&mut self) {
        match self {
            MasterChannel::LocalDamping(c) => c.forget_leader(),
            MasterChannel::Wave(w) => w.forget_leader(),
        }
    }

    /// At a haptic instant: recomputes and holds the force on the hand, N.
    pub fn update(&mut self, q_m: &Vector3<f64>, q_m_dot: &Vector3<f64>) -> Vector3<f64> {
        match self {
            MasterChannel::LocalDamping(c) => c.update(q_m, q_m_dot),
            MasterChannel::Wave(w) => w.update(q_m, q_m_dot),
        }
    }

    /// At a haptic instant with the `swarm-force` feedback: eq. (18) plus `f_env`, saturated.
    /// The wave channel takes no added force (config/src/feedback.rs refuses the combination and
    /// `OperatorPeer::new` does too), so there it is plain `update`.
    pub fn update_with_environment(
        &mut self,
        q_m: &Vector3<f64>,
        q_m_dot: &Vector3<f64>,
        f_env: &Vector3<f64>,
    ) -> Vector3<f64> {
        match self {
            MasterChannel::LocalDamping(c) => c.update_with_environment(q_m, q_m_dot, f_env),
            MasterChannel::Wave(w) => w.update(q_m, q_m_dot),
        }
    }

    /// What a MasterCommand carries at a command instant: q_m, or the forward wave u_m.
    pub fn command(&self, q_m: &Vector3<f64>) -> [f64; 3] {
        match self {
            MasterChannel::LocalDamping(_) => (*q_m).into(),
            MasterChannel::Wave(w) => w.forward_wave(q_m),
        }
    }

    /// The force on the hand held since the last haptic instant, world axes, N.
    pub fn force(&self) -> Vector3<f64> {
        match self {
            MasterChannel::LocalDamping(c) => c.force(),
            MasterChannel::Wave(w) => w.force(),
        }
    }

    /// When the feedback in use was sent.
    pub fn feedback_sent_at(&self) -> Option<SimTime> {
        match self {
            MasterChannel::LocalDamping(c) => c.feedback_sent_at(),
            MasterChannel::Wave(w) => w.feedback_sent_at(),
        }
    }

    /// The feedback in use: v_1 (m/s), or the returned wave used at the last haptic instant.
    pub fn feedback(&self) -> Vector3<f64> {
        match self {
            MasterChannel::LocalDamping(c) => c.leader_velocity(),
            MasterChannel::Wave(w) => w.returned_wave(),
        }
    }
}
