//! The wire encoding of envelopes and observations: the only place that knows the layout.
//!
//! Every message is a flat sequence of fields written with zenoh-ext's serialization
//! ([`ZSerializer`]), which is the same as serializing one zenoh-ext tuple: fixed-width
//! little-endian integers and IEEE-754 floats, no padding, no length prefixes. A `[f64; 3]`
//! is written as three plain `f64`s (a zenoh-ext tuple `(f64, f64, f64)`), not as a zenoh-ext
//! array, which would add a LEB128 length byte: this keeps every message fixed-size per kind,
//! so a reader in another language needs nothing but `struct.unpack("<...")`.
//!
//! The first byte is always the protocol version, so a reader rejects another version before
//! parsing anything else. `docs/wire.md` describes the layout field by field, for readers in
//! other languages; `wire/tests/wire.rs` checks it byte for byte. The tags, lengths and
//! [`WireError`] are pure data and live in `teleswarm_proto::layout` (re-exported here).
//!
//! Decoding never panics: truncated, over-long, foreign or wrong-version input is a
//! [`WireError`], which the caller counts and drops.

use teleswarm_proto::energy::{Direction, EnergyLedger, LinkTally, Tally};
use teleswarm_proto::layout::*;
use teleswarm_proto::reject::Cause;
use teleswarm_proto::{
    Arc, Body, Envelope, EnvironmentReport, Handover, LeaderFeedback, MasterCommand, Observation, PROTOCOL_VERSION,
    PeerId, PeerLost, SimTime, TopologyCommit, TopologyPrepare, TopologyReport, TopologyVote, UavState,
};
use zenoh::bytes::ZBytes;
use zenoh_ext::{ZDeserializer, ZSerializer};

// ----- envelopes -----

/// Encodes an envelope as zenoh payload bytes, ready for `put`.
pub fn encode_envelope_zbytes(envelope: &Envelope) -> ZBytes {
    let mut s = ZSerializer::new();
    put_envelope(&mut s, envelope);
    s.finish()
}

/// Writes an envelope's fields onto `s` (also inside the clock messages that carry envelopes).
pub(crate) fn put_envelope(s: &mut ZSerializer, envelope: &Envelope) {
    s.serialize(envelope.version);
    s.serialize(envelope.run_id);
    let (tag, id) = peer_tag(envelope.src);
    s.serialize(tag);
    s.serialize(id);
    s.serialize(envelope.seq);
    s.serialize(envelope.sent_at.as_nanos());
    match &envelope.body {
        Body::UavState(b) => {
            s.serialize(BODY_UAV_STATE);
            s.serialize(b.id);
            put_vec3(s, &b.position_m);
            put_vec3(s, &b.velocity_m_s);
            put_vec3(s, &b.reference_velocity_m_s);
            s.serialize(b.yaw_rad);
        }
        Body::MasterCommand(b) => {
            s.serialize(BODY_MASTER_COMMAND);
            put_vec3(s, &b.stylus_position_m);
        }
        Body::LeaderFeedback(b) => {
            s.serialize(BODY_LEADER_FEEDBACK);
            put_vec3(s, &b.velocity_m_s);
        }
        Body::TopologyReport(b) => {
            s.serialize(BODY_TOPOLOGY_REPORT);
            s.serialize(b.id);
            s.serialize(b.epoch);
            put_vec3(s, &b.position_m);
            s.serialize(list_len(b.silent.len()));
            for id in &b.silent {
                s.serialize(*id);
            }
        }
        Body::TopologyPrepare(b) => {
            s.serialize(BODY_TOPOLOGY_PREPARE);
            s.serialize(b.epoch);
            s.serialize(b.switch_at.as_nanos());
            put_arcs(s, &b.arcs);
        }
        Body::TopologyVote(b) => {
            s.serialize(BODY_TOPOLOGY_VOTE);
            s.serialize(b.epoch);
            s.serialize(b.id);
            s.serialize(u8::from(b.accept));
        }
        Body::TopologyCommit(b) => {
            s.serialize(BODY_TOPOLOGY_COMMIT);
            s.serialize(b.epoch);
            s.serialize(b.switch_at.as_nanos());
            put_arcs(s, &b.arcs);
        }
        Body::PeerLost(b) => {
            s.serialize(BODY_PEER_LOST);
            let (tag, id) = peer_tag(b.peer);
            s.serialize(tag);
            s.serialize(id);
        }
        Body::HandoverOffer(b) => {
            s.serialize(BODY_HANDOVER_OFFER);
            s.serialize(b.leader);
        }
        Body::HandoverAccept(b) => {
            s.serialize(BODY_HANDOVER_ACCEPT);
            s.serialize(b.leader);
        }
        Body::EnvironmentReport(b) => {
            s.serialize(BODY_ENVIRONMENT_REPORT);
            put_vec3(s, &b.force_n);
        }
    }
}

