//! `teleswarm-operator` / `teleswarm operator`: the operator as its own Zenoh peer process.

use crate::OperatorPeer;
use teleswarm_proto::driver::{PeerProcessArgs, PeerReport, run_peer_process};

pub fn run(args: &PeerProcessArgs) -> Result<PeerReport, String> {
    run_peer_process(args, || {
        let scenario = teleswarm_config::load_file(&args.scenario).map_err(|e| e.to_string())?;
        let peer = OperatorPeer::new(&scenario).map_err(|e| e.to_string())?;
        Ok((Box::new(peer), scenario.timing(), scenario.zenoh_endpoints("operator")))
    })
}
