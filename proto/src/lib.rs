//! teleswarm-proto: what every peer and driver shares.
//!
//! Simulated time ([`SimTime`]), peer identities ([`PeerId`]), the messages peers exchange
//! ([`Envelope`], [`Body`]), the ground-truth observations they expose ([`Observation`]),
//! and the [`Peer`] trait: a deterministic state machine that is handed time and messages
//! and returns the messages it sends. The peers themselves have no sockets, threads, clocks or
//! global randomness. Also here: the radio [`energy`] ledger, the [`information_age`] of what controllers used, the peers' [`schedule`]s, the
//! counter-based [`seed`]s, the Zenoh key names ([`keys`], plain strings), the trace writer, the
//! reject counters ([`reject`]) and the wire [`layout`]'s tags and lengths, and the
//! wave-variable channel's transform ([`wave`]) and receiver ([`wave_receiver`]).
//!
//! This crate is pure: it must not depend on zenoh, zenoh-ext, tokio or clap. The encoding is
//! teleswarm-wire's, the Zenoh runner of a peer process teleswarm-runner's.

pub mod energy;
pub mod histogram;
pub mod ids;
pub mod information_age;
pub mod keys;
pub mod layout;
pub mod live_input;
pub mod message;
pub mod peer;
pub mod reject;
pub mod schedule;
pub mod seed;
pub mod time;
pub mod trace;
pub mod wave;
pub mod wave_receiver;

pub use energy::{EnergyLedger, EnergyMeter, Radio, RadioMode, RadioModel};
pub use ids::PeerId;
pub use information_age::InformationAge;
pub use keys::Keys;
pub use layout::WireError;
pub use live_input::{LiveInput, LiveSample, LiveTally};
pub use message::{
    Arc, Body, Envelope, EnvironmentReport, Handover, LeaderFeedback, MasterCommand, Observation, PROTOCOL_VERSION,
    PeerLost, TopologyCommit, TopologyPrepare, TopologyReport, TopologyVote, UavState,
};
pub use peer::{Destinations, Outgoing, Peer, PeerEvent};
pub use schedule::RateSchedule;
pub use seed::{run_id, stream_seed};
pub use time::SimTime;
