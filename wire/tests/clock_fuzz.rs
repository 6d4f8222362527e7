//! Property tests over the clock decoders (Grant and Done with the envelopes they carry, Start,
//! Passed, the observation sample): arbitrary bytes and mutations of valid messages (teleswarm-fuzzkit's bit
//! flips, cuts, truncations, splices, field edits) never panic; whatever decodes is canonical
//! (encoding it again gives the same bytes), so no two byte strings mean the same message; a
//! count or length field edited is refused as the truncation, trailing bytes or mismatch it made.
//! The envelope and observation decoders have the same checks in codec_fuzz.rs.

use proptest::prelude::*;
use teleswarm_fuzzkit::bytes::{add_le, apply, length_delta, mutations, read_le};
use teleswarm_fuzzkit::messages::{envelope, observation, peer};
use teleswarm_fuzzkit::no_panic;
use teleswarm_proto::{PROTOCOL_VERSION, SimTime, WireError};
use teleswarm_wire::clock::{
    Delivery, Done, Grant, Handed, decode_done, decode_grant, decode_obs_sample, decode_passed, decode_start,
    encode_done, encode_grant, encode_obs_sample, encode_passed, encode_start,
};
use zenoh::bytes::ZBytes;

/// Decodes `bytes` as every clock message; panics (failing the property) if a decoder panics,
/// accepts a non-canonical encoding or miscounts trailing bytes. Returns how many accepted it.
fn decode_all(bytes: &[u8]) -> usize {
    let z = ZBytes::from(bytes.to_vec());
    let out = no_panic("a clock decoder", bytes, || {
        (decode_grant(&z), decode_done(&z), decode_start(&z), decode_obs_sample(&z), decode_passed(&z))
    });
    let errors =
        [out.0.as_ref().err(), out.1.as_ref().err(), out.2.as_ref().err(), out.3.as_ref().err(), out.4.as_ref().err()];
    for e in errors.into_iter().flatten() {
        if let WireError::TrailingBytes { count } = e {
            assert!(*count >= 1 && *count < bytes.len(), "{count} trailing of {}", bytes.len());
        }
    }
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
    if let Ok(t) = &out.4 {
        assert_eq!(encode_passed(*t).to_bytes().as_ref(), bytes, "passed not canonical");
        accepted += 1;
    }
    accepted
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
    let obs = (any::<u64>(), observation())
        .prop_map(|(t, o)| encode_obs_sample(SimTime::from_nanos(t), &o).to_bytes().into_owned());
    prop_oneof![
        grant().prop_map(|g| encode_grant(&g).to_bytes().into_owned()),
        done().prop_map(|d| encode_done(&d).to_bytes().into_owned()),
        any::<u64>().prop_map(|t| encode_start(t).to_bytes().into_owned()),
        any::<u64>().prop_map(|t| encode_passed(SimTime::from_nanos(t)).to_bytes().into_owned()),
        obs,
    ]
}

fn bytes_of(z: ZBytes) -> Vec<u8> {
    z.to_bytes().into_owned()
}

/// Offsets of a Grant's delivery count (u32) and, if its first delivery is carried, of that
/// envelope's length field (u32): version, kind, from, to; then at, how.
const GRANT_COUNT_AT: usize = 2 + 8 + 8;
const GRANT_FIRST_LEN_AT: usize = GRANT_COUNT_AT + 4 + 8 + 1;
/// A Done's count: version, kind, t, next_send, queried; its first length after the dst peer.
const DONE_COUNT_AT: usize = 2 + 8 + 8 + 4;
const DONE_FIRST_LEN_AT: usize = DONE_COUNT_AT + 4 + 3;

