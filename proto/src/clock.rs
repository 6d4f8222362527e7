//! Conductor messages of the virtual clock, and the ground-truth sample on `obs`, in the same
//! zenoh-ext layout as envelopes (docs/wire.md): version byte first, little-endian fixed-width fields.

use crate::wire::{self, WireError};
use crate::{Observation, PROTOCOL_VERSION, PeerId, SimTime};
use zenoh::bytes::ZBytes;
use zenoh_ext::{ZDeserializer, ZSerializer};

/// Netem -> peer, on `clock/tick/<peer>`: step every physics instant from `from` to `to` (both
/// included); the deliveries of the window, in the order to hand them to the peer, are the
/// envelopes (on `rx/<peer>`, or forwarded requests and replies) with these (instant, source,
/// sequence) keys, each handed at its instant.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Grant {
    pub from: SimTime,
    pub to: SimTime,
    pub deliveries: Vec<(SimTime, PeerId, u64)>,
}

/// Peer -> netem, on `clock/done/<peer>`: stepped through `t` (its grant's `to`), sent `sent`
/// envelopes stamped within the grant, and may next send on its own at `next_send`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Done {
    pub t: SimTime,
    pub sent: u32,
    pub next_send: SimTime,
}

fn header(s: &mut ZSerializer, kind: u8) {
    s.serialize(PROTOCOL_VERSION);
    s.serialize(kind);
}

// 0x10 and 0x11 were the one-step Tick and Done before windows; a reader of those rejects these.
const KIND_GRANT: u8 = 0x13;
const KIND_DONE: u8 = 0x14;
const KIND_START: u8 = 0x12;

pub fn encode_grant(grant: &Grant) -> ZBytes {
    let mut s = ZSerializer::new();
    header(&mut s, KIND_GRANT);
    s.serialize(grant.from.as_nanos());
    s.serialize(grant.to.as_nanos());
    s.serialize(grant.deliveries.len() as u32);
    for (at, src, seq) in &grant.deliveries {
        let (tag, id) = wire::peer_tag(*src);
        s.serialize(at.as_nanos());
        s.serialize(tag);
        s.serialize(id);
        s.serialize(*seq);
    }
    s.finish()
}

pub fn encode_done(done: &Done) -> ZBytes {
    let mut s = ZSerializer::new();
    header(&mut s, KIND_DONE);
    s.serialize(done.t.as_nanos());
    s.serialize(done.sent);
    s.serialize(done.next_send.as_nanos());
    s.finish()
}

/// Wall time: the instant simulated time 0 corresponds to, in ns since the UNIX epoch.
pub fn encode_start(unix_ns: u64) -> ZBytes {
    let mut s = ZSerializer::new();
    header(&mut s, KIND_START);
    s.serialize(unix_ns);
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

fn read_header(d: &mut ZDeserializer<'_>, kind: u8) -> Result<(), WireError> {
    let v: u8 = d.deserialize().map_err(|_| WireError::Truncated { field: "version" })?;
    if v != PROTOCOL_VERSION {
        return Err(WireError::WrongVersion { found: v, expected: PROTOCOL_VERSION });
    }
    let k: u8 = d.deserialize().map_err(|_| WireError::Truncated { field: "kind" })?;
    if k != kind {
        return Err(WireError::UnknownTag { what: "clock message", tag: k });
    }
    Ok(())
}

fn field<T: zenoh_ext::Deserialize>(d: &mut ZDeserializer<'_>, name: &'static str) -> Result<T, WireError> {
    d.deserialize().map_err(|_| WireError::Truncated { field: name })
}

/// A Grant, checked: its window is not empty and its deliveries are within it, in instant order.
pub fn decode_grant(bytes: &ZBytes) -> Result<Grant, WireError> {
    let mut d = ZDeserializer::new(bytes);
    read_header(&mut d, KIND_GRANT)?;
    let from = SimTime::from_nanos(field(&mut d, "grant.from")?);
    let to = SimTime::from_nanos(field(&mut d, "grant.to")?);
    let n: u32 = field(&mut d, "grant.count")?;
    let mut deliveries = Vec::with_capacity((n as usize).min(4096));
    for _ in 0..n {
        let at = SimTime::from_nanos(field(&mut d, "grant.at")?);
        let tag: u8 = field(&mut d, "grant.src tag")?;
        let id: u16 = field(&mut d, "grant.src id")?;
        let seq: u64 = field(&mut d, "grant.seq")?;
        deliveries.push((at, wire::peer_from_tag(tag, id)?, seq));
    }
    if !d.done() {
        return Err(WireError::TrailingBytes { count: 1 });
    }
    if to < from || deliveries.iter().any(|&(at, _, _)| at < from || at > to) {
        return Err(WireError::Unordered { field: "grant window" });
    }
    if !deliveries.windows(2).all(|w| w[0].0 <= w[1].0) {
        return Err(WireError::Unordered { field: "grant.at" });
    }
    Ok(Grant { from, to, deliveries })
}

pub fn decode_done(bytes: &ZBytes) -> Result<Done, WireError> {
    let mut d = ZDeserializer::new(bytes);
    read_header(&mut d, KIND_DONE)?;
    let done = Done {
        t: SimTime::from_nanos(field(&mut d, "done.t")?),
        sent: field(&mut d, "done.sent")?,
        next_send: SimTime::from_nanos(field(&mut d, "done.next_send")?),
    };
    if !d.done() {
        return Err(WireError::TrailingBytes { count: 1 });
    }
    Ok(done)
}

pub fn decode_start(bytes: &ZBytes) -> Result<u64, WireError> {
    let mut d = ZDeserializer::new(bytes);
    read_header(&mut d, KIND_START)?;
    let unix_ns = field(&mut d, "start.unix_ns")?;
    if !d.done() {
        return Err(WireError::TrailingBytes { count: 1 });
    }
    Ok(unix_ns)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EnergyLedger;

    #[test]
    fn clock_messages_round_trip_and_reject_garbage() {
        let ms = SimTime::from_millis;
        let grant = Grant {
            from: ms(17),
            to: ms(40),
            deliveries: vec![(ms(17), PeerId::Uav(2), 5), (ms(31), PeerId::Operator, 9)],
        };
        assert_eq!(decode_grant(&encode_grant(&grant)).unwrap(), grant);
        let done = Done { t: ms(3), sent: 4, next_send: ms(5) };
        assert_eq!(decode_done(&encode_done(&done)).unwrap(), done);
        assert_eq!(decode_start(&encode_start(123)).unwrap(), 123);
        assert!(decode_grant(&encode_done(&done)).is_err());
        // A delivery outside its window, a window that ends before it starts, deliveries out of order.
        for bad in [
            Grant { from: ms(17), to: ms(40), deliveries: vec![(ms(41), PeerId::Uav(2), 5)] },
            Grant { from: ms(17), to: ms(16), deliveries: vec![] },
            Grant {
                from: ms(17),
                to: ms(40),
                deliveries: vec![(ms(20), PeerId::Uav(2), 5), (ms(18), PeerId::Uav(3), 1)],
            },
        ] {
            assert!(decode_grant(&encode_grant(&bad)).is_err(), "{bad:?}");
        }
        assert!(decode_done(&ZBytes::from(vec![1u8])).is_err());
        let mut long = encode_start(123).to_bytes().into_owned();
        long.push(0);
        assert_eq!(decode_start(&ZBytes::from(long)), Err(WireError::TrailingBytes { count: 1 }));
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