/// Encodes an envelope as plain bytes (the same bytes as [`encode_envelope_zbytes`]).
pub fn encode_envelope(envelope: &Envelope) -> Vec<u8> {
    encode_envelope_zbytes(envelope).to_bytes().into_owned()
}

/// An envelope from the wire, checked against the run: it decodes and carries `run_id`.
pub fn accept_envelope(payload: &ZBytes, run_id: u64) -> Result<Envelope, Cause> {
    let env = decode_envelope_zbytes(payload).map_err(|e| Cause::of(&e))?;
    if env.run_id != run_id {
        return Err(Cause::WrongRun);
    }
    Ok(env)
}

/// Decodes an envelope from plain bytes.
pub fn decode_envelope(bytes: &[u8]) -> Result<Envelope, WireError> {
    decode_envelope_zbytes(&ZBytes::from(bytes))
}

/// Decodes an envelope from a zenoh payload (`sample.payload()`), fragmented or not.
pub fn decode_envelope_zbytes(bytes: &ZBytes) -> Result<Envelope, WireError> {
    let mut r = Reader::new(bytes);
    let envelope = r.envelope()?;
    r.finish(bytes.len(), envelope_encoded_len(&envelope))?;
    Ok(envelope)
}

impl Reader<'_> {
    /// Reads one envelope's fields; what follows it is the caller's to check.
    pub(crate) fn envelope(&mut self) -> Result<Envelope, WireError> {
        let r = self;
        let version = r.version()?;
        let run_id = r.u64("run_id")?;
        let src = r.peer()?;
        let seq = r.u64("seq")?;
        let sent_at = SimTime::from_nanos(r.u64("sent_at")?);
        let body = match r.u8("body tag")? {
            BODY_UAV_STATE => Body::UavState(UavState {
                id: r.u16("UavState.id")?,
                position_m: r.vec3("UavState.position_m")?,
                velocity_m_s: r.vec3("UavState.velocity_m_s")?,
                reference_velocity_m_s: r.vec3("UavState.reference_velocity_m_s")?,
                yaw_rad: r.f64("UavState.yaw_rad")?,
            }),
            BODY_MASTER_COMMAND => {
                Body::MasterCommand(MasterCommand { stylus_position_m: r.vec3("MasterCommand.stylus_position_m")? })
            }
            BODY_LEADER_FEEDBACK => {
                Body::LeaderFeedback(LeaderFeedback { velocity_m_s: r.vec3("LeaderFeedback.velocity_m_s")? })
            }
            BODY_TOPOLOGY_REPORT => Body::TopologyReport(TopologyReport {
                id: r.u16("TopologyReport.id")?,
                epoch: r.u64("TopologyReport.epoch")?,
                position_m: r.vec3("TopologyReport.position_m")?,
                silent: {
                    let n = r.u16("TopologyReport.silent count")?;
                    (0..n).map(|_| r.u16("TopologyReport.silent")).collect::<Result<_, _>>()?
                },
            }),
            BODY_TOPOLOGY_PREPARE => Body::TopologyPrepare(TopologyPrepare {
                epoch: r.u64("TopologyPrepare.epoch")?,
                switch_at: SimTime::from_nanos(r.u64("TopologyPrepare.switch_at")?),
                arcs: r.arcs("TopologyPrepare.arcs")?,
            }),
            BODY_TOPOLOGY_VOTE => Body::TopologyVote(TopologyVote {
                epoch: r.u64("TopologyVote.epoch")?,
                id: r.u16("TopologyVote.id")?,
                accept: match r.u8("TopologyVote.accept")? {
                    0 => false,
                    1 => true,
                    tag => return Err(WireError::UnknownTag { what: "TopologyVote.accept", tag }),
                },
            }),
            BODY_TOPOLOGY_COMMIT => Body::TopologyCommit(TopologyCommit {
                epoch: r.u64("TopologyCommit.epoch")?,
                switch_at: SimTime::from_nanos(r.u64("TopologyCommit.switch_at")?),
                arcs: r.arcs("TopologyCommit.arcs")?,
            }),
            BODY_PEER_LOST => {
                let tag = r.u8("PeerLost.peer_tag")?;
                let id = r.u16("PeerLost.peer_id")?;
                Body::PeerLost(PeerLost { peer: peer_from_tag(tag, id)? })
            }
            BODY_HANDOVER_OFFER => Body::HandoverOffer(Handover { leader: r.u16("HandoverOffer.leader")? }),
            BODY_HANDOVER_ACCEPT => Body::HandoverAccept(Handover { leader: r.u16("HandoverAccept.leader")? }),
            BODY_ENVIRONMENT_REPORT => {
                Body::EnvironmentReport(EnvironmentReport { force_n: r.vec3("EnvironmentReport.force_n")? })
            }
            tag => return Err(WireError::UnknownTag { what: "body", tag }),
        };
        Ok(Envelope { version, run_id, src, seq, sent_at, body })
    }
}

