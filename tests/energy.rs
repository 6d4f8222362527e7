//! The radio ledgers of a short default run: reproducible, and consistent with what netem carried.

use std::collections::BTreeMap;
use std::path::Path;
use teleswarm::InProcessDriver;
use teleswarm::driver::inproc::RunResult;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str_with};
use teleswarm_proto::energy::Direction;
use teleswarm_proto::{EnergyLedger, PeerId};

fn run(extra: &[&str]) -> RunResult {
    let mut overrides = vec!["duration_s=3".to_string(), "metrics.final_hover_s=1".to_string()];
    overrides.extend(extra.iter().map(|s| s.to_string()));
    let s = load_str_with(DEFAULT_SCENARIO_TOML, "paper", Path::new("."), &overrides).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    InProcessDriver::new(&s).unwrap().run(tmp.path(), |_| {}).unwrap()
}

fn ledgers(r: &RunResult) -> &BTreeMap<PeerId, EnergyLedger> {
    r.metrics.energy()
}

#[test]
fn a_short_run_has_the_same_ledgers_twice_and_rx_is_exactly_what_netem_delivered() {
    let (a, b) = (run(&[]), run(&[]));
    assert_eq!(ledgers(&a), ledgers(&b), "the ledger is part of the deterministic state");
    assert_eq!(ledgers(&a).len(), 6, "the operator and five UAVs");
    let bits = 400; // paper.toml: radio.message_bits
    let mut delivered_bits = 0;
    for (src, dst, st) in &a.link_stats {
        let rx = ledgers(&a)[dst].link(*src, Direction::Rx);
        assert_eq!((rx.messages, rx.bits), (st.delivered, st.delivered * bits), "{src}->{dst} at {dst}");
        let tx = ledgers(&a)[src].link(*dst, Direction::Tx);
        assert_eq!((tx.messages, tx.bits), (st.sent, st.sent * bits), "{src}->{dst} at {src}");
        assert!(tx.bits >= rx.bits);
        delivered_bits += st.delivered * bits;
    }
    let rx_bits: u64 = ledgers(&a).values().map(|l| l.rx.bits).sum();
    assert_eq!(rx_bits, delivered_bits);
    assert!(rx_bits > 0);
    for l in ledgers(&a).values() {
        let link_sum: u64 = l.links().filter(|e| e.direction == Direction::Rx).map(|e| e.tally.bits).sum();
        assert_eq!(link_sum, l.rx.bits);
        // Nothing but E_rx: l E_elec per bit.
        assert!((l.rx.joules - l.rx.bits as f64 * 50e-9).abs() <= 1e-9 * l.rx.joules);
        assert!(l.tx.joules > l.tx.bits as f64 * 50e-9, "E_tx adds the amplifier term");
    }
}

#[test]
fn with_loss_the_senders_pay_for_messages_nobody_receives() {
    let r = run(&["network.uav_to_uav.loss={ model = \"bernoulli\", p = 0.3 }"]);
    let bits = 400; // paper.toml: radio.message_bits
    let (mut sent, mut lost, mut undelivered) = (0, 0, 0);
    for (src, dst, st) in &r.link_stats {
        // netem's tally adds up: every message sent was delivered, lost, or is still on its way.
        assert_eq!(st.sent, st.delivered + st.lost + st.dropped_by_fault + st.in_flight, "{src}->{dst}: {st:?}");
        assert_eq!(st.dropped_by_fault, 0, "{src}->{dst}: no fault in this scenario");
        // The sender pays for every message it sent, the receiver for exactly those delivered.
        let tx = ledgers(&r)[src].link(*dst, Direction::Tx);
        let rx = ledgers(&r)[dst].link(*src, Direction::Rx);
        assert_eq!((tx.messages, tx.bits), (st.sent, st.sent * bits), "{src}->{dst} at {src}");
        assert_eq!((rx.messages, rx.bits), (st.delivered, st.delivered * bits), "{src}->{dst} at {dst}");
        // The loss is configured on the UAV-to-UAV links only.
        let between_uavs = matches!((src, dst), (PeerId::Uav(_), PeerId::Uav(_)));
        if between_uavs {
            sent += st.sent;
            lost += st.lost;
        } else {
            assert_eq!(st.lost, 0, "{src}->{dst} has no loss model: {st:?}");
        }
        undelivered += st.sent - st.delivered;
    }
    // Bernoulli(0.3) over the UAV links: the share lost is 0.3 within 5 standard deviations
    // (the run is deterministic; this says the loss is the configured one, not just some).
    let share = lost as f64 / sent as f64;
    let sigma = (0.3 * 0.7 / sent as f64).sqrt();
    assert!((share - 0.3).abs() < 5.0 * sigma, "lost {lost} of {sent} UAV-link messages ({share:.3})");
    // What the senders paid beyond what the receivers did is exactly the undelivered messages.
    let tx: u64 = ledgers(&r).values().map(|l| l.tx.bits).sum();
    let rx: u64 = ledgers(&r).values().map(|l| l.rx.bits).sum();
    assert_eq!(tx - rx, undelivered * bits, "tx {tx} bits, rx {rx} bits");
    assert!(lost > 0 && undelivered >= lost);
}

#[test]
fn without_a_configured_length_a_message_costs_its_encoded_size() {
    // paper.toml sets message_bits = 400; a scenario without it uses the real size (docs/wire.md).
    let text = DEFAULT_SCENARIO_TOML.replacen("message_bits = 400\n", "", 1);
    // `full`: only state, command and feedback messages, whose sizes are fixed (the negotiated
    // topologies add prepare/vote/commit bodies of variable size on the UAV links).
    let overrides =
        ["duration_s=1".to_string(), "metrics.final_hover_s=1".to_string(), "formation.topology=full".to_string()];
    let s = load_str_with(&text, "paper", Path::new("."), &overrides).unwrap();
    assert_eq!(s.radio.message_bits, None);
    let tmp = tempfile::tempdir().unwrap();
    let r = InProcessDriver::new(&s).unwrap().run(tmp.path(), |_| {}).unwrap();
    for (src, dst, st) in &r.link_stats {
        // A UAV state is 29 + 82 bytes, a command or a feedback 29 + 24.
        let size = if matches!((src, dst), (PeerId::Uav(_), PeerId::Uav(_))) { 111 } else { 53 };
        assert_eq!(ledgers(&r)[dst].link(*src, Direction::Rx).bits, st.delivered * 8 * size, "{src}->{dst}");
    }
}
