//! teleswarm-netem: the emulated network between the peers (DESIGN.md, "The network path").
//!
//! Each directed link has a [`LinkModel`]: a bounded time-varying [`DelayModel`] and a
//! [`LinkLoss`], both drawn from counter-based streams seeded by (scenario seed, link label), so a
//! message's fate is a pure function of the seed, its link, its send time and its sequence number
//! (with Gilbert-Elliott loss, also of the link's earlier messages, which every driver hands the
//! relay in sequence order).
//! The [`Relay`] holds one model per link and a single queue that releases envelopes by
//! (due time, source, sequence, destination), never by arrival. It also applies the scenario's
//! link faults ([`LinkFaults`]: outages, burst loss, delay spikes) by each message's send time.
//! The [`conductor`] owns virtual time; [`proxy`] keeps the negotiation's query bookkeeping.
//!
//! Nothing here opens a socket, starts a thread or reads a clock: `teleswarm-netem-peer` carries
//! these over Zenoh, and the in-process driver calls them directly.

pub mod conductor;
mod delay;
mod draw_cache;
mod error;
mod fault_tally;
mod faults;
mod link;
mod link_book;
mod link_table;
pub mod lookahead;
mod loss;
pub mod proxy;
mod queue;
mod relay;
mod stream;

pub use delay::DelayModel;
pub use draw_cache::DrawCache;
pub use error::NetemError;
pub use fault_tally::{FaultTally, Tally, WindowMessages};
pub use faults::{FaultEffect, LinkFaults, burst_stream_label};
pub use link::{DelayError, Fate, LinkModel, LinkStats, delay_stream_label, loss_stream_label};
pub use loss::{GeParams, GilbertElliott, LinkLoss, LossModel};
pub use relay::{Relay, Submitted};
pub use stream::CounterStreams;
pub use teleswarm_proto::histogram::{BIN_WIDTH, DelayHistogram, HistogramSummary};
