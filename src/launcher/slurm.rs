//! `--launcher slurm`: a batch script for sbatch. Node i of the allocation (`scontrol show
//! hostnames`) is host i of the plan; each peer is one `srun` step of one task on its node. The
//! nodes' addresses are known only when the job runs, so netem's endpoint is the one word of the
//! plan's commands this script changes: netem listens on every interface, and the other peers
//! connect to the first node by name (or `$TELESWARM_NETEM_ADDRESS`).

use super::{LaunchOptions, SCENARIO_HERE, WAIT_ALL, comment, header, notes, peer_names};
use crate::plan::{HOST_CREDENTIALS, Plan, PlanOptions, shell_word};
use anyhow::{Result, bail};
use std::fmt::Write;

pub(super) fn script(p: &Plan, o: &PlanOptions, l: &LaunchOptions) -> Result<String> {
    if !o.addresses.is_empty() {
        bail!(
            "--launcher slurm: --address has no meaning here: the nodes are the allocation's, known when the job \
             runs (netem listens on the first node, the others connect to it by name)"
        );
    }
    let peers: usize = p.hosts.iter().map(|h| h.peers.len()).sum();
    if let Some(idle) = p.hosts.iter().find(|h| h.peers.is_empty()) {
        bail!(
            "--launcher slurm: {} hosts for {peers} peers would leave node {} and on idle: give --hosts {} at most",
            o.hosts,
            idle.number,
            idle.number - 1
        );
    }
    let n = p.hosts.len();
    let listen = format!("tcp/0.0.0.0:{}", o.port);
    let connect = format!("\"tcp/${{NETEM_ADDRESS}}:{}\"", o.port);
    // The recorder is a step of the job too, on the first node beside netem, one port up.
    let recorder_port = u32::from(o.port) + 1;
    let to_recorder = format!("\"tcp/${{NETEM_ADDRESS}}:{recorder_port}\"");

    let mut out = format!(
        "#!/bin/bash\n#SBATCH --job-name=teleswarm-{}\n#SBATCH --nodes={n}\n#SBATCH --ntasks={}\n",
        o.run,
        peers + 1
    );
    let w = &mut out;
    header(w, p, o, l, "slurm");
    let mut usage = String::from(
        "Add your cluster's #SBATCH lines (partition, account, time limit) next to those above.\n\n\
         Submit it from the directory holding scenario.toml, on a filesystem every node sees (the peers\n\
         run there and write trace/ and logs/ there) with `sbatch` and this file. Every node needs\n\
         `teleswarm` on its PATH. Node i of the allocation (scontrol show hostnames) is host i of the plan:\n",
    );
    for h in &p.hosts {
        let _ = writeln!(usage, "  node {}: {}", h.number, peer_names(h));
    }
    let _ = write!(
        usage,
        "Netem listens on {listen}; every other peer connects to the first node by its name, or to\n\
         $TELESWARM_NETEM_ADDRESS when set (an address or name of the first node the others reach).\n\
         Each peer is one srun step of one task (--overlap: the steps share the nodes; Slurm 20.11 or\n\
         later), logging to logs/<peer>.log; so is `teleswarm record` on the first node (logs/record.log),\n\
         which writes the run directory. The job ends when every step has, with a failed one's status."
    );
    if let Some(dir) = &o.secure {
        let _ = write!(
            usage,
            "\nmtls: {HOST_CREDENTIALS}/ beside scenario.toml holds the files of {} the peers need: ca.pem and\n\
             each peer's <peer>.pem and <peer>.key (never ca.key).",
            comment(&dir.display().to_string())
        );
    }
    notes(w, &usage);
    let _ = write!(
        w,
        "set -euo pipefail\n\n\
         : \"${{SLURM_JOB_NODELIST:?is not set: submit this script with sbatch}}\"\n\
         nodes=\"$(scontrol show hostnames \"$SLURM_JOB_NODELIST\")\"\n\
         mapfile -t NODES <<< \"$nodes\"\n\
         if [ \"${{#NODES[@]}}\" -lt {n} ]; then\n  \
           echo \"$0: the plan is for {n} nodes; the allocation has ${{#NODES[@]}} ($SLURM_JOB_NODELIST)\" >&2\n  \
           exit 1\n\
         fi\n\
         NETEM_ADDRESS=\"${{TELESWARM_NETEM_ADDRESS:-${{NODES[0]}}}}\"\n\
         {SCENARIO_HERE}\
         mkdir -p logs\n\
         echo \"netem on ${{NODES[0]}}: the peers connect to tcp/$NETEM_ADDRESS:{}\"\n\n\
         pids=()\n",
        o.port
    );
    for h in &p.hosts {
        let _ = writeln!(w, "# node {}: {}", h.number, peer_names(h));
        for (peer, cmd) in h.peers.iter().zip(&h.commands) {
            // netem's endpoint: listened on after `--listen`, connected to anywhere else.
            let words: Vec<String> = cmd
                .iter()
                .enumerate()
                .map(|(i, word)| match (word == &p.netem_endpoint, i > 0 && cmd[i - 1] == "--listen") {
                    _ if word == &p.recorder_endpoint => to_recorder.clone(),
                    (false, _) => shell_word(word),
                    (true, true) => listen.clone(),
                    (true, false) => connect.clone(),
                })
                .collect();
            let node = h.number - 1;
            let _ = writeln!(
                w,
                "srun --nodes=1 --ntasks=1 --nodelist=\"${{NODES[{node}]}}\" --overlap --output=logs/{peer}.log {} &\n\
                 pids+=(\"$!\")",
                words.join(" ")
            );
        }
    }
    let clock = if o.clock == teleswarm_runner::ClockMode::Wall { " --clock wall" } else { "" };
    let _ = writeln!(
        w,
        "# node 1: the recorder, which writes runs/{}/\n\
         srun --nodes=1 --ntasks=1 --nodelist=\"${{NODES[0]}}\" --overlap --output=logs/record.log \
         teleswarm record scenario.toml --connect {connect} --listen tcp/0.0.0.0:{recorder_port} --run {}{clock} \
         --timeout-s {} &\n\
         pids+=(\"$!\")",
        shell_word(&p.scenario.name),
        shell_word(&o.run),
        o.timeout_s
    );
    let _ = write!(w, "\n{WAIT_ALL}");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::tests::{launch, options};
    use super::super::{Launcher, script};
    use crate::plan::{PlanOptions, plan};

    #[test]
    fn slurm_changes_netems_endpoint_and_nothing_else() {
        let s = teleswarm_config::default_scenario();
        let o = options(4);
        let p = plan(&s, &o).unwrap();
        let text = script(&p, &o, &launch(Launcher::Slurm)).unwrap();
        assert!(!text.contains("10.0.0."), "a placeholder address is left:\n{text}");
        assert_eq!(text.matches("--listen tcp/0.0.0.0:7447").count(), 1);
        assert_eq!(text.matches("--connect \"tcp/${NETEM_ADDRESS}:7447\"").count(), 7, "6 peers and the recorder");
        assert_eq!(text.matches("--connect \"tcp/${NETEM_ADDRESS}:7448\"").count(), 7, "every peer to the recorder");
        assert_eq!(text.matches(" teleswarm record scenario.toml ").count(), 1);
        assert!(text.contains("#SBATCH --nodes=4\n#SBATCH --ntasks=8\n"));
        // Every other word of every command is the plan's.
        for h in &p.hosts {
            for cmd in &h.commands {
                let kept: Vec<&str> = cmd
                    .iter()
                    .map(String::as_str)
                    .filter(|w| *w != p.netem_endpoint && *w != p.recorder_endpoint)
                    .collect();
                let start = format!("{} ", kept[..4].join(" "));
                let peer_line = text.lines().find(|l| l.contains(&start)).unwrap();
                assert!(kept.iter().all(|w| peer_line.contains(w)), "{peer_line}");
            }
        }
        // Addresses, and hosts that would idle, are refused.
        let with_addresses =
            PlanOptions { addresses: (1..=4).map(|i| std::net::IpAddr::from([10, 1, 1, i])).collect(), ..o };
        let p2 = plan(&s, &with_addresses).unwrap();
        assert!(script(&p2, &with_addresses, &launch(Launcher::Slurm)).is_err());
        let o9 = options(9);
        let err = script(&plan(&s, &o9).unwrap(), &o9, &launch(Launcher::Slurm)).unwrap_err().to_string();
        assert!(err.contains("node 7 and on idle") && err.contains("--hosts 6"), "{err}");
    }
}
