//! The `teleswarm` command line. The flags are in src/cli/flags.rs, one `Args` struct per
//! command; each command is a module of src/cli/ that takes its `Args` whole. Here: parse,
//! dispatch, and turn the outcome into the exit status.

mod cli;

use clap::Parser;
use cli::flags::{Cli, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let outcome = match Cli::parse().command {
        Command::Run(args) => cli::run::run(&args).map(|()| ExitCode::SUCCESS),
        Command::View(args) => cli::view::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Agent(args) => Ok(cli::peer::agent(&args)),
        Command::Operator(args) => Ok(cli::peer::operator(&args)),
        Command::Netem(args) => Ok(cli::peer::netem(&args)),
        Command::Compare(args) => cli::compare::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Sweep(args) => cli::sweep::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Plan(args) => cli::plan::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Record(args) => cli::record::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Report(args) => cli::report::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Input(args) => cli::input::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Bench(args) => cli::bench::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Check(args) => cli::check::run(&args),
        Command::Topology(args) => cli::topology::run(&args),
    };
    // A SIGINT/SIGTERM being handled decides the exit (130/143) and says what happened; the
    // failure it causes on the way (killed peers) is not this command's result.
    teleswarm::interrupt::defer();
    match outcome {
        Ok(code) => code,
        // Usage errors exit 2 too (clap's own).
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
