//! The netem peer behind Zenoh: it relays every envelope over the link models and, in virtual
//! time, conducts the clock (DESIGN.md, "Time"): for each tick t it publishes the deliveries due at
//! t on `rx/<dst>`, then `clock/tick/<dst>` naming them in (due, source, sequence) order; it waits
//! for every peer's `clock/done/<peer>` and the envelopes it announced on `tx/<peer>/*`, submits
//! them to the relay, and moves to the next tick. The relay is the same code the in-process driver
//! uses, so the two produce the same deliveries. Negotiation requests come as queries on
//! `net/<src>/<dst>` and leave as queries to `ctl/<dst>/topology` ([`crate::proxy`]); they are
//! counted, ordered and delivered like the envelopes on `tx`.

use crate::proxy::{self, Delivery, Forwarded, Proxies, Route};
use crate::{LinkStats, Relay, Submitted};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Duration;
use teleswarm_proto::clock::{Tick, decode_done, encode_tick};
use teleswarm_proto::driver::DriverError;
use teleswarm_proto::keys::Keys;
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter, Rejects, accept_envelope};
use teleswarm_proto::wire::encode_envelope_zbytes;
use teleswarm_proto::{Envelope, PeerId, SimTime};
use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender, unbounded_channel};
use zenoh::Session;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

#[derive(Clone, Debug)]
pub struct ConductorOptions {
    pub step: SimTime,
    pub end: SimTime,
    /// How long to wait for every peer to appear, and for any answer during the run.
    pub peer_timeout: Duration,
    /// Also wait for the recorder (`teleswarm run`) before the first tick.
    pub await_recorder: bool,
    /// Process kills of the scenario, on the tick grid: at that tick the victim gets no more
    /// ticks, netem drops everything from and to it, waits until its liveliness token is gone
    /// (the supervisor kills it on seeing the tick), and tells the others one step later.
    pub kills: Vec<(SimTime, PeerId)>,
}

impl ConductorOptions {
    /// The scenario's kills of peers (not of netem itself), each on the first tick at or after
    /// its time.
    pub fn kills_of(scenario: &teleswarm_config::Scenario) -> Vec<(SimTime, PeerId)> {
        let h = scenario.physics_step().as_nanos();
        let mut kills: Vec<(SimTime, PeerId)> = scenario
            .faults
            .iter()
            .filter_map(|f| match f {
                teleswarm_config::Fault::Kill { peer, at_s } => {
                    let peer: PeerId = peer.parse().ok()?;
                    let at = SimTime::from_secs_f64(*at_s).as_nanos().div_ceil(h) * h;
                    (peer != PeerId::Netem).then_some((SimTime::from_nanos(at), peer))
                }
                _ => None,
            })
            .collect();
        kills.sort();
        kills
    }
}

#[derive(Clone, Debug, Default)]
pub struct ConductorReport {
    pub ticks: u64,
    pub relayed: u64,
    /// Messages dropped from the wire (malformed, foreign, on a wrong key, stamped with another
    /// time than their tick): `rejects.total`.
    pub rejected: u64,
    /// The same by key family and cause (docs/wire.md, "Bad input").
    pub rejects: Rejects,
    pub links: Vec<(PeerId, PeerId, LinkStats)>,
    /// The link faults' start and end events up to the end of the run (events.csv, source `netem`).
    pub events: Vec<teleswarm_proto::PeerEvent>,
    /// Per fault, in scenario order: the messages sent in its window and their fates.
    pub fault_messages: Vec<crate::WindowMessages>,
    /// What the negotiation's queries did on netem's proxies.
    pub queries: proxy::QueryCounts,
}

enum Event {
    Tx {
        src: PeerId,
        dst: PeerId,
        env: Envelope,
        route: Route,
    },
    Done {
        src: PeerId,
        t: SimTime,
        sent: u32,
    },
    Alive {
        peer: PeerId,
        present: bool,
    },
    /// A forwarded request's query ended (`replied`: a reply came, and is on its way as a Tx).
    ForwardEnded {
        request: proxy::MessageKey,
        replied: bool,
    },
}

impl Event {
    /// What a forwarded query brings back, as conductor events.
    fn forwarded(f: Forwarded) -> Event {
        match f {
            Forwarded::Reply { dst, env, answers } => {
                Event::Tx { src: env.src, dst, env, route: Route::Reply { answers } }
            }
            Forwarded::Ended { request, replied } => Event::ForwardEnded { request, replied },
        }
    }
}

