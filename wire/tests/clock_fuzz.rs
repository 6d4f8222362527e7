//! Property tests over the clock decoders (Grant and Done with the envelopes they carry, Start, the
//! observation sample): arbitrary bytes and mutations of valid messages never panic, and whatever decodes is canonical (encoding
//! it again gives the same bytes), so no two byte strings mean the same message. The envelope and
//! observation decoders have the same checks in tests/wire.rs.

use proptest::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};
use teleswarm_proto::{
    Body, EnergyLedger, Envelope, LeaderFeedback, Observation, PROTOCOL_VERSION, PeerId, SimTime, TopologyReport,
};
use teleswarm_wire::clock::{
    Delivery, Done, Grant, Handed, decode_done, decode_grant, decode_obs_sample, decode_start, encode_done,
    encode_grant, encode_obs_sample, encode_start,
};
use zenoh::bytes::ZBytes;

/// Decodes `bytes` as every clock message; panics (failing the property) if a decoder panics or
/// accepts a non-canonical encoding. Returns how many decoders accepted it.
fn decode_all(bytes: &[u8]) -> usize {
    let z = ZBytes::from(bytes.to_vec());
    let out =
        catch_unwind(AssertUnwindSafe(|| (decode_grant(&z), decode_done(&z), decode_start(&z), decode_obs_sample(&z))))
            .unwrap_or_else(|_| panic!("a clock decoder panicked on {bytes:02x?}"));
    let mut accepted = 0;
    if let Ok(g) = &out.0 {
        assert_eq!(encode_grant(g).to_bytes().as_ref(), bytes, "grant not canonical");
        accepted += 1;
    }
    if let Ok(d) = &out.1 {
        assert_eq!(encode_done(d).to_bytes().as_ref(), bytes, "done not canonical");
        accepted += 1;
    }
    if let Ok(s) = &out.2 {
        assert_eq!(encode_start(*s).to_bytes().as_ref(), bytes, "start not canonical");
        accepted += 1;
    }
    if let Ok((t, o)) = &out.3 {
        assert_eq!(encode_obs_sample(*t, o).to_bytes().as_ref(), bytes, "obs sample not canonical");
        accepted += 1;
    }
    accepted
}

fn peer() -> impl Strategy<Value = PeerId> {
    prop_oneof![Just(PeerId::Operator), Just(PeerId::Netem), (1u16..=u16::MAX).prop_map(PeerId::Uav)]
}

/// A valid envelope: a fixed-size body or one with a list (its length then varies).
fn envelope() -> impl Strategy<Value = Envelope> {
    let finite = || any::<[f64; 3]>().prop_map(|v| v.map(|x| if x.is_finite() { x } else { 0.5 }));
    let body = prop_oneof![
        finite().prop_map(|v| Body::LeaderFeedback(LeaderFeedback { velocity_m_s: v })),
        (1u16..50, any::<u64>(), finite(), prop::collection::vec(1u16..50, 0..4)).prop_map(|(id, epoch, p, silent)| {
            Body::TopologyReport(TopologyReport { id, epoch, position_m: p, silent })
        }),
    ];
    (peer(), any::<u64>(), any::<u64>(), any::<u64>(), body).prop_map(|(src, run_id, seq, t, body)| Envelope {
        version: PROTOCOL_VERSION,
        run_id,
        src,
        seq,
        sent_at: SimTime::from_nanos(t),
        body,
    })
}

/// How a delivery travels: carried, or named.
fn handed() -> impl Strategy<Value = Handed> {
    prop_oneof![
        envelope().prop_map(Handed::Carried),
        (peer(), any::<u64>()).prop_map(|(src, seq)| Handed::Queried { src, seq }),
    ]
}

/// A valid Grant: a window and deliveries inside it, in instant order.
fn grant() -> impl Strategy<Value = Grant> {
    (0u64..1u64 << 40, 0u64..5_000, prop::collection::vec((any::<u64>(), handed()), 0..12)).prop_map(
        |(from, len, raw)| {
            let (from, to) = (SimTime::from_nanos(from), SimTime::from_nanos(from + len));
            let mut deliveries: Vec<Delivery> = raw
                .into_iter()
                .map(|(at, what)| Delivery { at: SimTime::from_nanos(from.as_nanos() + at % (len + 1)), what })
                .collect();
            deliveries.sort_by_key(|d| d.at);
            Grant { from, to, deliveries }
        },
    )
}