// ----- observations -----

/// Encodes an observation (the `obs/<id>` stream) as zenoh payload bytes.
pub fn encode_observation_zbytes(observation: &Observation) -> ZBytes {
    let mut s = ZSerializer::new();
    s.serialize(PROTOCOL_VERSION);
    match observation {
        Observation::Uav { id, position_m, velocity_m_s, commanded_velocity_m_s, .. } => {
            s.serialize(OBS_UAV);
            s.serialize(*id);
            put_vec3(&mut s, position_m);
            put_vec3(&mut s, velocity_m_s);
            match commanded_velocity_m_s {
                // The presence byte is a zenoh-ext bool: 0 or 1.
                None => s.serialize(false),
                Some(v) => {
                    s.serialize(true);
                    put_vec3(&mut s, v);
                }
            }
        }
        Observation::Operator { stylus_position_m, feedback_force_n, hand_force_n, .. } => {
            s.serialize(OBS_OPERATOR);
            put_vec3(&mut s, stylus_position_m);
            put_vec3(&mut s, feedback_force_n);
            put_vec3(&mut s, hand_force_n);
        }
    }
    put_energy(&mut s, observation.energy());
    s.finish()
}

/// Encodes an observation as plain bytes (the same bytes as [`encode_observation_zbytes`]).
pub fn encode_observation(observation: &Observation) -> Vec<u8> {
    encode_observation_zbytes(observation).to_bytes().into_owned()
}

/// Decodes an observation from plain bytes.
pub fn decode_observation(bytes: &[u8]) -> Result<Observation, WireError> {
    decode_observation_zbytes(&ZBytes::from(bytes))
}

/// Decodes an observation from a zenoh payload.
pub fn decode_observation_zbytes(bytes: &ZBytes) -> Result<Observation, WireError> {
    let mut r = Reader::new(bytes);
    r.version()?;
    let observation = match r.u8("observation tag")? {
        OBS_UAV => {
            let id = r.u16("Uav.id")?;
            let position_m = r.vec3("Uav.position_m")?;
            let velocity_m_s = r.vec3("Uav.velocity_m_s")?;
            // Read as u8, not bool, so that a bad presence byte is reported as a tag.
            let commanded_velocity_m_s = match r.u8("Uav.commanded_velocity_m_s presence")? {
                0 => None,
                1 => Some(r.vec3("Uav.commanded_velocity_m_s")?),
                tag => return Err(WireError::UnknownTag { what: "commanded_velocity_m_s presence", tag }),
            };
            let energy = r.energy()?;
            Observation::Uav { id, position_m, velocity_m_s, commanded_velocity_m_s, energy }
        }
        OBS_OPERATOR => Observation::Operator {
            stylus_position_m: r.vec3("Operator.stylus_position_m")?,
            feedback_force_n: r.vec3("Operator.feedback_force_n")?,
            hand_force_n: r.vec3("Operator.hand_force_n")?,
            energy: r.energy()?,
        },
        tag => return Err(WireError::UnknownTag { what: "observation", tag }),
    };
    r.finish(bytes.len(), observation_encoded_len(&observation))?;
    Ok(observation)
}

