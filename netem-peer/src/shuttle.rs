//! The netem peer behind Zenoh in virtual time: a shuttle between the sans-IO conductor
//! ([`teleswarm_netem::conductor`]) and the peers' sessions. Per round it carries out the conductor's
//! grants: one Grant per granted peer on `clock/tick/<dst>`, carrying the window's ordinary
//! deliveries and naming those that travel as Zenoh queries (a request forwarded to
//! `ctl/<dst>/topology`, or the reply to the peer's own query), with a copy on `view/grant/<dst>`
//! for observers. It collects every granted peer's Done on `clock/done/<peer>`, with the envelopes
//! it carries, and the requests the peer sent as queries on `net/<src>/<dst>`, checks each is
//! stamped within the peer's window, and hands them to the conductor. It waits for a killed peer's
//! liveliness token to go before the next round. What arrives on the wire is checked here and
//! counted when refused (docs/wire.md, "Bad input").

use crate::zenoh_proxy::{self, Forwarded, ZenohRoute};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Duration;
use teleswarm_netem::conductor::{Conductor, ConductorError, Declared, Grant, Kill, Next, Sent, Window, WindowStats};
use teleswarm_netem::proxy::{self, Delivery, Route};
use teleswarm_netem::{LinkStats, Relay};
use teleswarm_proto::keys::Keys;
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter, Rejects};
use teleswarm_proto::{Envelope, PeerId, SimTime};
use teleswarm_runner::{DriverError, observer_publisher};
use teleswarm_wire::clock::{self, Grant as GrantMsg, Handed, decode_done, encode_grant};
use teleswarm_wire::encode_envelope_zbytes;
use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender, unbounded_channel};
use zenoh::Session;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::sample::SampleKind;

/// What the netem peer's clock is told by the scenario and the flags.
#[derive(Clone, Debug)]
pub struct ConductorOptions {
    /// The physics step.
    pub step: SimTime,
    /// The end of the run.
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

/// What netem's clock did over a run (either clock).
#[derive(Clone, Debug, Default)]
pub struct ConductorReport {
    /// Rounds of grants (virtual time).
    pub ticks: u64,
    /// Envelopes the relay delivered.
    pub relayed: u64,
    /// Messages dropped from the wire (malformed, foreign, on a wrong key, stamped with another
    /// time than their tick): `rejects.total`.
    pub rejected: u64,
    /// The same by key family and cause (docs/wire.md, "Bad input").
    pub rejects: Rejects,
    /// Per directed link (source, destination): its tallies.
    pub links: Vec<(PeerId, PeerId, LinkStats)>,
    /// The link faults' start and end events up to the end of the run (events.csv, source `netem`).
    pub events: Vec<teleswarm_proto::PeerEvent>,
    /// Per fault, in scenario order: the messages sent in its window and their fates.
    pub fault_messages: Vec<teleswarm_netem::WindowMessages>,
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
        route: ZenohRoute,
    },
    Done {
        src: PeerId,
        t: SimTime,
        next_send: SimTime,
        /// Envelopes of the window sent as queries or replies (they come as `Tx` events).
        queried: u32,
        /// The envelopes the Done carried, to their destinations.
        sent: Vec<(PeerId, Envelope)>,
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
    tick: BTreeMap<PeerId, Publisher<'static>>,
    /// The observers' copies of the Grants.
    view: BTreeMap<PeerId, Publisher<'static>>,
    /// The progress, on `clock/passed`.
    passed: Publisher<'static>,
    rejects: Arc<RejectCounter>,
}

async fn wire_up(session: &Session, keys: &Keys, peers: &[PeerId], run_id: u64) -> Result<Wiring, DriverError> {
    let (send, events) = unbounded_channel();
    let rejects = Arc::new(RejectCounter::default());
    let mut subs = Vec::new();
    let s = send.clone();
    let r = Arc::clone(&rejects);
    let known = peers.to_vec();
    // Callbacks only decode, check and push or count: they never block. In virtual time a peer's
    // envelopes travel inside its Done: whatever comes on tx is counted and dropped.
    drop(s);
    subs.push(
        session
            .declare_subscriber(keys.tx_all())
            .callback(move |sample| {
                let cause = zenoh_proxy::accept_tx(sample.key_expr().as_str(), sample.payload(), run_id, &known)
                    .map_or_else(|cause| cause, |_| Cause::WrongKey);
                r.count(KeyFamily::Tx, cause)
            })
            .await
            .map_err(DriverError::zenoh)?,
    );
    let s = send.clone();
    let proxy = zenoh_proxy::declare_proxies(session, keys, run_id, peers, &rejects, move |dst, env, query| {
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
                        let sent = carried_sends(src, d.sent, run_id, &known, &r);
                        let _ = s.send(Event::Done { src, t: d.t, next_send: d.next_send, queried: d.queried, sent });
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
                if let Some(peer) = awaited_by_token(sample.key_expr().as_str()) {
                    let _ = s.send(Event::Alive { peer, present: sample.kind() == SampleKind::Put });
                }
            })
            .await
            .map_err(DriverError::zenoh)?,
    );
    let token = session.liveliness().declare_token(keys.alive(PeerId::Netem)).await.map_err(DriverError::zenoh)?;
    let mut view = BTreeMap::new();
    let mut tick = BTreeMap::new();
    for &p in peers {
        view.insert(p, observer_publisher(session, keys.view_grant(p)).await?);
        let pub_tick = session
            .declare_publisher(keys.tick(p))
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .await
            .map_err(DriverError::zenoh)?;
        tick.insert(p, pub_tick);
    }
    let passed = observer_publisher(session, keys.passed()).await?;
    Ok(Wiring { events, send, _subs: subs, _proxy: proxy, _token: token, tick, view, passed, rejects })
}

