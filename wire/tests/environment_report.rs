//! The EnvironmentReport body (tag 10, UAV -> operator with `operator.feedback = "swarm-force"`):
//! its round trip, its exact layout (the one docs/wire.md shows) and its rejections.

mod common;

use teleswarm_proto::{Body, Envelope, EnvironmentReport, PROTOCOL_VERSION, PeerId, SimTime, WireError};
use teleswarm_wire::{decode_envelope, encode_envelope, envelope_encoded_len};

/// docs/wire.md's example: uav3 reports (-1.5, 0.25, 0.0) N as its message 7, at t = 2 s.
fn documented() -> Envelope {
    Envelope {
        version: PROTOCOL_VERSION,
        run_id: 0x0102_0304_0506_0708,
        src: PeerId::Uav(3),
        seq: 7,
        sent_at: SimTime::from_millis(2000),
        body: Body::EnvironmentReport(EnvironmentReport { force_n: [-1.5, 0.25, 0.0] }),
    }
}

#[rustfmt::skip]
const DOCUMENTED_BYTES: [u8; 53] = [
    0x02,                                           // version u8 = 2 (PROTOCOL_VERSION)
    0x08, 0x07, 0x06, 0x05, 0x04, 0x03, 0x02, 0x01, // run_id u64 LE = 0x0102030405060708
    0x01,                                           // source tag u8 = 1 (uav)
    0x03, 0x00,                                     // source id u16 LE = 3
    0x07, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // seq u64 LE = 7
    0x00, 0x94, 0x35, 0x77, 0x00, 0x00, 0x00, 0x00, // sent_at_ns u64 LE = 2_000_000_000
    0x0a,                                           // body tag u8 = 10 (EnvironmentReport)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf8, 0xbf, // force_n[0] f64 LE = -1.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0x3f, // force_n[1] f64 LE = 0.25
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // force_n[2] f64 LE = 0.0
];

#[test]
fn the_layout_is_the_documented_one_and_round_trips() {
    let e = documented();
    assert_eq!(encode_envelope(&e), DOCUMENTED_BYTES);
    assert_eq!(envelope_encoded_len(&e), 53, "the energy ledger charges the real size");
    assert_eq!(decode_envelope(&DOCUMENTED_BYTES).unwrap(), e);
    // Signed zeros and extremes survive bit for bit.
    let odd = [-0.0, f64::MIN_POSITIVE / 2.0, f64::MAX];
    let e = Envelope { body: Body::EnvironmentReport(EnvironmentReport { force_n: odd }), ..documented() };
    let Body::EnvironmentReport(back) = decode_envelope(&encode_envelope(&e)).unwrap().body else {
        panic!("decoded to another body")
    };
    assert_eq!(back.force_n.map(f64::to_bits), odd.map(f64::to_bits));
}

#[test]
fn docs_wire_md_shows_the_tested_bytes() {
    let doc = common::wire_md();
    let marker = "<!-- example-environment-report: checked by wire/tests/environment_report.rs -->";
    let parsed = common::annotated_bytes(&doc, marker);
    assert_eq!(parsed, DOCUMENTED_BYTES, "the annotated EnvironmentReport example in docs/wire.md");
    assert!(
        doc.contains("| 10 | EnvironmentReport (every UAV -> operator"),
        "docs/wire.md's table of bodies lists tag 10"
    );
}

#[test]
fn truncated_and_non_finite_reports_name_the_field() {
    for cut in 29..53 {
        assert_eq!(
            decode_envelope(&DOCUMENTED_BYTES[..cut]),
            Err(WireError::Truncated { field: "EnvironmentReport.force_n" }),
            "cut at {cut}"
        );
    }
    let mut longer = DOCUMENTED_BYTES.to_vec();
    longer.push(0);
    assert_eq!(decode_envelope(&longer), Err(WireError::TrailingBytes { count: 1 }));
    for component in 0..3 {
        let mut bytes = DOCUMENTED_BYTES;
        bytes[29 + 8 * component..37 + 8 * component].copy_from_slice(&f64::INFINITY.to_le_bytes());
        assert_eq!(
            decode_envelope(&bytes),
            Err(WireError::NonFinite { field: "EnvironmentReport.force_n", component })
        );
    }
}
