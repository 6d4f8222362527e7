//! The commands of the `teleswarm` binary, one module each: each takes its `Args` (flags.rs)
//! whole, does its work through the library and prints. What more than one of them needs is here
//! and in progress.rs.

pub mod bench;
pub mod check;
pub mod compare;
pub mod flags;
pub mod input;
pub mod peer;
pub mod plan;
pub mod progress;
pub mod record;
pub mod report;
pub mod run;
pub mod sweep;
pub mod topology;
pub mod view;

use anyhow::Result;
use flags::ScenarioArgs;
use std::path::{Path, PathBuf};
use teleswarm::check::preflight;
use teleswarm_config::{DEFAULT_SCENARIO_LABEL, DEFAULT_SCENARIO_TOML, Scenario, load_file_with, load_str_with};

/// Loads the scenario of `args`, with `seed` over its own, and where it came from. One clear
/// message, nothing else: a bad scenario never starts anything. The peers are built once here
/// (and dropped), so what they would refuse is refused with its key too.
fn load(args: &ScenarioArgs, seed: Option<u64>) -> Result<(Scenario, String)> {
    let mut overrides = args.overrides.clone();
    if let Some(seed) = seed {
        overrides.push(format!("seed={seed}"));
    }
    let loaded = match &args.scenario {
        Some(path) => load_file_with(path, &overrides).map(|s| (s, path.display().to_string())),
        None => load_str_with(DEFAULT_SCENARIO_TOML, DEFAULT_SCENARIO_LABEL, Path::new("."), &overrides)
            .map(|s| (s, DEFAULT_SCENARIO_LABEL.to_string())),
    };
    let (s, source) = loaded.map_err(|e| anyhow::anyhow!("{e}"))?;
    preflight(&s, &source).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok((s, source))
}

/// Writes a command's output file, naming it in the error.
fn write(path: &Path, contents: impl AsRef<[u8]>) -> Result<()> {
    std::fs::write(path, contents).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}

/// The directory a scenario file's relative paths are resolved against: its own, or `.`.
fn base_dir(scenario: Option<&Path>) -> PathBuf {
    scenario.and_then(Path::parent).map_or(PathBuf::from("."), Path::to_path_buf)
}

/// A library's exit status as the process's: its low byte, as `std::process::exit` would take it.
fn exit_code(code: i32) -> std::process::ExitCode {
    std::process::ExitCode::from(code as u8)
}
