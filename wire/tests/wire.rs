//! The wire encoding: round trips, the exact layout (the one docs/wire.md shows), every
//! rejection, and a fuzz pass proving that malformed input is an error, never a panic.

mod common;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{AssertUnwindSafe, catch_unwind};
use teleswarm_proto::energy::{Direction, LinkTally, Tally};
use teleswarm_proto::{
    Arc, Body, EnergyLedger, Envelope, LeaderFeedback, MasterCommand, Observation, PROTOCOL_VERSION, PeerId, SimTime,
    TopologyCommit, TopologyPrepare, TopologyReport, TopologyVote, UavState, WireError,
};
use teleswarm_wire::{
    ENERGY_FIXED_LEN, decode_envelope, decode_envelope_zbytes, decode_observation, decode_observation_zbytes,
    encode_envelope, encode_envelope_zbytes, encode_observation, encode_observation_zbytes, envelope_encoded_len,
    observation_encoded_len,
};
use zenoh::bytes::ZBytes;

fn envelope(src: PeerId, body: Body) -> Envelope {
    Envelope { version: PROTOCOL_VERSION, run_id: 7, src, seq: 3, sent_at: SimTime::from_millis(1234), body }
}

fn uav_state(id: u16, p: [f64; 3], v: [f64; 3], r: [f64; 3]) -> Body {
    Body::UavState(UavState { id, position_m: p, velocity_m_s: v, reference_velocity_m_s: r, yaw_rad: -2.75 })
}

/// Awkward floats: signed zeros, subnormals, the extremes, values with no short decimal form.
const EXTREME_F64: [f64; 12] = [
    -0.0,
    0.0,
    5e-324, // the smallest subnormal
    -5e-324,
    f64::MIN_POSITIVE / 2.0, // a subnormal with many bits set
    f64::MIN_POSITIVE,       // the smallest normal
    f64::MAX,
    f64::MIN,
    f64::EPSILON,
    1.0 + f64::EPSILON,
    std::f64::consts::PI,
    -1.0 / 3.0,
];

fn extreme_vec3(i: usize) -> [f64; 3] {
    [EXTREME_F64[i % 12], EXTREME_F64[(i + 1) % 12], EXTREME_F64[(i + 2) % 12]]
}

/// A sample of valid envelopes: every body, every kind of source, ordinary and extreme values.
fn sample_envelopes() -> Vec<Envelope> {
    let mut out = vec![
        envelope(PeerId::Uav(2), uav_state(2, [1.0, 2.0, -3.5], [0.1, -0.2, 0.3], [0.5, 0.0, 0.0])),
        envelope(PeerId::Operator, Body::MasterCommand(MasterCommand { stylus_position_m: [0.01, -0.02, 0.03] })),
        envelope(PeerId::Uav(1), Body::LeaderFeedback(LeaderFeedback { velocity_m_s: [0.4, 0.5, -0.6] })),
        envelope(PeerId::Netem, Body::MasterCommand(MasterCommand { stylus_position_m: [0.0; 3] })),
        envelope(
            PeerId::Uav(3),
            Body::TopologyReport(TopologyReport { id: 3, epoch: 7, position_m: [1.5, -2.0, 0.25], silent: vec![1, 4] }),
        ),
        envelope(
            PeerId::Uav(2),
            Body::TopologyReport(TopologyReport { id: 2, epoch: 0, position_m: [0.0; 3], silent: vec![] }),
        ),
        envelope(
            PeerId::Uav(1),
            Body::TopologyPrepare(TopologyPrepare {
                epoch: u64::MAX,
                switch_at: SimTime::from_nanos(3_800_000_000),
                arcs: arcs(9),
            }),
        ),
        envelope(
            PeerId::Uav(1),
            Body::TopologyPrepare(TopologyPrepare { epoch: 1, switch_at: SimTime::ZERO, arcs: vec![] }),
        ),
        envelope(PeerId::Uav(4), Body::TopologyVote(TopologyVote { epoch: 2, id: 4, accept: true })),
        envelope(PeerId::Uav(5), Body::TopologyVote(TopologyVote { epoch: 2, id: 5, accept: false })),
        envelope(
            PeerId::Uav(1),
            Body::TopologyCommit(TopologyCommit { epoch: 2, switch_at: SimTime::from_nanos(u64::MAX), arcs: arcs(20) }),
        ),
        envelope(PeerId::Netem, Body::PeerLost(teleswarm_proto::PeerLost { peer: PeerId::Uav(3) })),
        envelope(PeerId::Netem, Body::PeerLost(teleswarm_proto::PeerLost { peer: PeerId::Operator })),
        envelope(PeerId::Uav(2), Body::HandoverOffer(teleswarm_proto::Handover { leader: 2 })),
        envelope(PeerId::Operator, Body::HandoverAccept(teleswarm_proto::Handover { leader: 2 })),
        envelope(
            PeerId::Uav(4),
            Body::EnvironmentReport(teleswarm_proto::EnvironmentReport { force_n: [-0.75, 0.0, -0.0] }),
        ),
    ];
    for i in 0..12 {
        let body = match i % 3 {
            0 => uav_state(u16::MAX, extreme_vec3(i), extreme_vec3(i + 3), extreme_vec3(i + 6)),
            1 => Body::MasterCommand(MasterCommand { stylus_position_m: extreme_vec3(i) }),
            _ => Body::LeaderFeedback(LeaderFeedback { velocity_m_s: extreme_vec3(i) }),
        };
        let src = [PeerId::Operator, PeerId::Uav(u16::MAX), PeerId::Netem, PeerId::Uav(1)][i % 4];
        out.push(Envelope {
            version: PROTOCOL_VERSION,
            run_id: if i % 2 == 0 { u64::MAX } else { 0 },
            src,
            seq: u64::MAX - i as u64,
            sent_at: SimTime::from_nanos(if i % 2 == 0 { u64::MAX } else { 0 }),
            body,
        });
    }
    out
}

