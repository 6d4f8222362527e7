//! Conductor messages of the virtual clock, and the ground-truth sample on `obs`, in the same
//! zenoh-ext layout as envelopes (docs/wire.md): version byte first, little-endian fixed-width fields.

use crate::codec::{self as wire, Reader};
use teleswarm_proto::layout::{WireError, envelope_encoded_len};
use teleswarm_proto::{Envelope, Observation, PROTOCOL_VERSION, PeerId, SimTime};
use zenoh::bytes::ZBytes;
use zenoh_ext::ZSerializer;

/// Netem -> peer, on `clock/tick/<peer>`: step every physics instant from `from` to `to` (both
/// included), handing each delivery at its instant, in this order.
#[derive(Clone, Debug, PartialEq)]
pub struct Grant {
    pub from: SimTime,
    pub to: SimTime,
    pub deliveries: Vec<Delivery>,
}

/// One delivery of a [`Grant`].
#[derive(Clone, Debug, PartialEq)]
pub struct Delivery {
    /// The instant to hand it to the peer at.
    pub at: SimTime,
    pub what: Handed,
}

/// How a delivery reaches the peer.
#[derive(Clone, Debug, PartialEq)]
pub enum Handed {
    /// The envelope travels inside the Grant.
    Carried(Envelope),
    /// The envelope travels as a Zenoh query: a negotiation request netem forwards to
    /// `ctl/<peer>/topology`, or the reply to one of the peer's own requests. The Grant names it.
    Queried { src: PeerId, seq: u64 },
}

impl Delivery {
    /// The (source, sequence) that names the delivered envelope.
    pub fn key(&self) -> (PeerId, u64) {
        match &self.what {
            Handed::Carried(env) => (env.src, env.seq),
            Handed::Queried { src, seq } => (*src, *seq),
        }
    }
}

/// Peer -> netem, on `clock/done/<peer>`: stepped through `t` (its grant's `to`); may next send on
/// its own at `next_send`; sent `queried` envelopes of the window as Zenoh queries or replies, and
/// the envelopes of `sent` (with their destinations, in the order sent) inside this message.
#[derive(Clone, Debug, PartialEq)]
pub struct Done {
    pub t: SimTime,
    pub next_send: SimTime,
    pub queried: u32,
    pub sent: Vec<(PeerId, Envelope)>,
}

fn header(s: &mut ZSerializer, kind: u8) {
    s.serialize(PROTOCOL_VERSION);
    s.serialize(kind);
}

// 0x10 and 0x11 were the one-step Tick and Done before windows; a reader of those rejects these.
const KIND_GRANT: u8 = 0x13;
const KIND_DONE: u8 = 0x14;
const KIND_START: u8 = 0x12;
const KIND_PASSED: u8 = 0x15;

/// How a Grant's delivery travels: inside it, or as a query the Grant names.
const HANDED_CARRIED: u8 = 0;
const HANDED_QUERIED: u8 = 1;

fn put_peer(s: &mut ZSerializer, peer: PeerId) {
    let (tag, id) = wire::peer_tag(peer);
    s.serialize(tag);
    s.serialize(id);
}

/// An envelope inside a clock message: its length in bytes (u32), then its encoding.
fn put_carried(s: &mut ZSerializer, env: &Envelope) {
    s.serialize(envelope_encoded_len(env) as u32);
    wire::put_envelope(s, env);
}

pub fn encode_grant(grant: &Grant) -> ZBytes {
    let mut s = ZSerializer::new();
    header(&mut s, KIND_GRANT);
    s.serialize(grant.from.as_nanos());
    s.serialize(grant.to.as_nanos());
    s.serialize(grant.deliveries.len() as u32);
    for d in &grant.deliveries {
        s.serialize(d.at.as_nanos());
        match &d.what {
            Handed::Carried(env) => {
                s.serialize(HANDED_CARRIED);
                put_carried(&mut s, env);
            }
            Handed::Queried { src, seq } => {
                s.serialize(HANDED_QUERIED);
                put_peer(&mut s, *src);
                s.serialize(*seq);
            }
        }
    }
    s.finish()
}

pub fn encode_done(done: &Done) -> ZBytes {
    let mut s = ZSerializer::new();
    header(&mut s, KIND_DONE);
    s.serialize(done.t.as_nanos());
    s.serialize(done.next_send.as_nanos());
    s.serialize(done.queried);
    s.serialize(done.sent.len() as u32);
    for (dst, env) in &done.sent {
        put_peer(&mut s, *dst);
        put_carried(&mut s, env);
    }
    s.finish()
}

/// Wall time: the instant simulated time 0 corresponds to, in ns since the UNIX epoch.
pub fn encode_start(unix_ns: u64) -> ZBytes {
    let mut s = ZSerializer::new();
    header(&mut s, KIND_START);
    s.serialize(unix_ns);
    s.finish()
}

/// Virtual time, on `clock/passed`: every live peer has stepped every instant before `t`.
pub fn encode_passed(t: SimTime) -> ZBytes {
    let mut s = ZSerializer::new();
    header(&mut s, KIND_PASSED);
    s.serialize(t.as_nanos());
    s.finish()
}

