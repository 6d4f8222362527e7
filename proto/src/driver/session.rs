//! Opening a Zenoh session: peer mode, explicit listen/connect endpoints, no multicast scouting.

use super::DriverError;
use zenoh::{Config, Session};

#[derive(Clone, Debug, Default)]
pub struct ZenohEndpoints {
    /// e.g. `tcp/127.0.0.1:7447`
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// Multicast scouting finds peers on the LAN by itself; off unless asked for.
    pub multicast_scouting: bool,
}

/// How long a blocked put waits for room before Zenoh closes the link (µs): longer than any
/// stall a loaded 2-core host shows, shorter than "forever".
const BLOCK_WAIT_BEFORE_CLOSE_US: u64 = 60_000_000;

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", quoted.join(","))
}

pub fn config(endpoints: &ZenohEndpoints) -> Result<Config, DriverError> {
    let mut c = Config::default();
    let set =
        |c: &mut Config, k: &str, v: &str| c.insert_json5(k, v).map_err(|e| DriverError::Zenoh(format!("{k}: {e}")));
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "listen/endpoints", &json_list(&endpoints.listen))?;
    set(&mut c, "connect/endpoints", &json_list(&endpoints.connect))?;
    set(&mut c, "scouting/multicast/enabled", if endpoints.multicast_scouting { "true" } else { "false" })?;
    // A blocking (virtual-time) message waits for queue space instead of closing the link after
    // Zenoh's default 5 s: on a starved host a busy receiver is slow, not dead, and a closed link
    // loses what was queued on it. Dead peers are found by their liveliness lease instead.
    set(
        &mut c,
        "transport/link/tx/queue/congestion_control/block/wait_before_close",
        &BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
    )?;
    Ok(c)
}

/// A client session's configuration: it connects to `endpoint` only and takes no part in the
/// peers' mesh (the supervisor watchdog's session, see `watchdog.rs`).
pub(crate) fn client_config(endpoint: &str) -> Result<Config, DriverError> {
    let mut c = config(&ZenohEndpoints { connect: vec![endpoint.to_string()], ..Default::default() })?;
    c.insert_json5("mode", "\"client\"").map_err(|e| DriverError::Zenoh(format!("mode: {e}")))?;
    Ok(c)
}

/// Opens a session; call from inside a multi-thread tokio runtime.
pub async fn open_session(endpoints: &ZenohEndpoints) -> Result<Session, DriverError> {
    zenoh::open(config(endpoints)?).await.map_err(DriverError::zenoh)
}

/// Checks that `s` is a Zenoh endpoint this build can use: `tcp/<host>:<port>` (TCP is the only
/// transport compiled in), e.g. `tcp/10.0.0.1:7447`, `tcp/[::1]:7447`, `tcp/0.0.0.0:7447`.
/// Returns the host and the port.
pub fn parse_endpoint(s: &str) -> Result<(String, u16), String> {
    let ep: zenoh::config::EndPoint =
        s.parse().map_err(|e| format!("`{s}` is not a Zenoh endpoint (like tcp/10.0.0.1:7447): {e}"))?;
    if ep.protocol().as_str() != "tcp" {
        return Err(format!("`{s}`: only tcp endpoints are built in (like tcp/10.0.0.1:7447)"));
    }
    let addr = ep.address();
    let addr = addr.as_str();
    let (host, port) = addr.rsplit_once(':').ok_or_else(|| format!("`{s}`: the address needs a port, host:port"))?;
    let port: u16 = port.parse().map_err(|_| format!("`{s}`: `{port}` is not a port (0..=65535)"))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() || host.contains(char::is_whitespace) {
        return Err(format!("`{s}`: the address needs a host, host:port"));
    }
    Ok((host.to_string(), port))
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
