//! `decode_observation` and the ground-truth sample on `obs` on any bytes: no panic, and an
//! accepted one re-encodes to exactly the input.
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleswarm_wire::clock::{decode_obs_sample, encode_obs_sample};
use teleswarm_wire::{decode_observation, encode_observation};
use zenoh::bytes::ZBytes;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(obs) = decode_observation(bytes) {
        assert_eq!(encode_observation(&obs), bytes, "not canonical");
    }
    if let Ok((t, obs)) = decode_obs_sample(&ZBytes::from(bytes)) {
        assert_eq!(encode_obs_sample(t, &obs).to_bytes().as_ref(), bytes, "sample not canonical");
    }
});
