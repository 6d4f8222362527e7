//! Determinism pins: values that must not change from one build, platform or release to the
//! next, written down here rather than recomputed. Every other determinism test compares two runs
//! of one build, which a change to the seed derivation would pass.
//!
//! If one of these fails, a change moved every random stream of every run: the delays, the
//! losses, the bursts and the run ids, hence every trace hash. That may be deliberate (a new
//! derivation); then update these values in the same commit, along with the trace hash pinned in
//! tests/zenoh_transport.rs and the hash README.md shows, and say so in the commit message.
//! Never update them to make a test pass without knowing why they moved.

use teleswarm_proto::stream_seed;

/// (scenario seed, stream label, stream seed). The labels are the ones netem and the drivers
/// use: a link's delay stream `<src>-><dst>`, its loss stream `<src>-><dst>/loss`, a burst
/// fault's stream `<src>-><dst>/burst/<k>`, and the scenario's name for the run id. The values
/// were computed independently (a Python transcription of the FNV-1a and SplitMix64 steps in
/// proto/src/seed.rs) and agree with the code.
const STREAM_SEEDS: [(u64, &str, u64); 11] = [
    (1, "uav1->uav2", 0x5248_e8f2_7e62_28ab),
    (1, "uav2->uav1", 0xf801_639c_2891_d387),
    (1, "operator->uav1", 0x344a_132d_62ea_7e85),
    (1, "uav1->operator", 0xd0e5_088e_13a0_eb77),
    (1, "uav1->uav2/loss", 0xee7a_30e1_8f16_fe7c),
    (1, "uav3->uav4/burst/0", 0xa357_e7bf_c365_46dd),
    (1, "paper", 0x5149_4b69_6b70_c4a0),
    (2, "uav1->uav2", 0x1c5b_a45c_475c_88d8),
    (2, "paper", 0xb301_045a_be01_063c),
    (0, "", 0x5b21_f68f_fa77_f14c),
    (u64::MAX, "uav5->uav4", 0x2981_a643_fd9f_f84e),
];

#[test]
fn determinism_pin_stream_seeds() {
    for (seed, label, pinned) in STREAM_SEEDS {
        assert_eq!(
            stream_seed(seed, label),
            pinned,
            "determinism pin: stream_seed({seed}, {label:?}) moved (see this file's header before updating it)"
        );
    }
}
