//! `teleswarm topology`: the rigid graph of some positions (src/topology_cmd.rs). Its exit
//! status says whether one exists: 0, 1 when none, 2 on bad input.

use super::flags::TopologyArgs;
use anyhow::Result;
use std::process::ExitCode;
use teleswarm::topology_cmd::{read_positions, topology};
use teleswarm_config::load_file_with;

pub fn run(args: &TopologyArgs) -> Result<ExitCode> {
    let scenario = match &args.scenario {
        Some(path) => Some(load_file_with(path, &[]).map_err(|e| anyhow::anyhow!("{e}"))?),
        None => None,
    };
    let positions = &args.positions;
    let uavs = read_positions(positions)?;
    let outcome =
        topology(&uavs, scenario.as_ref(), args.json).map_err(|e| anyhow::anyhow!("{}: {e:#}", positions.display()))?;
    if outcome.exit_code == 0 {
        print!("{}", outcome.text);
    } else {
        eprint!("error: {}: {}", positions.display(), outcome.text);
    }
    Ok(super::exit_code(outcome.exit_code))
}
