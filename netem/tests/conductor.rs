//! The conductor's windows deliver exactly what the lockstep delivers: the same envelopes to the
//! same peers at the same instants in the same order, with the same link statistics, fault
//! tallies and query counts, over random delay processes (0, exactly one step, sub-step holds,
//! truncated normals), losses, link faults and kills. The peers are toys whose sends depend on
//! what they receive (a peer answers some deliveries at once, and every negotiation request), so
//! a delivery moved by one step would change everything after it. Toys that declare their
//! destinations and control instants get the same deliveries again, and a toy that breaks its
//! declaration is refused. All of it holds whether a round's grants are taken with the round or
//! opened one by one between the other peers' answers.

use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleswarm_config::{DelayProcess, Fault, LinkOverride, LossModel, Scenario, default_scenario};
use teleswarm_netem::Relay;
use teleswarm_netem::conductor::{Conductor, ConductorError, Declared, Kill, Next, Sent, Window};
use teleswarm_netem::proxy::{Delivery, MessageKey, Route};
use teleswarm_proto::{
    Body, Destinations, Envelope, PROTOCOL_VERSION, PeerId, SimTime, TopologyPrepare, TopologyVote, UavState,
};

const H: SimTime = SimTime::from_millis(1);

/// How a toy breaks its word, if it does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Lie {
    /// It announces its next send 50 steps later than it is.
    NextSend,
    /// It declares its destinations, and sometimes sends to a peer it did not declare.
    Destination,
    /// It announces its next control message 50 steps later than it is.
    Control,
}

/// A deterministic peer: it sends on its own every `period` steps (at `phase`), answers a
/// delivery at once when the delivery's key hashes so, and votes on every prepare. It sends only
/// to `declared`, which a control message widens by its source (and a lost peer's notice by a
/// peer chosen by hash), as a real peer's destinations grow with the negotiation.
struct Toy {
    id: PeerId,
    others: Vec<PeerId>,
    declared: Vec<PeerId>,
    period: u64,
    phase: u64,
    next_seq: u64,
    /// Every delivery: (instant, source, sequence).
    log: Vec<(SimTime, PeerId, u64)>,
    last: SimTime,
    lie: Option<Lie>,
}

fn mix(a: u64, b: u64) -> u64 {
    let mut x = a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_add(0xD1B5_4A32_D192_ED03);
    x ^= x >> 31;
    x.wrapping_mul(0xBF58_476D_1CE4_E5B9) >> 7
}

fn state(id: u16) -> Body {
    Body::UavState(UavState {
        id,
        position_m: [0.0; 3],
        velocity_m_s: [0.0; 3],
        reference_velocity_m_s: [0.0; 3],
        yaw_rad: 0.0,
    })
}

impl Toy {
    fn spontaneous(&self, k: u64) -> bool {
        k % self.period == self.phase
    }

    /// Steps `now` with `inbox`; pushes (destination, body) sends.
    fn step(&mut self, now: SimTime, inbox: &[Envelope], out: &mut Vec<(PeerId, Body)>) {
        self.last = now;
        let id = match self.id {
            PeerId::Uav(i) => i,
            _ => 0,
        };
        for env in inbox {
            self.log.push((now, env.src, env.seq));
            if env.body.is_control() {
                let widen = match &env.body {
                    Body::PeerLost(_) => self.others[(mix(env.seq, 3) % self.others.len() as u64) as usize],
                    _ => env.src,
                };
                if !self.declared.contains(&widen) {
                    self.declared.push(widen);
                }
            }
            match &env.body {
                Body::TopologyPrepare(p) if env.src != PeerId::Netem => out.push((
                    env.src,
                    Body::TopologyVote(TopologyVote {
                        epoch: p.epoch,
                        id,
                        accept: mix(p.epoch, id as u64).is_multiple_of(2),
                    }),
                )),
                _ if self.declared.contains(&env.src) && mix(env.src.order_key() as u64, env.seq).is_multiple_of(4) => {
                    out.push((env.src, state(id)))
                }
                _ => {}
            }
        }
        let k = now.as_nanos() / H.as_nanos();
        if self.spontaneous(k) {
            for &o in &self.declared {
                if mix(k, o.order_key() as u64).is_multiple_of(2) {
                    out.push((o, state(id)));
                }
            }
            if self.lie == Some(Lie::Destination) && mix(k, 99).is_multiple_of(3) {
                out.extend(self.others.iter().find(|o| !self.declared.contains(o)).map(|&o| (o, state(id))));
            }
            if self.prepares_at(k) {
                let o = self.declared[(mix(k, 5) % self.declared.len() as u64) as usize];
                let prepare = TopologyPrepare { epoch: k, switch_at: now, arcs: Vec::new() };
                out.push((o, Body::TopologyPrepare(prepare)));
            }
        }
    }