fn arcs(n: u16) -> Vec<Arc> {
    (0..n).map(|k| Arc { listener: k % 5 + 1, source: u16::MAX - k }).collect()
}

/// A ledger with links to every kind of peer, both directions, and awkward joules.
fn sample_ledger(i: usize) -> EnergyLedger {
    let t = |k: usize| Tally { messages: k as u64, bits: u64::MAX - k as u64, joules: EXTREME_F64[(i + k) % 12].abs() };
    let links = [
        (PeerId::Operator, Direction::Tx),
        (PeerId::Operator, Direction::Rx),
        (PeerId::Uav(2), Direction::Rx),
        (PeerId::Uav(u16::MAX), Direction::Tx),
        (PeerId::Netem, Direction::Rx),
    ];
    let links =
        links.iter().take(i % 6).enumerate().map(|(k, &(peer, direction))| LinkTally { peer, direction, tally: t(k) });
    EnergyLedger::from_parts(t(7), t(8), i as u64, u64::MAX, links)
}

fn sample_observations() -> Vec<Observation> {
    let mut out = vec![
        Observation::Uav {
            id: 1,
            position_m: [0.0, 0.0, 10.0],
            velocity_m_s: [0.5, 0.0, 0.0],
            commanded_velocity_m_s: Some([0.5, 0.0, 0.0]),
            energy: EnergyLedger::default(),
        },
        Observation::Uav {
            id: 3,
            position_m: [-2.0, 1.0, 10.0],
            velocity_m_s: [0.4, 0.1, 0.0],
            commanded_velocity_m_s: None,
            energy: EnergyLedger::default(),
        },
        Observation::Operator {
            stylus_position_m: [0.01, 0.0, -0.01],
            feedback_force_n: [-0.3, 0.0, 0.0],
            hand_force_n: [0.5, 0.1, 0.0],
            energy: EnergyLedger::default(),
        },
    ];
    for i in 0..6 {
        out.push(Observation::Uav {
            id: u16::MAX,
            position_m: extreme_vec3(i),
            velocity_m_s: extreme_vec3(i + 4),
            commanded_velocity_m_s: (i % 2 == 0).then(|| extreme_vec3(i + 8)),
            energy: sample_ledger(i),
        });
        out.push(Observation::Operator {
            stylus_position_m: extreme_vec3(i),
            feedback_force_n: extreme_vec3(i + 4),
            hand_force_n: extreme_vec3(i + 8),
            energy: sample_ledger(i + 3),
        });
    }
    out
}

/// `PartialEq` on f64 says -0.0 == 0.0; the wire must keep every bit, so compare bits.
fn envelope_bits(e: &Envelope) -> String {
    format!("{e:?} {:?}", body_floats(&e.body).iter().map(|x| x.to_bits()).collect::<Vec<_>>())
}

fn body_floats(b: &Body) -> Vec<f64> {
    match b {
        Body::UavState(s) => [s.position_m, s.velocity_m_s, s.reference_velocity_m_s].concat(),
        Body::MasterCommand(c) => c.stylus_position_m.to_vec(),
        Body::LeaderFeedback(f) => f.velocity_m_s.to_vec(),
        Body::EnvironmentReport(r) => r.force_n.to_vec(),
        Body::TopologyReport(r) => r.position_m.to_vec(),
        Body::TopologyPrepare(_)
        | Body::TopologyVote(_)
        | Body::TopologyCommit(_)
        | Body::PeerLost(_)
        | Body::HandoverOffer(_)
        | Body::HandoverAccept(_) => vec![],
    }
}

