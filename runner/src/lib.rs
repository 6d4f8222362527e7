//! teleswarm-runner: one peer as a Zenoh process, shared by every peer binary and by the
//! `teleswarm agent|operator|netem` subcommands: sessions with explicit endpoints, the peer
//! process's arguments and runtime, the virtual-time and wall-time runners of one
//! `teleswarm_proto::Peer` (with its query client, metronome and supervisor watchdog), and their errors.
//!
//! It depends on teleswarm-proto (the peer and its messages), teleswarm-wire (the bytes),
//! teleswarm-config (a peer's [`Timing`] and [`ZenohEndpoints`], re-exported here), zenoh, tokio, sha2 (the handover's hash)
//! and clap. It must not depend on the peer crates (agents, operator, netem): they, their
//! binaries and the root crate depend on it.
//!
//! Zenoh rules kept here: explicit endpoints, multicast scouting off unless asked for, sessions
//! opened only inside a multi-thread tokio runtime (the binaries build one), and callbacks that only
//! decode and push into an unbounded channel, never block.

pub mod acl;
pub mod handover;
mod metronome;
mod peer_runner;
pub mod process;
pub mod queries;
mod session;
pub mod watchdog;

pub use peer_runner::{ClockMode, PeerReport, PeerRunOptions, observer_publisher, run_peer};
pub use process::{ClockArg, PeerProcessArgs, WindowArg, run_peer_process, runtime};
pub use session::{open_client_session, open_session};
pub use teleswarm_config::{Timing, TlsIdentity, ZenohEndpoints, parse_endpoint};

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
