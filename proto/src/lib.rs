//! teleswarm-proto: what every peer and driver shares.
//!
//! Simulated time ([`SimTime`]), peer identities ([`PeerId`]), the messages peers exchange
//! ([`Envelope`], [`Body`]), the ground-truth observations they expose ([`Observation`]),
//! and the [`Peer`] trait: a deterministic state machine that is handed time and messages
//! and returns the messages it sends. No sockets, threads, clocks or global randomness here.

pub mod ids;
pub mod message;
pub mod peer;
pub mod schedule;
pub mod seed;
pub mod time;

pub use ids::PeerId;
pub use message::{Body, Envelope, LeaderFeedback, MasterCommand, Observation, PROTOCOL_VERSION, UavState};
pub use peer::{Outgoing, Peer, PeerEvent};
pub use schedule::RateSchedule;
pub use seed::stream_seed;
pub use time::SimTime;
