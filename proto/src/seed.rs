//! Deterministic seeds for independent random streams: one per (scenario seed, label),
//! where the label names a peer or a directed link. No global randomness anywhere.

/// SplitMix64 finaliser: a bijective 64-bit mixer (Steele, Lea, Flood 2014).
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of the random stream named `label` in a run seeded with `seed`.
/// FNV-1a over the label, mixed with the run seed; stable across platforms and releases.
pub fn stream_seed(seed: u64, label: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in label.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    splitmix64(splitmix64(seed) ^ h)
}

/// The `run_id` every envelope of the Zenoh run named `run` carries (the `<run>` of its keys,
/// docs/wire.md): the stream seed of the name under seed 0, so that two runs with different names
/// drop each other's envelopes. It depends on the name alone, not on the scenario or its seed.
pub fn run_id(run: &str) -> u64 {
    stream_seed(0, run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_label_and_seed_and_are_stable() {
        assert_ne!(stream_seed(1, "uav1->uav2"), stream_seed(1, "uav2->uav1"));
        assert_ne!(stream_seed(1, "uav1->uav2"), stream_seed(2, "uav1->uav2"));
        assert_eq!(stream_seed(7, "operator->uav1"), stream_seed(7, "operator->uav1"));
        // docs/wire.md gives this value, and docs/examples/decode.py computes it the same way.
        assert_eq!(run_id("teleswarm"), 0x5bcd_adc1_df2e_518e);
    }
}
