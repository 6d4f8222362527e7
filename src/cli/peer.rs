//! `teleswarm agent|operator|netem`: one peer as a Zenoh process, what the supervisor of
//! `teleswarm run` starts (src/driver/zenoh.rs) and what the peer crates' own binaries run.

use super::flags::{AgentArgs, PeerArgs};
use std::process::ExitCode;
use teleswarm_agents::AgentPeer;
use teleswarm_operator::OperatorPeer;
use teleswarm_runner::run_peer_process;

/// The same as `teleswarm-agent` (agents/src/bin/teleswarm-agent.rs).
pub fn agent(args: &AgentArgs) -> ExitCode {
    let (peer, id) = (&args.peer, args.id);
    let run = run_peer_process(peer, || {
        let scenario = teleswarm_config::load_file(&peer.scenario).map_err(|e| e.to_string())?;
        let uav = AgentPeer::new(&scenario, id).map_err(|e| e.to_string())?;
        Ok((Box::new(uav), scenario.timing(), scenario.zenoh_endpoints(&format!("uav{id}"))))
    });
    exit(run.map(|_| ()))
}

/// The same as `teleswarm-operator` (operator/src/bin/teleswarm-operator.rs).
pub fn operator(args: &PeerArgs) -> ExitCode {
    let peer = &args.peer;
    let run = run_peer_process(peer, || {
        let scenario = teleswarm_config::load_file(&peer.scenario).map_err(|e| e.to_string())?;
        let wall = peer.clock == teleswarm_runner::ClockArg::Wall;
        scenario.operator.input.check_clock(wall)?;
        let op = OperatorPeer::new(&scenario).map_err(|e| e.to_string())?;
        Ok((Box::new(op), scenario.timing(), scenario.zenoh_endpoints("operator")))
    });
    exit(run.map(|_| ()))
}

pub fn netem(args: &PeerArgs) -> ExitCode {
    exit(teleswarm_netem_peer::process::run(&args.peer).map(|_| ()))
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
