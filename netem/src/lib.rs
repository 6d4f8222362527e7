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

pub mod conductor;
mod delay;
mod error;
mod fault_tally;
mod faults;
mod histogram;
mod link;
pub mod lookahead;
mod loss;
pub mod process;
pub mod proxy;
pub mod realtime;
mod relay;
pub mod scheduler;
pub mod shuttle;
mod stream;
pub mod wall;
pub mod zenoh_proxy;

pub use delay::{DelayModel, DrawCache};
pub use error::NetemError;
pub use fault_tally::{FaultTally, Tally, WindowMessages};
pub use faults::{FaultEffect, LinkFaults, burst_stream_label};
pub use histogram::{BIN_WIDTH, DelayHistogram, HistogramSummary};
pub use link::{DelayError, Fate, LinkModel, LinkStats, delay_stream_label, loss_stream_label};
pub use loss::{GeParams, GilbertElliott, LinkLoss, LossModel};
pub use relay::{Relay, Submitted};
pub use scheduler::{DeliveryScheduler, SchedulerConfig, SchedulerHandle, SchedulerStats, ShutdownMode};
pub use stream::CounterStreams;
