//! `decode_grant` (the conductor's Tick: a window and its deliveries) and `decode_start` on any
//! bytes: no panic, and an accepted message re-encodes to exactly the input.
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleswarm_wire::clock::{decode_grant, decode_start, encode_grant, encode_start};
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
});
