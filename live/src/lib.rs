//! The live view: a run's observation samples, as they are taken, on the channels of `run.mcap`
//! (teleswarm-report), served over the Foxglove WebSocket protocol (`foxglove.websocket.v1`,
//! JSON messages, simulated time as log time). `teleswarm run --live` feeds it from the run's
//! own observations, `teleswarm view --connect` from the obs stream of a run already going
//! (docs/viewing.md). The run never waits for it: bounded queues that drop the oldest.

pub mod assemble;
pub mod hub;
pub mod protocol;
pub mod ring;
pub mod server;
pub mod view;

pub use server::{LiveOptions, LiveServer, LiveSink, LiveStats};

/// Where `--live` listens without an address.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8765";
