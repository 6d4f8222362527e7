//! `--launcher ssh`: run where the plan was made. First, on every host, one ssh makes the remote
//! directory and checks that the peers' program runs, and scp copies scenario.toml (embedded in the
//! script) and, with `--secure`, that host's credentials; then one ssh per host starts its peers
//! in the background with nohup and returns. Nothing starts unless every host passed the first part.

use super::{LaunchOptions, credential_files, header, line, notes, peer_names};
use crate::plan::{HOST_CREDENTIALS, HostPlan, Plan, PlanOptions, shell_word};
use anyhow::{Context, Result, bail};
use std::fmt::Write;
use std::net::IpAddr;
use std::path::{Path, PathBuf};

pub(super) fn script(p: &Plan, o: &PlanOptions, l: &LaunchOptions) -> Result<String> {
    if o.addresses.is_empty() {
        bail!(
            "--launcher ssh: give every host's address with --address, once per host ({} in all); \
             the 10.0.0.x placeholders are for reading the plan only (names go in ~/.ssh/config)",
            o.hosts
        );
    }
    let dir = l.remote_dir.clone().unwrap_or_else(|| format!("teleswarm-{}", o.run));
    check_remote_dir(&dir)?;
    let credentials = match &o.secure {
        Some(d) => {
            Some(std::path::absolute(d).with_context(|| format!("--secure: cannot make `{}` absolute", d.display()))?)
        }
        None => None,
    };
    let toml = p.scenario.to_toml();
    let toml = if toml.ends_with('\n') { toml } else { toml + "\n" };
    let eof = delimiter(&toml);
    let active: Vec<&HostPlan> = p.hosts.iter().filter(|h| !h.peers.is_empty()).collect();

    let mut out = String::from("#!/bin/bash\n");
    let w = &mut out;
    header(w, p, o, l, "ssh");
    let mut usage = format!(
        "\nRun it here, where the plan was made: it needs bash, ssh and scp, and a key-based login to every\n\
         host (a name or user per address goes in ~/.ssh/config). Every host needs `teleswarm` on the PATH\n\
         that ssh commands get, and a POSIX login shell.\n\
         1. On every host it makes the directory {dir} (relative to the remote home unless absolute),\n   \
            copies scenario.toml (below) there{} and checks that teleswarm\n   \
            runs; nothing starts unless every host passes.\n\
         2. On every host it starts the host's peers in the background with nohup, each logging to\n   \
            {dir}/logs/<peer>.log (its pid in <peer>.pid) and writing {dir}/trace/; then ssh returns.\n\
         The script exits once every peer is started; the peers run on without it or the ssh connection,\n\
         each waiting up to {} s for the others. Every peer connects to netem at {}.\n",
        if credentials.is_some() { ", with that host's credentials only," } else { "" },
        o.timeout_s,
        p.netem_endpoint
    );
    for h in &p.hosts {
        let _ = writeln!(usage, "  host {} ({}): {}", h.number, h.address, peer_names(h));
    }
    notes(w, &usage);
    let _ = write!(
        w,
        "set -euo pipefail\n\n\
         tmp=\"$(mktemp -d)\"\n\
         trap 'rm -rf \"$tmp\"' EXIT\n\
         # The scenario every host runs: the plan's, with netem's endpoint in network.endpoints.\n\
         cat > \"$tmp/scenario.toml\" <<'{eof}'\n{toml}{eof}\n\n\
         # 1. Copy, and check, on every host.\n"
    );
    for h in &active {
        prepare(w, h, &dir, credentials.as_deref());
    }
    let _ = writeln!(w, "\n# 2. Start every host's peers.");
    for h in &active {
        start(w, h, &dir);
    }
    let done = format!(
        "every peer started; netem listens at {}; each host logs to {dir}/logs/ and writes {dir}/trace/",
        p.netem_endpoint
    );
    let _ = writeln!(w, "\necho {} >&2", shell_word(&done));
    Ok(out)
}

/// Host `h`'s first part: make the directory, check the programs run there, copy the files.
fn prepare(w: &mut String, h: &HostPlan, dir: &str, credentials: Option<&Path>) {
    let addr = h.address.to_string();
    let mut remote = match credentials {
        Some(_) => {
            let creds = shell_word(&format!("{dir}/{HOST_CREDENTIALS}"));
            format!("mkdir -p {creds} && chmod 700 {creds} || exit 1")
        }
        None => format!("mkdir -p {} || exit 1", shell_word(dir)),
    };
    let mut programs: Vec<&str> = h.commands.iter().filter_map(|c| c.first().map(String::as_str)).collect();
    programs.sort_unstable();
    programs.dedup();
    for prog in programs {
        let missing = format!("{addr}: no {prog} on the PATH of commands run by ssh");
        let _ = write!(
            remote,
            "; command -v {} >/dev/null || {{ echo {} >&2; exit 1; }}",
            shell_word(prog),
            shell_word(&missing)
        );
    }
    let _ = writeln!(w, "# host {} ({}): {}", h.number, h.address, peer_names(h));
    let _ = writeln!(w, "ssh {} {}", shell_word(&addr), shell_word(&remote));
    let scenario = scp_target(h.address, &format!("{dir}/scenario.toml"));
    let _ = writeln!(w, "scp \"$tmp/scenario.toml\" {}", shell_word(&scenario));
    if let Some(cdir) = credentials {
        let files: Vec<String> = credential_files(h)
            .iter()
            .map(|f| shell_word(&PathBuf::from(cdir).join(f).display().to_string()))
            .collect();
        let to = scp_target(h.address, &format!("{dir}/{HOST_CREDENTIALS}/"));
        let _ = writeln!(w, "scp {} {}", files.join(" "), shell_word(&to));
    }
}

