//! Link faults in the relay: outages drop exactly the messages sent in their window on the links
//! they select, Gilbert-Elliott loss matches its chain's statistics, delay spikes add their extra
//! delay, and no fault moves another link's random draws.

mod common;
use common::envelope;
use std::collections::BTreeMap;
use teleswarm_config::{DelayProcess, Fault, LinkSpec, LossModel as SpecLoss, Scenario, default_scenario};
use teleswarm_netem::{GeParams, LinkLoss, LinkModel, LossModel, Relay, Submitted};
use teleswarm_proto::{Envelope, PeerId, SimTime};

/// The paper's traffic for `until_ms`: every UAV to every other at 200 Hz (UAV states), the
/// operator to the leader at 30 Hz, the leader to the operator at 200 Hz; one sequence counter per
/// source; grouped by send tick (1 ms).
fn traffic(s: &Scenario, until_ms: u64) -> Vec<Vec<(PeerId, Envelope)>> {
    let leader = PeerId::Uav(s.formation.leader);
    let uavs: Vec<PeerId> = s.uav_ids().into_iter().map(PeerId::Uav).collect();
    let mut seq: BTreeMap<PeerId, u64> = BTreeMap::new();
    let mut send = |src: PeerId, dst: PeerId, t: SimTime, batch: &mut Vec<(PeerId, Envelope)>| {
        let n = seq.entry(src).or_insert(0);
        batch.push((dst, envelope(src, *n, t)));
        *n += 1;
    };
    (0..until_ms)
        .map(|ms| {
            let t = SimTime::from_millis(ms);
            let mut batch = Vec::new();
            if ms % 33 == 0 {
                send(PeerId::Operator, leader, t, &mut batch);
            }
            if ms % 5 == 0 {
                send(leader, PeerId::Operator, t, &mut batch);
                for &i in &uavs {
                    for &j in uavs.iter().filter(|&&j| j != i) {
                        send(i, j, t, &mut batch);
                    }
                }
            }
            batch
        })
        .collect()
}

/// (source, destination, sequence, sent at, due).
type Delivery = (PeerId, PeerId, u64, SimTime, SimTime);

/// Submits `ticks` in lockstep and delivers everything (the delay bound is 1.2 s).
fn run(relay: &mut Relay, ticks: &[Vec<(PeerId, Envelope)>]) -> Vec<Delivery> {
    let mut log = Vec::new();
    let mut out = Vec::new();
    for ms in 0..ticks.len() as u64 + 1300 {
        let t = SimTime::from_millis(ms);
        relay.deliver_due_timed(t, &mut out);
        log.extend(out.drain(..).map(|(dst, e, due)| (e.src, dst, e.seq, e.sent_at, due)));
        for (dst, env) in ticks.get(ms as usize).into_iter().flatten() {
            relay.submit(*dst, env.clone());
        }
    }
    assert_eq!(relay.in_flight(), 0);
    log
}

fn with_faults(faults: Vec<Fault>) -> Scenario {
    let mut s = default_scenario();
    s.faults = faults;
    s
}

fn uav(i: u16) -> PeerId {
    PeerId::Uav(i)
}

/// Runs the paper's traffic for 3 s without faults and with `faults`, and checks that the faulted
/// run delivers exactly the unfaulted deliveries minus those `dropped` selects (by link and send
/// time), at the same due times, and counts each link's drops as `dropped_by_fault`.
fn drops_exactly(
    faults: Vec<Fault>,
    dropped: impl Fn(PeerId, PeerId, SimTime) -> bool,
) -> BTreeMap<(PeerId, PeerId), u64> {
    let base = default_scenario();
    let ticks = traffic(&base, 3000);
    let clean = run(&mut Relay::new(&base).unwrap(), &ticks);
    let s = with_faults(faults);
    let mut relay = Relay::new(&s).unwrap();
    let faulted = run(&mut relay, &ticks);
    let expected: Vec<Delivery> = clean.iter().copied().filter(|&(a, b, _, sent, _)| !dropped(a, b, sent)).collect();
    assert!(expected.len() < clean.len(), "the faults drop something");
    assert_eq!(faulted, expected, "the faulted run delivers the clean run's messages minus the dropped ones");
    let mut drops = BTreeMap::new();
    for (a, b, st) in relay.stats() {
        let sent_in = ticks.iter().flatten().filter(|(d, e)| e.src == a && *d == b && dropped(a, b, e.sent_at)).count();
        assert_eq!(st.dropped_by_fault, sent_in as u64, "{a}->{b}");
        assert_eq!((st.lost, st.in_flight), (0, 0), "{a}->{b}");
        assert_eq!(st.sent, st.delivered + st.dropped_by_fault, "{a}->{b}");
        if st.dropped_by_fault > 0 {
            drops.insert((a, b), st.dropped_by_fault);
        }
    }
    drops
}

