//! One UAV as its own Zenoh peer process (the same as `teleswarm agent`).

use clap::Parser;
use std::process::ExitCode;
use teleswarm_proto::driver::PeerProcessArgs;

#[derive(Parser)]
#[command(name = "teleswarm-agent", version, about = "One teleswarm UAV as a Zenoh peer")]
struct Args {
    /// The UAV's id in the scenario.
    #[arg(long)]
    id: u16,
    #[command(flatten)]
    peer: PeerProcessArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match teleswarm_agents::process::run(&args.peer, args.id) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
