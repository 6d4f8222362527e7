//! Determinism pins for netem's random streams: the labels it derives a link's seeds from and
//! the first numbers of a counter stream (ChaCha8 seeded through `seed_from_u64`), written down
//! rather than recomputed. A change of label, of `rand`/`rand_chacha`'s seeding or of the stream
//! layout moves every delay and loss of every run, hence every trace hash, and two runs of the
//! same build would still agree. Update these deliberately (with proto/tests/determinism_pins.rs,
//! the trace hash pinned in tests/zenoh_transport.rs and the one README.md shows), never to make
//! a test pass.

use rand::Rng;
use teleswarm_netem::{CounterStreams, burst_stream_label, delay_stream_label, loss_stream_label};
use teleswarm_proto::{PeerId, stream_seed};

#[test]
fn determinism_pin_stream_labels() {
    let (op, u1, u2) = (PeerId::Operator, PeerId::Uav(1), PeerId::Uav(2));
    assert_eq!(delay_stream_label(u1, u2), "uav1->uav2", "determinism pin");
    assert_eq!(delay_stream_label(op, u1), "operator->uav1", "determinism pin");
    assert_eq!(loss_stream_label(u2, u1), "uav2->uav1/loss", "determinism pin");
    assert_eq!(burst_stream_label(u1, u2, 3), "uav1->uav2/burst/3", "determinism pin");
}

#[test]
fn determinism_pin_counter_stream_draws() {
    // The delay stream of uav1->uav2 in a run of seed 1, at events 0, 1 and 1000.
    let streams = CounterStreams::new(stream_seed(1, "uav1->uav2"));
    let draws: Vec<[u64; 2]> = [0u64, 1, 1000]
        .iter()
        .map(|&k| {
            let mut rng = streams.at(k);
            [rng.next_u64(), rng.next_u64()]
        })
        .collect();
    assert_eq!(draws, PINNED_DRAWS, "determinism pin: the counter streams moved (see this file's header)");
}

/// Pinned with rand 0.10 and rand_chacha 0.10 (Cargo.lock).
const PINNED_DRAWS: [[u64; 2]; 3] = [
    [0x1dd1_971f_1908_3797, 0x9f21_e2b9_147a_292a],
    [0x7461_7e2b_f9db_0ce2, 0xa0ee_81c0_3098_0b30],
    [0xf285_a782_7fc3_6e38, 0xc9c5_3d23_d758_184e],
];