fn in_window(t: SimTime, at_ms: u64, until_ms: u64) -> bool {
    (SimTime::from_millis(at_ms)..SimTime::from_millis(until_ms)).contains(&t)
}

#[test]
fn a_link_down_window_drops_exactly_the_messages_sent_in_it_on_that_link() {
    let down = Fault::LinkDown { from: "uav1".into(), to: "uav2".into(), at_s: 1.0, until_s: Some(1.5) };
    let drops = drops_exactly(vec![down], |a, b, t| (a, b) == (uav(1), uav(2)) && in_window(t, 1000, 1500));
    // UAV states at 200 Hz over [1.0, 1.5) s: 100 messages, sent at 1.000 .. 1.495 s; the one sent
    // at 1.5 s is delivered.
    assert_eq!(drops, BTreeMap::from([((uav(1), uav(2)), 100)]));
}

#[test]
fn pair_down_and_peer_links_down_cut_both_directions() {
    let pair = Fault::PairDown { a: "uav2".into(), b: "uav3".into(), at_s: 0.5, until_s: Some(0.6) };
    let drops = drops_exactly(vec![pair], |a, b, t| {
        ((a, b) == (uav(2), uav(3)) || (a, b) == (uav(3), uav(2))) && in_window(t, 500, 600)
    });
    assert_eq!(drops, BTreeMap::from([((uav(2), uav(3)), 20), ((uav(3), uav(2)), 20)]));
    // The leader's links, the operator's included; open-ended: until the end of the traffic.
    let peer = Fault::PeerLinksDown { peer: "uav1".into(), at_s: 2.0, until_s: None };
    let drops = drops_exactly(vec![peer], |a, b, t| (a == uav(1) || b == uav(1)) && t >= SimTime::from_millis(2000));
    assert_eq!(drops.len(), 2 + 2 * 4, "operator <-> leader and leader <-> each follower");
    // 1 s of 200 Hz states on each UAV link and the leader's feedback; 30 Hz commands:
    // sent at multiples of 33 ms in [2000, 3000): 2013 .. 2970, 30 of them.
    assert_eq!(drops[&(uav(1), PeerId::Operator)], 200);
    assert_eq!(drops[&(PeerId::Operator, uav(1))], 30);
    assert!((2..=5).all(|j| drops[&(uav(1), uav(j))] == 200 && drops[&(uav(j), uav(1))] == 200));
}

#[test]
fn a_partition_drops_every_cross_message_both_ways_and_none_within_a_side() {
    let (side_a, side_b) = (["operator", "uav1", "uav2"], ["uav3", "uav4"]);
    let name = |p: PeerId| p.to_string();
    let part = Fault::Partition {
        side_a: side_a.iter().map(|s| s.to_string()).collect(),
        side_b: side_b.iter().map(|s| s.to_string()).collect(),
        at_s: 1.0,
        until_s: Some(2.0),
    };
    let on = |side: &[&str], p: PeerId| side.contains(&name(p).as_str());
    let cross = |a: PeerId, b: PeerId| (on(&side_a, a) && on(&side_b, b)) || (on(&side_b, a) && on(&side_a, b));
    let drops = drops_exactly(vec![part], |a, b, t| cross(a, b) && in_window(t, 1000, 2000));
    // uav{1,2} x uav{3,4} both ways: 8 links, 200 states each; the operator has no link to side B;
    // uav5, on neither side, keeps all its links.
    let expected: BTreeMap<_, _> = [1, 2]
        .into_iter()
        .flat_map(|i| [3, 4].into_iter().flat_map(move |j| [((uav(i), uav(j)), 200), ((uav(j), uav(i)), 200)]))
        .collect();
    assert_eq!(drops, expected);
}

/// Loss indicators of `n` messages from a steady Gilbert-Elliott link loss.
fn chain_losses(params: GeParams, seed: u64, n: u64) -> Vec<bool> {
    let mut loss = LinkLoss::new(LossModel::GilbertElliott(params), seed).unwrap();
    (0..n).map(|seq| loss.is_lost(seq)).collect()
}

