//! The network emulator and virtual-time conductor as its own Zenoh peer process (the same as
//! `teleswarm netem`).

use clap::Parser;
use std::process::ExitCode;
use teleswarm_runner::PeerProcessArgs;

#[derive(Parser)]
#[command(name = "teleswarm-netem", version, about = "The teleswarm network emulator as a Zenoh peer")]
struct Args {
    #[command(flatten)]
    peer: PeerProcessArgs,
}

fn main() -> ExitCode {
    match teleswarm_netem_peer::process::run(&Args::parse().peer) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