fn observation_bits(o: &Observation) -> String {
    let mut floats: Vec<f64> = match o {
        Observation::Uav { position_m, velocity_m_s, commanded_velocity_m_s, .. } => {
            [*position_m, *velocity_m_s, commanded_velocity_m_s.unwrap_or([0.0; 3])].concat()
        }
        Observation::Operator { stylus_position_m, feedback_force_n, hand_force_n, .. } => {
            [*stylus_position_m, *feedback_force_n, *hand_force_n].concat()
        }
    };
    let e = o.energy();
    floats.extend([e.tx.joules, e.rx.joules]);
    floats.extend(e.links().map(|l| l.tally.joules));
    let floats: Vec<u64> = floats.iter().map(|x| x.to_bits()).collect();
    format!("{o:?} {floats:?}")
}

#[test]
fn every_envelope_round_trips_bit_for_bit() {
    for e in sample_envelopes() {
        let bytes = encode_envelope(&e);
        assert_eq!(bytes.len(), envelope_encoded_len(&e), "{e:?}");
        let back = decode_envelope(&bytes).unwrap();
        assert_eq!(back, e);
        assert_eq!(envelope_bits(&back), envelope_bits(&e));
        // The ZBytes forms carry the same bytes.
        let z = encode_envelope_zbytes(&e);
        assert_eq!(z.to_bytes().as_ref(), bytes.as_slice());
        assert_eq!(envelope_bits(&decode_envelope_zbytes(&z).unwrap()), envelope_bits(&e));
    }
}

#[test]
fn every_observation_round_trips_bit_for_bit() {
    for o in sample_observations() {
        let bytes = encode_observation(&o);
        assert_eq!(bytes.len(), observation_encoded_len(&o), "{o:?}");
        assert_eq!(bytes[0], PROTOCOL_VERSION, "observations are versioned by their first byte too");
        let back = decode_observation(&bytes).unwrap();
        assert_eq!(back, o);
        assert_eq!(observation_bits(&back), observation_bits(&o));
        let z = encode_observation_zbytes(&o);
        assert_eq!(z.to_bytes().as_ref(), bytes.as_slice());
        assert_eq!(observation_bits(&decode_observation_zbytes(&z).unwrap()), observation_bits(&o));
    }
}

#[test]
fn a_fragmented_payload_decodes_like_a_contiguous_one() {
    // Zenoh may hand a subscriber a payload in several slices; the decoder must not care.
    let e = &sample_envelopes()[0];
    let bytes = encode_envelope(e);
    let mut writer = ZBytes::writer();
    for chunk in bytes.chunks(7) {
        writer.append(ZBytes::from(chunk.to_vec()));
    }
    let z = writer.finish();
    assert!(z.slices().count() > 1);
    assert_eq!(decode_envelope_zbytes(&z).unwrap(), *e);
}

/// The envelope of docs/wire.md: the leader (uav 1) reports its velocity to the operator.
fn documented_envelope() -> Envelope {
    Envelope {
        version: 2,
        run_id: 0x0102_0304_0506_0708,
        src: PeerId::Uav(1),
        seq: 42,
        sent_at: SimTime::from_millis(1500),
        body: Body::LeaderFeedback(LeaderFeedback { velocity_m_s: [1.0, -2.5, 0.125] }),
    }
}

#[rustfmt::skip]
const DOCUMENTED_BYTES: [u8; 53] = [
    0x02,                                           // version u8 = 2
    0x08, 0x07, 0x06, 0x05, 0x04, 0x03, 0x02, 0x01, // run_id u64 LE = 0x0102030405060708
    0x01,                                           // source tag u8 = 1 (uav)
    0x01, 0x00,                                     // source id u16 LE = 1
    0x2a, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // seq u64 LE = 42
    0x00, 0x2f, 0x68, 0x59, 0x00, 0x00, 0x00, 0x00, // sent_at_ns u64 LE = 1_500_000_000
    0x02,                                           // body tag u8 = 2 (LeaderFeedback)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f, // velocity_m_s[0] f64 LE = 1.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x04, 0xc0, // velocity_m_s[1] f64 LE = -2.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, 0x3f, // velocity_m_s[2] f64 LE = 0.125
];

#[test]
fn envelope_layout_is_the_documented_one() {
    assert_eq!(PROTOCOL_VERSION, 2, "a new version needs a new example here and in docs/wire.md");
    assert_eq!(encode_envelope(&documented_envelope()), DOCUMENTED_BYTES);
    assert_eq!(decode_envelope(&DOCUMENTED_BYTES).unwrap(), documented_envelope());
}

