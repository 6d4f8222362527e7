//! `teleswarm plan SCENARIO --hosts N`: the commands that start a run across N hosts.
//!
//! Assignment: netem (and the virtual clock) on host 1, listening; the operator and the leader on
//! host 2, so that the tightest loop of the teleoperation shares a host; the followers dealt in id
//! order over hosts 3..=N. With two hosts every UAV is on host 2; with one, everything is on host 1.
//! Every peer connects to netem at host 1's address, and nothing else is needed. Each peer writes
//! its files where it runs and hands them over to `teleswarm record` (`--hand-over`), which
//! netem waits for (`--await-recorder`) and which writes the run directory.

use anyhow::{Result, bail};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::net::IpAddr;
use std::path::PathBuf;
use teleswarm_config::{PeerEndpoints, Scenario, Security, SecurityMode};
use teleswarm_proto::PeerId;
use teleswarm_runner::ClockMode;

#[derive(Clone, Debug)]
pub struct PlanOptions {
    pub hosts: usize,
    /// One per host, in host order; empty: 10.0.0.1, 10.0.0.2, ...
    pub addresses: Vec<IpAddr>,
    pub port: u16,
    /// Where `teleswarm record` listens (on `port + 1`); `None`: host 1's address.
    pub recorder_address: Option<IpAddr>,
    pub run: String,
    pub clock: ClockMode,
    /// Seconds a peer waits for the others (they are started by hand, one host after another).
    pub timeout_s: f64,
    /// `--secure DIR`: the run is `mtls`, with the credentials written to DIR (credentials.rs).
    pub secure: Option<PathBuf>,
}

/// Where each host keeps its credentials, beside its scenario.toml.
pub const HOST_CREDENTIALS: &str = "credentials";

#[derive(Clone, Debug, PartialEq)]
pub struct HostPlan {
    pub number: usize,
    pub address: IpAddr,
    pub peers: Vec<PeerId>,
    /// One argv per peer, program first.
    pub commands: Vec<Vec<String>>,
}

#[derive(Clone, Debug)]
pub struct Plan {
    pub hosts: Vec<HostPlan>,
    pub netem_endpoint: String,
    /// Where `teleswarm record` listens; every peer connects to it too.
    pub recorder_endpoint: String,
    /// The scenario with `network.endpoints` filled in: what `scenario.toml` must hold on every host.
    pub scenario: Scenario,
}

fn endpoint(ip: IpAddr, port: u16) -> String {
    match ip {
        IpAddr::V4(v4) => format!("tcp/{v4}:{port}"),
        IpAddr::V6(v6) => format!("tcp/[{v6}]:{port}"),
    }
}

