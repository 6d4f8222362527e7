//! Where every process of a run listens and connects: the scenario's `network.endpoints` when it
//! spans several hosts, free loopback ports otherwise. The recorder (this supervisor) listens too
//! and every peer connects to it, so ground truth goes straight to it instead of relying on netem
//! to broker between peers.

use anyhow::{Context, Result};
use std::path::Path;
use teleswarm_config::Scenario;
use teleswarm_proto::PeerId;
use teleswarm_runner::parse_endpoint;

pub(super) struct Endpoints {
    /// `network.endpoints` is set: each peer uses its own entry (it may be on another host).
    on_hosts: bool,
    /// Where the peers, and the recorder, reach netem.
    pub netem_at: Vec<String>,
    /// Where the recorder listens.
    pub recorder: String,
    recorder_port: u16,
}

impl Endpoints {
    /// Picks the ports. Netem's free loopback port is taken before the recorder's, and its
    /// listener is held until the recorder's is picked: a port just released can be handed out
    /// again at once, and netem and the recorder on one port would fail to start.
    pub fn resolve(s: &Scenario, recorder_listen: Option<&str>) -> Result<Self> {
        let on_hosts = !s.network.endpoints.is_empty();
        let netem_hold = if on_hosts { None } else { Some(free_loopback_listener()?) };
        let netem_at = match &netem_hold {
            Some(l) => vec![format!("tcp/127.0.0.1:{}", l.local_addr()?.port())],
            None => s.netem_connect_endpoints(),
        };
        let recorder = match recorder_listen {
            Some(ep) => {
                parse_endpoint(ep).map_err(|e| anyhow::anyhow!("the recorder's endpoint: {e}"))?;
                ep.to_string()
            }
            None if on_hosts => {
                let (host, _) = parse_endpoint(&netem_at[0]).map_err(anyhow::Error::msg)?;
                let listened: Vec<u16> = s
                    .network
                    .endpoints
                    .values()
                    .flat_map(|e| &e.listen)
                    .filter_map(|ep| parse_endpoint(ep).ok().map(|(_, port)| port))
                    .collect();
                free_endpoint_on(&host, &listened).with_context(|| {
                    format!("the recorder listens on netem's address {host} unless told where (--recorder-listen)")
                })?
            }
            None => format!("tcp/127.0.0.1:{}", free_loopback_listener()?.local_addr()?.port()),
        };
        drop(netem_hold);
        let (_, recorder_port) = parse_endpoint(&recorder).map_err(anyhow::Error::msg)?;
        Ok(Endpoints { on_hosts, netem_at, recorder, recorder_port })
    }

    /// The run's name, its key prefix: unique to this supervisor and its port, so that two runs
    /// on one network never hear each other.
    pub fn run_name(&self) -> String {
        format!("run{}x{}", std::process::id(), self.recorder_port)
    }

    /// `peer`'s `--listen` and `--connect` flags. They are always passed, and override the
    /// scenario's: its own endpoints, then the recorder and the `observers`.
    pub fn peer_args(&self, s: &Scenario, peer: PeerId, observers: &[String]) -> Vec<String> {
        let (listen, mut connect) = if self.on_hosts {
            let e = s.peer_endpoints(&peer.to_string());
            (e.listen, e.connect)
        } else if peer == PeerId::Netem {
            (self.netem_at.clone(), Vec::new())
        } else {
            (Vec::new(), self.netem_at.clone())
        };
        connect.push(self.recorder.clone());
        connect.extend(observers.iter().cloned());
        let mut a = flags("--listen", &listen);
        a.extend(flags("--connect", &connect));
        a
    }
}

/// Writes the run's name, its key prefix, its envelopes' run id and the endpoints (netem's, the
/// recorder's, the observers') to `file` as JSON and, when `print`, says them on stderr: netem's
/// ports are picked at random, and an observer needs them to connect (docs/wire.md).
pub(super) fn announce(ep: &Endpoints, run: &str, observers: &[String], file: &Path, print: bool) -> Result<()> {
    let run_id = teleswarm_proto::run_id(run);
    let json = serde_json::json!({
        "run": run,
        "key_prefix": format!("teleswarm/{run}"),
        "run_id": run_id,
        "netem": ep.netem_at,
        "recorder": ep.recorder,
        "observers": observers,
    });
    std::fs::write(file, format!("{json:#}\n")).with_context(|| format!("cannot write {}", file.display()))?;
    if print {
        eprintln!(
            "zenoh: run `{run}` (keys teleswarm/{run}/..., run_id {run_id}): netem listens on {}, the recorder on {} \
             (both in endpoints.json of the run directory)",
            ep.netem_at.join(", "),
            ep.recorder
        );
    }
    Ok(())
}

fn flags(flag: &str, values: &[String]) -> Vec<String> {
    values.iter().flat_map(|v| [flag.to_string(), v.clone()]).collect()
}

/// A listener on a free loopback port: the port stays taken while it is held.
fn free_loopback_listener() -> Result<std::net::TcpListener> {
    std::net::TcpListener::bind("127.0.0.1:0").context("no free loopback port")
}

/// A free TCP port on `host` (an address of this machine), as an endpoint, other than the
/// scenario's `listened` ports: those peers may not have started yet, so their ports can look
/// free now.
fn free_endpoint_on(host: &str, listened: &[u16]) -> Result<String> {
    let ip: std::net::IpAddr = host.parse().with_context(|| format!("`{host}` is not an IP address"))?;
    let mut held = Vec::new();
    let port = loop {
        let l = std::net::TcpListener::bind((ip, 0)).with_context(|| format!("no free port on {host}"))?;
        let port = l.local_addr()?.port();
        if !listened.contains(&port) {
            break port;
        }
        // Held, so that the next bind is given another port.
        held.push(l);
    };
    Ok(if ip.is_ipv6() { format!("tcp/[{ip}]:{port}") } else { format!("tcp/{ip}:{port}") })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Netem and the recorder never share a loopback port. A port released and picked again
    /// at once comes back about once in 10,000 pairs here, so 20,000 resolutions would catch
    /// a release between the two picks most of the time.
    #[test]
    fn netem_and_the_recorder_get_distinct_loopback_ports() {
        let s = teleswarm_config::default_scenario();
        for _ in 0..20_000 {
            let ep = Endpoints::resolve(&s, None).unwrap();
            assert_ne!(ep.netem_at, vec![ep.recorder.clone()]);
        }
    }
}
