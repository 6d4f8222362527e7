//! The netem peer behind Zenoh in virtual time: a shuttle between the sans-IO conductor
//! ([`crate::conductor`]) and the peers' sessions. Per round it carries out the conductor's
//! grants: each delivery of a grant goes out as the conductor says (published on `rx/<dst>`, a
//! request forwarded to `ctl/<dst>/topology`, or the reply to the sender's query), then the
//! Grant on `clock/tick/<dst>` names them with their instants. It collects every granted peer's
//! envelopes (on `tx/<peer>/*`, and requests as queries on `net/<src>/<dst>`) and its Done on
//! `clock/done/<peer>`, checks each is stamped within the peer's window, and hands them to the
//! conductor. It waits for a killed peer's liveliness token to go before the next round. What
//! arrives on the wire is checked here and counted when refused (docs/wire.md, "Bad input").

use crate::LinkStats;
use crate::Relay;
use crate::conductor::{Conductor, ConductorError, Grant, Kill, Next, Sent, Window, WindowStats};
use crate::proxy::{self, Delivery, Forwarded, Route};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Duration;
use teleswarm_proto::clock::{Grant as GrantMsg, decode_done, encode_grant};
use teleswarm_proto::driver::DriverError;
use teleswarm_proto::keys::Keys;
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter, Rejects, accept_envelope};
use teleswarm_proto::wire::encode_envelope_zbytes;
use teleswarm_proto::{Envelope, PeerId, SimTime};
use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender, unbounded_channel};
use zenoh::Session;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::sample::SampleKind;

#[derive(Clone, Debug)]
pub struct ConductorOptions {
    pub step: SimTime,
    pub end: SimTime,
    /// How long to wait for every peer to appear, and for any answer during the run.
    pub peer_timeout: Duration,
    /// Also wait for the recorder (`teleswarm run`) before the first tick.
    pub await_recorder: bool,
    /// Process kills of the scenario, on the physics grid ([`Kill::of_scenario`]): from that
    /// instant the victim gets no more grants, netem drops everything from and to it, waits until
    /// its liveliness token is gone (the supervisor kills it on seeing a grant from that
    /// instant), and tells the others one step later.
    pub kills: Vec<Kill>,
    /// Grants of one step, or up to the lookahead.
    pub window: Window,
}

#[derive(Clone, Debug, Default)]
pub struct ConductorReport {
    /// Rounds of grants (virtual time).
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
    /// Virtual time: the conductor's rounds, grants, steps, deliveries.
    pub windows: Option<WindowStats>,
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
        next_send: SimTime,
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
                        let _ = s.send(Event::Done { src, t: d.t, sent: d.sent, next_send: d.next_send });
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
    relay: Relay,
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
    let mut conductor: Conductor<Box<Query>> =
        Conductor::new(relay, peers, run_id, opts.step, opts.end, opts.kills.clone(), opts.window);
    let mut relayed = 0u64;
    loop {
        let round = match conductor.poll_round() {
            Next::Round(round) => round,
            Next::Finished => break,
            Next::Wait => return Err(DriverError::Protocol("the conductor is waiting between rounds".into())),
        };
        let mut windows = BTreeMap::new();
        for grant in round.grants {
            windows.insert(grant.peer, (grant.from, grant.to));
            relayed += publish_grant(session, keys, &w, grant).await?;
        }
        collect_round(&mut w, &mut conductor, peers, &windows, opts.peer_timeout).await?;
    }
    session.put(keys.end(), Vec::<u8>::new()).await.map_err(DriverError::zenoh)?;
    // Let the end reach every peer before netem's liveliness token goes away with its session.
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    // The ends of the last forwarded queries may come after their receivers' last Done.
    while let Ok(ev) = w.events.try_recv() {
        if let Event::ForwardEnded { request, replied } = ev {
            conductor.forward_ended(request, replied);
        }
    }
    let finished = conductor.finish();
    let rejects = w.rejects.snapshot();
    Ok(ConductorReport {
        ticks: finished.stats.rounds,
        relayed,
        rejected: rejects.total,
        rejects,
        links: finished.links,
        events: finished.events,
        fault_messages: finished.fault_messages,
        queries: finished.queries,
        windows: Some(finished.stats),
    })
}

