//! `decode_grant` (the conductor's Tick: a window and its deliveries), `decode_start` and
//! `decode_passed` on any bytes: no panic, and an accepted message re-encodes to exactly the input.
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleswarm_wire::clock::{decode_grant, decode_passed, decode_start, encode_grant, encode_passed, encode_start};
use zenoh::bytes::ZBytes;

fuzz_target!(|bytes: &[u8]| {
    let z = ZBytes::from(bytes);
    if let Ok(grant) = decode_grant(&z) {
        assert_eq!(encode_grant(&grant).to_bytes().as_ref(), bytes, "not canonical");
        assert!(grant.from <= grant.to && grant.deliveries.windows(2).all(|w| w[0].at <= w[1].at));
    }
    if let Ok(t) = decode_start(&z) {
        assert_eq!(encode_start(t).to_bytes().as_ref(), bytes, "start not canonical");
    }
    if let Ok(t) = decode_passed(&z) {
        assert_eq!(encode_passed(t).to_bytes().as_ref(), bytes, "passed not canonical");
    }
});
