//! Peer identities. UAV ids are the scenario's 1-based ids (the paper's UAV1..UAV5).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum PeerId {
    Operator,
    Uav(u16),
    Netem,
}

impl PeerId {
    /// A stable small integer used to order deliveries (due time, source, sequence).
    pub fn order_key(self) -> u32 {
        match self {
            PeerId::Operator => 0,
            PeerId::Uav(i) => 1 + i as u32,
            PeerId::Netem => u32::MAX,
        }
    }
}

impl fmt::Display for PeerId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PeerId::Operator => write!(f, "operator"),
            PeerId::Uav(i) => write!(f, "uav{i}"),
            PeerId::Netem => write!(f, "netem"),
        }
    }
}

#[derive(Debug, thiserror::Error)]
#[error("`{0}` is not a peer id: expected `operator`, `netem` or `uav<N>` with N >= 1")]
pub struct ParsePeerIdError(pub String);

impl FromStr for PeerId {
    type Err = ParsePeerIdError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "operator" => Ok(PeerId::Operator),
            "netem" => Ok(PeerId::Netem),
            _ => s
                .strip_prefix("uav")
                .and_then(|n| n.parse::<u16>().ok())
                .filter(|&n| n >= 1)
                .map(PeerId::Uav)
                .ok_or_else(|| ParsePeerIdError(s.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_text() {
        for id in [PeerId::Operator, PeerId::Netem, PeerId::Uav(1), PeerId::Uav(42)] {
            assert_eq!(id.to_string().parse::<PeerId>().unwrap(), id);
        }
        assert!("uav0".parse::<PeerId>().is_err());
        assert!("drone3".parse::<PeerId>().is_err());
    }
}
