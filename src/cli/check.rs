//! `teleswarm check`: validate a scenario and check Theorem 1's conditions (src/check.rs).

use super::flags::CheckArgs;
use anyhow::Result;
use std::process::ExitCode;

pub fn run(args: &CheckArgs) -> Result<ExitCode> {
    let (s, source) = super::load(&args.scenario, None)?;
    let outcome = teleswarm::check::check(&s, &source);
    print!("{}", outcome.text);
    Ok(super::exit_code(outcome.exit_code))
}
