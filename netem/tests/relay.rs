//! The relay: links of a scenario, delivery order, reordering, rejection, accounting.

mod common;
use common::envelope;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use teleswarm_config::{DelayProcess, LinkOverride, LinkSpec, LossModel, Scenario, default_scenario};
use teleswarm_netem::{NetemError, Relay, Submitted};
use teleswarm_proto::{Envelope, PeerId, SimTime};

fn constant(value_s: f64) -> LinkSpec {
    LinkSpec { delay: DelayProcess::Constant { value_s }, delay_bound_s: 1.2, loss: LossModel::None }
}

/// What peers send in the paper's setting for `until_ms`: every UAV to every other UAV at 200 Hz,
/// the operator to the leader at 30 Hz, the leader to the operator at 200 Hz. One sequence
/// counter per source. Grouped by send tick (1 ms).
fn traffic(s: &Scenario, until_ms: u64) -> Vec<(SimTime, Vec<(PeerId, Envelope)>)> {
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
            (t, batch)
        })
        .collect()
}

/// A delivery: (tick at which it left, destination, source, sequence).
type Delivery = (SimTime, PeerId, PeerId, u64);

fn run_in_lockstep(relay: &mut Relay, ticks: &[(SimTime, Vec<(PeerId, Envelope)>)], end_ms: u64) -> Vec<Delivery> {
    let mut log = Vec::new();
    let mut out = Vec::new();
    for ms in 0..end_ms {
        let t = SimTime::from_millis(ms);
        if let Some((_, batch)) = ticks.get(ms as usize) {
            for (dst, env) in batch {
                relay.submit(*dst, env.clone());
            }
        }
        relay.deliver_due(t, &mut out);
        log.extend(out.drain(..).map(|(dst, e)| (t, dst, e.src, e.seq)));
    }
    log
}

#[test]
fn a_relay_has_exactly_the_scenarios_directed_links() {
    let s = default_scenario();
    let mut relay = Relay::new(&s).unwrap();
    let n = s.uavs.len();
    let links: Vec<(PeerId, PeerId)> = relay.links();
    let leader = PeerId::Uav(s.formation.leader);
    // The operator has a link to every UAV (a hand-over makes another UAV its leader).
    assert_eq!(links.len(), 2 * n + n * (n - 1));
    assert!((1..=n as u16).all(|i| relay.is_link(PeerId::Operator, PeerId::Uav(i))));
    assert!((1..=n as u16).all(|i| relay.is_link(PeerId::Uav(i), PeerId::Operator)));
    assert!((1..=n as u16).all(|i| !relay.is_link(PeerId::Uav(i), PeerId::Uav(i))));
    // Every link's model can be built; only links that carried something have stats, in a
    // stable (source, destination) order.
    for &(a, b) in links.iter().rev() {
        relay.link_mut(a, b).expect("a link");
    }
    assert!(relay.link_mut(PeerId::Uav(1), PeerId::Uav(1)).is_none());
    assert!(relay.stats().is_empty());
    for (i, &(a, b)) in links.iter().rev().enumerate() {
        relay.submit(b, envelope(a, i as u64, SimTime::from_millis(1)));
    }
    assert_eq!(relay.stats().len(), links.len());
    let order: Vec<(PeerId, PeerId)> = relay.stats().into_iter().map(|(a, b, _)| (a, b)).collect();
    let mut sorted = order.clone();
    sorted.sort();
    assert_eq!(order, sorted);
    // The class bounds of the paper: 0.7 s operator -> leader, 1.2 s the others.
    assert_eq!(relay.link(PeerId::Operator, leader).unwrap().delay_model().bound(), SimTime::from_millis(700));
    assert_eq!(relay.link(PeerId::Uav(2), PeerId::Uav(5)).unwrap().delay_model().bound(), SimTime::from_millis(1200));
}