/// The tolerance on a loss count over `n` messages of the chain, started in the good state:
/// 4 standard deviations of the count plus the bias of the start.
///
/// With the chain stationary, the loss indicators X_k have mean mu = pi_B l_B + pi_G l_G and
/// autocovariance Cov(X_0, X_k) = pi_G pi_B (l_B - l_G)^2 lambda^k for k >= 1, where
/// lambda = 1 - p_gb - p_bg is the chain's second eigenvalue (given the states the losses are
/// independent, so only the states correlate). The variance of the count is then
/// n [mu (1 - mu) + 2 pi_G pi_B (l_B - l_G)^2 lambda / (1 - lambda)] up to O(1). Starting good
/// instead of stationary lowers the expected count by pi_B (l_B - l_G) / (1 - lambda) in total.
fn count_tolerance(p: &GeParams, n: u64) -> f64 {
    let (bad, mu) = (p.stationary_bad(), p.stationary_loss());
    let lambda = 1.0 - p.p_good_to_bad - p.p_bad_to_good;
    let d2 = (p.loss_bad - p.loss_good).powi(2);
    let var = n as f64 * (mu * (1.0 - mu) + 2.0 * (1.0 - bad) * bad * d2 * lambda / (1.0 - lambda));
    4.0 * var.sqrt() + bad * (p.loss_bad - p.loss_good).abs() / (1.0 - lambda)
}

/// Lengths of the runs of consecutive losses.
fn bursts(lost: &[bool]) -> Vec<u64> {
    let mut out = Vec::new();
    let mut run = 0;
    for &l in lost {
        if l {
            run += 1;
        } else if run > 0 {
            out.push(run);
            run = 0;
        }
    }
    if run > 0 {
        out.push(run);
    }
    out
}

/// With loss_good = 0 and loss_bad = 1 a burst is a stay in the bad state: geometric with mean
/// 1 / p_bg and variance (1 - p_bg) / p_bg^2, so the mean of m bursts is within 4 (1 - p_bg)^(1/2)
/// / (p_bg m^(1/2)) of 1 / p_bg (the bursts are independent: the chain renews at each entry into B).
fn assert_burst_statistics(lost: &[bool], p: &GeParams, what: &str) {
    let n = lost.len() as u64;
    let count = lost.iter().filter(|&&l| l).count() as f64;
    let expected = n as f64 * p.stationary_loss();
    let tol = count_tolerance(p, n);
    eprintln!("{what}: {count} lost of {n}, expected {expected:.1} +- {tol:.1}");
    assert!((count - expected).abs() <= tol, "{what}: {count} lost of {n}, expected {expected:.1} +- {tol:.1}");
    if p.loss_good == 0.0 && p.loss_bad == 1.0 {
        let b = bursts(lost);
        let m = b.len() as f64;
        let mean = b.iter().sum::<u64>() as f64 / m;
        let r = p.p_bad_to_good;
        let tol = 4.0 * (1.0 - r).sqrt() / (r * m.sqrt());
        eprintln!("{what}: mean burst {mean:.3} over {m} bursts, expected {} +- {tol:.3}", 1.0 / r);
        assert!(
            (mean - 1.0 / r).abs() <= tol,
            "{what}: mean burst {mean:.3} over {m} bursts, expected {} +- {tol:.3}",
            1.0 / r
        );
    }
}

const N: u64 = 200_000;

#[test]
fn gilbert_elliott_link_loss_matches_the_stationary_rate_and_the_mean_burst_length() {
    // pi_B = 0.01 / 0.21: 4.76 % loss in bursts of 5 on average, ~1900 bursts in 200 000 messages.
    let classic = GeParams { p_good_to_bad: 0.01, p_bad_to_good: 0.2, loss_good: 0.0, loss_bad: 1.0 };
    assert_burst_statistics(&chain_losses(classic, 7, N), &classic, "classic");
    // Lossy in both states: 0.05 / 0.35 x 0.7 + 0.3 / 0.35 x 0.02 = 11.7 %.
    let leaky = GeParams { p_good_to_bad: 0.05, p_bad_to_good: 0.3, loss_good: 0.02, loss_bad: 0.7 };
    assert_burst_statistics(&chain_losses(leaky, 8, N), &leaky, "leaky");
    // The test can tell chains apart: bursts of 1 / p_gb or a Bernoulli rate of p_gb would fail it.
    let lost = chain_losses(classic, 7, N);
    let b = bursts(&lost);
    let mean = b.iter().sum::<u64>() as f64 / b.len() as f64;
    assert!((mean - 5.0).abs() < 0.5 && b.iter().filter(|&&l| l >= 10).count() > 100, "bursty: {mean}");
    // Certain and impossible chains.
    let stuck_good = GeParams { p_good_to_bad: 0.0, p_bad_to_good: 0.5, loss_good: 0.0, loss_bad: 1.0 };
    assert!(chain_losses(stuck_good, 1, 10_000).iter().all(|&l| !l));
    let flip = GeParams { p_good_to_bad: 1.0, p_bad_to_good: 1.0, loss_good: 0.0, loss_bad: 1.0 };
    let alternate: Vec<bool> = (0..100).map(|k| k % 2 == 1).collect();
    assert_eq!(chain_losses(flip, 1, 100), alternate, "good first, then bad, then good ...");
    assert!(LinkLoss::new(LossModel::GilbertElliott(GeParams { loss_bad: 1.5, ..classic }), 1).is_err());
}

