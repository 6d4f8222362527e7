//! `teleswarm compare`: the scenario under each topology, in process, into one table
//! (src/compare.rs).

use super::flags::CompareArgs;
use super::progress::{Bar, Eta};
use anyhow::{Result, bail};
use std::path::PathBuf;
use teleswarm::compare::{MODES, compare, table};

pub fn run(args: &CompareArgs) -> Result<()> {
    let (scenario, source) = super::load(&args.scenario, args.seed)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-compare", scenario.name)));
    if out.exists() && std::fs::read_dir(&out).map(|mut d| d.next().is_some()).unwrap_or(true) {
        bail!("--out {}: exists and is not empty; nothing was run", out.display());
    }
    let base_dir = super::base_dir(args.scenario.scenario.as_deref());
    eprintln!("comparing the topologies of `{}` from {source} (seed {})", scenario.name, scenario.seed);
    let bar = Bar::new(MODES.len() as u64, Eta::Hidden);
    let runs = compare(&scenario, &source, &base_dir, &out, |mode, f| {
        let k = MODES.iter().position(|m| *m == mode).unwrap_or(0) as f64;
        bar.show(k + f, mode.name());
    })?;
    bar.clear();
    let table = table(&runs);
    let doc = format!(
        "# Topologies compared: `{}`, seed {}\n\nMade by `teleswarm compare` ({source}).\n\n{table}",
        scenario.name, scenario.seed
    );
    std::fs::write(out.join("compare.md"), &doc)?;
    print!("{table}");
    println!("results in {}", out.display());
    Ok(())
}