#[test]
fn docs_wire_md_shows_the_tested_bytes() {
    let doc = common::wire_md();
    let parsed = common::annotated_bytes(&doc, "<!-- example-envelope: checked by wire/tests/wire.rs -->");
    assert_eq!(parsed, DOCUMENTED_BYTES, "the annotated example in docs/wire.md");
    // The hex the Python snippet decodes (string literals split over lines, joined).
    let hex: String = DOCUMENTED_BYTES.iter().map(|b| format!("{b:02x}")).collect();
    let call = &doc[doc.find("bytes.fromhex(").expect("docs/wire.md's Python snippet calls bytes.fromhex") + 14..];
    let literal: String = call[..call.find(')').expect("the call is closed")]
        .chars()
        .filter(|c| !c.is_whitespace() && *c != '"')
        .collect();
    assert_eq!(literal, hex, "docs/wire.md's Python snippet decodes the documented envelope");
}

#[test]
fn observation_layout_is_the_documented_one() {
    let o = Observation::Uav {
        id: 2,
        position_m: [1.0, 0.0, 0.0],
        velocity_m_s: [0.0, 0.0, -0.5],
        commanded_velocity_m_s: None,
        energy: EnergyLedger::default(),
    };
    let mut expected = vec![0x02, 0x01, 0x02, 0x00];
    for x in [1.0f64, 0.0, 0.0, 0.0, 0.0, -0.5] {
        expected.extend_from_slice(&x.to_le_bytes());
    }
    expected.push(0x00);
    expected.extend_from_slice(&[0; ENERGY_FIXED_LEN]); // an empty ledger: every count 0, no links
    assert_eq!(encode_observation(&o), expected);

    let o = Observation::Operator {
        stylus_position_m: [0.5; 3],
        feedback_force_n: [1.0; 3],
        hand_force_n: [2.0; 3],
        energy: EnergyLedger::default(),
    };
    let mut expected = vec![0x02, 0x00];
    for x in [0.5f64, 0.5, 0.5, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0] {
        expected.extend_from_slice(&x.to_le_bytes());
    }
    expected.extend_from_slice(&[0; ENERGY_FIXED_LEN]);
    assert_eq!(encode_observation(&o), expected);
}

#[test]
fn energy_block_layout_is_the_documented_one() {
    // The operator sent 3 messages of 400 bits to uav1 and received 2 from it.
    let tx = Tally { messages: 3, bits: 1200, joules: 6.0e-5 };
    let rx = Tally { messages: 2, bits: 800, joules: 4.0e-5 };
    let links = [
        LinkTally { peer: PeerId::Uav(1), direction: Direction::Tx, tally: tx },
        LinkTally { peer: PeerId::Uav(1), direction: Direction::Rx, tally: rx },
    ];
    let energy = EnergyLedger::from_parts(tx, rx, 3, 1, links);
    let o = Observation::Operator {
        stylus_position_m: [0.0; 3],
        feedback_force_n: [0.0; 3],
        hand_force_n: [0.0; 3],
        energy,
    };
    let bytes = encode_observation(&o);
    let mut expected = Vec::new();
    let tally = |v: &mut Vec<u8>, t: &Tally| {
        v.extend_from_slice(&t.messages.to_le_bytes());
        v.extend_from_slice(&t.bits.to_le_bytes());
        v.extend_from_slice(&t.joules.to_le_bytes());
    };
    tally(&mut expected, &tx);
    tally(&mut expected, &rx);
    expected.extend_from_slice(&3u64.to_le_bytes()); // transmissions
    expected.extend_from_slice(&1u64.to_le_bytes()); // unknown_distance
    expected.extend_from_slice(&2u16.to_le_bytes()); // link count
    for (direction, t) in [(0u8, &tx), (1, &rx)] {
        expected.extend_from_slice(&[0x01, 0x01, 0x00, direction]); // peer tag uav, id 1, direction
        tally(&mut expected, t);
    }
    assert_eq!(&bytes[2 + 72..], expected.as_slice());
    assert_eq!(bytes.len(), 2 + 72 + 66 + 2 * 28);
}

/// What a Python reader does with `zenoh.ext.z_deserialize(tuple[...], payload)`: the layout is
/// literally one zenoh-ext tuple, so zenoh-ext's own deserializer reads it field by field.
#[test]
fn the_layout_is_a_zenoh_ext_tuple() {
    type Header = (u8, u64, u8, u16, u64, u64, u8);
    type Vec3 = (f64, f64, f64);
    let z = encode_envelope_zbytes(&documented_envelope());
    let (header, v): (Header, Vec3) = zenoh_ext::z_deserialize(&z).unwrap();
    assert_eq!(header, (2, 0x0102_0304_0506_0708, 1, 1, 42, 1_500_000_000, 2));
    assert_eq!(v, (1.0, -2.5, 0.125));

    let e = &sample_envelopes()[0];
    let (header, id, p, _v, r, yaw): (Header, u16, Vec3, Vec3, Vec3, f64) =
        zenoh_ext::z_deserialize(&encode_envelope_zbytes(e)).unwrap();
    assert_eq!((header.6, id, p, r, yaw), (0, 2, (1.0, 2.0, -3.5), (0.5, 0.0, 0.0), -2.75));

    // Why not zenoh-ext arrays: `[f64; 3]` carries a LEB128 length byte before the floats.
    assert_eq!(zenoh_ext::z_serialize(&[1.0f64, 2.0, 3.0]).len(), 1 + 24);
    assert_eq!(zenoh_ext::z_serialize(&(1.0f64, 2.0f64, 3.0f64)).len(), 24);
}

