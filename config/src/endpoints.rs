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

/// A peer's Zenoh endpoints as the runner opens its session with them (teleswarm-runner's
/// `open_session`): plain data, so that the scenario names them without linking Zenoh.
#[derive(Clone, Debug, Default)]
pub struct ZenohEndpoints {
    /// e.g. `tcp/127.0.0.1:7447`
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// Multicast scouting finds peers on the LAN by itself; off unless asked for.
    pub multicast_scouting: bool,
    /// In `mtls` mode, who this session is and its credentials: every endpoint is then opened as
    /// `tls/` at the same address, and the run's access control is enforced.
    pub tls: Option<crate::TlsIdentity>,
}

/// The form every Zenoh endpoint takes (zenoh's own message, without its source location).
const ENDPOINT_FORM: &str = "Endpoints must be of the form <protocol>/<address>[?<metadata>][#<config>]";
const ENDPOINT_PARAMS: &str =
    "Endpoint metadata and config must contain at least one valid parameter with a non-empty key";

/// Zenoh's own check of an endpoint string (`zenoh::config::EndPoint`'s parser, 1.10), without
/// Zenoh: `<protocol>/<address>[?<metadata>][#<config>]`, protocol and the rest non-empty, metadata
/// after the `/`, config after the metadata, each a non-empty `k=v;...` list with non-empty keys.
/// Returns the protocol and the address.
fn split_endpoint(s: &str) -> Result<(&str, &str), String> {
    let form = || format!("{ENDPOINT_FORM}: {s}");
    let params = || format!("{ENDPOINT_PARAMS}: {s}");
    let well_formed = |p: &str| {
        let mut items = p.split(';').filter(|i| !i.is_empty()).map(|i| i.split_once('=').map_or(i, |(k, _)| k));
        items.clone().next().is_some() && items.all(|k| !k.is_empty())
    };
    let pidx = s.find('/').filter(|&i| !s[..i].is_empty() && !s[i + 1..].is_empty()).ok_or_else(form)?;
    match (s.find('?'), s.find('#')) {
        (None, None) => {}
        (Some(m), None) if m > pidx && !s[m + 1..].is_empty() => {
            if !well_formed(&s[m + 1..]) {
                return Err(params());
            }
        }
        (None, Some(c)) if c > pidx && !s[c + 1..].is_empty() => {
            if !well_formed(&s[c + 1..]) {
                return Err(params());
            }
        }
        (Some(m), Some(c)) if m > pidx && c > m && !s[m + 1..c].is_empty() && !s[c + 1..].is_empty() => {
            if !well_formed(&s[m + 1..c]) || !well_formed(&s[c + 1..]) {
                return Err(params());
            }
        }
        _ => return Err(form()),
    }
    let end = [s.find('?'), s.find('#')].into_iter().flatten().min().unwrap_or(s.len());
    Ok((&s[..pidx], &s[pidx + 1..end]))
}

/// Checks that `s` is a Zenoh endpoint this build can use: `tcp/<host>:<port>` (an `mtls` run
/// opens it as `tls/` at the same address, teleswarm-runner's session), e.g. `tcp/10.0.0.1:7447`, `tcp/[::1]:7447`, `tcp/0.0.0.0:7447`.
/// Returns the host and the port.
pub fn parse_endpoint(s: &str) -> Result<(String, u16), String> {
    let (protocol, addr) =
        split_endpoint(s).map_err(|e| format!("`{s}` is not a Zenoh endpoint (like tcp/10.0.0.1:7447): {e}"))?;
    if protocol != "tcp" {
        return Err(format!("`{s}`: only tcp endpoints are built in (like tcp/10.0.0.1:7447)"));
    }
    let (host, port) = addr.rsplit_once(':').ok_or_else(|| format!("`{s}`: the address needs a port, host:port"))?;
    let port: u16 = port.parse().map_err(|_| format!("`{s}`: `{port}` is not a port (0..=65535)"))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() || host.contains(char::is_whitespace) {
        return Err(format!("`{s}`: the address needs a host, host:port"));
    }
    Ok((host.to_string(), port))
}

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

    /// [`Self::peer_endpoints`] as the Zenoh driver takes them (multicast scouting off), with
    /// `peer`'s TLS identity in `mtls` mode.
    pub fn zenoh_endpoints(&self, peer: &str) -> ZenohEndpoints {
        let e = self.peer_endpoints(peer);
        ZenohEndpoints { listen: e.listen, connect: e.connect, multicast_scouting: false, tls: self.tls_identity(peer) }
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

#[cfg(test)]
mod tests {
    use super::parse_endpoint;

    #[test]
    fn endpoints_parse_strictly() {
        assert_eq!(parse_endpoint("tcp/10.0.0.1:7447"), Ok(("10.0.0.1".into(), 7447)));
        assert_eq!(parse_endpoint("tcp/[::1]:7447"), Ok(("::1".into(), 7447)));
        for bad in ["10.0.0.1:7447", "udp/10.0.0.1:7447", "tcp/10.0.0.1", "tcp/10.0.0.1:99999", "tcp/:7447", ""] {
            assert!(parse_endpoint(bad).is_err(), "{bad}");
        }
    }
}
