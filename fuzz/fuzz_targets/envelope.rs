//! `decode_envelope` and `accept_envelope` on any bytes: no panic, and an accepted envelope
//! re-encodes to exactly the input (the encoding is canonical).
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleswarm_wire::{accept_envelope, decode_envelope, encode_envelope};
use zenoh::bytes::ZBytes;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(env) = decode_envelope(bytes) {
        assert_eq!(encode_envelope(&env), bytes, "not canonical");
        assert_eq!(accept_envelope(&ZBytes::from(bytes), env.run_id), Ok(env));
    }
});
