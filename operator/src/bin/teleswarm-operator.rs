//! The operator as its own Zenoh peer process (the same as `teleswarm operator`).

use clap::Parser;
use std::process::ExitCode;
use teleswarm_proto::driver::PeerProcessArgs;

#[derive(Parser)]
#[command(
    name = "teleswarm-operator",
    version,
    about = "The teleswarm operator (Omni + scripted hand) as a Zenoh peer"
)]
struct Args {
    #[command(flatten)]
    peer: PeerProcessArgs,
}

fn main() -> ExitCode {
    match teleswarm_operator::process::run(&Args::parse().peer) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
