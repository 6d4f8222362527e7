//! `decode_done` (a peer's end of a window, with the envelopes it sent) on any bytes: no panic,
//! and an accepted Done re-encodes to exactly the input.
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleswarm_wire::clock::{decode_done, encode_done};
use zenoh::bytes::ZBytes;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(done) = decode_done(&ZBytes::from(bytes)) {
        assert_eq!(encode_done(&done).to_bytes().as_ref(), bytes, "not canonical");
    }
});