// ----- rejections -----

#[test]
fn rejects_truncated_messages_naming_the_field() {
    assert_eq!(decode_envelope(&[]), Err(WireError::Truncated { field: "version" }));
    assert_eq!(decode_envelope(&DOCUMENTED_BYTES[..5]), Err(WireError::Truncated { field: "run_id" }));
    assert_eq!(decode_envelope(&DOCUMENTED_BYTES[..11]), Err(WireError::Truncated { field: "source id" }));
    assert_eq!(
        decode_envelope(&DOCUMENTED_BYTES[..29]),
        Err(WireError::Truncated { field: "LeaderFeedback.velocity_m_s" })
    );
    assert_eq!(
        decode_envelope(&DOCUMENTED_BYTES[..52]),
        Err(WireError::Truncated { field: "LeaderFeedback.velocity_m_s" })
    );
    assert_eq!(decode_observation(&[]), Err(WireError::Truncated { field: "version" }));
    assert_eq!(decode_observation(&[2]), Err(WireError::Truncated { field: "observation tag" }));
    let o = Observation::Uav {
        id: 1,
        position_m: [0.0; 3],
        velocity_m_s: [0.0; 3],
        commanded_velocity_m_s: Some([1.0; 3]),
        energy: EnergyLedger::default(),
    };
    let bytes = encode_observation(&o);
    assert_eq!(
        decode_observation(&bytes[..bytes.len() - ENERGY_FIXED_LEN - 1]),
        Err(WireError::Truncated { field: "Uav.commanded_velocity_m_s" })
    );
    assert_eq!(decode_observation(&bytes[..bytes.len() - 1]), Err(WireError::Truncated { field: "energy.link_count" }));
    let o = Observation::Uav {
        id: 1,
        position_m: [0.0; 3],
        velocity_m_s: [0.0; 3],
        commanded_velocity_m_s: Some([1.0; 3]),
        energy: sample_ledger(3),
    };
    let bytes = encode_observation(&o);
    assert_eq!(decode_observation(&bytes[..bytes.len() - 1]), Err(WireError::Truncated { field: "energy.link" }));
}

#[test]
fn rejects_trailing_bytes() {
    let mut bytes = DOCUMENTED_BYTES.to_vec();
    bytes.push(0);
    assert_eq!(decode_envelope(&bytes), Err(WireError::TrailingBytes { count: 1 }));
    bytes.extend_from_slice(&[0xff; 9]);
    assert_eq!(decode_envelope(&bytes), Err(WireError::TrailingBytes { count: 10 }));
    // An observation without a commanded velocity followed by one's worth of bytes.
    let o = Observation::Uav {
        id: 1,
        position_m: [0.0; 3],
        velocity_m_s: [0.0; 3],
        commanded_velocity_m_s: None,
        energy: EnergyLedger::default(),
    };
    let mut bytes = encode_observation(&o);
    bytes.extend_from_slice(&[0; 24]);
    assert_eq!(decode_observation(&bytes), Err(WireError::TrailingBytes { count: 24 }));
}

#[test]
fn rejects_unknown_tags_saying_which() {
    let mut bytes = DOCUMENTED_BYTES;
    bytes[9] = 3;
    assert_eq!(decode_envelope(&bytes), Err(WireError::UnknownTag { what: "source", tag: 3 }));
    let mut bytes = DOCUMENTED_BYTES;
    bytes[28] = 0xee;
    assert_eq!(decode_envelope(&bytes), Err(WireError::UnknownTag { what: "body", tag: 0xee }));
    assert_eq!(decode_observation(&[2, 2]), Err(WireError::UnknownTag { what: "observation", tag: 2 }));
    let o = Observation::Uav {
        id: 1,
        position_m: [0.0; 3],
        velocity_m_s: [0.0; 3],
        commanded_velocity_m_s: None,
        energy: EnergyLedger::default(),
    };
    let mut bytes = encode_observation(&o);
    bytes[52] = 2;
    assert_eq!(
        decode_observation(&bytes),
        Err(WireError::UnknownTag { what: "commanded_velocity_m_s presence", tag: 2 })
    );
    // The direction byte of the first energy link.
    let o = Observation::Uav {
        id: 1,
        position_m: [0.0; 3],
        velocity_m_s: [0.0; 3],
        commanded_velocity_m_s: None,
        energy: sample_ledger(1),
    };
    let mut bytes = encode_observation(&o);
    bytes[53 + ENERGY_FIXED_LEN + 3] = 2;
    assert_eq!(decode_observation(&bytes), Err(WireError::UnknownTag { what: "energy link direction", tag: 2 }));
}