// ----- helpers -----

pub(crate) fn peer_tag(peer: PeerId) -> (u8, u16) {
    match peer {
        PeerId::Operator => (PEER_OPERATOR, 0),
        PeerId::Uav(i) => (PEER_UAV, i),
        PeerId::Netem => (PEER_NETEM, 0),
    }
}

/// The peer a (tag, id) pair names; the inverse of [`peer_tag`].
pub(crate) fn peer_from_tag(tag: u8, id: u16) -> Result<PeerId, WireError> {
    match (tag, id) {
        (PEER_OPERATOR, 0) => Ok(PeerId::Operator),
        (PEER_NETEM, 0) => Ok(PeerId::Netem),
        (PEER_UAV, 1..) => Ok(PeerId::Uav(id)),
        (PEER_OPERATOR | PEER_UAV | PEER_NETEM, _) => Err(WireError::InvalidPeerId { tag, id }),
        _ => Err(WireError::UnknownTag { what: "source", tag }),
    }
}

/// A list's u16 count. Lists longer than [`MAX_LIST_LEN`] cannot be built by a peer (a formation
/// has at most u16::MAX UAVs and far fewer arcs); saturating keeps the encoder total.
fn list_len(n: usize) -> u16 {
    u16::try_from(n).unwrap_or(u16::MAX)
}

fn put_arcs(s: &mut ZSerializer, arcs: &[Arc]) {
    s.serialize(list_len(arcs.len()));
    for a in arcs.iter().take(MAX_LIST_LEN) {
        s.serialize(a.listener);
        s.serialize(a.source);
    }
}

fn put_tally(s: &mut ZSerializer, t: &Tally) {
    s.serialize(t.messages);
    s.serialize(t.bits);
    s.serialize(t.joules);
}

/// The energy block: fixed-width fields and a plain u16 count (not a zenoh-ext sequence, whose
/// LEB128 length would need a varint reader), then the links in (peer, direction) order.
fn put_energy(s: &mut ZSerializer, e: &EnergyLedger) {
    put_tally(s, &e.tx);
    put_tally(s, &e.rx);
    s.serialize(e.transmissions);
    s.serialize(e.unknown_distance);
    // A peer has at most 2 entries per other peer; u16 ids bound that below 2^17, and a ledger with
    // more than 65535 entries (over 32767 peers) is not representable: saturate rather than wrap.
    let count = e.link_count().min(u16::MAX as usize);
    s.serialize(count as u16);
    for l in e.links().take(count) {
        let (tag, id) = peer_tag(l.peer);
        s.serialize(tag);
        s.serialize(id);
        s.serialize(match l.direction {
            Direction::Tx => DIRECTION_TX,
            Direction::Rx => DIRECTION_RX,
        });
        put_tally(s, &l.tally);
    }
}

fn put_vec3(s: &mut ZSerializer, v: &[f64; 3]) {
    // Three f64s one after the other: a zenoh-ext tuple, not an array (no length prefix).
    for x in v {
        s.serialize(*x);
    }
}