    fn prepares_at(&self, k: u64) -> bool {
        self.spontaneous(k) && mix(k, 77).is_multiple_of(5) && !self.declared.is_empty()
    }

    /// The next instant after its last step for which `sends` holds (far ahead if none comes).
    fn next(&self, sends: impl Fn(u64) -> bool, lie: bool) -> SimTime {
        let first = self.last.as_nanos() / H.as_nanos() + 1;
        let k = (first..first + 100_000).find(|&k| sends(k)).unwrap_or(first + 100_000);
        SimTime::from_nanos(if lie { k + 50 } else { k } * H.as_nanos())
    }

    /// What it says after a window: its next send, with `declare` its destinations and next
    /// prepare too.
    fn declared(&self, declare: bool) -> Declared {
        let next_send = self.next(|k| self.spontaneous(k), self.lie == Some(Lie::NextSend));
        if !declare {
            return Declared::next_send(next_send);
        }
        Declared {
            next_send,
            next_control_send: self.next(|k| self.prepares_at(k), self.lie == Some(Lie::Control)),
            destinations: Destinations::only(self.declared.iter().copied()),
        }
    }
}

struct Outcome {
    logs: Vec<Vec<(SimTime, PeerId, u64)>>,
    finished: String,
    rounds: u64,
}

/// When a driver takes each grant of a round.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Opened {
    /// All at once, with the round ([`Conductor::poll_round`]).
    WithTheRound,
    /// Each just before its peer steps, after the `done` of every earlier peer of the round
    /// ([`Conductor::poll_plan`] and [`Conductor::open`]): every message sent earlier in the round
    /// is queued before the grant's deliveries are taken.
    OneByOne,
}

/// Runs the toys over `s`; with `declare` they declare their destinations and control instants,
/// and `liar` breaks its word as it says.
fn run(
    s: &Scenario,
    window: Window,
    periods: &[(u64, u64)],
    declare: bool,
    liar: Option<(usize, Lie)>,
) -> Result<Outcome, ConductorError> {
    run_opened(s, window, periods, declare, liar, Opened::WithTheRound)
}

