//! The operator as its own Zenoh peer process (the same as `teleswarm operator`).

use clap::Parser;
use std::process::ExitCode;
use teleswarm_operator::OperatorPeer;
use teleswarm_runner::{PeerProcessArgs, PeerReport, run_peer_process};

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
    match run(&Args::parse().peer) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Loads the scenario, builds the operator and runs it to the end of the run.
fn run(args: &PeerProcessArgs) -> Result<PeerReport, String> {
    run_peer_process(args, || {
        let scenario = teleswarm_config::load_file(&args.scenario).map_err(|e| e.to_string())?;
        let wall = args.clock == teleswarm_runner::ClockArg::Wall;
        scenario.operator.input.check_clock(wall)?;
        let peer = OperatorPeer::new(&scenario).map_err(|e| e.to_string())?;
        Ok((Box::new(peer), scenario.timing(), scenario.zenoh_endpoints("operator")))
    })
}
