//! Property tests over `decode_bundle` (wire/src/handover.rs), the bundle a recorder receives from
//! every peer it records: arbitrary bytes and mutations of valid bundles (fuzzkit's bit flips,
//! overwrites, insertions, cuts, truncations, splices, edits of a length field) never panic;
//! whatever decodes is canonical (encoding it again gives the input); a refusal names where it
//! went wrong.

use proptest::prelude::*;
use teleswarm_fuzzkit::bytes::{apply, mutations};
use teleswarm_fuzzkit::no_panic;
use teleswarm_wire::WireError;
use teleswarm_wire::handover::{HandoverFile, decode_bundle, encode_bundle};

/// A valid bundle: any subset of the files in tag order, each with a few arbitrary bytes.
fn bundle() -> impl Strategy<Value = Vec<(HandoverFile, Vec<u8>)>> {
    (
        proptest::collection::vec(any::<bool>(), 4),
        proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..40), 4),
    )
        .prop_map(|(keep, data)| {
            HandoverFile::ALL.into_iter().zip(data).zip(keep).filter(|(_, k)| *k).map(|(f, _)| f).collect()
        })
}

/// Checks what a decode of `bytes` did: an accepted bundle re-encodes to `bytes`, a refusal
/// names its field or counts its trailing bytes.
fn check(bytes: &[u8]) {
    match no_panic("decode_bundle", bytes, || decode_bundle(bytes)) {
        Ok(files) => assert_eq!(encode_bundle(&files), bytes, "an accepted bundle is canonical"),
        Err(WireError::Truncated { field }) | Err(WireError::Unordered { field }) => {
            assert!(field.starts_with("bundle."), "{field}")
        }
        Err(WireError::TrailingBytes { count }) => assert!(count >= 1 && count < bytes.len()),
        Err(WireError::WrongVersion { found, .. }) => assert_eq!(Some(&found), bytes.first()),
        Err(WireError::UnknownTag { what, .. }) => assert_eq!(what, "handover file"),
        Err(e) => panic!("an error a bundle cannot give: {e}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn a_valid_bundle_round_trips(files in bundle()) {
        prop_assert_eq!(decode_bundle(&encode_bundle(&files)).unwrap(), files);
    }

    #[test]
    fn arbitrary_bytes_never_panic_and_what_decodes_is_canonical(bytes in proptest::collection::vec(any::<u8>(), 0..120)) {
        check(&bytes);
    }

    #[test]
    fn mutated_bundles_never_panic_and_what_decodes_is_canonical(
        files in bundle(),
        donor in bundle(),
        edits in mutations(),
    ) {
        let bytes = apply(encode_bundle(&files), &edits, &encode_bundle(&donor));
        check(&bytes);
    }
}
