//! What peers say to each other (envelopes) and what they show to recorders (observations).

use crate::energy::EnergyLedger;
use crate::{PeerId, SimTime};
use serde::{Deserialize, Serialize};

/// Bumped whenever a body's layout changes; a receiver drops other versions.
pub const PROTOCOL_VERSION: u8 = 2;

/// One message on one directed link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    pub version: u8,
    pub run_id: u64,
    pub src: PeerId,
    /// Per-source sequence number, starting at 0.
    pub seq: u64,
    pub sent_at: SimTime,
    pub body: Body,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Body {
    UavState(UavState),
    MasterCommand(MasterCommand),
    LeaderFeedback(LeaderFeedback),
    TopologyReport(TopologyReport),
    TopologyPrepare(TopologyPrepare),
    TopologyVote(TopologyVote),
    TopologyCommit(TopologyCommit),
    /// Netem -> every surviving peer: `peer`'s liveliness token is gone (it crashed or was
    /// killed); delivered one physics step after netem saw it go.
    PeerLost(PeerLost),
    /// The new leader -> the operator, after the leader was lost: "I lead now, command me".
    HandoverOffer(Handover),
    /// The operator -> the new leader: the offer is taken; commands follow on this link.
    HandoverAccept(Handover),
    /// Every UAV -> the operator, with `operator.feedback = "swarm-force"`: the environment's
    /// force on it, for the feedback force f_m.
    EnvironmentReport(EnvironmentReport),
}

impl Body {
    /// A request travels as a Zenoh query through netem's proxy (`net/<src>/<dst>`), not as a
    /// publication on `tx` (DESIGN.md, "Topology"): the coordinator's prepare and commit.
    pub fn is_request(&self) -> bool {
        matches!(self, Body::TopologyPrepare(_) | Body::TopologyCommit(_))
    }

    /// A control message: one whose delivery may make its receiver send to a peer it did not
    /// declare ([`crate::Peer::destinations`]) or send a control message before the instant it
    /// declared ([`crate::Peer::next_control_send`]). The negotiation's prepare, vote and
    /// commit, a lost peer's notice and the hand-over's offer and accept. A report is not one: the
    /// coordinator decides on its own schedule, never at a report's arrival.
    pub fn is_control(&self) -> bool {
        matches!(
            self,
            Body::TopologyPrepare(_)
                | Body::TopologyVote(_)
                | Body::TopologyCommit(_)
                | Body::PeerLost(_)
                | Body::HandoverOffer(_)
                | Body::HandoverAccept(_)
        )
    }

    /// Whether this body is the reply to `request`: a vote answers the prepare of its epoch. A
    /// commit has no reply (its query ends without one).
    pub fn answers(&self, request: &Body) -> bool {
        matches!((self, request), (Body::TopologyVote(v), Body::TopologyPrepare(p)) if v.epoch == p.epoch)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PeerLost {
    pub peer: PeerId,
}

/// The two steps of the operator's hand-over to a new leader.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Handover {
    pub leader: u16,
}

/// A directed link of the formation graph: `listener` hears `source` (the source transmits its
/// state to the listener; in the persistent graph the arc listener -> source counts in the
/// listener's out-degree).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Arc {
    pub listener: u16,
    pub source: u16,
}

/// Member -> coordinator, every report period: where the member is and what it hears. The
/// coordinator computes the graph from these; a member whose reports stop is treated as lost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopologyReport {
    pub id: u16,
    /// The epoch the member is flying in (0: the bootstrap graph).
    pub epoch: u64,
    pub position_m: [f64; 3],
    /// Sources the member should hear in its epoch but has not heard from within the silent-link
    /// timeout, in increasing order.
    pub silent: Vec<u16>,
}

/// Coordinator -> member: the proposed graph of `epoch`, to take effect at `switch_at`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopologyPrepare {
    pub epoch: u64,
    pub switch_at: SimTime,
    /// In increasing (listener, source) order.
    pub arcs: Vec<Arc>,
}

/// Member -> coordinator: the vote on a prepare.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopologyVote {
    pub epoch: u64,
    pub id: u16,
    pub accept: bool,
}

/// Coordinator -> member: every member voted yes; switch at `switch_at`. The arcs are repeated
/// so that a member whose prepare was lost can still switch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopologyCommit {
    pub epoch: u64,
    pub switch_at: SimTime,
    pub arcs: Vec<Arc>,
}

/// A UAV's broadcast state, sampled at the control instant it was sent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UavState {
    pub id: u16,
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
    /// The sender's estimate of the formation's reference velocity (the leader's commanded
    /// velocity r_s, relayed down the graph); used by the default controller's damping.
    pub reference_velocity_m_s: [f64; 3],
    /// The sender's yaw psi_j (ZYX Euler of its attitude, rad in [-pi, pi]): what the yaw
    /// consensus of its listeners compares with (eqs 20-21 as corrected, agents/src/yaw.rs).
    pub yaw_rad: f64,
}

/// Operator -> leader: the stylus position q_m (eq. 14 uses it, not its velocity). With
/// `operator.channel = "wave"` the same three numbers are the forward wave
/// u_m = (b xdot_m + F_m)/sqrt(2b), in sqrt(W) (the field keeps its name: docs/wire.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MasterCommand {
    pub stylus_position_m: [f64; 3],
}

/// Leader -> operator: the leader's velocity v_1, fed back through eq. (18). With
/// `operator.channel = "wave"` the same three numbers are the returned wave
/// v_s = (b xdot_s - F_s)/sqrt(2b), in sqrt(W).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeaderFeedback {
    pub velocity_m_s: [f64; 3],
}

/// UAV -> operator (`operator.feedback = "swarm-force"`, at `operator.swarm_force.report_rate_hz`):
/// the avoidance field's force f_i^e on the sender at its last control instant, world axes, N
/// (the sender is the envelope's source). The operator sums the freshest of every UAV into f_m.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvironmentReport {
    pub force_n: [f64; 3],
}

/// Ground truth that a peer exposes to recorders and metrics; never impaired by netem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Observation {
    Uav {
        id: u16,
        position_m: [f64; 3],
        velocity_m_s: [f64; 3],
        /// The leader only: the commanded velocity r_s = k_n q_m(t - T_m1) it is tracking.
        commanded_velocity_m_s: Option<[f64; 3]>,
        /// The UAV's radio ledger since the start of the run.
        energy: EnergyLedger,
    },
    Operator {
        stylus_position_m: [f64; 3],
        /// f_m after saturation: the force the device applies to the hand.
        feedback_force_n: [f64; 3],
        hand_force_n: [f64; 3],
        /// The operator's (ground station's) radio ledger since the start of the run.
        energy: EnergyLedger,
    },
}

impl Observation {
    /// The peer this observation is of.
    pub fn peer(&self) -> PeerId {
        match self {
            Observation::Uav { id, .. } => PeerId::Uav(*id),
            Observation::Operator { .. } => PeerId::Operator,
        }
    }

    /// The peer's radio ledger.
    pub fn energy(&self) -> &EnergyLedger {
        match self {
            Observation::Uav { energy, .. } | Observation::Operator { energy, .. } => energy,
        }
    }
}
