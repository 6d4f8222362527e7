//! What a peer declares after each window (the lookahead's "Declared destinations").

use teleswarm_proto::{Destinations, SimTime};

/// What a peer says at the end of a window about what it may send next (see
/// [`teleswarm_proto::Peer::next_send`], [`teleswarm_proto::Peer::next_control_send`] and
/// [`teleswarm_proto::Peer::destinations`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Declared {
    pub next_send: SimTime,
    pub next_control_send: SimTime,
    pub destinations: Destinations,
}

impl Declared {
    /// Only the next spontaneous send: a control message from then on, to any peer.
    pub fn next_send(next_send: SimTime) -> Self {
        Declared { next_send, next_control_send: next_send, destinations: Destinations::Any }
    }
}
