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
