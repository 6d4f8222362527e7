//! Drivers run the same peer state machines under different clocks and transports.
//! Only the in-process lockstep driver exists so far.

pub mod inproc;