/// The run name `plan` and `record` use when none is given: the scenario's name, with every
/// character a key chunk cannot hold replaced by `_`.
pub fn default_run_name(s: &Scenario) -> String {
    s.name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// Which host (1-based) runs `peer`.
pub fn host_of(s: &Scenario, hosts: usize, peer: PeerId) -> usize {
    let leader = PeerId::Uav(s.formation.leader);
    match (hosts, peer) {
        (1, _) | (_, PeerId::Netem) => 1,
        (2, _) => 2,
        (_, PeerId::Operator) => 2,
        (_, p) if p == leader => 2,
        (n, PeerId::Uav(id)) => {
            let followers: Vec<u16> = s.uav_ids().into_iter().filter(|&i| PeerId::Uav(i) != leader).collect();
            let k = followers.iter().position(|&i| i == id).unwrap_or(0);
            3 + k % (n - 2)
        }
    }
}

pub fn plan(s: &Scenario, o: &PlanOptions) -> Result<Plan> {
    if o.hosts == 0 {
        bail!("--hosts must be at least 1");
    }
    let addresses: Vec<IpAddr> = if o.addresses.is_empty() {
        (1..=o.hosts).map(|i| IpAddr::from([10, 0, 0, i.min(254) as u8])).collect()
    } else if o.addresses.len() == o.hosts {
        o.addresses.clone()
    } else {
        bail!("--address: give one per host, {} in all (got {})", o.hosts, o.addresses.len());
    };
    if o.hosts > 254 && o.addresses.is_empty() {
        bail!("more than 254 hosts: give their addresses with --address");
    }
    let netem_endpoint = endpoint(addresses[0], o.port);
    let Some(recorder_port) = o.port.checked_add(1) else {
        bail!("--port {}: the recorder listens on the next port, so give one below 65535", o.port);
    };
    let recorder_endpoint = endpoint(o.recorder_address.unwrap_or(addresses[0]), recorder_port);
    let clock = match o.clock {
        ClockMode::Virtual => "virtual",
        ClockMode::Wall => "wall",
    };
    let common = |cmd: &mut Vec<String>| {
        for a in ["--scenario", "scenario.toml", "--run", &o.run, "--clock", clock, "--trace-dir", "trace"] {
            cmd.push(a.to_string());
        }
        cmd.extend(["--timeout-s".to_string(), format!("{}", o.timeout_s)]);
    };
    let peers: Vec<PeerId> =
        [PeerId::Netem, PeerId::Operator].into_iter().chain(s.uav_ids().into_iter().map(PeerId::Uav)).collect();
    let mut hosts: Vec<HostPlan> = addresses
        .iter()
        .enumerate()
        .map(|(i, &address)| HostPlan { number: i + 1, address, peers: Vec::new(), commands: Vec::new() })
        .collect();
    for p in peers {
        let mut cmd = vec!["teleswarm".to_string()];
        match p {
            PeerId::Netem => cmd.push("netem".into()),
            PeerId::Operator => cmd.push("operator".into()),
            PeerId::Uav(id) => cmd.extend(["agent".into(), "--id".into(), id.to_string()]),
        }
        common(&mut cmd);
        let host = host_of(s, o.hosts, p);
        match p {
            PeerId::Netem => cmd
                .extend(["--listen", &netem_endpoint, "--report", "netem.json", "--await-recorder"].map(String::from)),
            _ => {
                cmd.extend(["--connect".into(), netem_endpoint.clone()]);
                for (flag, ext) in [("--report", "json"), ("--obs-log", "obs"), ("--events-log", "events")] {
                    cmd.extend([flag.to_string(), format!("logs/{p}.{ext}")]);
                }
            }
        }
        // Every peer hands its files over to `teleswarm record`, which names a lost one's host. It
        // connects to the recorder directly: the recorder sees a lost peer's token go at once,
        // not through netem, which may stop first.
        cmd.extend(["--connect".into(), recorder_endpoint.clone()]);
        cmd.extend(["--hand-over".into(), "--host-label".into(), format!("host{host}")]);
        let h = &mut hosts[host - 1];
        h.peers.push(p);
        h.commands.push(cmd);
    }
    let mut scenario = s.clone();
    scenario.network.endpoints = BTreeMap::from([(
        "netem".to_string(),
        PeerEndpoints { listen: vec![netem_endpoint.clone()], connect: Vec::new() },
    )]);
    if o.secure.is_some() {
        scenario.security = Security { mode: SecurityMode::Mtls, credentials: Some(HOST_CREDENTIALS.into()) };
    }
    Ok(Plan { hosts, netem_endpoint, recorder_endpoint, scenario })
}

/// A shell word: quoted only when it needs to be (`[` and `]` do: they are glob characters).
pub fn shell_word(w: &str) -> String {
    if !w.is_empty() && w.chars().all(|c| c.is_ascii_alphanumeric() || "-_./:=@".contains(c)) {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', r"'\''"))
    }
}

/// The plan as text to copy and paste, section by section.
pub fn render(p: &Plan, o: &PlanOptions, source: &str, scenario_cmd: &str) -> String {
    let s = &p.scenario;
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(
        w,
        "# teleswarm plan: scenario `{}` (seed {}) from {source} on {} host(s), {} clock, run `{}`",
        s.name,
        s.seed,
        o.hosts,
        if o.clock == ClockMode::Wall { "wall" } else { "virtual" },
        o.run
    );
    if o.addresses.is_empty() {
        let _ = writeln!(w, "# Addresses are placeholders (10.0.0.1, ...): give yours with --address, once per host.");
    }
    let _ = writeln!(w, "# Every peer connects to netem at {}; netem must be reachable there.", p.netem_endpoint);
    if o.clock == ClockMode::Wall {
        let _ = writeln!(
            w,
            "# Wall clock: the hosts' clocks must agree (NTP/PTP); netem announces time 0 as a UNIX instant."
        );
    }
    let _ = writeln!(w, "#");
    let _ = writeln!(
        w,
        "# 0. On this machine, write the resolved scenario (with these endpoints) and copy it to every host:"
    );
    let _ = writeln!(w, "#      {scenario_cmd}");
    let _ = writeln!(
        w,
        "#    then, on each host, in the directory holding scenario.toml, start its peers (any host order;"
    );
    let _ = writeln!(w, "#    each peer waits up to {} s for the others):", o.timeout_s);
    for h in &p.hosts {
        let names: Vec<String> = h.peers.iter().map(|p| p.to_string()).collect();
        let _ = writeln!(w);
        let _ = writeln!(
            w,
            "## host {} ({}): {}",
            h.number,
            h.address,
            if names.is_empty() { "nothing (more hosts than peers)".to_string() } else { names.join(", ") }
        );
        if let (Some(dir), false) = (&o.secure, h.peers.is_empty()) {
            let mut files = vec!["ca.pem".to_string()];
            files.extend(h.peers.iter().flat_map(|p| [format!("{p}.pem"), format!("{p}.key")]));
            let _ = writeln!(w, "# {HOST_CREDENTIALS}/ beside scenario.toml holds these files of {}:", dir.display());
            let _ = writeln!(w, "#   {}", files.join(" "));
        }
        let n = h.commands.len();
        for cmd in &h.commands {
            let line: Vec<String> = cmd.iter().map(|a| shell_word(a)).collect();
            let _ = writeln!(w, "{}{}", line.join(" "), if n > 1 { " &" } else { "" });
        }
        if n > 1 {
            let _ = writeln!(w, "wait");
        }
    }
    let _ = writeln!(w);
    let _ = writeln!(w, "# Netem starts the clock once every peer and the recorder are there. Record the run on the");
    let _ = writeln!(
        w,
        "# machine at {} (--recorder-address), in a directory holding the same scenario.toml:",
        p.recorder_endpoint
    );
    let clock_flag = if o.clock == ClockMode::Wall { " --clock wall" } else { "" };
    let _ = writeln!(
        w,
        "#   teleswarm record scenario.toml --connect {} --listen {} --run {}{clock_flag} --timeout-s {}",
        p.netem_endpoint,
        p.recorder_endpoint,
        shell_word(&o.run),
        o.timeout_s
    );
    let _ = writeln!(
        w,
        "# It collects every peer's files over Zenoh and writes runs/{}/ as `teleswarm run` does; each host",
        s.name
    );
    let _ = writeln!(w, "# also keeps its own: trace/<peer>.csv and logs/ (host 1: netem.json).");
    let _ = writeln!(
        w,
        "# To watch the run live, subscribe to teleswarm/{}/obs/* through {} (docs/wire.md).",
        o.run, p.netem_endpoint
    );
    if let Some(dir) = &o.secure {
        let _ = writeln!(
            w,
            "# The run is mtls: the recorder's credentials/ beside its scenario.toml holds {0}/ca.pem,\n\
             # recorder.pem and recorder.key; an observer connects with tls/ and {0}/ca.pem, observer.pem, observer.key;\n\
             # keep {0}/ca.key (it signs certificates) off the run's hosts.",
            dir.display()
        );
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use clap::Parser;
    use teleswarm_runner::PeerProcessArgs;

    #[derive(Parser)]
    struct Peer {
        #[command(subcommand)]
        role: Role,
    }

    #[derive(clap::Subcommand)]
    enum Role {
        Netem {
            #[command(flatten)]
            peer: PeerProcessArgs,
        },
        Operator {
            #[command(flatten)]
            peer: PeerProcessArgs,
        },
        Agent {
            #[arg(long)]
            id: u16,
            #[command(flatten)]
            peer: PeerProcessArgs,
        },
    }

    /// The plan options tests build from: the defaults of `teleswarm plan`.
    pub(crate) fn options(hosts: usize) -> PlanOptions {
        PlanOptions {
            hosts,
            addresses: Vec::new(),
            port: 7447,
            run: "paper".into(),
            clock: ClockMode::Virtual,
            timeout_s: 600.0,
            secure: None,
            recorder_address: None,
        }
    }

    #[test]
    fn netem_first_then_operator_and_leader_then_the_followers() {
        let s = teleswarm_config::default_scenario();
        let p = plan(&s, &options(4)).unwrap();
        let peers: Vec<Vec<String>> = p.hosts.iter().map(|h| h.peers.iter().map(|p| p.to_string()).collect()).collect();
        assert_eq!(peers, [vec!["netem"], vec!["operator", "uav1"], vec!["uav2", "uav4"], vec!["uav3", "uav5"]]);
        let one = plan(&s, &options(1)).unwrap();
        assert_eq!(one.hosts[0].peers.len(), 7);
        let two = plan(&s, &options(2)).unwrap();
        assert_eq!(two.hosts.iter().map(|h| h.peers.len()).collect::<Vec<_>>(), [1, 6]);
        assert!(plan(&s, &PlanOptions { addresses: vec!["10.1.1.1".parse().unwrap()], ..options(2) }).is_err());
    }

    #[test]
    fn every_command_is_a_valid_peer_command_line_and_agrees_with_the_scenario() {
        let s = teleswarm_config::default_scenario();
        let p = plan(&s, &options(3)).unwrap();
        // The scenario written for the hosts is valid and gives every peer the same endpoints.
        let resolved =
            teleswarm_config::load_str(&p.scenario.to_toml(), "plan.toml", std::path::Path::new(".")).unwrap();
        assert_eq!(resolved.peer_endpoints("netem").listen, ["tcp/10.0.0.1:7447"]);
        let mut seen = Vec::new();
        for h in &p.hosts {
            for cmd in &h.commands {
                let parsed = Peer::try_parse_from(cmd).unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
                let (name, args) = match parsed.role {
                    Role::Netem { peer } => ("netem".to_string(), peer),
                    Role::Operator { peer } => ("operator".to_string(), peer),
                    Role::Agent { id, peer } => (format!("uav{id}"), peer),
                };
                let from_file = resolved.zenoh_endpoints(&name);
                assert_eq!(args.endpoints_over(from_file.clone()).listen, from_file.listen, "{name}");
                // The scenario's, and the recorder's.
                let mut connect = from_file.connect.clone();
                connect.push(p.recorder_endpoint.clone());
                assert_eq!(args.endpoints_over(from_file.clone()).connect, connect, "{name}");
                assert!(args.hand_over, "{name} hands over");
                assert_eq!(args.run, "paper");
                seen.push(name);
            }
        }
        seen.sort();
        assert_eq!(seen, ["netem", "operator", "uav1", "uav2", "uav3", "uav4", "uav5"]);
    }
}
