//! teleswarm-proto: what every peer and driver shares.
//!
//! Simulated time ([`SimTime`]), peer identities ([`PeerId`]), the messages peers exchange
//! ([`Envelope`], [`Body`]), the ground-truth observations they expose ([`Observation`]),
//! and the [`Peer`] trait: a deterministic state machine that is handed time and messages
//! and returns the messages it sends. The peers themselves have no sockets, threads, clocks or
//! global randomness; the Zenoh [`driver`] that runs them over the network lives here too, so that
//! every peer binary shares it.

pub mod clock;
pub mod driver;
pub mod energy;
pub mod ids;
pub mod keys;
pub mod message;
pub mod peer;
pub mod reject;
pub mod schedule;
pub mod seed;
pub mod time;
pub mod trace;
pub mod wire;

pub use energy::{EnergyLedger, EnergyMeter, Radio, RadioMode, RadioModel};
pub use ids::PeerId;
pub use keys::Keys;
pub use message::{
    Arc, Body, Envelope, Handover, LeaderFeedback, MasterCommand, Observation, PROTOCOL_VERSION, PeerLost,
    TopologyCommit, TopologyPrepare, TopologyReport, TopologyVote, UavState,
};
pub use peer::{Outgoing, Peer, PeerEvent};
pub use schedule::RateSchedule;
pub use seed::stream_seed;
pub use time::SimTime;
pub use wire::WireError;