#[test]
fn rejects_energy_links_out_of_order() {
    let o = Observation::Uav {
        id: 1,
        position_m: [0.0; 3],
        velocity_m_s: [0.0; 3],
        commanded_velocity_m_s: None,
        energy: sample_ledger(2),
    };
    let mut bytes = encode_observation(&o);
    // Swap the two links (operator tx, operator rx): the same ledger, a second encoding.
    let first = 53 + ENERGY_FIXED_LEN;
    let (a, b) = bytes[first..].split_at_mut(28);
    a.swap_with_slice(&mut b[..28]);
    assert_eq!(decode_observation(&bytes), Err(WireError::Unordered { field: "energy.links" }));
}

#[test]
fn rejects_other_versions_before_parsing_the_rest() {
    for found in [0u8, 1, 3, 0xff] {
        let expected = Err(WireError::WrongVersion { found, expected: PROTOCOL_VERSION });
        let expected_obs: Result<Observation, _> = Err(WireError::WrongVersion { found, expected: PROTOCOL_VERSION });
        let mut bytes = DOCUMENTED_BYTES;
        bytes[0] = found;
        assert_eq!(decode_envelope(&bytes), expected);
        // Whatever follows the version byte is not looked at: not even its length.
        assert_eq!(decode_envelope(&[found]), expected);
        assert_eq!(decode_envelope(&[found, 0xde, 0xad]), expected);
        assert_eq!(decode_observation(&[found, 0xff]), expected_obs);
    }
    // An envelope built with another version encodes it, and is refused on the way in.
    let e = Envelope { version: PROTOCOL_VERSION + 1, ..documented_envelope() };
    assert_eq!(
        decode_envelope(&encode_envelope(&e)),
        Err(WireError::WrongVersion { found: PROTOCOL_VERSION + 1, expected: PROTOCOL_VERSION })
    );
}

#[test]
fn rejects_non_finite_floats_naming_the_field() {
    for bad in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for component in 0..3 {
            let mut bytes = DOCUMENTED_BYTES;
            let at = 29 + 8 * component;
            bytes[at..at + 8].copy_from_slice(&bad.to_le_bytes());
            assert_eq!(
                decode_envelope(&bytes),
                Err(WireError::NonFinite { field: "LeaderFeedback.velocity_m_s", component })
            );
        }
        let mut v = [0.0; 3];
        v[1] = bad;
        let e = envelope(PeerId::Uav(1), uav_state(1, [0.0; 3], [0.0; 3], v));
        assert_eq!(
            decode_envelope(&encode_envelope(&e)),
            Err(WireError::NonFinite { field: "UavState.reference_velocity_m_s", component: 1 })
        );
        let o = Observation::Operator {
            stylus_position_m: [0.0; 3],
            feedback_force_n: v,
            hand_force_n: [0.0; 3],
            energy: EnergyLedger::default(),
        };
        assert_eq!(
            decode_observation(&encode_observation(&o)),
            Err(WireError::NonFinite { field: "Operator.feedback_force_n", component: 1 })
        );
        let o = Observation::Uav {
            id: 4,
            position_m: [0.0; 3],
            velocity_m_s: [0.0; 3],
            commanded_velocity_m_s: Some(v),
            energy: EnergyLedger::default(),
        };
        assert_eq!(
            decode_observation(&encode_observation(&o)),
            Err(WireError::NonFinite { field: "Uav.commanded_velocity_m_s", component: 1 })
        );
    }
}

#[test]
fn rejects_peer_ids_with_two_encodings() {
    for (tag, id) in [(0u8, 1u16), (2, 7), (1, 0)] {
        let mut bytes = DOCUMENTED_BYTES;
        bytes[9] = tag;
        bytes[10..12].copy_from_slice(&id.to_le_bytes());
        assert_eq!(decode_envelope(&bytes), Err(WireError::InvalidPeerId { tag, id }));
    }
}

// ----- fuzz -----