/// [`run`], with the grants taken as `opened` says.
fn run_opened(
    s: &Scenario,
    window: Window,
    periods: &[(u64, u64)],
    declare: bool,
    liar: Option<(usize, Lie)>,
    opened: Opened,
) -> Result<Outcome, ConductorError> {
    let ids: Vec<PeerId> = std::iter::once(PeerId::Operator).chain(s.uav_ids().into_iter().map(PeerId::Uav)).collect();
    let relay = Relay::new(s).expect("a valid network");
    let mut toys: Vec<Toy> = ids
        .iter()
        .enumerate()
        .map(|(i, &id)| {
            let others: Vec<PeerId> = ids.iter().copied().filter(|&o| o != id && relay.is_link(id, o)).collect();
            // Without declarations a toy may send to every peer; with them, to about half.
            let mut declared: Vec<PeerId> = others
                .iter()
                .copied()
                .filter(|o| !declare || mix(o.order_key() as u64, i as u64).is_multiple_of(2))
                .collect();
            if declared.is_empty() {
                declared.extend(others.first());
            }
            (id, others, declared, i)
        })
        .map(|(id, others, declared, i)| Toy {
            id,
            others,
            declared,
            period: periods[i].0,
            phase: periods[i].1,
            next_seq: 0,
            log: Vec::new(),
            last: SimTime::ZERO,
            lie: liar.filter(|&(l, _)| l == i).map(|(_, lie)| lie),
        })
        .collect();
    let mut c: Conductor<()> = Conductor::new(relay, &ids, 7, H, s.end_time(), Kill::of_scenario(s), window);
    let mut dead = vec![false; ids.len()];
    loop {
        let (kills, grants) = match opened {
            Opened::WithTheRound => match c.poll_round() {
                Next::Round(r) => (r.kills, r.grants.into_iter().map(Ok).collect::<Vec<_>>()),
                Next::Finished => break,
                Next::Wait => panic!("nothing to wait for"),
            },
            Opened::OneByOne => match c.poll_plan() {
                Next::Round(p) => (p.kills, p.openings.into_iter().map(Err).collect()),
                Next::Finished => break,
                Next::Wait => panic!("nothing to wait for"),
            },
        };
        for k in kills {
            dead[ids.iter().position(|&p| p == k.peer).unwrap()] = true;
            c.peer_gone(k.peer)?;
        }
        for g in grants {
            let g = g.unwrap_or_else(|opening| c.open(opening));
            let i = ids.iter().position(|&p| p == g.peer).unwrap();
            assert!(!dead[i], "a grant to a killed peer");
            let toy = &mut toys[i];
            let mut deliveries = g.deliveries.into_iter().peekable();
            let mut sent = Vec::new();
            let mut now = g.from;
            while now <= g.to {
                let mut inbox = Vec::new();
                let mut held: Vec<MessageKey> = Vec::new();
                while let Some(d) = deliveries.next_if(|d| d.at == now) {
                    if let Delivery::Forward = d.how {
                        held.push((d.env.src, d.env.seq));
                    }
                    inbox.push(d.env);
                }
                let mut out = Vec::new();
                toy.step(now, &inbox, &mut out);
                for (dst, body) in out {
                    let env = Envelope {
                        version: PROTOCOL_VERSION,
                        run_id: 7,
                        src: toy.id,
                        seq: toy.next_seq,
                        sent_at: now,
                        body,
                    };
                    toy.next_seq += 1;
                    let answered = inbox
                        .iter()
                        .position(|r| r.src == dst && env.body.answers(&r.body) && held.contains(&(r.src, r.seq)));
                    let route = if env.body.is_request() {
                        Route::Request(())
                    } else if let Some(r) = answered {
                        let key = (inbox[r].src, inbox[r].seq);
                        held.retain(|&k| k != key);
                        Route::Reply { answers: key }
                    } else {
                        Route::Publish
                    };
                    sent.push(Sent { dst, env, route });
                }
                for key in held {
                    c.forward_ended(key, false);
                }
                now = now + H;
            }
            assert!(deliveries.next().is_none(), "a delivery outside its grant");
            c.done(g.peer, sent, toy.declared(declare))?;
        }
    }
    let f = c.finish();
    let finished = format!("{:?} {:?} {:?} {:?} {}", f.links, f.fault_messages, f.events, f.queries, f.in_flight);
    Ok(Outcome { logs: toys.into_iter().map(|t| t.log).collect(), finished, rounds: f.stats.rounds })
}

fn delay(rng: &mut ChaCha8Rng) -> (DelayProcess, f64) {
    match rng.random_range(0..6) {
        0 => (DelayProcess::Constant { value_s: 0.0 }, 0.0),
        1 => (DelayProcess::Constant { value_s: 0.001 }, 0.001),
        2 => (DelayProcess::Constant { value_s: 0.0137 }, 0.02),
        3 => (DelayProcess::Uniform { min_s: 0.0, max_s: 0.08, hold_s: 0.01 }, 0.08),
        4 => (DelayProcess::Uniform { min_s: 0.002, max_s: 0.3, hold_s: 0.0005 }, 0.3),
        _ => {
            (DelayProcess::TruncatedNormal { mean_s: 0.02, std_s: 0.01, min_s: 0.0, max_s: 0.06, hold_s: 0.003 }, 0.06)
        }
    }
}

fn loss(rng: &mut ChaCha8Rng) -> LossModel {
    match rng.random_range(0..3) {
        0 => LossModel::None,
        1 => LossModel::Bernoulli { p: 0.2 },
        _ => LossModel::GilbertElliott { p_good_to_bad: 0.1, p_bad_to_good: 0.3, loss_good: 0.0, loss_bad: 1.0 },
    }
}