/// The envelopes a Done carries that are `src`'s, of this run, to a peer of the run; the others
/// are counted under `clock/done` and dropped.
fn carried_sends(
    src: PeerId,
    sent: Vec<(PeerId, Envelope)>,
    run_id: u64,
    peers: &[PeerId],
    rejects: &RejectCounter,
) -> Vec<(PeerId, Envelope)> {
    sent.into_iter()
        .filter(|(dst, env)| {
            let cause = if env.run_id != run_id {
                Some(Cause::WrongRun)
            } else if env.src != src || !peers.contains(dst) {
                Some(Cause::WrongKey)
            } else {
                None
            };
            cause.inspect(|&c| rejects.count(KeyFamily::Done, c)).is_none()
        })
        .collect()
}

/// The participant a liveliness token of the run stands for, as netem waits for them: a peer by
/// its id, and the recorder's token (`alive/recorder/recorder`) as the netem id, since netem
/// never waits for itself. Netem's own token (which its subscriber also sees) stands for nobody:
/// were it read as the netem id, `--await-recorder` would hold without any recorder.
pub(crate) fn awaited_by_token(key: &str) -> Option<PeerId> {
    if key.ends_with("/alive/recorder/recorder") {
        Some(PeerId::Netem)
    } else if key.ends_with("/alive/netem/netem") {
        None
    } else {
        Keys::last_peer(key)
    }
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
    let mut progress = PassedPublisher::default();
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
        progress.offer(&w.passed, conductor.low_water(), false).await?;
    }
    // The last word, whatever the period: every instant was stepped.
    progress.offer(&w.passed, conductor.low_water(), true).await?;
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

/// How often, in wall time, netem says on `clock/passed` how far every peer has come: often
/// enough for a progress bar, and a few small messages a second whatever the swarm's size.
const PASSED_PERIOD: Duration = Duration::from_millis(50);

/// The progress on `clock/passed`: the conductor's low water, when it has moved and at most once
/// a [`PASSED_PERIOD`] (but for the last). A lost message only delays the bar: the next one
/// names a later instant.
#[derive(Default)]
struct PassedPublisher {
    said: Option<(std::time::Instant, SimTime)>,
}

impl PassedPublisher {
    async fn offer(
        &mut self,
        publisher: &Publisher<'static>,
        low_water: SimTime,
        last: bool,
    ) -> Result<(), DriverError> {
        let due = self.said.is_none_or(|(at, t)| low_water > t && (last || at.elapsed() >= PASSED_PERIOD));
        if due {
            publisher.put(clock::encode_passed(low_water)).await.map_err(DriverError::zenoh)?;
            self.said = Some((std::time::Instant::now(), low_water));
        }
        Ok(())
    }
}

