//! Property tests over the envelope and observation decoders (`decode_envelope`,
//! `decode_observation`, `accept_envelope`): arbitrary bytes and mutations of valid encodings of
//! every body and observation kind (bit flips, overwrites, insertions, cuts, truncations, splices
//! from another message, edits of a count field) never panic; whatever decodes is canonical
//! (encoding it again gives the input); a refusal names the field, and a count edited by `d`
//! is refused as exactly the truncation or the `d` entries of trailing bytes it made.
//! tests/wire.rs has the exhaustive byte-flip pass over its fixed samples.

use proptest::prelude::*;
use teleswarm_fuzzkit::bytes::{add_le, apply, length_delta, mutations, read_le};
use teleswarm_fuzzkit::messages::{envelope, observation};
use teleswarm_fuzzkit::no_panic;
use teleswarm_proto::{Body, Envelope, Observation, PROTOCOL_VERSION};
use teleswarm_wire::{
    ENERGY_LINK_LEN, ENVELOPE_HEADER_LEN, WireError, accept_envelope, decode_envelope, decode_observation,
    encode_envelope, encode_observation, observation_encoded_len,
};
use zenoh::bytes::ZBytes;

/// Checks what an error says against the input: a truncation names a field, trailing bytes are
/// counted right, a wrong version is the first byte.
fn check_error(e: &WireError, bytes: &[u8], decoded_len: Option<usize>) {
    let shown = e.to_string();
    match e {
        WireError::Truncated { field } | WireError::NonFinite { field, .. } | WireError::Unordered { field } => {
            assert!(!field.is_empty() && shown.contains(field), "{shown}")
        }
        WireError::TrailingBytes { count } => {
            assert!(*count >= 1 && *count < bytes.len(), "{count} trailing of {}", bytes.len());
            if let Some(used) = decoded_len {
                assert_eq!(*count, bytes.len() - used, "trailing count");
            }
        }
        WireError::WrongVersion { found, expected } => {
            assert_eq!((Some(found), *expected), (bytes.first(), PROTOCOL_VERSION), "{shown}")
        }
        WireError::UnknownTag { what, .. } => assert!(shown.contains(what), "{shown}"),
        WireError::InvalidPeerId { .. } | WireError::LengthMismatch { .. } => assert!(!shown.is_empty()),
    }
}

/// Decodes `bytes` both ways and as an accepted envelope of its own run; fails on a panic, on an
/// accepted message that re-encodes differently, or on an error that misdescribes the input.
fn decode_anything(bytes: &[u8]) -> (Result<Envelope, WireError>, Result<Observation, WireError>) {
    let (e, o) = no_panic("decoding", bytes, || (decode_envelope(bytes), decode_observation(bytes)));
    match &e {
        Ok(env) => {
            assert_eq!(encode_envelope(env), bytes, "envelope not canonical");
            let accepted = no_panic("accept_envelope", bytes, || accept_envelope(&ZBytes::from(bytes), env.run_id));
            assert_eq!(accepted.as_ref(), Ok(env));
        }
        Err(err) => check_error(err, bytes, None),
    }
    match &o {
        Ok(obs) => assert_eq!(encode_observation(obs), bytes, "observation not canonical"),
        Err(err) => check_error(err, bytes, None),
    }
    (e, o)
}

/// Where a list's u16 count sits in an envelope, and how many bytes one entry takes.
fn list_count(env: &Envelope) -> Option<(usize, usize)> {
    match env.body {
        Body::TopologyReport(_) => Some((ENVELOPE_HEADER_LEN + 2 + 8 + 24, 2)),
        Body::TopologyPrepare(_) | Body::TopologyCommit(_) => Some((ENVELOPE_HEADER_LEN + 8 + 8, 4)),
        _ => None,
    }
}