/// Decodes arbitrary bytes as both kinds of message; a panic fails with the input in hex.
/// An accepted message must re-encode to exactly the input: the encoding is canonical.
fn decode_anything(bytes: &[u8]) -> (Result<Envelope, WireError>, Result<Observation, WireError>) {
    let hex = || bytes.iter().map(|b| format!("{b:02x}")).collect::<String>();
    let out = catch_unwind(AssertUnwindSafe(|| (decode_envelope(bytes), decode_observation(bytes))))
        .unwrap_or_else(|_| panic!("decoding panicked on {}", hex()));
    if let Ok(e) = &out.0 {
        assert_eq!(encode_envelope(e), bytes, "envelope not canonical: {}", hex());
    }
    if let Ok(o) = &out.1 {
        assert_eq!(encode_observation(o), bytes, "observation not canonical: {}", hex());
    }
    out
}

/// Every sample message's encoding, with whether it is an envelope (else an observation).
fn valid_encodings() -> Vec<(Vec<u8>, bool)> {
    let mut out: Vec<(Vec<u8>, bool)> = sample_envelopes().iter().map(|e| (encode_envelope(e), true)).collect();
    out.extend(sample_observations().iter().map(|o| (encode_observation(o), false)));
    out
}

#[test]
fn fuzz_every_truncation_is_truncated() {
    for (bytes, is_envelope) in valid_encodings() {
        for len in 0..bytes.len() {
            // The other kind may, rarely, accept a prefix: `decode_anything` still checks it
            // does not panic and re-encodes canonically.
            let (e, o) = decode_anything(&bytes[..len]);
            let own = if is_envelope { e.map(|_| ()) } else { o.map(|_| ()) };
            assert!(matches!(own, Err(WireError::Truncated { .. })), "prefix {len} of {bytes:02x?}: {own:?}");
        }
    }
}

#[test]
fn fuzz_flipped_bytes_never_panic() {
    let mut accepted = 0usize;
    let mut rejected = 0usize;
    for (bytes, _) in valid_encodings() {
        for at in 0..bytes.len() {
            for mask in 1..=255u8 {
                let mut mutated = bytes.clone();
                mutated[at] ^= mask;
                let (e, o) = decode_anything(&mutated);
                if e.is_ok() || o.is_ok() {
                    accepted += 1;
                } else {
                    rejected += 1;
                }
                if at == 0 {
                    assert!(matches!(e, Err(WireError::WrongVersion { .. })));
                    assert!(matches!(o, Err(WireError::WrongVersion { .. })));
                }
            }
        }
    }
    // Flipping a float's bits usually yields another valid message; flipping a tag usually not.
    assert!(accepted > 0 && rejected > 0, "accepted {accepted}, rejected {rejected}");
}

/// What a decoder made of some bytes, coarsely: the body (or observation) it accepted, or the
/// error's variant and the field or tag it names. The fuzz tally of these shows how deep the
/// mutated inputs got: an error deep in a body, or an accepted body after a mutation, means the
/// decoder was walked all the way there.
fn outcome<T>(r: &Result<T, WireError>, accepted: impl Fn(&T) -> String) -> String {
    match r {
        Ok(x) => format!("ok {}", accepted(x)),
        Err(WireError::Truncated { field }) => format!("truncated in {field}"),
        Err(WireError::TrailingBytes { .. }) => "trailing bytes".into(),
        Err(WireError::UnknownTag { what, .. }) => format!("unknown {what} tag"),
        Err(WireError::WrongVersion { .. }) => "wrong version".into(),
        Err(WireError::NonFinite { field, .. }) => format!("non-finite {field}"),
        Err(WireError::InvalidPeerId { .. }) => "invalid peer id".into(),
        Err(WireError::Unordered { field }) => format!("unordered {field}"),
        Err(WireError::LengthMismatch { field, .. }) => format!("length mismatch in {field}"),
    }
}

fn body_name(e: &Envelope) -> String {
    format!("{:?}", e.body).split(['(', ' ', '{']).next().unwrap().to_string()
}

fn observation_name(o: &Observation) -> String {
    match o {
        Observation::Uav { .. } => "uav".into(),
        Observation::Operator { .. } => "operator".into(),
    }
}

