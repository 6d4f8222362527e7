//! The one behaviour that every driver runs.

use crate::{Body, Envelope, InformationAge, LiveInput, Observation, PeerId, SimTime};

/// A message a peer sends at the current tick; the driver stamps it into an [`Envelope`].
#[derive(Clone, Debug, PartialEq)]
pub struct Outgoing {
    pub dst: PeerId,
    pub body: Body,
}

/// Something a peer wants recorded in `events.csv`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PeerEvent {
    pub time: SimTime,
    pub kind: String,
    pub detail: String,
}

/// The peers a peer may send to ([`Peer::destinations`]).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Destinations {
    /// Any peer: always correct, never the longest window.
    #[default]
    Any,
    /// Only these, ascending by [`PeerId::order_key`] and without repeats.
    Only(Vec<PeerId>),
}

impl Destinations {
    /// Exactly `peers` (any order, repeats allowed).
    pub fn only(peers: impl IntoIterator<Item = PeerId>) -> Self {
        let mut v: Vec<PeerId> = peers.into_iter().collect();
        v.sort_by_key(|p| p.order_key());
        v.dedup();
        Destinations::Only(v)
    }

    /// Whether a message to `peer` is declared.
    pub fn contains(&self, peer: PeerId) -> bool {
        match self {
            Destinations::Any => true,
            Destinations::Only(v) => v.binary_search_by_key(&peer.order_key(), |p| p.order_key()).is_ok(),
        }
    }
}

/// A deterministic state machine: no sockets, threads, clocks or global randomness inside.
///
/// The driver calls [`Peer::step`] at every physics tick t = k h, in increasing order, with the
/// envelopes whose due time is in (t - h, t], ordered by (due time, source, sequence). The peer
/// advances its state from the previous tick to `now`, takes in the deliveries, and pushes what it
/// sends at `now` into `out`.
pub trait Peer {
    fn id(&self) -> PeerId;
    fn step(&mut self, now: SimTime, inbox: &[Envelope], out: &mut Vec<Outgoing>);
    /// Ground truth at the last tick.
    fn observe(&self) -> Observation;
    /// Column names of this peer's trace (the first column, `t_s`, is added by the driver).
    fn trace_columns(&self) -> Vec<String>;
    /// One trace row, in the order of [`Peer::trace_columns`].
    fn trace_row(&self, row: &mut Vec<f64>);
    /// Events raised since the last call.
    fn drain_events(&mut self, _events: &mut Vec<PeerEvent>) {}
    /// The earliest instant after the last step at which the peer may send with no new input (it
    /// may also send at any instant something is delivered to it). The virtual-time conductor
    /// grants other peers time up to what could arrive from here ("Windows" in
    /// netem/src/conductor.rs); sending earlier than announced is a protocol error it reports.
    /// The default, `SimTime::ZERO`, means "at any step": always correct, never the longest window.
    fn next_send(&self) -> SimTime {
        SimTime::ZERO
    }
    /// The peers this one may send to from its next step on, until it is handed a control message
    /// ([`Body::is_control`]): from the instant of that delivery it may send to any peer, until
    /// it declares again after its window. The conductor walks only declared links to bound the
    /// other peers' windows, and refuses a message to an undeclared peer. The default, any peer,
    /// is always correct.
    fn destinations(&self) -> Destinations {
        Destinations::Any
    }
    /// The earliest instant after the last step at which the peer may send a control message
    /// with no control message handed to it (it may also send one at any instant a control
    /// message is delivered to it). The conductor bounds when a peer's destinations may widen by
    /// it; sending a control message earlier is a protocol error it reports. It is never before
    /// [`Peer::next_send`] (a control message is a message); the default, `SimTime::ZERO`, means
    /// "whenever it may send anything".
    fn next_control_send(&self) -> SimTime {
        SimTime::ZERO
    }
    /// How old the samples this peer's controller used were, per source, over the run so far
    /// (`summary.json` `links.*.information_age`). The default: the peer uses none.
    fn information_age(&self) -> InformationAge {
        InformationAge::default()
    }
    /// The peer's live input, when a device steers it (`operator.input = "zenoh"`, wall time);
    /// the default: none, and the runner subscribes to nothing for it.
    fn live_input(&mut self) -> Option<&mut dyn LiveInput> {
        None
    }
}
