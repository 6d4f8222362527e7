//! What a round is made of: the windows' kind, the grants and their deliveries, the openings of a
//! plan, what a peer sent, and what the conductor says next ([`super::Conductor`]).

use super::Kill;
use crate::proxy::{Delivery, Route};
use teleswarm_proto::{Envelope, PeerId, SimTime};

/// How long a grant may be.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Window {
    /// Up to the lookahead bound: as far as nothing unsent could reach the peer.
    #[default]
    Lookahead,
    /// One physics step per grant: the lockstep.
    Step,
}

/// One envelope handed to a peer at the physics instant `at`.
pub struct Delivered<Q> {
    pub at: SimTime,
    pub env: Envelope,
    /// How it reaches the peer: published, a forwarded request, or the reply to a request.
    pub how: Delivery<Q>,
}

/// Leave for one peer to step from `from` to `to` (both included) with these deliveries.
pub struct Grant<Q> {
    pub peer: PeerId,
    pub from: SimTime,
    pub to: SimTime,
    /// In delivery order: by instant, then (due, source, sequence).
    pub deliveries: Vec<Delivered<Q>>,
}

/// What the driver must carry out in one round.
pub struct Round<Q> {
    /// Peers killed at the round's start: stop them, then report each with `peer_gone`.
    pub kills: Vec<Kill>,
    pub grants: Vec<Grant<Q>>,
}

/// A window decided for one peer whose deliveries are not taken yet: [`super::Conductor::open`] makes it
/// the peer's [`Grant`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Opening {
    pub peer: PeerId,
    pub from: SimTime,
    pub to: SimTime,
    pub(super) slot: usize,
}

/// A round whose grants are opened one by one ([`super::Conductor::poll_plan`]).
pub struct Plan {
    /// Peers killed at the round's start: stop them, then report each with `peer_gone`.
    pub kills: Vec<Kill>,
    pub openings: Vec<Opening>,
}

/// What [`super::Conductor::poll_round`] ([`Round`]) and [`super::Conductor::poll_plan`] ([`Plan`]) say.
pub enum Next<R> {
    Round(R),
    /// A grant is unanswered or a killed peer is not gone yet.
    Wait,
    Finished,
}

/// One envelope a peer sent in its window, with how it left the peer.
pub struct Sent<Q> {
    pub dst: PeerId,
    pub env: Envelope,
    pub route: Route<Q>,
}
