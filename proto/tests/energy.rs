//! The first-order radio model against hand computations, and the ledger's accounting rules.

use teleswarm_proto::energy::{Direction, EnergyMeter, Radio, RadioMode, RadioModel};
use teleswarm_proto::{Body, Envelope, LeaderFeedback, Outgoing, PROTOCOL_VERSION, PeerId, SimTime, UavState};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

fn state(id: u16) -> Body {
    Body::UavState(UavState {
        id,
        position_m: [1.0; 3],
        velocity_m_s: [0.0; 3],
        reference_velocity_m_s: [0.0; 3],
        yaw_rad: 0.0,
    })
}

fn radio(mode: RadioMode, bits: Option<u64>) -> Radio {
    Radio { mode, message_bits: bits, ..Radio::default() }
}

#[test]
fn one_400_bit_message_over_5_m_costs_the_hand_computed_energy() {
    let m = RadioModel::PAPER;
    // E_tx = 400 * 50 nJ + 400 * 10 pJ/m^2 * (5 m)^2 = 2.0e-5 + 1.0e-7 J.
    let e_tx = 400.0 * 50.0e-9 + 400.0 * 10.0e-12 * 5.0 * 5.0;
    assert!(close(e_tx, 2.01e-5));
    assert!(close(m.tx_energy_j(400, 5.0), e_tx), "{}", m.tx_energy_j(400, 5.0));
    assert!(close(m.rx_energy_j(400), 400.0 * 50.0e-9));

    // The same through a meter, sender and receiver side.
    let mut sender = EnergyMeter::new(radio(RadioMode::Unicast, Some(400)));
    let body = state(1);
    sender.account(&[], &[Outgoing { dst: PeerId::Uav(2), body: body.clone() }], |_| Some(5.0));
    let tx = sender.ledger().link(PeerId::Uav(2), Direction::Tx);
    assert_eq!((tx.messages, tx.bits), (1, 400));
    assert!(close(tx.joules, e_tx) && close(sender.ledger().tx.joules, e_tx));
    let mut receiver = EnergyMeter::new(radio(RadioMode::Unicast, Some(400)));
    let env =
        Envelope { version: PROTOCOL_VERSION, run_id: 0, src: PeerId::Uav(1), seq: 0, sent_at: SimTime::ZERO, body };
    receiver.account(&[env], &[], |_| None);
    let rx = receiver.ledger().link(PeerId::Uav(1), Direction::Rx);
    assert_eq!((rx.messages, rx.bits), (1, 400));
    assert!(close(rx.joules, 2.0e-5));
}

#[test]
fn beyond_d0_the_multipath_term_applies_and_the_cost_is_continuous_at_d0() {
    let m = RadioModel::PAPER;
    let d0 = (10.0e-12f64 / 0.0013e-12).sqrt();
    assert!(close(m.crossover_distance_m(), d0));
    // At 200 m: 400 * 50 nJ + 400 * 0.0013 pJ/m^4 * 200^4.
    assert!(close(m.tx_energy_j(400, 200.0), 400.0 * 50.0e-9 + 400.0 * 0.0013e-12 * 200.0f64.powi(4)));
    let below = m.tx_energy_j(400, d0 * (1.0 - 1e-12));
    let at = m.tx_energy_j(400, d0);
    // The two branches meet: the jump at d0 is rounding, not a step (the d^2 term is ~60 % of E_tx here).
    assert!((below - at).abs() <= 1e-9 * at, "{below} vs {at}");
    // And both branches agree with the free-space formula there.
    assert!(close(at, 400.0 * 50.0e-9 + 400.0 * 10.0e-12 * d0 * d0));
}

#[test]
fn a_message_costs_its_real_encoded_size_unless_a_length_is_configured() {
    let feedback = Body::LeaderFeedback(LeaderFeedback { velocity_m_s: [0.0; 3] });
    // docs/wire.md: a 29-byte header, then 82 bytes of UavState or 24 of a vec3 body.
    assert_eq!(radio(RadioMode::Unicast, None).body_bits(&state(1)), 8 * (29 + 82));
    assert_eq!(radio(RadioMode::Unicast, None).body_bits(&feedback), 8 * (29 + 24));
    assert_eq!(radio(RadioMode::Unicast, Some(400)).body_bits(&feedback), 400);
}

/// One step of a UAV sending its state to `k` listeners at distances 3, 4, 5, ... m.
fn send_to(k: u16, mode: RadioMode) -> EnergyMeter {
    let mut m = EnergyMeter::new(radio(mode, Some(400)));
    let out: Vec<Outgoing> = (2..2 + k).map(|j| Outgoing { dst: PeerId::Uav(j), body: state(1) }).collect();
    m.account(&[], &out, |p| match p {
        PeerId::Uav(j) => Some(1.0 + j as f64),
        _ => None,
    });
    m
}

#[test]
fn broadcast_costs_less_than_unicast_for_several_recipients_and_the_same_for_one() {
    let (uni, bro) = (send_to(1, RadioMode::Unicast), send_to(1, RadioMode::Broadcast));
    assert_eq!(uni.ledger(), bro.ledger());
    for k in 2..6 {
        let (uni, bro) = (send_to(k, RadioMode::Unicast), send_to(k, RadioMode::Broadcast));
        assert!(bro.ledger().tx.joules < uni.ledger().tx.joules, "k = {k}");
        // One transmission at the farthest recipient (2 + k m away)...
        let farthest = 1.0 + (1 + k) as f64;
        assert!(close(bro.ledger().tx.joules, RadioModel::PAPER.tx_energy_j(400, farthest)));
        assert_eq!((bro.ledger().transmissions, uni.ledger().transmissions), (1, k as u64));
        // ...while every link still carried its message, as netem counts them.
        assert_eq!(bro.ledger().tx.messages, k as u64);
        assert_eq!(bro.ledger().tx.bits, uni.ledger().tx.bits);
        let shares: f64 = bro.ledger().links().map(|l| l.tally.joules).sum();
        assert!(close(shares, bro.ledger().tx.joules));
    }
}

#[test]
fn broadcast_groups_only_equal_bodies() {
    let mut m = EnergyMeter::new(radio(RadioMode::Broadcast, Some(400)));
    let feedback = Body::LeaderFeedback(LeaderFeedback { velocity_m_s: [0.0; 3] });
    let out = [
        Outgoing { dst: PeerId::Uav(2), body: state(1) },
        Outgoing { dst: PeerId::Uav(3), body: state(1) },
        Outgoing { dst: PeerId::Operator, body: feedback },
    ];
    m.account(&[], &out, |_| Some(1.0));
    assert_eq!(m.ledger().transmissions, 2);
}

#[test]
fn an_unknown_distance_is_charged_at_the_fallback_and_counted() {
    let mut m = EnergyMeter::new(Radio { unknown_distance_m: 30.0, ..radio(RadioMode::Unicast, Some(400)) });
    let out = [Outgoing { dst: PeerId::Uav(2), body: state(1) }, Outgoing { dst: PeerId::Uav(3), body: state(1) }];
    m.account(&[], &out, |p| (p == PeerId::Uav(3)).then_some(5.0));
    assert_eq!(m.ledger().unknown_distance, 1);
    assert!(close(m.ledger().link(PeerId::Uav(2), Direction::Tx).joules, RadioModel::PAPER.tx_energy_j(400, 30.0)));
    assert!(close(m.ledger().link(PeerId::Uav(3), Direction::Tx).joules, 2.01e-5));
}