/// A ground-truth sample on `obs/<peer>`: the observation's encoding (version byte first), then the
/// simulated time it was taken at, u64 ns little-endian, as the last 8 bytes.
pub fn encode_obs_sample(t: SimTime, obs: &Observation) -> ZBytes {
    let mut bytes = wire::encode_observation(obs);
    bytes.extend(t.as_nanos().to_le_bytes());
    ZBytes::from(bytes)
}

pub fn decode_obs_sample(bytes: &ZBytes) -> Result<(SimTime, Observation), WireError> {
    let raw = bytes.to_bytes();
    if raw.first().is_some_and(|&v| v != PROTOCOL_VERSION) {
        return Err(WireError::WrongVersion { found: raw[0], expected: PROTOCOL_VERSION });
    }
    let Some(split) = raw.len().checked_sub(8) else { return Err(WireError::Truncated { field: "obs t_ns" }) };
    let t = u64::from_le_bytes(raw[split..].try_into().expect("8 bytes"));
    Ok((SimTime::from_nanos(t), wire::decode_observation(&raw[..split])?))
}

/// Bytes of a Start: version, kind, unix_ns.
const START_LEN: usize = 2 + 8;
const PASSED_LEN: usize = 2 + 8;
/// Bytes of a Grant or Done before its list: version, kind, two instants, and a Done's `queried`.
const GRANT_FIXED_LEN: usize = 2 + 8 + 8 + 4;
const DONE_FIXED_LEN: usize = 2 + 8 + 8 + 4 + 4;
/// A carried envelope's length field, and a peer (tag u8, id u16).
const LEN_FIELD: usize = 4;
const PEER_LEN: usize = 3;

/// The encoded length of a Grant with these deliveries (a refusal counts the bytes past it).
fn grant_encoded_len(deliveries: &[Delivery]) -> usize {
    let one = |d: &Delivery| match &d.what {
        Handed::Carried(env) => 8 + 1 + LEN_FIELD + envelope_encoded_len(env),
        Handed::Queried { .. } => 8 + 1 + PEER_LEN + 8,
    };
    GRANT_FIXED_LEN + deliveries.iter().map(one).sum::<usize>()
}

/// The encoded length of a Done that sent these envelopes.
fn done_encoded_len(sent: &[(PeerId, Envelope)]) -> usize {
    DONE_FIXED_LEN + sent.iter().map(|(_, env)| PEER_LEN + LEN_FIELD + envelope_encoded_len(env)).sum::<usize>()
}

fn read_header(r: &mut Reader<'_>, kind: u8) -> Result<(), WireError> {
    r.version()?;
    match r.u8("kind")? {
        k if k == kind => Ok(()),
        k => Err(WireError::UnknownTag { what: "clock message", tag: k }),
    }
}

/// An envelope inside a clock message, checked against its length field.
fn read_carried(r: &mut Reader<'_>, field: &'static str) -> Result<Envelope, WireError> {
    let len = r.u32(field)?;
    let env = r.envelope()?;
    if envelope_encoded_len(&env) != len as usize {
        return Err(WireError::LengthMismatch { field, declared: len as usize, actual: envelope_encoded_len(&env) });
    }
    Ok(env)
}

fn read_delivery(r: &mut Reader<'_>) -> Result<Delivery, WireError> {
    let at = SimTime::from_nanos(r.u64("grant.at")?);
    let what = match r.u8("grant.how")? {
        HANDED_CARRIED => Handed::Carried(read_carried(r, "grant.len")?),
        HANDED_QUERIED => {
            Handed::Queried { src: r.peer_field("grant.src tag", "grant.src id")?, seq: r.u64("grant.seq")? }
        }
        tag => return Err(WireError::UnknownTag { what: "grant delivery", tag }),
    };
    Ok(Delivery { at, what })
}

/// A Grant, checked: its window is not empty and its deliveries are within it, in instant order.
pub fn decode_grant(bytes: &ZBytes) -> Result<Grant, WireError> {
    let mut r = Reader::new(bytes);
    read_header(&mut r, KIND_GRANT)?;
    let from = SimTime::from_nanos(r.u64("grant.from")?);
    let to = SimTime::from_nanos(r.u64("grant.to")?);
    let n = r.u32("grant.count")?;
    let mut deliveries = Vec::with_capacity((n as usize).min(4096));
    for _ in 0..n {
        deliveries.push(read_delivery(&mut r)?);
    }
    r.finish(bytes.len(), grant_encoded_len(&deliveries))?;
    if to < from || deliveries.iter().any(|d| d.at < from || d.at > to) {
        return Err(WireError::Unordered { field: "grant window" });
    }
    if !deliveries.windows(2).all(|w| w[0].at <= w[1].at) {
        return Err(WireError::Unordered { field: "grant.at" });
    }
    Ok(Grant { from, to, deliveries })
}