#[test]
fn deliveries_leave_by_due_source_sequence_whatever_the_submission_order() {
    let s = default_scenario();
    let ticks = traffic(&s, 2000);
    let end_ms = 2000 + 1300;
    // A: submitted tick by tick, in the order the peers produced them.
    let mut a = Relay::new(&s).unwrap();
    let log_a = run_in_lockstep(&mut a, &ticks, end_ms);
    // B: everything submitted up front, in reverse and interleaved across sources.
    let mut b = Relay::new(&s).unwrap();
    let mut all: Vec<(PeerId, Envelope)> = ticks.iter().flat_map(|(_, batch)| batch.clone()).collect();
    all.reverse();
    let len = all.len();
    let mut due = BTreeMap::new();
    for k in 0..len {
        let (dst, env) = all[(k * 7_919) % len].clone(); // 7919 is prime and does not divide len
        if let Submitted::Queued { due: d } = b.submit(dst, env.clone()) {
            due.insert((env.src, env.seq, dst), d);
        }
    }
    assert_eq!(due.len(), len, "no loss configured, every envelope queued once");
    let log_b = run_in_lockstep(&mut b, &[], end_ms);
    assert_eq!(log_a, log_b, "deliveries depend on the envelopes, not on their arrival order");
    assert_eq!(log_a.len(), len);
    assert_eq!((a.in_flight(), b.in_flight()), (0, 0));
    // The global order is strictly increasing in (due, source, sequence, destination), and each
    // envelope leaves at the first tick at or after its due time.
    let keys: Vec<(SimTime, u32, u64, u32)> = log_a
        .iter()
        .map(|&(tick, dst, src, seq)| {
            let d = due[&(src, seq, dst)];
            assert!(d <= tick && tick.as_nanos() < d.as_nanos() + 1_000_000, "{src}#{seq} due {d} left at {tick}");
            (d, src.order_key(), seq, dst.order_key())
        })
        .collect();
    assert!(keys.windows(2).all(|w| w[0] < w[1]));
    // Time-varying delays reorder messages: later-sent ones overtake earlier ones on a link,
    // and each link's `reordered` counts exactly the deliveries that came after a higher seq.
    let mut highest: BTreeMap<(PeerId, PeerId), u64> = BTreeMap::new();
    let mut reordered: BTreeMap<(PeerId, PeerId), u64> = BTreeMap::new();
    for &(_, dst, src, seq) in &log_a {
        let h = highest.entry((src, dst)).or_insert(seq);
        if seq < *h {
            *reordered.entry((src, dst)).or_insert(0) += 1;
        } else {
            *h = seq;
        }
    }
    let total: u64 = reordered.values().sum();
    assert!(total > 1000, "uniform [0, 0.8] s redrawn every 10 ms must reorder 5 ms traffic");
    for (from, to, st) in a.stats() {
        if st.sent == 0 {
            continue; // the operator's links to the UAVs that do not lead carry nothing here
        }
        assert_eq!(st.reordered, reordered.get(&(from, to)).copied().unwrap_or(0), "{from} -> {to}");
        assert_eq!(st.delivered, st.sent);
        assert_eq!((st.lost, st.in_flight), (0, 0));
        assert!(st.delay_max_s.unwrap() <= st.delay_bound_s);
    }
    // The same scenario with another seed delivers in another order.
    let mut other = s.clone();
    other.seed += 1;
    assert_ne!(run_in_lockstep(&mut Relay::new(&other).unwrap(), &ticks, end_ms), log_a);
}

#[test]
fn a_later_sent_message_arriving_first_is_reported_as_reordered() {
    // uav1 -> uav2 replays a trace: 0.5 s for messages sent before 0.1 s, then 0.1 s.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("overtake.csv");
    std::fs::File::create(&file).unwrap().write_all(b"t_s,delay_s\n0.0,0.5\n0.1,0.1\n").unwrap();
    let mut s = default_scenario();
    s.network.links.push(LinkOverride {
        from: "uav1".into(),
        to: "uav2".into(),
        delay: DelayProcess::Trace { file, repeat: false },
        delay_bound_s: 0.5,
        loss: LossModel::None,
    });
    let mut relay = Relay::new(&s).unwrap();
    let (a, b) = (PeerId::Uav(1), PeerId::Uav(2));
    assert_eq!(relay.submit(b, envelope(a, 0, SimTime::ZERO)), Submitted::Queued { due: SimTime::from_millis(500) });
    assert_eq!(
        relay.submit(b, envelope(a, 1, SimTime::from_millis(100))),
        Submitted::Queued { due: SimTime::from_millis(200) }
    );
    let mut out = Vec::new();
    relay.deliver_due(SimTime::from_millis(199), &mut out);
    assert!(out.is_empty());
    relay.deliver_due(SimTime::from_millis(200), &mut out);
    assert_eq!(out.iter().map(|(d, e)| (*d, e.seq)).collect::<Vec<_>>(), [(b, 1)]);
    let st = relay.link(a, b).unwrap().stats();
    assert_eq!((st.delivered, st.in_flight, st.reordered), (1, 1, 0));
    relay.deliver_due(SimTime::from_millis(500), &mut out);
    assert_eq!(out.iter().map(|(d, e)| (*d, e.seq)).collect::<Vec<_>>(), [(b, 1), (b, 0)]);
    let st = relay.link(a, b).unwrap().stats();
    assert_eq!((st.sent, st.delivered, st.in_flight, st.reordered), (2, 2, 0, 1));
    assert_eq!((st.delay_min_s, st.delay_max_s), (Some(0.1), Some(0.5)));
}

