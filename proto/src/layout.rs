//! The wire layout without the encoder: the tags, the fixed lengths, the encoded size of a
//! message computed without encoding it (the energy ledger charges by it), and [`WireError`].
//!
//! These are pure data: the encoder and decoder that write and read this layout with zenoh-ext
//! live in the `teleswarm-wire` crate (wire/src/codec.rs), which re-exports everything here.
//! `docs/wire.md` describes the layout field by field.

use crate::{Body, Envelope, Observation};

/// Source tag of [`PeerId::Operator`](crate::PeerId::Operator) (its id field is 0).
pub const PEER_OPERATOR: u8 = 0;
/// Source tag of [`PeerId::Uav`](crate::PeerId::Uav) (its id field is the UAV's 1-based id).
pub const PEER_UAV: u8 = 1;
/// Source tag of [`PeerId::Netem`](crate::PeerId::Netem) (its id field is 0).
pub const PEER_NETEM: u8 = 2;

/// Body tag of [`Body::UavState`].
pub const BODY_UAV_STATE: u8 = 0;
/// Body tag of [`Body::MasterCommand`].
pub const BODY_MASTER_COMMAND: u8 = 1;
/// Body tag of [`Body::LeaderFeedback`].
pub const BODY_LEADER_FEEDBACK: u8 = 2;
/// Body tag of [`Body::TopologyReport`].
pub const BODY_TOPOLOGY_REPORT: u8 = 3;
/// Body tag of [`Body::TopologyPrepare`].
pub const BODY_TOPOLOGY_PREPARE: u8 = 4;
/// Body tag of [`Body::TopologyVote`].
pub const BODY_TOPOLOGY_VOTE: u8 = 5;
/// Body tag of [`Body::TopologyCommit`].
pub const BODY_TOPOLOGY_COMMIT: u8 = 6;
/// Body tag of [`Body::PeerLost`].
pub const BODY_PEER_LOST: u8 = 7;
/// Body tag of [`Body::HandoverOffer`].
pub const BODY_HANDOVER_OFFER: u8 = 8;
/// Body tag of [`Body::HandoverAccept`].
pub const BODY_HANDOVER_ACCEPT: u8 = 9;
/// Body tag of [`Body::EnvironmentReport`].
pub const BODY_ENVIRONMENT_REPORT: u8 = 10;
/// The most entries a list field (arcs, silent sources) may hold: a u16 count, and no more
/// arcs than a complete directed graph of the largest formation has.
pub const MAX_LIST_LEN: usize = u16::MAX as usize;

/// Observation tag of [`Observation::Operator`]; equal to the operator's source tag.
pub const OBS_OPERATOR: u8 = PEER_OPERATOR;
/// Observation tag of [`Observation::Uav`]; equal to a UAV's source tag.
pub const OBS_UAV: u8 = PEER_UAV;

/// Bytes before the body: version, run id, source tag, source id, seq, sent_at, body tag.
pub const ENVELOPE_HEADER_LEN: usize = 1 + 8 + 1 + 2 + 8 + 8 + 1;
const VEC3_LEN: usize = 3 * 8;
/// Bytes of an observation's energy block before its links: tx and rx (messages u64, bits u64,
/// joules f64 each), transmissions u64, unknown_distance u64, link count u16.
pub const ENERGY_FIXED_LEN: usize = 2 * 3 * 8 + 8 + 8 + 2;
/// Bytes of one link of the energy block: peer tag u8, peer id u16, direction u8, messages u64,
/// bits u64, joules f64.
pub const ENERGY_LINK_LEN: usize = 1 + 2 + 1 + 3 * 8;
/// Direction byte of a link whose traffic the observed peer sent.
pub const DIRECTION_TX: u8 = 0;
/// Direction byte of a link whose traffic the observed peer received.
pub const DIRECTION_RX: u8 = 1;

/// Why a byte string is not a valid message. Every variant names where it went wrong.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("message truncated: it ends inside `{field}`")]
    Truncated { field: &'static str },
    #[error("{count} trailing byte(s) after a complete message")]
    TrailingBytes { count: usize },
    #[error("unknown {what} tag {tag}")]
    UnknownTag { what: &'static str, tag: u8 },
    #[error("protocol version {found}, expected {expected}")]
    WrongVersion { found: u8, expected: u8 },
    #[error("non-finite value in `{field}[{component}]`")]
    NonFinite { field: &'static str, component: usize },
    /// A UAV source with id 0, or an operator or netem source with a non-zero id: rejected so
    /// that every accepted message has exactly one encoding.
    #[error("invalid peer id {id} for source tag {tag}")]
    InvalidPeerId { tag: u8, id: u16 },
    /// Entries of a list that must be strictly increasing are not (also: an entry twice).
    #[error("`{field}` out of order or repeated")]
    Unordered { field: &'static str },
    /// A length field that disagrees with the length of what it prefixes.
    #[error("`{field}` says {declared} bytes, the envelope it prefixes is {actual}")]
    LengthMismatch { field: &'static str, declared: usize, actual: usize },
}

/// The encoded size of an envelope in bytes, without encoding it (for the energy ledger).
pub fn envelope_encoded_len(envelope: &Envelope) -> usize {
    ENVELOPE_HEADER_LEN + body_encoded_len(&envelope.body)
}

/// The encoded size of a body in bytes, after the header (whose last byte is the body tag).
pub fn body_encoded_len(body: &Body) -> usize {
    match body {
        Body::UavState(_) => 2 + 3 * VEC3_LEN + 8,
        Body::MasterCommand(_) | Body::LeaderFeedback(_) | Body::EnvironmentReport(_) => VEC3_LEN,
        Body::TopologyReport(b) => 2 + 8 + VEC3_LEN + 2 + 2 * b.silent.len(),
        Body::TopologyPrepare(b) => 8 + 8 + 2 + 4 * b.arcs.len(),
        Body::TopologyVote(_) => 8 + 2 + 1,
        Body::TopologyCommit(b) => 8 + 8 + 2 + 4 * b.arcs.len(),
        Body::PeerLost(_) => 1 + 2,
        Body::HandoverOffer(_) | Body::HandoverAccept(_) => 2,
    }
}

/// The encoded size of an observation in bytes, without encoding it.
pub fn observation_encoded_len(observation: &Observation) -> usize {
    2 + match observation {
        Observation::Uav { commanded_velocity_m_s, .. } => {
            2 + 2 * VEC3_LEN + 1 + if commanded_velocity_m_s.is_some() { VEC3_LEN } else { 0 }
        }
        Observation::Operator { .. } => 3 * VEC3_LEN,
    } + ENERGY_FIXED_LEN
        + ENERGY_LINK_LEN * observation.energy().link_count().min(u16::MAX as usize)
}
