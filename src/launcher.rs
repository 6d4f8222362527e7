//! `teleswarm plan --launcher shell|ssh|slurm`: the plan of src/plan.rs as one launch script for an
//! engine people already run clusters with (docs/launchers.md).
//!
//! - `shell`: run on every host with its number; starts that host's peers and waits for them.
//! - `ssh`: run where the plan was made; copies scenario.toml (embedded in the script) and each
//!   host's credentials with scp, then starts each host's peers in the background with one ssh
//!   each, and returns.
//! - `slurm`: a batch script for sbatch; one `srun` step per peer, host i of the plan on node i of
//!   the allocation. Node addresses are known only at run time: netem listens on every interface
//!   and the other peers connect to the first node by name.
//!
//! Every script starts exactly `Plan.hosts[i].commands`, each word quoted by `shell_word`, and
//! nothing else: no retries, no daemon, nothing watching. The only word a script changes is netem's
//! endpoint, and only for slurm. The peers find each other through it as when started by hand.

mod shell;
mod slurm;
mod ssh;

use crate::plan::{HostPlan, Plan, PlanOptions, shell_word};
use anyhow::{Context, Result, bail};
use std::fmt::Write;
use std::path::Path;
use teleswarm_runner::ClockMode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Launcher {
    /// One script for every host, run on each with its host number.
    Shell,
    /// Run here: scp the files to every host, then one ssh per host starts its peers.
    Ssh,
    /// A Slurm batch script: one srun step per peer on the nodes of the allocation.
    Slurm,
}

#[derive(Clone, Debug)]
pub struct LaunchOptions {
    pub launcher: Launcher,
    /// ssh: the directory on every host [default: `teleswarm-<run>`].
    pub remote_dir: Option<String>,
    /// Where the scenario came from, for the script's header.
    pub source: String,
}

/// The launch script of `p` for `l.launcher`: bash, `set -euo pipefail`. Refuses what the
/// launcher cannot do (ssh without real addresses, slurm with addresses, ...) with one message.
pub fn script(p: &Plan, o: &PlanOptions, l: &LaunchOptions) -> Result<String> {
    if l.remote_dir.is_some() && l.launcher != Launcher::Ssh {
        bail!("--remote-dir is for --launcher ssh only");
    }
    match l.launcher {
        Launcher::Shell => Ok(shell::script(p, o, l)),
        Launcher::Ssh => ssh::script(p, o, l),
        Launcher::Slurm => slurm::script(p, o, l),
    }
}

/// Refuses an `--out` that exists (a launch script is never overwritten) or whose directory does
/// not: checked before anything is written.
pub fn check_out(path: &Path) -> Result<()> {
    if path.symlink_metadata().is_ok() {
        bail!("--out: `{}` exists; a launch script is never overwritten: remove it or name a new file", path.display());
    }
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => {
            bail!("--out: cannot write `{}`: `{}` is not a directory", path.display(), dir.display())
        }
        _ => Ok(()),
    }
}

/// Writes the script to a new file (never over an existing one), executable.
pub fn write_script(path: &Path, text: &str) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    check_out(path)?;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o755)
        .open(path)
        .with_context(|| format!("--out: cannot write `{}`", path.display()))?;
    f.write_all(text.as_bytes()).with_context(|| format!("--out: cannot write `{}`", path.display()))
}

/// What to tell the user once the script is written to `path`.
pub fn how_to_run(l: Launcher, path: &Path, hosts: usize) -> String {
    let shown = Path::new(".").join(path.file_name().unwrap_or(path.as_os_str())).display().to_string();
    match l {
        Launcher::Shell if hosts == 1 => format!("run it beside scenario.toml: {shown} 1"),
        Launcher::Shell => {
            format!("run it on every host, beside scenario.toml, with the host's number: {shown} 1 ... {shown} {hosts}")
        }
        Launcher::Ssh => format!("run it here: {shown}"),
        Launcher::Slurm => format!("submit it from the directory holding scenario.toml: sbatch {}", path.display()),
    }
}

