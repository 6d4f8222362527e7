//! `teleswarm plan`: the commands that start a scenario across hosts (src/plan.rs).

use super::flags::PlanArgs;
use anyhow::Result;
use teleswarm::launcher::{self, LaunchOptions};
use teleswarm::plan::{PlanOptions, default_run_name, plan, render, shell_word};

pub fn run(args: &PlanArgs) -> Result<()> {
    let (scenario, source) = super::load(&args.scenario, args.seed)?;
    let run = args.run.clone().unwrap_or_else(|| default_run_name(&scenario));
    teleswarm_proto::Keys::new(&run).map_err(|e| anyhow::anyhow!("--run {run}: {e}"))?;
    let opts = PlanOptions {
        hosts: args.hosts,
        addresses: args.addresses.clone(),
        port: args.port,
        recorder_address: args.recorder_address,
        run,
        clock: args.clock.into(),
        timeout_s: args.timeout_s,
        secure: args.secure.clone(),
    };
    let p = plan(&scenario, &opts)?;
    // Everything a launch script could refuse is refused before anything is written.
    let script = match args.launcher {
        Some(launcher) => {
            if let Some(out) = &args.out {
                launcher::check_out(out)?;
            }
            let l = LaunchOptions { launcher, remote_dir: args.remote_dir.clone(), source: source.clone() };
            Some((launcher, launcher::script(&p, &opts, &l)?))
        }
        None => None,
    };
    if let Some(dir) = &args.secure {
        let written = teleswarm::credentials::write_credentials(&scenario, dir)?;
        eprintln!("wrote {} credential files to {}", written.len(), dir.display());
    }
    match (&script, &args.out) {
        (Some((launcher, text)), Some(out)) => {
            launcher::write_script(out, text)?;
            eprintln!("wrote {}: {}", out.display(), launcher::how_to_run(*launcher, out, opts.hosts));
        }
        (Some((_, text)), None) => print!("{text}"),
        (None, _) => print!("{}", render(&p, &opts, &source, &this_command_writing_scenario())),
    }
    if let Some(path) = &args.write_scenario {
        super::write(path, p.scenario.to_toml())?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// The command that writes scenario.toml, for the plan to show: this one, with
/// `--write-scenario scenario.toml` in place of any it had, quoted for a shell.
fn this_command_writing_scenario() -> String {
    let mut argv: Vec<String> = std::env::args().collect();
    argv[0] = "teleswarm".into();
    if let Some(i) = argv.iter().position(|a| a == "--write-scenario") {
        argv.drain(i..(i + 2).min(argv.len()));
    }
    argv.retain(|a| !a.starts_with("--write-scenario="));
    argv.extend(["--write-scenario".into(), "scenario.toml".into()]);
    let quoted: Vec<String> = argv.iter().map(|a| shell_word(a)).collect();
    quoted.join(" ")
}
