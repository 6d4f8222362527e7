//! `teleswarm-agent` / `teleswarm agent`: one UAV as its own Zenoh peer process.

use crate::AgentPeer;
use teleswarm_proto::driver::{PeerProcessArgs, PeerReport, run_peer_process};

pub fn run(args: &PeerProcessArgs, id: u16) -> Result<PeerReport, String> {
    run_peer_process(args, || {
        let scenario = teleswarm_config::load_file(&args.scenario).map_err(|e| e.to_string())?;
        let peer = AgentPeer::new(&scenario, id).map_err(|e| e.to_string())?;
        Ok((Box::new(peer), scenario.timing(), scenario.zenoh_endpoints(&format!("uav{id}"))))
    })
}