pub fn decode_done(bytes: &ZBytes) -> Result<Done, WireError> {
    let mut r = Reader::new(bytes);
    read_header(&mut r, KIND_DONE)?;
    let t = SimTime::from_nanos(r.u64("done.t")?);
    let next_send = SimTime::from_nanos(r.u64("done.next_send")?);
    let queried = r.u32("done.queried")?;
    let n = r.u32("done.count")?;
    let mut sent = Vec::with_capacity((n as usize).min(4096));
    for _ in 0..n {
        let dst = r.peer_field("done.dst tag", "done.dst id")?;
        sent.push((dst, read_carried(&mut r, "done.len")?));
    }
    r.finish(bytes.len(), done_encoded_len(&sent))?;
    Ok(Done { t, next_send, queried, sent })
}

pub fn decode_start(bytes: &ZBytes) -> Result<u64, WireError> {
    let mut r = Reader::new(bytes);
    read_header(&mut r, KIND_START)?;
    let unix_ns = r.u64("start.unix_ns")?;
    r.finish(bytes.len(), START_LEN)?;
    Ok(unix_ns)
}

pub fn decode_passed(bytes: &ZBytes) -> Result<SimTime, WireError> {
    let mut r = Reader::new(bytes);
    read_header(&mut r, KIND_PASSED)?;
    let t = SimTime::from_nanos(r.u64("passed.t")?);
    r.finish(bytes.len(), PASSED_LEN)?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleswarm_proto::EnergyLedger;

    fn envelope(src: PeerId, seq: u64, at: SimTime) -> Envelope {
        Envelope {
            version: PROTOCOL_VERSION,
            run_id: 7,
            src,
            seq,
            sent_at: at,
            body: teleswarm_proto::Body::LeaderFeedback(teleswarm_proto::LeaderFeedback {
                velocity_m_s: [1.0, -2.0, 0.5],
            }),
        }
    }

    #[test]
    fn clock_messages_round_trip_and_reject_garbage() {
        let ms = SimTime::from_millis;
        let carried = |at, src, seq| Delivery { at, what: Handed::Carried(envelope(src, seq, ms(1))) };
        let queried = |at, src, seq| Delivery { at, what: Handed::Queried { src, seq } };
        let grant = Grant {
            from: ms(17),
            to: ms(40),
            deliveries: vec![carried(ms(17), PeerId::Uav(2), 5), queried(ms(31), PeerId::Operator, 9)],
        };
        assert_eq!(decode_grant(&encode_grant(&grant)).unwrap(), grant);
        let done = Done {
            t: ms(3),
            next_send: ms(5),
            queried: 2,
            sent: vec![(PeerId::Uav(1), envelope(PeerId::Operator, 4, ms(2)))],
        };
        assert_eq!(decode_done(&encode_done(&done)).unwrap(), done);
        assert_eq!(decode_start(&encode_start(123)).unwrap(), 123);
        assert_eq!(decode_passed(&encode_passed(ms(17))).unwrap(), ms(17));
        assert_eq!(encode_passed(ms(17)).len(), PASSED_LEN);
        // One clock message is never taken for another of the same length.
        assert!(decode_passed(&encode_start(123)).is_err());
        assert!(decode_start(&encode_passed(ms(17))).is_err());
        assert!(decode_grant(&encode_done(&done)).is_err());
        // A delivery outside its window, a window that ends before it starts, deliveries out of order.
        for bad in [
            Grant { from: ms(17), to: ms(40), deliveries: vec![queried(ms(41), PeerId::Uav(2), 5)] },
            Grant { from: ms(17), to: ms(16), deliveries: vec![] },
            Grant {
                from: ms(17),
                to: ms(40),
                deliveries: vec![carried(ms(20), PeerId::Uav(2), 5), queried(ms(18), PeerId::Uav(3), 1)],
            },
        ] {
            assert!(decode_grant(&encode_grant(&bad)).is_err(), "{bad:?}");
        }
        // A carried envelope's length field must be its length.
        let mut lying = encode_done(&done).to_bytes().into_owned();
        let len_at = 2 + 8 + 8 + 4 + 4 + 3;
        lying[len_at] += 1;
        assert!(matches!(decode_done(&ZBytes::from(lying)), Err(WireError::LengthMismatch { .. })));
        assert!(decode_done(&ZBytes::from(vec![1u8])).is_err());
        let mut long = encode_start(123).to_bytes().into_owned();
        long.push(0);
        assert_eq!(decode_start(&ZBytes::from(long)), Err(WireError::TrailingBytes { count: 1 }));
        let short = encode_passed(ms(17)).to_bytes()[..PASSED_LEN - 1].to_vec();
        assert!(decode_passed(&ZBytes::from(short)).is_err());
        let obs = Observation::Uav {
            id: 3,
            position_m: [1.0, 2.0, 3.0],
            velocity_m_s: [0.0; 3],
            commanded_velocity_m_s: None,
            energy: EnergyLedger::default(),
        };
        let (t, back) = decode_obs_sample(&encode_obs_sample(SimTime::from_millis(5), &obs)).unwrap();
        assert_eq!((t, back), (SimTime::from_millis(5), obs));
    }
}
