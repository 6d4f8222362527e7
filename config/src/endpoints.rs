//! Where each peer is reached: the optional `[network.endpoints.<peer>]` tables, for runs across
//! several hosts (DESIGN.md, "One behaviour, three drivers").
//!
//! ```toml
//! [network.endpoints.netem]
//! listen = ["tcp/10.0.0.1:7447"]
//! [network.endpoints.operator]
//! connect = ["tcp/10.0.0.1:7447"]
//! ```
//!
//! A peer process (`teleswarm agent|operator|netem`, `teleswarm-*`) takes its endpoints from here
//! unless `--listen`/`--connect` are given (each replaces its list). A peer that is not named, or
//! names no `connect`, connects to netem's `listen` endpoints. Without the section, `teleswarm run`
//! puts every peer on loopback as before.

use crate::Scenario;
use serde::{Deserialize, Serialize};
use teleswarm_proto::driver::{ZenohEndpoints, parse_endpoint};

/// One peer's Zenoh endpoints.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeerEndpoints {
    /// Where this peer listens, e.g. `tcp/10.0.0.1:7447` (or `tcp/0.0.0.0:7447`: every address).
    #[serde(default)]
    pub listen: Vec<String>,
    /// Where this peer connects, e.g. `tcp/10.0.0.1:7447`.
    #[serde(default)]
    pub connect: Vec<String>,
}

impl Scenario {
    /// The endpoints of `peer` (`netem`, `operator`, `uav<N>`) from the scenario: its own lists;
    /// a peer other than netem without `connect` connects to netem's `listen` endpoints
    /// (with an unspecified address, `0.0.0.0` or `::`, read as loopback: only right on netem's host).
    /// Empty lists when the scenario names no endpoints.
    pub fn peer_endpoints(&self, peer: &str) -> PeerEndpoints {
        let table = &self.network.endpoints;
        let mut e = table.get(peer).cloned().unwrap_or_default();
        if peer != "netem" && e.connect.is_empty() {
            e.connect = self.netem_connect_endpoints();
        }
        e
    }

    /// [`Self::peer_endpoints`] as the Zenoh driver takes them (multicast scouting off).
    pub fn zenoh_endpoints(&self, peer: &str) -> ZenohEndpoints {
        let e = self.peer_endpoints(peer);
        ZenohEndpoints { listen: e.listen, connect: e.connect, multicast_scouting: false }
    }

    /// Netem's `listen` endpoints as another peer connects to them.
    pub fn netem_connect_endpoints(&self) -> Vec<String> {
        let listen = self.network.endpoints.get("netem").map(|e| e.listen.clone()).unwrap_or_default();
        listen
            .into_iter()
            .map(|ep| match parse_endpoint(&ep) {
                Ok((host, port)) if host == "0.0.0.0" => format!("tcp/127.0.0.1:{port}"),
                Ok((host, port)) if host == "::" => format!("tcp/[::1]:{port}"),
                _ => ep,
            })
            .collect()
    }
}

/// Validation: every peer named exists, every endpoint parses, netem listens somewhere if any
/// endpoint is named, and no two peers listen on the same endpoint.
pub(crate) fn validate(s: &Scenario) -> Result<(), (String, String)> {
    let table = &s.network.endpoints;
    if table.is_empty() {
        return Ok(());
    }
    let ids = s.uav_ids();
    let mut listening: Vec<(&str, &str)> = Vec::new();
    for (peer, e) in table {
        let key = format!("network.endpoints.{peer}");
        let known = peer == "netem" || peer == "operator" || ids.iter().any(|id| format!("uav{id}") == *peer);
        if !known {
            return Err((
                key,
                format!("`{peer}` is not a peer: expected `netem`, `operator` or `uav1`..`uav{}`", ids.len()),
            ));
        }
        for (field, list) in [("listen", &e.listen), ("connect", &e.connect)] {
            for (i, ep) in list.iter().enumerate() {
                parse_endpoint(ep).map_err(|problem| (format!("{key}.{field}[{i}]"), problem))?;
            }
        }
        for ep in &e.listen {
            if let Some((other, _)) = listening.iter().find(|(_, l)| l == ep) {
                return Err((format!("{key}.listen"), format!("`{ep}` is also where `{other}` listens")));
            }
            listening.push((peer, ep));
        }
    }
    if table.get("netem").is_none_or(|e| e.listen.is_empty()) {
        return Err((
            "network.endpoints.netem.listen".into(),
            "must name at least one endpoint (like tcp/10.0.0.1:7447) when `network.endpoints` is given: \
             every peer connects to netem"
                .into(),
        ));
    }
    Ok(())
}