#[test]
fn equal_due_times_break_ties_by_source_then_sequence_then_destination() {
    let mut s = default_scenario();
    s.network.uav_to_uav = constant(0.1);
    s.network.master_to_leader = constant(0.1);
    let mut relay = Relay::new(&s).unwrap();
    let t = SimTime::from_millis(20);
    let (u1, u2, u3) = (PeerId::Uav(1), PeerId::Uav(2), PeerId::Uav(3));
    // Submitted in the worst order.
    for (dst, env) in [
        (u1, envelope(u3, 0, t)),
        (u3, envelope(u2, 9, t)),
        (u1, envelope(u2, 9, t)),
        (u1, envelope(u2, 8, t)),
        (u1, envelope(PeerId::Operator, 4, t)),
    ] {
        assert_eq!(relay.submit(dst, env), Submitted::Queued { due: SimTime::from_millis(120) });
    }
    assert_eq!(relay.next_due(), Some(SimTime::from_millis(120)));
    let mut out = Vec::new();
    relay.deliver_due(SimTime::from_millis(120), &mut out);
    let got: Vec<(PeerId, u64, PeerId)> = out.iter().map(|(d, e)| (e.src, e.seq, *d)).collect();
    assert_eq!(got, [(PeerId::Operator, 4, u1), (u2, 8, u1), (u2, 9, u1), (u2, 9, u3), (u3, 0, u1)]);
    assert_eq!(relay.next_due(), None);
}

#[test]
fn counters_add_up_with_loss_and_messages_in_flight() {
    let mut s = default_scenario();
    s.network.uav_to_uav.loss = LossModel::Bernoulli { p: 0.2 };
    s.network.leader_to_master.loss = LossModel::Bernoulli { p: 0.5 };
    let mut relay = Relay::new(&s).unwrap();
    let mut lost: BTreeMap<(PeerId, PeerId), u64> = BTreeMap::new();
    let mut submitted: BTreeMap<(PeerId, PeerId), u64> = BTreeMap::new();
    let mut out = Vec::new();
    for (t, batch) in traffic(&s, 1000) {
        for (dst, env) in batch {
            let link = (env.src, dst);
            *submitted.entry(link).or_insert(0) += 1;
            if relay.submit(dst, env) == Submitted::Lost {
                *lost.entry(link).or_insert(0) += 1;
            }
        }
        relay.deliver_due(t, &mut out);
    }
    // Mid-run: plenty still in flight.
    assert!(relay.in_flight() > 1000);
    let stats = relay.stats();
    let mut in_flight = 0;
    for (from, to, st) in &stats {
        let link = (*from, *to);
        assert_eq!(st.sent, submitted.get(&link).copied().unwrap_or(0), "{from} -> {to}");
        assert_eq!(st.lost, lost.get(&link).copied().unwrap_or(0));
        assert_eq!(st.sent, st.delivered + st.lost + st.in_flight);
        in_flight += st.in_flight;
    }
    assert_eq!(in_flight as usize, relay.in_flight());
    assert_eq!(stats.iter().map(|(_, _, st)| st.delivered).sum::<u64>() as usize, out.len());
    // Losses happened where configured and only there.
    let uav_lost: u64 =
        stats.iter().filter(|(f, t, _)| f != &PeerId::Operator && t != &PeerId::Operator).map(|x| x.2.lost).sum();
    let uav_sent: u64 =
        stats.iter().filter(|(f, t, _)| f != &PeerId::Operator && t != &PeerId::Operator).map(|x| x.2.sent).sum();
    let rate = uav_lost as f64 / uav_sent as f64;
    assert!((rate - 0.2).abs() < 4.0 * (0.2 * 0.8 / uav_sent as f64).sqrt(), "uav loss rate {rate}");
    let op = stats.iter().find(|(f, _, _)| *f == PeerId::Operator).unwrap();
    assert_eq!(op.2.lost, 0);
    // Drain: nothing remains, every sent message is delivered or lost.
    relay.deliver_due(SimTime::from_millis(1000 + 1200), &mut out);
    assert_eq!(relay.in_flight(), 0);
    for (_, _, st) in relay.stats() {
        assert_eq!((st.sent, st.in_flight), (st.delivered + st.lost, 0));
    }
}

