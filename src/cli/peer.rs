//! `teleswarm agent|operator|netem`: one peer as a Zenoh process, what the supervisor of
//! `teleswarm run` starts (src/driver/zenoh.rs) and what the peer crates' own binaries run.

use super::flags::{AgentArgs, PeerArgs};
use std::process::ExitCode;

pub fn agent(args: &AgentArgs) -> ExitCode {
    exit(teleswarm_agents::process::run(&args.peer, args.id).map(|_| ()))
}

pub fn operator(args: &PeerArgs) -> ExitCode {
    exit(teleswarm_operator::process::run(&args.peer).map(|_| ()))
}

pub fn netem(args: &PeerArgs) -> ExitCode {
    exit(teleswarm_netem::process::run(&args.peer).map(|_| ()))
}

/// A peer process's exit: its one-line error on stderr (the supervisor shows its tail), and 1.
fn exit(r: Result<(), String>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