/// A valid Done: any instants, and carried envelopes to any peers.
fn done() -> impl Strategy<Value = Done> {
    (any::<u64>(), any::<u64>(), any::<u32>(), prop::collection::vec((peer(), envelope()), 0..6)).prop_map(
        |(t, next, queried, sent)| Done {
            t: SimTime::from_nanos(t),
            next_send: SimTime::from_nanos(next),
            queried,
            sent,
        },
    )
}

fn valid_messages() -> impl Strategy<Value = Vec<u8>> {
    let obs = (any::<[f64; 3]>(), 1u16..100, any::<u64>()).prop_map(|(p, id, t)| {
        let o = Observation::Uav {
            id,
            position_m: p.map(|x| if x.is_finite() { x } else { 0.0 }),
            velocity_m_s: [0.0; 3],
            commanded_velocity_m_s: None,
            energy: EnergyLedger::default(),
        };
        encode_obs_sample(SimTime::from_nanos(t), &o).to_bytes().into_owned()
    });
    prop_oneof![
        grant().prop_map(|g| encode_grant(&g).to_bytes().into_owned()),
        done().prop_map(|d| encode_done(&d).to_bytes().into_owned()),
        any::<u64>().prop_map(|t| encode_start(t).to_bytes().into_owned()),
        obs,
    ]
}

/// A mutation of a message: overwrite, insert or cut a few bytes at an offset.
#[derive(Debug, Clone)]
enum Mutation {
    Overwrite(usize, u8),
    Insert(usize, u8),
    Cut(usize, usize),
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(
        prop_oneof![
            (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Overwrite(i, b)),
            (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Insert(i, b)),
            (any::<usize>(), 1usize..9).prop_map(|(i, n)| Mutation::Cut(i, n)),
        ],
        1..4,
    )
}

fn mutate(mut bytes: Vec<u8>, ms: &[Mutation]) -> Vec<u8> {
    for m in ms {
        let n = bytes.len().max(1);
        match *m {
            Mutation::Overwrite(i, b) if !bytes.is_empty() => bytes[i % n] = b,
            Mutation::Insert(i, b) => bytes.insert(i % (bytes.len() + 1), b),
            Mutation::Cut(i, k) if !bytes.is_empty() => {
                let at = i % n;
                bytes.drain(at..(at + k).min(bytes.len()));
            }
            _ => {}
        }
    }
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        decode_all(&bytes);
    }

    /// Version 1 and a clock kind byte first, random after: reaches the field parsers.
    #[test]
    fn plausible_headers_never_panic(kind in 0x12u8..=0x14, rest in prop::collection::vec(any::<u8>(), 0..120)) {
        let mut bytes = vec![1u8, kind];
        bytes.extend(rest);
        decode_all(&bytes);
    }

    #[test]
    fn valid_messages_decode_and_mutations_never_panic(bytes in valid_messages(), ms in mutations()) {
        prop_assert!(decode_all(&bytes) >= 1, "a valid message was refused: {:02x?}", bytes);
        decode_all(&mutate(bytes, &ms));
    }

    #[test]
    fn every_truncation_of_a_valid_grant_is_refused(g in grant()) {
        let bytes = encode_grant(&g).to_bytes().into_owned();
        prop_assert_eq!(&decode_grant(&ZBytes::from(bytes.clone())).unwrap(), &g);
        for len in 0..bytes.len() {
            prop_assert!(decode_grant(&ZBytes::from(bytes[..len].to_vec())).is_err(), "prefix {len} accepted");
        }
    }

    #[test]
    fn every_truncation_of_a_valid_done_is_refused(d in done()) {
        let bytes = encode_done(&d).to_bytes().into_owned();
        prop_assert_eq!(&decode_done(&ZBytes::from(bytes.clone())).unwrap(), &d);
        for len in 0..bytes.len() {
            prop_assert!(decode_done(&ZBytes::from(bytes[..len].to_vec())).is_err(), "prefix {len} accepted");
        }
    }
}