/// A zenoh-ext deserializer that turns its one opaque error into a [`WireError`]. Reading a
/// fixed-width primitive fails only when the input runs out, so that error means truncation.
pub(crate) struct Reader<'a> {
    de: ZDeserializer<'a>,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a ZBytes) -> Self {
        Reader { de: ZDeserializer::new(bytes) }
    }

    pub(crate) fn u32(&mut self, field: &'static str) -> Result<u32, WireError> {
        self.de.deserialize::<u32>().map_err(|_| WireError::Truncated { field })
    }

    pub(crate) fn u8(&mut self, field: &'static str) -> Result<u8, WireError> {
        self.de.deserialize::<u8>().map_err(|_| WireError::Truncated { field })
    }

    pub(crate) fn u16(&mut self, field: &'static str) -> Result<u16, WireError> {
        self.de.deserialize::<u16>().map_err(|_| WireError::Truncated { field })
    }

    pub(crate) fn u64(&mut self, field: &'static str) -> Result<u64, WireError> {
        self.de.deserialize::<u64>().map_err(|_| WireError::Truncated { field })
    }

    pub(crate) fn version(&mut self) -> Result<u8, WireError> {
        match self.u8("version")? {
            PROTOCOL_VERSION => Ok(PROTOCOL_VERSION),
            found => Err(WireError::WrongVersion { found, expected: PROTOCOL_VERSION }),
        }
    }

    fn peer(&mut self) -> Result<PeerId, WireError> {
        self.peer_field("source tag", "source id")
    }

    pub(crate) fn peer_field(&mut self, tag_field: &'static str, id_field: &'static str) -> Result<PeerId, WireError> {
        let tag = self.u8(tag_field)?;
        // Check the tag before reading the id: an unknown tag is the more useful diagnosis.
        if !matches!(tag, PEER_OPERATOR | PEER_UAV | PEER_NETEM) {
            return Err(WireError::UnknownTag { what: "source", tag });
        }
        let id = self.u16(id_field)?;
        peer_from_tag(tag, id)
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, WireError> {
        let x = self.de.deserialize::<f64>().map_err(|_| WireError::Truncated { field })?;
        if x.is_finite() { Ok(x) } else { Err(WireError::NonFinite { field, component: 0 }) }
    }

    fn tally(&mut self, field: &'static str) -> Result<Tally, WireError> {
        Ok(Tally { messages: self.u64(field)?, bits: self.u64(field)?, joules: self.f64(field)? })
    }

    fn energy(&mut self) -> Result<EnergyLedger, WireError> {
        let tx = self.tally("energy.tx")?;
        let rx = self.tally("energy.rx")?;
        let transmissions = self.u64("energy.transmissions")?;
        let unknown_distance = self.u64("energy.unknown_distance")?;
        let count = self.u16("energy.link_count")?;
        let mut links: Vec<LinkTally> = Vec::with_capacity(count.min(1024) as usize);
        for _ in 0..count {
            let peer = self.peer_field("energy.link peer tag", "energy.link peer id")?;
            let direction = match self.u8("energy.link direction")? {
                DIRECTION_TX => Direction::Tx,
                DIRECTION_RX => Direction::Rx,
                tag => return Err(WireError::UnknownTag { what: "energy link direction", tag }),
            };
            let tally = self.tally("energy.link")?;
            // One encoding per ledger: links strictly in (peer, direction) order, each once.
            if links.last().is_some_and(|l| (l.peer, l.direction) >= (peer, direction)) {
                return Err(WireError::Unordered { field: "energy.links" });
            }
            links.push(LinkTally { peer, direction, tally });
        }
        Ok(EnergyLedger::from_parts(tx, rx, transmissions, unknown_distance, links))
    }

    fn vec3(&mut self, field: &'static str) -> Result<[f64; 3], WireError> {
        let mut v = [0.0; 3];
        for (component, x) in v.iter_mut().enumerate() {
            *x = self.de.deserialize::<f64>().map_err(|_| WireError::Truncated { field })?;
            if !x.is_finite() {
                return Err(WireError::NonFinite { field, component });
            }
        }
        Ok(v)
    }

    fn arcs(&mut self, field: &'static str) -> Result<Vec<Arc>, WireError> {
        let n = self.u16(field)?;
        (0..n).map(|_| Ok(Arc { listener: self.u16(field)?, source: self.u16(field)? })).collect()
    }

    /// `total` is the input's length, `used` the encoded length of what was decoded.
    pub(crate) fn finish(self, total: usize, used: usize) -> Result<(), WireError> {
        if self.de.done() { Ok(()) } else { Err(WireError::TrailingBytes { count: total.saturating_sub(used) }) }
    }
}
