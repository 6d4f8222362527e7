//! Drivers run the same peer state machines under different clocks and transports: in process
//! (lockstep, virtual time) or one process per peer over Zenoh (virtual or wall time).

pub mod inproc;
pub mod zenoh;

/// How `teleswarm run` carries the messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// Every peer a separate process; Zenoh on loopback.
    Zenoh,
    /// Every peer in this process, lockstep.
    Inproc,
}
