//! `--launcher shell`: one script for every host, run on each with the host's number; a `case`
//! arm per host starts that host's commands of the plan and waits for them.

use super::{LaunchOptions, SCENARIO_HERE, WAIT_ALL, comment, credential_files, header, line, notes, peer_names};
use crate::plan::{HOST_CREDENTIALS, Plan, PlanOptions};
use std::fmt::Write;

pub(super) fn script(p: &Plan, o: &PlanOptions, l: &LaunchOptions) -> String {
    let n = p.hosts.len();
    let mut out = String::from("#!/bin/bash\n");
    let w = &mut out;
    header(w, p, o, l, "shell");
    let mut usage = format!(
        "\nRun it on every host, in the directory holding scenario.toml (the same file on every host),\n\
         with that host's number in the plan (any host order; each peer waits up to {} s for the others):\n",
        o.timeout_s
    );
    for h in &p.hosts {
        let _ = writeln!(usage, "  with {} on host {} ({}): {}", h.number, h.number, h.address, peer_names(h));
    }
    if o.addresses.is_empty() {
        usage.push_str("(The addresses are placeholders: plan again with --address, once per host.)\n");
    }
    let _ = write!(
        usage,
        "It starts that host's peers, waits for them and exits with a failed peer's status (0 when every\n\
         one ended well); Ctrl-C or SIGTERM stops them. Every peer connects to netem at {}.",
        p.netem_endpoint
    );
    notes(w, &usage);
    let _ = write!(
        w,
        "set -euo pipefail\n\n\
         if [ \"$#\" -ne 1 ]; then\n  \
           echo \"usage: $0 HOST_NUMBER   (1 to {n}: this host's number in the plan)\" >&2\n  \
           exit 2\n\
         fi\n\
         HOST_NUMBER=\"$1\"\n\
         {SCENARIO_HERE}\n\
         pids=()\n\
         stop() {{ for pid in ${{pids[@]+\"${{pids[@]}}\"}}; do kill -TERM \"$pid\" 2>/dev/null || true; done; }}\n\
         trap 'stop; exit 130' INT\n\
         trap 'stop; exit 143' TERM\n\n\
         case \"$HOST_NUMBER\" in\n"
    );
    for h in &p.hosts {
        let _ = writeln!(w, "  {})\n    # host {} ({}): {}", h.number, h.number, h.address, peer_names(h));
        if let (Some(dir), false) = (&o.secure, h.peers.is_empty()) {
            let from = comment(&dir.display().to_string());
            let _ = writeln!(w, "    # needs {HOST_CREDENTIALS}/ beside scenario.toml with, from {from}:");
            let _ = writeln!(w, "    #   {}", credential_files(h).join(" "));
        }
        for cmd in &h.commands {
            let _ = writeln!(w, "    {} &\n    pids+=(\"$!\")", line(cmd));
        }
        let _ = writeln!(w, "    ;;");
    }
    let _ = write!(
        w,
        "  *)\n    echo \"$0: no host $HOST_NUMBER in this plan: give 1 to {n}\" >&2\n    exit 2\n    ;;\nesac\n\n{WAIT_ALL}"
    );
    out
}

#[cfg(test)]
mod tests {
    use super::super::tests::{launch, options};
    use super::super::{Launcher, line, script};
    use crate::plan::plan;

    #[test]
    fn every_peer_command_is_in_its_hosts_arm_once_quoted_as_the_plan_quotes_it() {
        let s = teleswarm_config::default_scenario();
        let o = options(3);
        let p = plan(&s, &o).unwrap();
        let text = script(&p, &o, &launch(Launcher::Shell)).unwrap();
        for h in &p.hosts {
            let arm = text.split(&format!("\n  {})\n", h.number)).nth(1).unwrap().split("\n    ;;\n").next().unwrap();
            for cmd in &h.commands {
                assert_eq!(arm.matches(&format!("    {} &\n", line(cmd))).count(), 1, "{cmd:?}");
                assert_eq!(text.matches(&format!("    {} &\n", line(cmd))).count(), 1, "{cmd:?}");
            }
        }
    }
}