struct Wiring {
    events: UnboundedReceiver<Event>,
    /// For the callbacks of the queries netem forwards.
    send: UnboundedSender<Event>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    _proxy: zenoh::query::Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
    rx: BTreeMap<PeerId, Publisher<'static>>,
    tick: BTreeMap<PeerId, Publisher<'static>>,
    rejects: Arc<RejectCounter>,
}

/// An envelope on `tx/<src>/<dst>`, checked: it decodes, is of this run, comes from the key's
/// `src` (a peer of the run) and goes to a peer named by the key. Whether `src -> dst` is a link is
/// the relay's to say.
pub(crate) fn accept_tx(
    key: &str,
    payload: &zenoh::bytes::ZBytes,
    run_id: u64,
    peers: &[PeerId],
) -> Result<(PeerId, Envelope), Cause> {
    let env = accept_envelope(payload, run_id)?;
    match (Keys::second_last_peer(key), Keys::last_peer(key)) {
        (Some(src), Some(dst)) if env.src == src && peers.contains(&src) => Ok((dst, env)),
        _ => Err(Cause::WrongKey),
    }
}

async fn wire_up(session: &Session, keys: &Keys, peers: &[PeerId], run_id: u64) -> Result<Wiring, DriverError> {
    let (send, events) = unbounded_channel();
    let rejects = Arc::new(RejectCounter::default());
    let mut subs = Vec::new();
    let s = send.clone();
    let r = Arc::clone(&rejects);
    let known = peers.to_vec();
    // Callbacks only decode, check and push or count: they never block.
    subs.push(
        session
            .declare_subscriber(keys.tx_all())
            .callback(move |sample| match accept_tx(sample.key_expr().as_str(), sample.payload(), run_id, &known) {
                Ok((dst, env)) => {
                    let _ = s.send(Event::Tx { src: env.src, dst, env, route: Route::Publish });
                }
                Err(cause) => r.count(KeyFamily::Tx, cause),
            })
            .await
            .map_err(DriverError::zenoh)?,
    );
    let s = send.clone();
    let proxy = proxy::declare_proxies(session, keys, run_id, peers, &rejects, move |dst, env, query| {
        let _ = s.send(Event::Tx { src: env.src, dst, env, route: Route::Request(query) });
    })
    .await
    .map_err(DriverError::zenoh)?;
    let s = send.clone();
    let r = Arc::clone(&rejects);
    let known = peers.to_vec();
    subs.push(
        session
            .declare_subscriber(keys.done_all())
            .callback(move |sample| {
                let done =
                    decode_done(sample.payload()).map_err(|e| Cause::of(&e)).and_then(|d| {
                        match Keys::last_peer(sample.key_expr().as_str()) {
                            Some(src) if known.contains(&src) => Ok((src, d)),
                            _ => Err(Cause::WrongKey),
                        }
                    });
                match done {
                    Ok((src, d)) => {
                        let _ = s.send(Event::Done { src, t: d.t, sent: d.sent });
                    }
                    Err(cause) => r.count(KeyFamily::Done, cause),
                }
            })
            .await
            .map_err(DriverError::zenoh)?,
    );
    let s = send.clone();
    subs.push(
        session
            .liveliness()
            .declare_subscriber(keys.alive_all())
            .history(true)
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                // The recorder's token counts as the netem id: netem never waits for itself.
                let peer =
                    if key.ends_with("/alive/recorder/recorder") { Some(PeerId::Netem) } else { Keys::last_peer(key) };
                if let Some(peer) = peer {
                    let _ = s.send(Event::Alive { peer, present: sample.kind() == SampleKind::Put });
                }
            })
            .await
            .map_err(DriverError::zenoh)?,
    );
    let token = session.liveliness().declare_token(keys.alive(PeerId::Netem)).await.map_err(DriverError::zenoh)?;
    let mut rx = BTreeMap::new();
    let mut tick = BTreeMap::new();
    for &p in peers {
        let pub_rx = session
            .declare_publisher(keys.rx(p))
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(DriverError::zenoh)?;
        let pub_tick = session
            .declare_publisher(keys.tick(p))
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .await
            .map_err(DriverError::zenoh)?;
        rx.insert(p, pub_rx);
        tick.insert(p, pub_tick);
    }
    Ok(Wiring { events, send, _subs: subs, _proxy: proxy, _token: token, rx, tick, rejects })
}