#[test]
fn a_burst_loss_fault_follows_its_chain_in_its_window_and_leaves_other_links_alone() {
    let (a, b) = (uav(1), uav(2));
    let params = GeParams { p_good_to_bad: 0.02, p_bad_to_good: 0.25, loss_good: 0.0, loss_bad: 1.0 };
    let burst = Fault::BurstLoss {
        from: Some("uav1".into()),
        to: Some("uav2".into()),
        p_good_to_bad: params.p_good_to_bad,
        p_bad_to_good: params.p_bad_to_good,
        loss_good: params.loss_good,
        loss_bad: params.loss_bad,
        at_s: 10.0,
        until_s: Some(10.0 + N as f64 * 1e-3),
    };
    let spec = LinkSpec { delay: DelayProcess::Constant { value_s: 0.1 }, delay_bound_s: 0.2, loss: SpecLoss::None };
    let relay = |seed: u64| {
        Relay::from_links([LinkModel::new(a, b, &spec, seed).unwrap(), LinkModel::new(b, a, &spec, seed).unwrap()])
            .with_faults(std::slice::from_ref(&burst), seed)
            .unwrap()
    };
    // One message per ms from 9 s to the window's end plus 1 s, on both directions.
    let pattern = |r: &mut Relay, src: PeerId, dst: PeerId| -> Vec<bool> {
        (9_000..11_000 + N)
            .map(|ms| r.submit(dst, envelope(src, ms, SimTime::from_millis(ms))) == Submitted::DroppedByFault)
            .collect()
    };
    let mut r = relay(3);
    let forward = pattern(&mut r, a, b);
    let backward = pattern(&mut r, b, a);
    assert!(backward.iter().all(|&d| !d), "uav2 -> uav1 is not selected");
    assert!(
        forward[..1000].iter().all(|&d| !d) && forward[1000 + N as usize..].iter().all(|&d| !d),
        "outside the window"
    );
    assert_burst_statistics(&forward[1000..1000 + N as usize], &params, "burst-loss fault");
    let st = r.link(a, b).unwrap().stats();
    assert_eq!(st.dropped_by_fault, forward.iter().filter(|&&d| d).count() as u64);
    assert_eq!(st.lost, 0);
    // Deterministic from the seed; another seed, another pattern.
    assert_eq!(pattern(&mut relay(3), a, b), forward);
    assert_ne!(pattern(&mut relay(4), a, b), forward);
}