/// A scenario of `uavs` UAVs with a random process and loss on every directed link, and faults.
fn scenario(seed: u64, uavs: u16, duration_s: f64) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = default_scenario();
    s.seed = seed;
    s.duration_s = duration_s;
    s.uavs.truncate(uavs as usize);
    let names: Vec<String> =
        std::iter::once("operator".to_string()).chain((1..=uavs).map(|i| format!("uav{i}"))).collect();
    for a in &names {
        for b in names.iter().filter(|b| *b != a && (a.starts_with("uav") || b.starts_with("uav"))) {
            let (delay, bound) = delay(&mut rng);
            let loss = loss(&mut rng);
            s.network.links.push(LinkOverride { from: a.clone(), to: b.clone(), delay, delay_bound_s: bound, loss });
        }
    }
    let at = |rng: &mut ChaCha8Rng| (rng.random_range(0..(duration_s * 1000.0) as u64) as f64) / 1000.0 + 0.0004;
    let uav = |rng: &mut ChaCha8Rng| format!("uav{}", rng.random_range(1..=uavs));
    let t0 = at(&mut rng);
    s.faults = vec![
        Fault::LinkDown { from: uav(&mut rng), to: "operator".into(), at_s: t0, until_s: Some(t0 + 0.2) },
        Fault::BurstLoss {
            from: None,
            to: Some(uav(&mut rng)),
            p_good_to_bad: 0.2,
            p_bad_to_good: 0.2,
            loss_good: 0.0,
            loss_bad: 1.0,
            at_s: at(&mut rng),
            until_s: None,
        },
        Fault::DelaySpike { from: Some(uav(&mut rng)), to: None, extra_s: 0.05, at_s: at(&mut rng), until_s: None },
    ];
    if rng.random_bool(0.7) {
        s.faults.push(Fault::Kill { peer: uav(&mut rng), at_s: at(&mut rng) });
    }
    s
}

fn periods(seed: u64, n: usize) -> Vec<(u64, u64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xA5A5);
    (0..n)
        .map(|_| {
            let p = [1, 3, 5, 33][rng.random_range(0..4)];
            (p, rng.random_range(0..p))
        })
        .collect()
}

/// The windows deliver what the lockstep delivers, peer by peer, with the same link statistics,
/// fault tallies and query counts; with `declare` the toys declare their destinations.
fn same_as_lockstep(seed: u64, uavs: u16, declare: bool) -> Result<(), TestCaseError> {
    let s = scenario(seed, uavs, 1.5);
    let p = periods(seed, uavs as usize + 1);
    let step = run(&s, Window::Step, &p, declare, None).expect("the lockstep is never refused");
    // A rare draw (seed 11579289919249503512, 2 UAVs) carries too little to tell the two
    // apart: it is drawn again rather than passed or failed.
    prop_assume!(step.logs.iter().map(Vec::len).sum::<usize>() > 100, "too little traffic to tell");
    for opened in [Opened::WithTheRound, Opened::OneByOne] {
        let windowed =
            run_opened(&s, Window::Lookahead, &p, declare, None, opened).expect("honest peers are never refused");
        for (i, (a, b)) in step.logs.iter().zip(&windowed.logs).enumerate() {
            prop_assert_eq!(a, b, "{:?}: peer {}'s deliveries differ", opened, i);
        }
        prop_assert_eq!(&step.finished, &windowed.finished, "{:?}", opened);
        prop_assert!(windowed.rounds <= step.rounds);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]
    #[test]
    fn windows_deliver_what_the_lockstep_delivers(seed in any::<u64>(), uavs in 2u16..=4) {
        same_as_lockstep(seed, uavs, false)?;
    }

    #[test]
    fn declared_windows_deliver_what_the_lockstep_delivers(seed in any::<u64>(), uavs in 2u16..=5) {
        same_as_lockstep(seed, uavs, true)?;
    }
}

#[test]
fn windows_are_longer_than_a_step_on_slow_links() {
    let mut s = scenario(3, 3, 2.0);
    s.faults.clear();
    for l in &mut s.network.links {
        l.delay = DelayProcess::Constant { value_s: 0.05 };
        l.delay_bound_s = 0.05;
    }
    let p = periods(3, 4);
    let step = run(&s, Window::Step, &p, false, None).unwrap();
    let windowed = run(&s, Window::Lookahead, &p, false, None).unwrap();
    assert_eq!(step.logs, windowed.logs);
    assert_eq!(step.rounds, 2001);
    // 50 ms of lookahead: about 2000 / 50 rounds.
    assert!(windowed.rounds <= 45, "{} rounds", windowed.rounds);
}

