//! Topology negotiation (DESIGN.md "Topology"): the leader coordinates, every UAV is a member.
//! Pure state machines: the messages cross netem's links like every other envelope, so delays and
//! losses apply to the negotiation too, and every driver runs it identically.

pub mod coordinator;
pub mod member;

pub use coordinator::{Coordinator, arcs_text};
pub use member::{Epoch, Member};

/// Why the coordinator started a new epoch (recorded in `events.csv`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    Initial,
    Obstacle,
    Reoptimization,
    LinkFailure,
    PeerLoss,
    PeerRejoin,
}

impl Reason {
    pub fn name(self) -> &'static str {
        match self {
            Reason::Initial => "initial",
            Reason::Obstacle => "obstacle",
            Reason::Reoptimization => "re-optimization",
            Reason::LinkFailure => "link-failure",
            Reason::PeerLoss => "peer-loss",
            Reason::PeerRejoin => "peer-rejoin",
        }
    }
}
