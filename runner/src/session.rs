//! Opening a Zenoh session: peer mode, explicit listen/connect endpoints, no multicast scouting.

use super::DriverError;
use teleswarm_config::{TlsIdentity, ZenohEndpoints};
use zenoh::{Config, Session};

/// How long a blocked put waits for room before Zenoh closes the link (µs): longer than any
/// stall a loaded 2-core host shows, shorter than "forever".
const BLOCK_WAIT_BEFORE_CLOSE_US: u64 = 60_000_000;

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", quoted.join(","))
}

/// An endpoint as this session opens it: in `mtls` mode every `tcp/` endpoint is a `tls/` one at the
/// same address, so that a scenario names its addresses once for both modes.
fn opened_as(endpoints: &[String], tls: bool) -> Vec<String> {
    endpoints
        .iter()
        .map(|e| match e.strip_prefix("tcp/") {
            Some(rest) if tls => format!("tls/{rest}"),
            _ => e.clone(),
        })
        .collect()
}

fn set(c: &mut Config, k: &str, v: &str) -> Result<(), DriverError> {
    c.insert_json5(k, v).map_err(|e| DriverError::Zenoh(format!("{k}: {e}")))
}

/// Mutual TLS with `id`'s certificate, and the run's access control (acl.rs). The peer's name is
/// not checked against the endpoint's host (`verify_name_on_connect` off): a certificate names a
/// participant, not a host, and what a participant may do is decided by that name.
fn secure(c: &mut Config, id: &TlsIdentity) -> Result<(), DriverError> {
    id.check_files().map_err(DriverError::Zenoh)?;
    let path = |p: &std::path::Path| format!("{:?}", p.display().to_string());
    set(c, "transport/link/tls/root_ca_certificate", &path(&id.ca))?;
    set(c, "transport/link/tls/listen_certificate", &path(&id.certificate))?;
    set(c, "transport/link/tls/listen_private_key", &path(&id.private_key))?;
    set(c, "transport/link/tls/connect_certificate", &path(&id.certificate))?;
    set(c, "transport/link/tls/connect_private_key", &path(&id.private_key))?;
    set(c, "transport/link/tls/enable_mtls", "true")?;
    set(c, "transport/link/tls/verify_name_on_connect", "false")?;
    set(c, "access_control", &super::acl::access_control(&id.me, &id.peers).to_string())
}

pub fn config(endpoints: &ZenohEndpoints) -> Result<Config, DriverError> {
    let mut c = Config::default();
    let tls = endpoints.tls.is_some();
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "listen/endpoints", &json_list(&opened_as(&endpoints.listen, tls)))?;
    set(&mut c, "connect/endpoints", &json_list(&opened_as(&endpoints.connect, tls)))?;
    set(&mut c, "scouting/multicast/enabled", if endpoints.multicast_scouting { "true" } else { "false" })?;
    // A blocking (virtual-time) message waits for queue space instead of closing the link after
    // Zenoh's default 5 s: on a starved host a busy receiver is slow, not dead, and a closed link
    // loses what was queued on it. Dead peers are found by their liveliness lease instead.
    set(
        &mut c,
        "transport/link/tx/queue/congestion_control/block/wait_before_close",
        &BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
    )?;
    if let Some(id) = &endpoints.tls {
        secure(&mut c, id)?;
    }
    Ok(c)
}

/// A client session's configuration: it connects to `endpoint` only and takes no part in the
/// peers' mesh (the supervisor watchdog's session, see `watchdog.rs`), with `tls` in `mtls` mode.
pub(crate) fn client_config(endpoint: &str, tls: Option<TlsIdentity>) -> Result<Config, DriverError> {
    let acl = tls.as_ref().map(|id| super::acl::client_access_control(&id.me, &id.peers));
    let mut c = config(&ZenohEndpoints { connect: vec![endpoint.to_string()], tls, ..Default::default() })?;
    set(&mut c, "mode", "\"client\"")?;
    if let Some(acl) = acl {
        set(&mut c, "access_control", &acl.to_string())?;
    }
    Ok(c)
}

/// Opens a client session to `endpoint` (see [`client_config`]): a participant that joins a run
/// through one of its peers, which routes to it (`teleswarm view --connect`, `teleswarm record
/// --connect`); call from inside a multi-thread tokio runtime. With `tls` it authenticates as
/// that identity, as an `mtls` run requires.
pub async fn open_client_session(endpoint: &str, tls: Option<TlsIdentity>) -> Result<Session, DriverError> {
    zenoh::open(client_config(endpoint, tls)?).await.map_err(DriverError::zenoh)
}

/// Opens a session; call from inside a multi-thread tokio runtime.
pub async fn open_session(endpoints: &ZenohEndpoints) -> Result<Session, DriverError> {
    zenoh::open(config(endpoints)?).await.map_err(DriverError::zenoh)
}

#[cfg(test)]
mod tests {
    use teleswarm_config::parse_endpoint;

    /// Config's parse (without Zenoh) accepts what Zenoh's `EndPoint` parser accepts, and of that
    /// the tcp endpoints with a host and a port, and reads the same address.
    #[test]
    fn config_parses_endpoints_as_zenoh_does() {
        let cases = [
            "tcp/10.0.0.1:7447",
            "tcp/[::1]:7447",
            "tcp/0.0.0.0:7447",
            "tcp/host.lan:1",
            "tcp/10.0.0.1:7447?a=b",
            "tcp/10.0.0.1:7447#iface=eth0",
            "tcp/10.0.0.1:7447?a=b;c=d#e=f",
            "tcp/10.0.0.1:7447?",
            "tcp/10.0.0.1:7447#",
            "tcp/10.0.0.1:7447?=b",
            "tcp/10.0.0.1:7447#a=b?c=d",
            "tcp/10.0.0.1:7447?;;",
            "tcp/",
            "/x",
            "tcp",
            "",
            "udp/10.0.0.1:7447",
            "tcp/10.0.0.1",
            "tcp/10.0.0.1:99999",
            "tcp/:7447",
            "tcp/ :7447",
            "tcp/a b:7447",
            "tcp/10.0.0.1:7447/x",
            "tcp?a=b/x:1",
            "10.0.0.1:7447",
        ];
        for s in cases {
            let zenoh: Result<zenoh::config::EndPoint, _> = s.parse();
            let ours = parse_endpoint(s);
            match &zenoh {
                Err(_) => assert!(ours.is_err(), "{s}: zenoh rejects it, config accepts it"),
                Ok(ep) => {
                    let addr = ep.address();
                    let tcp_with_port = ep.protocol().as_str() == "tcp" && addr.as_str().contains(':');
                    if !tcp_with_port {
                        assert!(ours.is_err(), "{s}");
                    } else if let Ok((host, port)) = &ours {
                        let (h, p) = addr.as_str().rsplit_once(':').unwrap();
                        assert_eq!(
                            (h.trim_start_matches('[').trim_end_matches(']'), p),
                            (host.as_str(), &*port.to_string()),
                            "{s}"
                        );
                    }
                }
            }
        }
    }
}
