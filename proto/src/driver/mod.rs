//! The Zenoh driver shared by every peer binary: sessions with explicit endpoints, the
//! virtual-time and wall-time runners of one [`crate::Peer`], and their errors.
//!
//! Zenoh rules kept here: explicit endpoints, multicast scouting off unless asked for, sessions
//! opened only inside a multi-thread tokio runtime (the binaries build one), and callbacks that only
//! decode and push into an unbounded channel, never block.

mod metronome;
mod peer_runner;
pub mod process;
pub mod queries;
mod session;
pub mod watchdog;

pub use peer_runner::{ClockMode, PeerReport, PeerRunOptions, observer_publisher, run_peer};
pub use process::{ClockArg, PeerProcessArgs, Timing, WindowArg, run_peer_process, runtime};
pub use session::{ZenohEndpoints, open_session, parse_endpoint};

#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("netem is gone: {0}")]
    LostNetem(String),
    #[error("timed out: {0}")]
    Timeout(String),
    #[error("protocol: {0}")]
    Protocol(String),
}

impl DriverError {
    pub fn zenoh(e: impl std::fmt::Display) -> Self {
        DriverError::Zenoh(e.to_string())
    }
}
