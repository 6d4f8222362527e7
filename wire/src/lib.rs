//! teleswarm-wire: the bytes on the wire, written and read with zenoh-ext's serialization.
//!
//! - [`codec`] (re-exported at the root): envelopes and observations to and from bytes, and
//!   [`accept_envelope`], the check every receiver applies to a payload (docs/wire.md, "Bad input").
//! - [`clock`]: the virtual clock's messages (start, grant, done) and the ground-truth sample on `obs`.
//! - [`handover`]: the bundle of files a peer hands over to `teleswarm record`.
//! - The layout's tags, lengths and [`WireError`] are pure data and live in `teleswarm_proto::layout`;
//!   they are re-exported here so that one path names the whole encoding.
//!
//! This crate depends on teleswarm-proto, zenoh (for `ZBytes`) and zenoh-ext only: no sessions,
//! no tokio, no clap, no scenario. `docs/wire.md` describes the layout field by field and
//! `tests/wire.rs` checks it byte for byte.

pub mod clock;
pub mod codec;
pub mod handover;

pub use codec::*;
pub use teleswarm_proto::layout::*;
