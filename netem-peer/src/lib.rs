//! teleswarm-netem-peer: the network emulator as a Zenoh peer process (`teleswarm netem`,
//! `teleswarm-netem`).
//!
//! The models, the relay and the sans-IO conductor live in `teleswarm-netem`, which knows no
//! network, runtime or thread. This crate is what carries them over Zenoh:
//! - [`shuttle`]: in virtual time, a thin driver of the conductor; per round it publishes the
//!   grants and gathers the Dones (docs/wire.md, "Grant", "Done");
//! - [`wall`]: in wall time, the relay fed from `tx/*/*`, with a delivery thread ([`scheduler`],
//!   under SCHED_FIFO where allowed, [`realtime`]) publishing each envelope on `rx/<dst>` when due;
//! - [`zenoh_proxy`]: the Zenoh side of the negotiation's query proxies;
//! - [`process`]: the process itself, its session, its clock and its report (netem.json).

#![warn(missing_docs)]

pub mod forgery;
pub mod process;
pub mod realtime;
pub mod scheduler;
pub mod shuttle;
pub mod wall;
pub mod zenoh_proxy;

pub use scheduler::{DeliveryScheduler, SchedulerConfig, SchedulerHandle, SchedulerStats, ShutdownMode};