/// What a count edited from `old` to `new` must give: a truncation, or as many trailing bytes
/// as the entries past `new` take (`kept_len` is the length of the message with `new` entries).
fn check_count_edit<T: std::fmt::Debug>(out: Result<T, WireError>, old: u64, new: u64, total: usize, kept_len: usize) {
    match out {
        Err(WireError::Truncated { .. }) if new > old => {}
        Err(WireError::TrailingBytes { count }) if new < old => assert_eq!(count, total - kept_len),
        other => panic!("count {old} edited to {new}: {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        decode_all(&bytes);
    }

    /// The current version and a clock kind byte first, random after: reaches the field parsers.
    #[test]
    fn plausible_headers_never_panic(kind in 0x12u8..=0x15, rest in prop::collection::vec(any::<u8>(), 0..120)) {
        let mut bytes = vec![PROTOCOL_VERSION, kind];
        bytes.extend(rest);
        decode_all(&bytes);
    }

    #[test]
    fn valid_messages_decode_and_mutations_never_panic(bytes in valid_messages(), donor in valid_messages(), ms in mutations()) {
        prop_assert!(decode_all(&bytes) >= 1, "a valid message was refused: {:02x?}", bytes);
        decode_all(&apply(bytes, &ms, &donor));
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

    /// Bytes after a complete message are refused, counted right.
    #[test]
    fn trailing_bytes_are_counted(g in grant(), d in done(), t in any::<u64>(), extra in prop::collection::vec(any::<u8>(), 1..20)) {
        let with = |mut b: Vec<u8>| { b.extend(&extra); ZBytes::from(b) };
        let want = Err(WireError::TrailingBytes { count: extra.len() });
        prop_assert_eq!(decode_grant(&with(bytes_of(encode_grant(&g)))).map(|_| ()), want.clone());
        prop_assert_eq!(decode_done(&with(bytes_of(encode_done(&d)))).map(|_| ()), want.clone());
        prop_assert_eq!(decode_start(&with(bytes_of(encode_start(t)))).map(|_| ()), want.clone());
        let passed = encode_passed(SimTime::from_nanos(t));
        prop_assert_eq!(decode_passed(&with(bytes_of(passed))).map(|_| ()), want);
    }

    /// A Grant's delivery count edited: refused, as the truncation or the trailing deliveries it made.
    #[test]
    fn an_edited_grant_count_is_refused(g in grant(), delta in length_delta()) {
        let mut bytes = bytes_of(encode_grant(&g));
        let old = read_le(&bytes, GRANT_COUNT_AT, 4);
        prop_assert_eq!(old, g.deliveries.len() as u64);
        add_le(&mut bytes, GRANT_COUNT_AT, 4, delta);
        let new = read_le(&bytes, GRANT_COUNT_AT, 4);
        prop_assume!(new != old);
        let kept = Grant { deliveries: g.deliveries[..(new.min(old) as usize)].to_vec(), ..g.clone() };
        let out = decode_grant(&ZBytes::from(bytes.clone()));
        check_count_edit(out, old, new, bytes.len(), bytes_of(encode_grant(&kept)).len());
    }

    /// A Done's envelope count edited, likewise.
    #[test]
    fn an_edited_done_count_is_refused(d in done(), delta in length_delta()) {
        let mut bytes = bytes_of(encode_done(&d));
        let old = read_le(&bytes, DONE_COUNT_AT, 4);
        prop_assert_eq!(old, d.sent.len() as u64);
        add_le(&mut bytes, DONE_COUNT_AT, 4, delta);
        let new = read_le(&bytes, DONE_COUNT_AT, 4);
        prop_assume!(new != old);
        let kept = Done { sent: d.sent[..(new.min(old) as usize)].to_vec(), ..d.clone() };
        let out = decode_done(&ZBytes::from(bytes.clone()));
        check_count_edit(out, old, new, bytes.len(), bytes_of(encode_done(&kept)).len());
    }

    /// A carried envelope's length field edited: refused as a mismatch naming both lengths.
    #[test]
    fn an_edited_envelope_length_is_refused(g in grant(), d in done(), delta in length_delta()) {
        let carried_first = matches!(g.deliveries.first(), Some(Delivery { what: Handed::Carried(_), .. }));
        let cases = [
            (carried_first, bytes_of(encode_grant(&g)), GRANT_FIRST_LEN_AT, "grant.len"),
            (!d.sent.is_empty(), bytes_of(encode_done(&d)), DONE_FIRST_LEN_AT, "done.len"),
        ];
        for (applies, mut bytes, at, field) in cases {
            if !applies {
                continue;
            }
            let actual = read_le(&bytes, at, 4) as usize;
            add_le(&mut bytes, at, 4, delta);
            let declared = read_le(&bytes, at, 4) as usize;
            if declared == actual {
                continue;
            }
            let z = ZBytes::from(bytes);
            let out = if field == "grant.len" { decode_grant(&z).map(|_| ()) } else { decode_done(&z).map(|_| ()) };
            prop_assert_eq!(out, Err(WireError::LengthMismatch { field, declared, actual }));
        }
    }
}