#[test]
fn messages_off_the_known_links_are_rejected_and_counted() {
    let mut relay = Relay::new(&default_scenario()).unwrap();
    let before = relay.stats();
    let t = SimTime::from_millis(1);
    for (src, dst) in [
        (PeerId::Operator, PeerId::Operator),
        (PeerId::Operator, PeerId::Uav(9)),
        (PeerId::Uav(1), PeerId::Uav(1)),
        (PeerId::Uav(1), PeerId::Netem),
        (PeerId::Netem, PeerId::Uav(1)),
        (PeerId::Uav(1), PeerId::Uav(9)), // no such UAV
        (PeerId::Uav(9), PeerId::Uav(1)),
    ] {
        assert_eq!(relay.submit(dst, envelope(src, 0, t)), Submitted::Rejected, "{src} -> {dst}");
    }
    assert_eq!(relay.rejected(), 7);
    assert_eq!(relay.in_flight(), 0);
    assert_eq!(relay.stats(), before, "no link counted a rejected message");
    assert!(matches!(relay.submit(PeerId::Uav(2), envelope(PeerId::Uav(1), 0, t)), Submitted::Queued { .. }));
}

#[test]
fn per_link_overrides_apply_to_their_link_only() {
    let mut s = default_scenario();
    s.network.uav_to_uav = constant(0.2);
    s.network.links.push(LinkOverride {
        from: "uav1".into(),
        to: "uav2".into(),
        delay: DelayProcess::Constant { value_s: 0.123 },
        delay_bound_s: 0.2,
        loss: LossModel::Bernoulli { p: 1.0 },
    });
    let mut relay = Relay::new(&s).unwrap();
    let t = SimTime::from_millis(7);
    let (u1, u2) = (PeerId::Uav(1), PeerId::Uav(2));
    assert_eq!(relay.submit(u2, envelope(u1, 0, t)), Submitted::Lost);
    assert_eq!(relay.link(u1, u2).unwrap().delay_model().delay_at(t), SimTime::from_millis(123));
    assert_eq!(relay.submit(u1, envelope(u2, 0, t)), Submitted::Queued { due: SimTime::from_millis(207) });
}

#[test]
fn a_link_that_could_exceed_its_bound_fails_the_relay_naming_the_link() {
    let mut s = default_scenario();
    s.network.links.push(LinkOverride {
        from: "uav3".into(),
        to: "uav4".into(),
        delay: DelayProcess::Uniform { min_s: 0.0, max_s: 0.9, hold_s: 0.01 },
        delay_bound_s: 0.8,
        loss: LossModel::None,
    });
    let e = Relay::new(&s).expect_err("refused");
    assert!(matches!(&e, NetemError::Link { from: PeerId::Uav(3), to: PeerId::Uav(4), .. }), "{e}");
    assert!(e.to_string().starts_with("link uav3 -> uav4: delay: max_s"), "{e}");
}

#[test]
fn link_stats_serialise_for_the_summary() {
    let s = default_scenario();
    let mut relay = Relay::new(&s).unwrap();
    let ticks = traffic(&s, 3000);
    run_in_lockstep(&mut relay, &ticks, 3000 + 1300);
    let stats = relay.stats();
    let (_, _, st) = stats.iter().find(|(f, t, _)| (*f, *t) == (PeerId::Uav(2), PeerId::Uav(3))).unwrap();
    // 600 messages, two per 10 ms draw of U[0, 0.8]: median 0.4 s, sd of the sample median
    // 0.8 / (2 sqrt 300) = 0.023 s; allow 4 of them.
    assert_eq!(st.delivered, 600);
    assert!((st.delay_p50_s.unwrap() - 0.4).abs() < 0.1, "{st:?}");
    assert!(st.delay_p50_s <= st.delay_p95_s && st.delay_p95_s <= st.delay_p99_s && st.delay_p99_s <= st.delay_max_s);
    let h = &st.delay_histogram;
    assert_eq!(h.bin_width_s, 0.001);
    assert_eq!(h.counts.iter().sum::<u64>(), st.delivered);
    assert!(h.counts.len() <= 801, "bins end at the largest delay, <= 0.8 s");
    let json = serde_json::to_value(st).unwrap();
    for key in
        ["sent", "delivered", "lost", "in_flight", "reordered", "delay_bound_s", "delay_p99_s", "delay_histogram"]
    {
        assert!(json.get(key).is_some(), "summary field {key}");
    }
    let back: teleswarm_netem::LinkStats = serde_json::from_value(json).unwrap();
    assert_eq!(&back, st);
    // Links of the operator carry their own class: T_m1 within [0, 0.3] s.
    let (_, _, m1) = stats.iter().find(|(f, _, _)| *f == PeerId::Operator).unwrap();
    assert!(m1.delay_max_s.unwrap() <= 0.3 && m1.delivered > 80);
    let links: BTreeSet<(PeerId, PeerId)> = stats.iter().map(|(a, b, _)| (*a, *b)).collect();
    assert_eq!(links.len(), stats.len());
}