#[test]
fn fuzz_random_bytes_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x7e1e_5a12);
    let valid = valid_encodings();
    // Outcomes of the mutated valid messages (the third kind of input), by decoder.
    let mut envelopes = std::collections::BTreeMap::<String, usize>::new();
    let mut observations = std::collections::BTreeMap::<String, usize>::new();
    for round in 0..20_000 {
        let bytes: Vec<u8> = match round % 3 {
            // Pure noise.
            0 => {
                let len = rng.random_range(0..128);
                (0..len).map(|_| rng.random()).collect()
            }
            // Valid version and plausible tags, random everything else: reaches the deep paths.
            1 => {
                let len = rng.random_range(0..128);
                let mut b: Vec<u8> = (0..len).map(|_| rng.random()).collect();
                if let Some(x) = b.get_mut(0) {
                    *x = PROTOCOL_VERSION;
                }
                if let Some(x) = b.get_mut(1) {
                    *x = rng.random_range(0..3);
                }
                if let Some(x) = b.get_mut(9) {
                    *x = rng.random_range(0..3);
                }
                if let Some(x) = b.get_mut(28) {
                    *x = rng.random_range(0..3);
                }
                b
            }
            // A valid message with a random splice: a few bytes overwritten, inserted or cut.
            _ => {
                let mut b = valid[rng.random_range(0..valid.len())].0.clone();
                for _ in 0..rng.random_range(1..4) {
                    let at = rng.random_range(0..=b.len());
                    match rng.random_range(0..3) {
                        0 if at < b.len() => b[at] = rng.random(),
                        1 => b.insert(at, rng.random()),
                        _ if at < b.len() => {
                            b.remove(at);
                        }
                        _ => {}
                    }
                }
                b
            }
        };
        let (e, o) = decode_anything(&bytes);
        if round % 3 == 2 {
            *envelopes.entry(outcome(&e, body_name)).or_default() += 1;
            *observations.entry(outcome(&o, observation_name)).or_default() += 1;
        }
    }
    println!("mutated valid messages, as envelopes: {envelopes:#?}\nas observations: {observations:#?}");
    // Every kind of body and of observation still decodes after some mutations (a float or a
    // count overwritten in range): the mutations walk each decoder to its end.
    let bodies: std::collections::BTreeSet<String> = sample_envelopes().iter().map(body_name).collect();
    let kinds: std::collections::BTreeSet<String> = sample_observations().iter().map(observation_name).collect();
    assert!(bodies.len() >= 10 && kinds.len() == 2, "{bodies:?} {kinds:?}");
    let deep_envelope = bodies.iter().map(|b| format!("ok {b}")).chain(
        [
            "non-finite UavState.position_m",
            "truncated in UavState.reference_velocity_m_s",
            "truncated in TopologyPrepare.arcs",
            "truncated in TopologyCommit.arcs",
            "truncated in TopologyReport.silent",
            "unknown TopologyVote.accept tag",
            "unknown body tag",
            "unknown source tag",
            "invalid peer id",
            "trailing bytes",
            "wrong version",
        ]
        .map(String::from),
    );
    for reached in deep_envelope {
        assert!(envelopes.contains_key(&reached), "no mutated envelope reached `{reached}`: {envelopes:#?}");
    }
    let deep_observation = kinds.iter().map(|k| format!("ok {k}")).chain(
        [
            "unknown commanded_velocity_m_s presence tag",
            "non-finite Operator.feedback_force_n",
            "truncated in energy.link",
            "non-finite energy.link",
            "unknown energy link direction tag",
            "unordered energy.links",
            "trailing bytes",
            "wrong version",
        ]
        .map(String::from),
    );
    for reached in deep_observation {
        assert!(observations.contains_key(&reached), "no mutated observation reached `{reached}`: {observations:#?}");
    }
}

#[test]
fn topology_bodies_have_the_documented_sizes_and_reject_bad_counts_and_flags() {
    let report = envelope(
        PeerId::Uav(3),
        Body::TopologyReport(TopologyReport { id: 3, epoch: 1, position_m: [0.0; 3], silent: vec![1, 2] }),
    );
    assert_eq!(encode_envelope(&report).len(), 65 + 2 * 2, "docs/wire.md: 65 + 2n");
    let prepare = envelope(
        PeerId::Uav(1),
        Body::TopologyPrepare(TopologyPrepare { epoch: 1, switch_at: SimTime::ZERO, arcs: arcs(9) }),
    );
    let bytes = encode_envelope(&prepare);
    assert_eq!(bytes.len(), 47 + 4 * 9, "docs/wire.md: 47 + 4n");
    // The count (u16 at offset 29 + 16) promises one arc more than follows: truncated, not a panic.
    let mut more = bytes.clone();
    more[45] = 10;
    assert!(matches!(decode_envelope(&more), Err(WireError::Truncated { .. })), "{:?}", decode_envelope(&more));
    // One arc fewer than follows: trailing bytes.
    let mut fewer = bytes.clone();
    fewer[45] = 8;
    assert!(
        matches!(decode_envelope(&fewer), Err(WireError::TrailingBytes { count: 4 })),
        "{:?}",
        decode_envelope(&fewer)
    );
    let vote = envelope(PeerId::Uav(4), Body::TopologyVote(TopologyVote { epoch: 2, id: 4, accept: true }));
    let mut bytes = encode_envelope(&vote);
    assert_eq!(bytes.len(), 40);
    *bytes.last_mut().unwrap() = 2;
    assert!(matches!(decode_envelope(&bytes), Err(WireError::UnknownTag { tag: 2, .. })));
}