/// Writes `text` as `#` comment lines.
fn notes(w: &mut String, text: &str) {
    for l in text.lines() {
        let _ = writeln!(w, "{}", if l.is_empty() { "#".to_string() } else { format!("# {l}") });
    }
}

/// Text for a `#` comment: one line, whatever the string holds.
fn comment(s: &str) -> String {
    s.chars().map(|c| if c.is_control() { ' ' } else { c }).collect()
}

fn line(words: &[String]) -> String {
    words.iter().map(|w| shell_word(w)).collect::<Vec<_>>().join(" ")
}

fn peer_names(h: &HostPlan) -> String {
    if h.peers.is_empty() {
        "nothing (more hosts than peers)".to_string()
    } else {
        h.peers.iter().map(|p| p.to_string()).collect::<Vec<_>>().join(", ")
    }
}

/// The header every script shares, after its first lines: what it starts, from which plan.
fn header(w: &mut String, p: &Plan, o: &PlanOptions, l: &LaunchOptions, launcher: &str) {
    let s = &p.scenario;
    let clock = if o.clock == ClockMode::Wall { "wall" } else { "virtual" };
    let _ = writeln!(w, "# teleswarm launch script ({launcher}), written by `teleswarm plan` (docs/launchers.md):");
    let _ = writeln!(
        w,
        "# scenario `{}` (seed {}) from {}, run `{}`, {clock} clock, {} host(s).",
        comment(&s.name),
        s.seed,
        comment(&l.source),
        o.run,
        o.hosts
    );
}

/// The credentials a host's peers need (`--secure`): the CA's certificate and their own pairs,
/// never `ca.key`.
fn credential_files(h: &HostPlan) -> Vec<String> {
    let mut files = vec!["ca.pem".to_string()];
    files.extend(h.peers.iter().flat_map(|p| [format!("{p}.pem"), format!("{p}.key")]));
    files
}

/// Waits for every peer started in the background, and exits with a failed one's status (0 when
/// all ended well). `pids` may be empty (a host with nothing to run): bash 3 has no empty arrays
/// under `set -u`, hence the `${pids[@]+...}`.
const WAIT_ALL: &str = "status=0
for pid in ${pids[@]+\"${pids[@]}\"}; do
  wait \"$pid\" || status=$?
done
exit \"$status\"
";

const SCENARIO_HERE: &str = "if [ ! -f scenario.toml ]; then
  echo \"$0: no scenario.toml in $PWD: run this beside the scenario the plan wrote (teleswarm plan ... --write-scenario scenario.toml)\" >&2
  exit 1
fi
";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::plan;

    pub(super) use crate::plan::tests::options;

    pub(super) fn launch(launcher: Launcher) -> LaunchOptions {
        LaunchOptions { launcher, remote_dir: None, source: "test".into() }
    }

    #[test]
    fn every_script_is_bash_with_errexit_and_remote_dir_is_for_ssh_only() {
        let s = teleswarm_config::default_scenario();
        let o =
            PlanOptions { addresses: (1..=3).map(|i| std::net::IpAddr::from([10, 1, 1, i])).collect(), ..options(3) };
        let p = plan(&s, &o).unwrap();
        for l in [Launcher::Shell, Launcher::Ssh] {
            let text = script(&p, &o, &launch(l)).unwrap();
            assert!(text.starts_with("#!/bin/bash\n") && text.contains("\nset -euo pipefail\n"), "{l:?}");
        }
        let shell = LaunchOptions { remote_dir: Some("x".into()), ..launch(Launcher::Shell) };
        assert!(script(&p, &o, &shell).unwrap_err().to_string().contains("--remote-dir is for --launcher ssh only"));
    }

    #[test]
    fn comments_stay_one_line_and_glob_characters_are_quoted() {
        assert_eq!(comment("a\nb\rc"), "a b c");
        // An IPv6 endpoint or scp target left bare would be a glob pattern matching `tcp/1:7447`.
        assert_eq!(shell_word("tcp/[::1]:7447"), "'tcp/[::1]:7447'");
        assert_eq!(shell_word("tcp/10.0.0.1:7447"), "tcp/10.0.0.1:7447");
        assert_eq!(shell_word("it's"), r"'it'\''s'");
    }
}