/// Sends a grant's queried deliveries the way the conductor says, then the Grant that carries the
/// others and names these, and its observers' copy.
async fn publish_grant(
    session: &Session,
    keys: &Keys,
    w: &Wiring,
    grant: Grant<Box<Query>>,
) -> Result<u64, DriverError> {
    let p = grant.peer;
    let mut deliveries = Vec::with_capacity(grant.deliveries.len());
    for d in grant.deliveries {
        let what = match d.how {
            Delivery::Publish => Handed::Carried(d.env),
            Delivery::Forward => {
                let s = w.send.clone();
                zenoh_proxy::forward(session, keys, p, &d.env, &w.rejects, move |f| {
                    let _ = s.send(Event::forwarded(f));
                })
                .await
                .map_err(DriverError::zenoh)?;
                Handed::Queried { src: d.env.src, seq: d.env.seq }
            }
            Delivery::Reply(query) => {
                query
                    .reply(query.key_expr().clone(), encode_envelope_zbytes(&d.env))
                    .await
                    .map_err(DriverError::zenoh)?;
                Handed::Queried { src: d.env.src, seq: d.env.seq }
            }
        };
        deliveries.push(clock::Delivery { at: d.at, what });
    }
    let n = deliveries.len() as u64;
    let msg = encode_grant(&GrantMsg { from: grant.from, to: grant.to, deliveries });
    w.tick[&p].put(msg.clone()).await.map_err(DriverError::zenoh)?;
    w.view[&p].put(msg).await.map_err(DriverError::zenoh)?;
    Ok(n)
}

/// A peer's Done: how many queries it announced, the end of its window, and its envelopes.
type DoneReport = (u32, SimTime, Vec<(PeerId, Envelope)>);

/// Waits for every granted peer's Done and the queries it announced, and for every killed peer's
/// token to go, then hands each peer's envelopes to the conductor in peer order.
async fn collect_round(
    w: &mut Wiring,
    conductor: &mut Conductor<Box<Query>>,
    peers: &[PeerId],
    windows: &BTreeMap<PeerId, (SimTime, SimTime)>,
    timeout: Duration,
) -> Result<(), DriverError> {
    // Per peer, what came as queries or replies, and what its Done carried.
    let mut queried: BTreeMap<PeerId, Vec<Sent<Box<Query>>>> = BTreeMap::new();
    let mut done: BTreeMap<PeerId, DoneReport> = BTreeMap::new();
    let complete = |queried: &BTreeMap<PeerId, Vec<Sent<Box<Query>>>>, done: &BTreeMap<PeerId, DoneReport>| {
        windows.keys().all(|p| done.get(p).is_some_and(|(n, _, _)| queried.get(p).map_or(0, Vec::len) == *n as usize))
    };
    let protocol = |e: ConductorError| DriverError::Protocol(e.to_string());
    while !complete(&queried, &done) || conductor.dying().next().is_some() {
        match tokio::time::timeout(timeout, w.events.recv()).await {
            // A killed peer's last words, sent before the signal landed: dropped, not counted.
            Ok(Some(Event::Tx { src, .. })) if !conductor.is_alive(src) => {}
            Ok(Some(Event::Tx { src, dst, env, route })) => match windows.get(&src) {
                Some(&(from, to)) if (from..=to).contains(&env.sent_at) => {
                    queried.entry(src).or_default().push(Sent { dst, env, route })
                }
                _ => w.rejects.count(KeyFamily::Net, Cause::WrongTime),
            },
            Ok(Some(Event::ForwardEnded { request, replied })) => conductor.forward_ended(request, replied),
            Ok(Some(Event::Done { src, t, next_send, queried: n, sent })) => match windows.get(&src) {
                Some(&(from, to)) if to == t => {
                    let (inside, outside): (Vec<_>, Vec<_>) =
                        sent.into_iter().partition(|(_, env)| (from..=to).contains(&env.sent_at));
                    for _ in outside {
                        w.rejects.count(KeyFamily::Done, Cause::WrongTime);
                    }
                    done.insert(src, (n, next_send, inside));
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
    for (p, (_, next_send, carried)) in done {
        let mut sent = queried.remove(&p).unwrap_or_default();
        sent.extend(carried.into_iter().map(|(dst, env)| Sent { dst, env, route: Route::Publish }));
        // Over Zenoh a Done carries only the next send: any destination, a control message at any step.
        let refused = conductor.done(p, sent, Declared::next_send(next_send)).map_err(protocol)?;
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
    done: &BTreeMap<PeerId, DoneReport>,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn netems_own_token_is_not_the_recorders() {
        let k = Keys::new("r").unwrap();
        assert_eq!(awaited_by_token(&k.recorder_alive()), Some(PeerId::Netem));
        assert_eq!(awaited_by_token(&k.alive(PeerId::Netem)), None);
        assert_eq!(awaited_by_token(&k.alive(PeerId::Uav(3))), Some(PeerId::Uav(3)));
        assert_eq!(awaited_by_token(&k.alive(PeerId::Operator)), Some(PeerId::Operator));
    }
}
