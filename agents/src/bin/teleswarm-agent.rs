//! One UAV as its own Zenoh peer process (the same as `teleswarm agent`).

use clap::Parser;
use std::process::ExitCode;
use teleswarm_agents::AgentPeer;
use teleswarm_runner::{PeerProcessArgs, PeerReport, run_peer_process};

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
    match run(&args.peer, args.id) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Loads the scenario, builds UAV `id` and runs it to the end of the run.
fn run(args: &PeerProcessArgs, id: u16) -> Result<PeerReport, String> {
    run_peer_process(args, || {
        let scenario = teleswarm_config::load_file(&args.scenario).map_err(|e| e.to_string())?;
        let peer = AgentPeer::new(&scenario, id).map_err(|e| e.to_string())?;
        Ok((Box::new(peer), scenario.timing(), scenario.zenoh_endpoints(&format!("uav{id}"))))
    })
}
