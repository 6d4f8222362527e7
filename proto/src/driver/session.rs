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
    Ok(c)
}

/// Opens a session; call from inside a multi-thread tokio runtime.
pub async fn open_session(endpoints: &ZenohEndpoints) -> Result<Session, DriverError> {
    zenoh::open(config(endpoints)?).await.map_err(DriverError::zenoh)
}