/// Waits until every expected peer's liveliness token is present.
async fn wait_for_peers(w: &mut Wiring, peers: &[PeerId], timeout: Duration) -> Result<(), DriverError> {
    let mut present = BTreeSet::new();
    let deadline = tokio::time::Instant::now() + timeout;
    while !peers.iter().all(|p| present.contains(p)) {
        match tokio::time::timeout_at(deadline, w.events.recv()).await {
            Ok(Some(Event::Alive { peer, present: true })) => {
                present.insert(peer);
            }
            Ok(Some(Event::Alive { peer, present: false })) => {
                present.remove(&peer);
            }
            Ok(Some(_)) => {}
            Ok(None) => return Err(DriverError::Protocol("event channel closed".into())),
            Err(_) => {
                let missing: Vec<String> =
                    peers.iter().filter(|p| !present.contains(p)).map(|p| p.to_string()).collect();
                return Err(DriverError::Timeout(format!("peers never appeared: {}", missing.join(", "))));
            }
        }
    }
    Ok(())
}

/// Virtual time: conducts the run from t = 0 to `end`, then announces the end.
pub async fn run_virtual(
    session: &Session,
    keys: &Keys,
    mut relay: Relay,
    peers: &[PeerId],
    run_id: u64,
    opts: &ConductorOptions,
) -> Result<ConductorReport, DriverError> {
    let mut w = wire_up(session, keys, peers, run_id).await?;
    let mut awaited = peers.to_vec();
    if opts.await_recorder {
        awaited.push(PeerId::Netem);
    }
    wait_for_peers(&mut w, &awaited, opts.peer_timeout).await?;
    let mut report = ConductorReport::default();
    let h = opts.step.as_nanos();
    let steps = opts.end.as_nanos() / h;
    let mut due = Vec::new();
    let mut per_dst: BTreeMap<PeerId, Vec<Envelope>> = peers.iter().map(|&p| (p, Vec::new())).collect();
    let mut sent: BTreeMap<PeerId, Vec<(PeerId, Envelope, Route)>> = BTreeMap::new();
    let mut proxies: Proxies = Proxies::default();
    let mut done: BTreeMap<PeerId, u32> = BTreeMap::new();
    // Peers still in the run, and the killed whose token has not gone yet.
    let mut active: Vec<PeerId> = peers.to_vec();
    let mut dying: BTreeSet<PeerId> = BTreeSet::new();
    let mut gone: BTreeSet<PeerId> = BTreeSet::new();
    for k in 0..=steps {
        let now = SimTime::from_nanos(k * h);
        for &(_, victim) in opts.kills.iter().filter(|(at, _)| *at == now) {
            if let Some(i) = active.iter().position(|&p| p == victim) {
                active.remove(i);
                per_dst.remove(&victim);
                relay.lose_peer(victim, now, now + opts.step, run_id, peers);
                if !gone.contains(&victim) {
                    dying.insert(victim);
                }
            }
        }
        due.clear();
        relay.deliver_due(now, &mut due);
        for (dst, env) in due.drain(..) {
            match per_dst.get_mut(&dst) {
                Some(v) => v.push(env),
                None => {
                    proxies.drop_undelivered((env.src, env.seq));
                    w.rejects.count(KeyFamily::Tx, Cause::WrongKey)
                }
            }
        }
        for (&p, envs) in per_dst.iter_mut() {
            let order: Vec<(PeerId, u64)> = envs.iter().map(|e| (e.src, e.seq)).collect();
            for env in envs.drain(..) {
                match proxies.deliver((env.src, env.seq)) {
                    Delivery::Publish => {
                        w.rx[&p].put(encode_envelope_zbytes(&env)).await.map_err(DriverError::zenoh)?
                    }
                    Delivery::Forward => {
                        let s = w.send.clone();
                        proxy::forward(session, keys, p, &env, &w.rejects, move |f| {
                            let _ = s.send(Event::forwarded(f));
                        })
                        .await
                        .map_err(DriverError::zenoh)?
                    }
                    Delivery::Reply(query) => query
                        .reply(query.key_expr().clone(), encode_envelope_zbytes(&env))
                        .await
                        .map_err(DriverError::zenoh)?,
                }
                report.relayed += 1;
            }
            w.tick[&p].put(encode_tick(&Tick { t: now, deliveries: order })).await.map_err(DriverError::zenoh)?;
        }
        // Collect every peer's answer and the envelopes it announced.
        sent.clear();
        done.clear();
        let complete = |sent: &BTreeMap<PeerId, Vec<(PeerId, Envelope, Route)>>, done: &BTreeMap<PeerId, u32>| {
            active.iter().all(|p| done.get(p).is_some_and(|&n| sent.get(p).map_or(0, Vec::len) == n as usize))
        };
        while !complete(&sent, &done) || !dying.is_empty() {
            match tokio::time::timeout(opts.peer_timeout, w.events.recv()).await {
                // A killed peer's last words, sent before the signal landed: dropped, not counted.
                Ok(Some(Event::Tx { src, .. })) if !active.contains(&src) => {}
                Ok(Some(Event::Alive { peer, present: false })) if !active.contains(&peer) && peers.contains(&peer) => {
                    dying.remove(&peer);
                    gone.insert(peer);
                }
                Ok(Some(Event::Tx { src, dst, env, route })) if env.sent_at == now => {
                    sent.entry(src).or_default().push((dst, env, route));
                }
                Ok(Some(Event::ForwardEnded { request, replied })) => proxies.forward_ended(request, replied),
                Ok(Some(Event::Tx { route, .. })) => {
                    let family = if matches!(route, Route::Publish) { KeyFamily::Tx } else { KeyFamily::Net };
                    w.rejects.count(family, Cause::WrongTime)
                }
                Ok(Some(Event::Done { src, t, sent: n })) if t == now => {
                    done.insert(src, n);
                }
                Ok(Some(Event::Done { .. })) => w.rejects.count(KeyFamily::Done, Cause::WrongTime),
                Ok(Some(Event::Alive { peer, present: false })) if peers.contains(&peer) => {
                    return Err(DriverError::Protocol(format!("{peer} left the run at t = {now} s")));
                }
                Err(_) if !dying.is_empty() => {
                    let names: Vec<String> = dying.iter().map(|p| p.to_string()).collect();
                    return Err(DriverError::Timeout(format!(
                        "{} should have been killed at t = {now} s (a scenario fault) but its liveliness token is \
                         still there: faults are applied by the supervisor (`teleswarm run`)",
                        names.join(", ")
                    )));
                }
                Ok(Some(Event::Alive { .. })) => {}
                Ok(None) => return Err(DriverError::Protocol("event channel closed".into())),
                Err(_) => {
                    let late: Vec<String> =
                        active.iter().filter(|p| !done.contains_key(p)).map(|p| p.to_string()).collect();
                    return Err(DriverError::Timeout(format!("no answer to tick {now} from {}", late.join(", "))));
                }
            }
        }
        // Submit in a fixed order (peer, then sequence): per link, the sequence order that a
        // Gilbert-Elliott chain is stepped in (other fates do not depend on the order).
        for p in &active {
            if let Some(mut envs) = sent.remove(p) {
                envs.sort_by_key(|(_, e, _)| e.seq);
                for (dst, env, route) in envs {
                    let key = (env.src, env.seq);
                    let family = if matches!(route, Route::Publish) { KeyFamily::Tx } else { KeyFamily::Net };
                    proxies.hold(key, route);
                    match relay.submit(dst, env) {
                        Submitted::Queued { .. } => {}
                        Submitted::Lost | Submitted::DroppedByFault => proxies.drop_undelivered(key),
                        // Off the known links (a key naming no link of the run): counted, dropped.
                        Submitted::Rejected => {
                            proxies.drop_undelivered(key);
                            w.rejects.count(family, Cause::WrongKey);
                        }
                    }
                }
            }
        }
        report.ticks += 1;
    }
    session.put(keys.end(), Vec::<u8>::new()).await.map_err(DriverError::zenoh)?;
    // Let the end reach every peer before netem's liveliness token goes away with its session.
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    // The ends of the last forwarded queries may come after their receivers' last Done.
    while let Ok(ev) = w.events.try_recv() {
        if let Event::ForwardEnded { request, replied } = ev {
            proxies.forward_ended(request, replied);
        }
    }
    report.queries = proxies.counts();
    report.rejects = w.rejects.snapshot();
    report.rejected = report.rejects.total;
    report.links = relay.stats();
    report.fault_messages = relay.fault_messages();
    relay.take_events(opts.end, &mut report.events);
    Ok(report)
}