#[test]
fn a_peer_that_sends_before_it_announced_is_caught() {
    let mut s = scenario(11, 2, 1.0);
    s.faults.clear();
    for l in &mut s.network.links {
        l.delay = DelayProcess::Constant { value_s: 0.002 };
        l.delay_bound_s = 0.002;
        l.loss = LossModel::None;
    }
    // uav1 sends every 5 steps but says it will not for 50 more: a window granted on that word
    // ends after one of its messages arrives.
    let p = vec![(33, 0), (5, 0), (33, 7)];
    match run(&s, Window::Lookahead, &p, false, Some((1, Lie::NextSend))) {
        Err(ConductorError::Lookahead { src, .. }) => assert_eq!(src, PeerId::Uav(1)),
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("the lie went unnoticed"),
    }
    // The operator, first in every round, lies the same way: opened one by one, every window it
    // breaks into is not opened yet when its sends are checked, and the same message is caught.
    let p = vec![(5, 0), (33, 0), (33, 7)];
    let caught = run(&s, Window::Lookahead, &p, false, Some((0, Lie::NextSend))).err();
    assert!(matches!(caught, Some(ConductorError::Lookahead { src: PeerId::Operator, .. })), "{caught:?}");
    let one_by_one = run_opened(&s, Window::Lookahead, &p, false, Some((0, Lie::NextSend)), Opened::OneByOne);
    assert_eq!(one_by_one.err(), caught);
    // The lockstep never trusts an announcement, so it is not fooled.
    run(&s, Window::Step, &p, false, Some((1, Lie::NextSend))).expect("the lockstep needs no announcement");
}

/// Constant delays everywhere: `declared_s` on the links the toys declare, 1 ms on the others.
fn fast_undeclared_links(seed: u64, uavs: u16, declared_s: f64) -> (Scenario, Vec<(u64, u64)>) {
    let mut s = scenario(seed, uavs, 1.0);
    s.faults.clear();
    let p = periods(seed, uavs as usize + 1);
    let ids: Vec<String> =
        std::iter::once("operator".to_string()).chain((1..=uavs).map(|i| format!("uav{i}"))).collect();
    for l in &mut s.network.links {
        let (from, to) = (ids.iter().position(|x| *x == l.from).unwrap(), ids.iter().position(|x| *x == l.to).unwrap());
        let to_id: PeerId = ids[to].parse().unwrap();
        // The toys' own rule for their first declared set (`run`).
        let d = if mix(to_id.order_key() as u64, from as u64).is_multiple_of(2) { declared_s } else { 0.001 };
        l.delay = DelayProcess::Constant { value_s: d };
        l.delay_bound_s = d;
        l.loss = LossModel::None;
    }
    (s, p)
}

#[test]
fn declared_destinations_lengthen_windows_over_fast_undeclared_links() {
    let (s, p) = fast_undeclared_links(5, 4, 0.04);
    let dense = run(&s, Window::Lookahead, &p, false, None).unwrap();
    let declared = run(&s, Window::Lookahead, &p, true, None).unwrap();
    let step = run(&s, Window::Step, &p, true, None).unwrap();
    assert_eq!(step.logs, declared.logs);
    // Undeclared 1 ms links bound every dense window to a step or two; declared 40 ms ones far
    // less, but for the toys' frequent prepares (each widening ends every window a step later).
    assert!(declared.rounds * 2 < dense.rounds, "{} rounds declared, {} dense", declared.rounds, dense.rounds);
}

#[test]
fn a_peer_that_breaks_its_declaration_is_caught() {
    let (s, p) = fast_undeclared_links(5, 4, 0.04);
    for lie in [Lie::Destination, Lie::Control] {
        let liar = (1..p.len()).find(|&i| run(&s, Window::Lookahead, &p, true, Some((i, lie))).is_err());
        let Some(i) = liar else { panic!("no toy's {lie:?} lie was noticed") };
        match run(&s, Window::Lookahead, &p, true, Some((i, lie))) {
            Err(ConductorError::Undeclared { peer, what, .. }) => {
                assert_eq!(peer, PeerId::Uav(i as u16));
                assert_eq!(what.contains("control"), lie == Lie::Control, "{what}");
            }
            other => panic!("{lie:?}: another outcome: {:?}", other.err()),
        }
        // The lockstep trusts no declaration.
        run(&s, Window::Step, &p, true, Some((i, lie))).expect("the lockstep needs no declaration");
    }
}
