//! `teleswarm topology`: the rigid graph of some positions (src/topology_cmd.rs). Its exit
//! status says whether one exists: 0, 1 when none, 2 on bad input.

use super::flags::TopologyArgs;
use super::progress::{Bar, Eta};
use anyhow::Result;
use std::process::ExitCode;
use teleswarm::topology_cmd::{read_positions, topology_with_progress};
use teleswarm_config::load_file_with;

pub fn run(args: &TopologyArgs) -> Result<ExitCode> {
    let scenario = match &args.scenario {
        Some(path) => Some(load_file_with(path, &[]).map_err(|e| anyhow::anyhow!("{e}"))?),
        None => None,
    };
    let positions = &args.positions;
    let uavs = read_positions(positions)?;
    // Drawn only on a terminal, and for a small swarm gone before it is seen.
    let bar = Bar::new(1, Eta::Shown);
    bar.show(0.0, format!("rigid graph of {} UAVs", uavs.len()));
    let outcome = topology_with_progress(&uavs, scenario.as_ref(), args.json, |rank, required| {
        bar.show(rank as f64 / required as f64, format!("rank {rank} of {required}"));
    });
    bar.clear();
    let outcome = outcome.map_err(|e| anyhow::anyhow!("{}: {e:#}", positions.display()))?;
    if outcome.exit_code == 0 {
        print!("{}", outcome.text);
    } else {
        eprint!("error: {}: {}", positions.display(), outcome.text);
    }
    Ok(super::exit_code(outcome.exit_code))
}