#[test]
fn a_fault_on_one_link_moves_no_other_links_draws() {
    // Bernoulli loss on every link so that every link draws; faults on uav1 -> uav2 only.
    let mut base = default_scenario();
    base.network.uav_to_uav.loss = SpecLoss::Bernoulli { p: 0.1 };
    let ticks = traffic(&base, 2000);
    let clean = run(&mut Relay::new(&base).unwrap(), &ticks);
    let mut s = base.clone();
    s.faults = vec![
        Fault::BurstLoss {
            from: Some("uav1".into()),
            to: Some("uav2".into()),
            p_good_to_bad: 0.1,
            p_bad_to_good: 0.3,
            loss_good: 0.0,
            loss_bad: 1.0,
            at_s: 0.5,
            until_s: None,
        },
        Fault::DelaySpike {
            from: Some("uav1".into()),
            to: Some("uav2".into()),
            extra_s: 0.3,
            at_s: 1.0,
            until_s: Some(1.2),
        },
        Fault::LinkDown { from: "uav1".into(), to: "uav2".into(), at_s: 1.5, until_s: Some(1.6) },
        Fault::Kill { peer: "uav4".into(), at_s: 1.0 },
    ];
    let mut relay = Relay::new(&s).unwrap();
    let faulted = run(&mut relay, &ticks);
    let other = |log: &[Delivery]| -> Vec<Delivery> {
        log.iter().copied().filter(|&(a, b, ..)| (a, b) != (uav(1), uav(2))).collect()
    };
    assert_eq!(other(&faulted), other(&clean), "every other link delivers the same messages at the same times");
    assert_ne!(faulted, clean);
    // On the faulted link the random loss is the link's own, unchanged: every message the clean
    // run delivered is either delivered or dropped by a fault, and none the clean run lost arrives.
    let st = relay.link(uav(1), uav(2)).unwrap().stats();
    let clean_st = Relay::new(&base).map(|mut r| {
        run(&mut r, &ticks);
        r.link(uav(1), uav(2)).unwrap().stats()
    });
    let clean_st = clean_st.unwrap();
    assert!(st.dropped_by_fault > 0 && st.lost < clean_st.lost, "fault drops are not counted as random loss");
    assert_eq!(st.delivered + st.dropped_by_fault + st.lost, clean_st.delivered + clean_st.lost);
    let delivered = |log: &[Delivery]| -> Vec<u64> {
        log.iter().filter(|&&(a, b, ..)| (a, b) == (uav(1), uav(2))).map(|d| d.2).collect()
    };
    let clean_seqs: std::collections::BTreeSet<u64> = delivered(&clean).into_iter().collect();
    assert!(delivered(&faulted).iter().all(|s| clean_seqs.contains(s)));
    // Same seed, same everything.
    assert_eq!(run(&mut Relay::new(&s).unwrap(), &ticks), faulted);
}

#[test]
fn a_delay_spike_adds_its_extra_delay_to_every_message_sent_in_its_window() {
    let spike = Fault::DelaySpike { from: None, to: Some("uav2".into()), extra_s: 0.5, at_s: 1.0, until_s: Some(1.25) };
    let s = with_faults(vec![spike]);
    let ticks = traffic(&s, 2000);
    let mut relay = Relay::new(&s).unwrap();
    let log = run(&mut relay, &ticks);
    let mut spiked = 0;
    for &(a, b, seq, sent, due) in &log {
        let base = relay.link(a, b).unwrap().delay_model().delay_at(sent);
        let extra = if b == uav(2) && in_window(sent, 1000, 1250) { SimTime::from_millis(500) } else { SimTime::ZERO };
        assert_eq!(due.as_nanos() - sent.as_nanos(), base.as_nanos() + extra.as_nanos(), "{a}->{b} #{seq} sent {sent}");
        spiked += (extra > SimTime::ZERO) as u32;
    }
    // uav1, uav3, uav4, uav5 -> uav2 at 200 Hz over 0.25 s.
    assert_eq!(spiked, 4 * 50);
    assert_eq!(log.len(), ticks.iter().map(Vec::len).sum::<usize>(), "a spike delays, it never drops");
    // The spike may exceed the link's bound: the histogram shows it.
    let st = relay.link(uav(3), uav(2)).unwrap().stats();
    assert!(st.delay_max_s.unwrap() > 0.5 && st.delay_max_s.unwrap() <= 1.3, "{:?}", st.delay_max_s);
}

#[test]
fn fault_events_come_out_of_the_relay_once_in_time_order() {
    let s = with_faults(vec![
        Fault::LinkDown { from: "uav1".into(), to: "uav2".into(), at_s: 1.0, until_s: Some(1.5) },
        Fault::Freeze { peer: "uav3".into(), at_s: 0.5, until_s: Some(0.7) },
        Fault::Partition {
            side_a: vec!["uav1".into()],
            side_b: vec!["uav2".into(), "uav3".into()],
            at_s: 0.2,
            until_s: None,
        },
    ]);
    let mut relay = Relay::new(&s).unwrap();
    let mut events = Vec::new();
    relay.take_events(SimTime::from_millis(1200), &mut events);
    relay.take_events(SimTime::from_millis(2000), &mut events);
    relay.take_events(SimTime::from_millis(3000), &mut events);
    let rows: Vec<String> = events.iter().map(|e| format!("{} {} {}", e.time, e.kind, e.detail)).collect();
    assert_eq!(
        rows,
        [
            "0.200000000 fault_start fault=2 partition uav1 | uav2,uav3 at 0.2 s",
            "1.000000000 fault_start fault=0 link-down uav1->uav2 1 s .. 1.5 s",
            "1.500000000 fault_end fault=0 link-down uav1->uav2 1 s .. 1.5 s",
        ]
    );
}