/// Host `h`'s second part: one ssh that starts each of its peers with nohup, in the background,
/// its output to logs/<peer>.log and its pid to logs/<peer>.pid, so that ssh returns at once.
fn start(w: &mut String, h: &HostPlan, dir: &str) {
    let addr = h.address.to_string();
    let mut remote = format!("cd {} || exit 1; mkdir -p logs || exit 1", shell_word(dir));
    for (peer, cmd) in h.peers.iter().zip(&h.commands) {
        let _ = write!(remote, "; nohup {} > logs/{peer}.log 2>&1 < /dev/null & echo $! > logs/{peer}.pid", line(cmd));
    }
    let started = format!("host {} ({addr}): started {}", h.number, peer_names(h));
    let _ = writeln!(w, "# host {} ({}): {}", h.number, h.address, peer_names(h));
    let _ = writeln!(w, "ssh {} {}", shell_word(&addr), shell_word(&remote));
    let _ = writeln!(w, "echo {} >&2", shell_word(&started));
}

/// A remote directory that scp (either protocol) and any login shell take as it is: relative to
/// the remote home, or absolute; letters, digits, `.`, `_`, `-` and `/` only, not starting with `-`.
fn check_remote_dir(d: &str) -> Result<()> {
    let ok = !d.is_empty()
        && !d.starts_with('-')
        && d.chars().all(|c| c.is_ascii_alphanumeric() || "._-/".contains(c))
        && d.split('/').all(|part| part != "..");
    if !ok {
        bail!(
            "--remote-dir {d:?}: give a path relative to the remote home or absolute, made of letters, digits, \
             `.`, `_`, `-` and `/` (no `..`, not starting with `-`)"
        );
    }
    Ok(())
}

/// `host:path` for scp: an IPv6 address in brackets.
fn scp_target(address: IpAddr, path: &str) -> String {
    match address {
        IpAddr::V4(a) => format!("{a}:{path}"),
        IpAddr::V6(a) => format!("[{a}]:{path}"),
    }
}

/// A here-document delimiter that is no line of `text`.
fn delimiter(text: &str) -> String {
    let mut d = "TELESWARM_SCENARIO".to_string();
    while text.lines().any(|l| l == d) {
        d.push('_');
    }
    d
}

#[cfg(test)]
mod tests {
    use super::super::tests::{launch, options};
    use super::super::{LaunchOptions, Launcher, script};
    use super::*;
    use crate::plan::plan;

    #[test]
    fn ssh_needs_addresses_and_a_plain_remote_dir() {
        let s = teleswarm_config::default_scenario();
        let o = options(2);
        let p = plan(&s, &o).unwrap();
        let err = script(&p, &o, &launch(Launcher::Ssh)).unwrap_err().to_string();
        assert!(err.contains("--address"), "{err}");
        let o = PlanOptions { addresses: vec!["10.1.1.1".parse().unwrap(), "::1".parse().unwrap()], ..o };
        let p = plan(&s, &o).unwrap();
        for bad in ["", "-x", "a b", "../up", "~/x", "a;b", "$HOME"] {
            let l = LaunchOptions { remote_dir: Some(bad.into()), ..launch(Launcher::Ssh) };
            assert!(script(&p, &o, &l).is_err(), "{bad:?}");
        }
        let l = LaunchOptions { remote_dir: Some("/scratch/me/run-1".into()), ..launch(Launcher::Ssh) };
        let text = script(&p, &o, &l).unwrap();
        assert!(text.contains("scp \"$tmp/scenario.toml\" '[::1]:/scratch/me/run-1/scenario.toml'\n"), "{text}");
        assert!(text.contains("\nssh ::1 'cd /scratch/me/run-1 || exit 1; "), "{text}");
    }

    #[test]
    fn the_embedded_scenario_is_the_plans_and_its_delimiter_no_line_of_it() {
        assert_eq!(delimiter("a = 1\n"), "TELESWARM_SCENARIO");
        assert_eq!(delimiter("x = '''\nTELESWARM_SCENARIO\n'''\n"), "TELESWARM_SCENARIO_");
        let s = teleswarm_config::default_scenario();
        let o = PlanOptions { addresses: vec!["10.1.1.1".parse().unwrap()], ..options(1) };
        let p = plan(&s, &o).unwrap();
        let text = script(&p, &o, &launch(Launcher::Ssh)).unwrap();
        let embedded = text.split("<<'TELESWARM_SCENARIO'\n").nth(1).unwrap().split("\nTELESWARM_SCENARIO\n").next();
        assert_eq!(format!("{}\n", embedded.unwrap()), p.scenario.to_toml());
    }
}