/// What a count field edited from `old` to `new` must give: a truncation inside the list, or
/// exactly the dropped entries as trailing bytes.
fn check_count_edit<T: std::fmt::Debug>(out: Result<T, WireError>, old: u64, new: u64, entry: usize, list: &str) {
    match out {
        Err(WireError::Truncated { field }) if new > old => assert!(field.starts_with(list), "{field}"),
        Err(WireError::TrailingBytes { count }) if new < old => assert_eq!(count, (old - new) as usize * entry),
        other => panic!("count {old} edited to {new}: {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let _ = decode_anything(&bytes);
    }

    /// The right version first and small tags where the header has them: reaches the bodies.
    #[test]
    fn plausible_headers_never_panic(mut bytes in prop::collection::vec(any::<u8>(), 30..160), src in 0u8..3, body in 0u8..11) {
        bytes[0] = PROTOCOL_VERSION;
        bytes[9] = src;
        bytes[ENVELOPE_HEADER_LEN - 1] = body;
        let _ = decode_anything(&bytes);
        bytes[1] = src;
        let _ = decode_anything(&bytes);
    }

    #[test]
    fn mutated_envelopes_never_panic(env in envelope(), donor in envelope(), ms in mutations()) {
        let bytes = encode_envelope(&env);
        prop_assert_eq!(decode_anything(&bytes).0.map(|e| encode_envelope(&e)), Ok(bytes.clone()));
        let _ = decode_anything(&apply(bytes, &ms, &encode_envelope(&donor)));
    }

    #[test]
    fn mutated_observations_never_panic(obs in observation(), donor in observation(), ms in mutations()) {
        let bytes = encode_observation(&obs);
        prop_assert_eq!(decode_anything(&bytes).1.map(|o| encode_observation(&o)), Ok(bytes.clone()));
        let _ = decode_anything(&apply(bytes, &ms, &encode_observation(&donor)));
    }

    #[test]
    fn every_truncation_is_refused_as_truncated(env in envelope(), obs in observation()) {
        let (env_bytes, obs_bytes) = (encode_envelope(&env), encode_observation(&obs));
        for len in 0..env_bytes.len() {
            let out = decode_anything(&env_bytes[..len]).0;
            prop_assert!(matches!(out, Err(WireError::Truncated { .. })), "envelope prefix {}: {:?}", len, out);
        }
        for len in 0..obs_bytes.len() {
            let out = decode_anything(&obs_bytes[..len]).1;
            prop_assert!(matches!(out, Err(WireError::Truncated { .. })), "observation prefix {}: {:?}", len, out);
        }
    }

    /// The silent list's or arcs' u16 count edited: refused, as the truncation or the trailing bytes it made.
    #[test]
    fn an_edited_list_count_is_refused(env in envelope().prop_filter("a list body", |e| list_count(e).is_some()), delta in length_delta()) {
        let (at, entry) = list_count(&env).unwrap();
        let mut bytes = encode_envelope(&env);
        let old = read_le(&bytes, at, 2);
        add_le(&mut bytes, at, 2, delta);
        let new = read_le(&bytes, at, 2);
        prop_assume!(new != old);
        let list = match env.body { Body::TopologyReport(_) => "TopologyReport.silent", _ => "Topology" };
        check_count_edit(decode_anything(&bytes).0, old, new, entry, list);
    }

    /// The energy block's u16 link count edited, likewise.
    #[test]
    fn an_edited_link_count_is_refused(obs in observation(), delta in length_delta()) {
        let mut bytes = encode_observation(&obs);
        prop_assert_eq!(bytes.len(), observation_encoded_len(&obs));
        let links = obs.energy().link_count();
        let at = bytes.len() - links * ENERGY_LINK_LEN - 2;
        prop_assert_eq!(read_le(&bytes, at, 2), links as u64);
        add_le(&mut bytes, at, 2, delta);
        let new = read_le(&bytes, at, 2);
        prop_assume!(new != links as u64);
        check_count_edit(decode_anything(&bytes).1, links as u64, new, ENERGY_LINK_LEN, "energy.link");
    }
}