/// Sends a grant's deliveries the way the conductor says, then the Grant that names them.
async fn publish_grant(
    session: &Session,
    keys: &Keys,
    w: &Wiring,
    grant: Grant<Box<Query>>,
) -> Result<u64, DriverError> {
    let p = grant.peer;
    let mut order = Vec::with_capacity(grant.deliveries.len());
    for d in grant.deliveries {
        order.push((d.at, d.env.src, d.env.seq));
        match d.how {
            Delivery::Publish => w.rx[&p].put(encode_envelope_zbytes(&d.env)).await.map_err(DriverError::zenoh)?,
            Delivery::Forward => {
                let s = w.send.clone();
                proxy::forward(session, keys, p, &d.env, &w.rejects, move |f| {
                    let _ = s.send(Event::forwarded(f));
                })
                .await
                .map_err(DriverError::zenoh)?
            }
            Delivery::Reply(query) => query
                .reply(query.key_expr().clone(), encode_envelope_zbytes(&d.env))
                .await
                .map_err(DriverError::zenoh)?,
        }
    }
    let n = order.len() as u64;
    let msg = GrantMsg { from: grant.from, to: grant.to, deliveries: order };
    w.tick[&p].put(encode_grant(&msg)).await.map_err(DriverError::zenoh)?;
    Ok(n)
}

/// Waits for every granted peer's Done and the envelopes it announced, and for every killed
/// peer's token to go, then hands each peer's envelopes to the conductor in peer order.
async fn collect_round(
    w: &mut Wiring,
    conductor: &mut Conductor<Box<Query>>,
    peers: &[PeerId],
    windows: &BTreeMap<PeerId, (SimTime, SimTime)>,
    timeout: Duration,
) -> Result<(), DriverError> {
    let mut sent: BTreeMap<PeerId, Vec<Sent<Box<Query>>>> = BTreeMap::new();
    let mut done: BTreeMap<PeerId, (u32, SimTime)> = BTreeMap::new();
    let complete = |sent: &BTreeMap<PeerId, Vec<Sent<Box<Query>>>>, done: &BTreeMap<PeerId, (u32, SimTime)>| {
        windows.keys().all(|p| done.get(p).is_some_and(|&(n, _)| sent.get(p).map_or(0, Vec::len) == n as usize))
    };
    let protocol = |e: ConductorError| DriverError::Protocol(e.to_string());
    while !complete(&sent, &done) || conductor.dying().next().is_some() {
        match tokio::time::timeout(timeout, w.events.recv()).await {
            // A killed peer's last words, sent before the signal landed: dropped, not counted.
            Ok(Some(Event::Tx { src, .. })) if !conductor.is_alive(src) => {}
            Ok(Some(Event::Tx { src, dst, env, route })) => match windows.get(&src) {
                Some(&(from, to)) if (from..=to).contains(&env.sent_at) => {
                    sent.entry(src).or_default().push(Sent { dst, env, route })
                }
                _ => {
                    let family = if matches!(route, Route::Publish) { KeyFamily::Tx } else { KeyFamily::Net };
                    w.rejects.count(family, Cause::WrongTime)
                }
            },
            Ok(Some(Event::ForwardEnded { request, replied })) => conductor.forward_ended(request, replied),
            Ok(Some(Event::Done { src, t, sent: n, next_send })) => match windows.get(&src) {
                Some(&(_, to)) if to == t => {
                    done.insert(src, (n, next_send));
                }
                _ => w.rejects.count(KeyFamily::Done, Cause::WrongTime),
            },
            Ok(Some(Event::Alive { peer, present: false })) if peers.contains(&peer) => {
                conductor.peer_gone(peer).map_err(protocol)?
            }
            Ok(Some(Event::Alive { .. })) => {}
            Ok(None) => return Err(DriverError::Protocol("event channel closed".into())),
            Err(_) => return Err(late_error(conductor, windows, &done)),
        }
    }
    for (&p, &(_, next_send)) in &done {
        let refused = conductor.done(p, sent.remove(&p).unwrap_or_default(), next_send).map_err(protocol)?;
        for route in refused {
            // Off the known links, or to or from a peer no longer in the run.
            let family = if matches!(route, Route::Publish) { KeyFamily::Tx } else { KeyFamily::Net };
            w.rejects.count(family, Cause::WrongKey);
        }
    }
    Ok(())
}

/// Who kept the round waiting.
fn late_error(
    conductor: &Conductor<Box<Query>>,
    windows: &BTreeMap<PeerId, (SimTime, SimTime)>,
    done: &BTreeMap<PeerId, (u32, SimTime)>,
) -> DriverError {
    let dying: Vec<String> = conductor.dying().map(|p| p.to_string()).collect();
    if !dying.is_empty() {
        return DriverError::Timeout(format!(
            "{} should have been killed (a scenario fault) but its liveliness token is still there: faults are \
             applied by the supervisor (`teleswarm run`)",
            dying.join(", ")
        ));
    }
    let late: Vec<String> = windows
        .iter()
        .filter(|(p, _)| !done.contains_key(p))
        .map(|(p, (from, to))| format!("{p} (granted {from} s ..= {to} s)"))
        .collect();
    DriverError::Timeout(format!("no answer to the grant from {}", late.join(", ")))
}
