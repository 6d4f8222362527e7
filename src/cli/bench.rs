//! `teleswarm bench virtual` (alias `lockstep`, src/bench.rs) and `teleswarm bench scale`
//! (src/scale_bench.rs): the figures of docs/performance.md.

use super::flags::{BenchArgs, BenchScaleArgs, BenchVirtualArgs};
use anyhow::{Result, bail};
use teleswarm::bench::{LockstepOptions, lockstep, table};
use teleswarm::scale_bench::{ScaleOptions, scale, scale_table};

pub fn run(args: &BenchArgs) -> Result<()> {
    match &args.what {
        super::flags::Bench::Virtual(args) => virtual_time(args),
        super::flags::Bench::Scale(args) => swarm_scale(args),
    }
}

fn swarm_scale(args: &BenchScaleArgs) -> Result<()> {
    let opts = ScaleOptions {
        agents: args.agents.clone(),
        sim_s: args.sim_s,
        exe: std::env::current_exe()?,
        sets: args.set.clone(),
    };
    let report = scale(&opts, |what| eprintln!("bench: {what}"))?;
    print!("{}", scale_table(&report));
    if let Some(path) = &args.out {
        super::write(path, serde_json::to_string_pretty(&report)? + "\n")?;
        println!("figures in {}", path.display());
    }
    Ok(())
}

fn virtual_time(args: &BenchVirtualArgs) -> Result<()> {
    let agents = &args.agents;
    if args.round_trips == 0 || agents.contains(&0) || agents.iter().any(|&n| n > u16::MAX as usize) {
        bail!("--round-trips and every --agents count must be at least 1 (and agents at most 65535)");
    }
    // The bench's Zenoh peers are this executable's `agent|operator|netem` subcommands.
    let peer_exe = std::env::current_exe()?;
    let opts = LockstepOptions {
        round_trips: args.round_trips,
        agents: agents.clone(),
        sim_s: args.sim_s,
        default_sim_s: args.default_sim_s,
        peer_exe,
    };
    let report = lockstep(&opts, |what| eprintln!("bench: {what}"))?;
    print!("{}", table(&report));
    if let Some(path) = &args.out {
        super::write(path, serde_json::to_string_pretty(&report)? + "\n")?;
        println!("figures in {}", path.display());
    }
    Ok(())
}
