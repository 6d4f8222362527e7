//! The netem peer in wall time: envelopes arrive on `tx/*/*` whenever peers send them; the relay
//! decides their fate and queues them; a dedicated delivery thread ([`DeliveryScheduler`]) wakes at
//! each due instant of the monotonic clock and publishes what is due on `rx/<dst>`. Negotiation
//! requests and replies take the same path through [`teleswarm_netem::proxy`]: queued like envelopes, then
//! forwarded or replied on the delivery thread.

use crate::scheduler::{DeliveryScheduler, SchedulerConfig, SchedulerStats, ShutdownMode};
use crate::shuttle::{ConductorOptions, ConductorReport};
use crate::zenoh_proxy::{self, Forwarded, ZenohRoute};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use teleswarm_netem::proxy::{self, Delivery, Proxies, Route};
use teleswarm_netem::{DelayError, Relay, Submitted};
use teleswarm_proto::keys::Keys;
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter};
use teleswarm_proto::{Envelope, PeerId, SimTime};
use teleswarm_runner::DriverError;
use teleswarm_wire::clock::encode_start;
use teleswarm_wire::encode_envelope_zbytes;
use tokio::sync::mpsc::unbounded_channel;
use zenoh::Session;
use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

enum Event {
    Tx(PeerId, Envelope, ZenohRoute),
    Alive(PeerId, bool),
    ForwardEnded(proxy::MessageKey, bool),
}

impl Event {
    fn forwarded(f: Forwarded) -> Event {
        match f {
            Forwarded::Reply { dst, env, answers } => Event::Tx(dst, env, Route::Reply { answers }),
            Forwarded::Ended { request, replied } => Event::ForwardEnded(request, replied),
        }
    }
}

/// Per directed link, measured - modelled delay of each delivery, ns.
type LinkErrors = BTreeMap<(PeerId, PeerId), Vec<i64>>;

/// What a wall-clock run of netem did.
#[derive(Clone, Debug, Default)]
pub struct WallReport {
    /// The tallies both clocks report.
    pub conductor: ConductorReport,
    /// Lateness of deliveries against their due instants on the monotonic clock.
    pub lateness: SchedulerStats,
    /// Whether the delivery thread got SCHED_FIFO ([`DELIVERY_PRIORITY`]).
    pub realtime: bool,
    /// The announced instant of simulated time 0, ns since the UNIX epoch.
    pub start_unix_ns: u64,
    /// When netem published that announcement, by its own clock (ns since the UNIX epoch).
    pub start_published_unix_ns: u64,
}

/// The SCHED_FIFO priority netem asks for its delivery thread (crate::realtime): above every
/// normal thread, low among real-time ones (the kernel's own run at 50 and above).
pub const DELIVERY_PRIORITY: i32 = 10;
/// The nice value netem takes in wall time before it starts its threads (crate::realtime).
pub const NETEM_NICE: i32 = -10;

/// Relays from the announced start instant until `end` (plus a margin for the last step's
/// messages to arrive). Every peer takes its last step at `end`, so a delivery due later would
/// reach no one: as in virtual time, what is still on a link then counts as `in_flight`.
pub async fn run_wall(
    session: &Session,
    keys: &Keys,
    relay: Relay,
    peers: &[PeerId],
    run_id: u64,
    opts: &ConductorOptions,
) -> Result<WallReport, DriverError> {
    let (send, mut events) = unbounded_channel();
    let s = send.clone();
    let rejects = Arc::new(RejectCounter::default());
    let r = Arc::clone(&rejects);
    let known = peers.to_vec();
    // The callback only decodes, checks and pushes or counts: it never blocks.
    let _tx = session
        .declare_subscriber(keys.tx_all())
        .callback(move |sample| {
            match zenoh_proxy::accept_tx(sample.key_expr().as_str(), sample.payload(), run_id, &known) {
                Ok((dst, env)) => {
                    let _ = s.send(Event::Tx(dst, env, Route::Publish));
                }
                Err(cause) => r.count(KeyFamily::Tx, cause),
            }
        })
        .await
        .map_err(DriverError::zenoh)?;
    let s = send.clone();
    let _proxy = zenoh_proxy::declare_proxies(session, keys, run_id, peers, &rejects, move |dst, env, query| {
        let _ = s.send(Event::Tx(dst, env, Route::Request(query)));
    })
    .await
    .map_err(DriverError::zenoh)?;
    let s = send.clone();
    let _alive = session
        .liveliness()
        .declare_subscriber(keys.alive_all())
        .history(true)
        .callback(move |sample| {
            if let Some(peer) = crate::shuttle::awaited_by_token(sample.key_expr().as_str()) {
                let _ = s.send(Event::Alive(peer, sample.kind() == SampleKind::Put));
            }
        })
        .await
        .map_err(DriverError::zenoh)?;
    let _token = session.liveliness().declare_token(keys.alive(PeerId::Netem)).await.map_err(DriverError::zenoh)?;

    let mut present = BTreeSet::new();
    let deadline = tokio::time::Instant::now() + opts.peer_timeout;
    let mut awaited = peers.to_vec();
    if opts.await_recorder {
        awaited.push(PeerId::Netem);
    }
    while !awaited.iter().all(|p| present.contains(p)) {
        match tokio::time::timeout_at(deadline, events.recv()).await {
            Ok(Some(Event::Alive(p, true))) => {
                present.insert(p);
            }
            Ok(Some(Event::Alive(p, false))) => {
                present.remove(&p);
            }
            Ok(Some(_)) => {}
            Ok(None) => return Err(DriverError::Protocol("event channel closed".into())),
            Err(_) => return Err(DriverError::Timeout("peers never appeared".into())),
        }
    }

    let mut rx = BTreeMap::new();
    for &p in peers {
        let publisher = session
            .declare_publisher(keys.rx(p))
            .congestion_control(CongestionControl::Drop)
            .await
            .map_err(DriverError::zenoh)?;
        rx.insert(p, publisher);
    }
    // Simulated time 0 is announced half a second ahead, so every peer can arm its clock.
    let lead = Duration::from_millis(500);
    let start = Instant::now() + lead;
    let start_unix =
        SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0) + lead.as_nanos() as u64;

    let relay = Arc::new(Mutex::new(relay));
    let deliver_relay = Arc::clone(&relay);
    let proxies: Arc<Mutex<Proxies<Box<zenoh::query::Query>>>> = Arc::default();
    let deliver_proxies = Arc::clone(&proxies);
    let (forward_session, forward_keys, forward_rejects) = (session.clone(), keys.clone(), Arc::clone(&rejects));
    // Per link, measured - modelled delay of each delivery, ns (teleswarm_netem::DelayError says how).
    let errors: Arc<Mutex<LinkErrors>> = Arc::default();
    let record_errors = Arc::clone(&errors);
    let mut batch = Vec::new();
    let scheduler = DeliveryScheduler::new(
        SchedulerConfig {
            thread_name: "netem-delivery".into(),
            realtime_priority: Some(DELIVERY_PRIORITY),
            ..SchedulerConfig::default()
        },
        move |due: SimTime, _lateness| {
            batch.clear();
            deliver_relay.lock().expect("relay lock").deliver_due_timed(due, &mut batch);
            for (dst, env, env_due) in batch.drain(..) {
                if let Some(p) = rx.get(&dst) {
                    // On the delivery thread, off the async runtime: the blocking forms are right here.
                    let delivery = deliver_proxies.lock().expect("proxies lock").deliver((env.src, env.seq));
                    match delivery {
                        Delivery::Publish => {
                            let _ = p.put(encode_envelope_zbytes(&env)).wait();
                        }
                        Delivery::Forward => {
                            let s = send.clone();
                            let _ = zenoh_proxy::forward(
                                &forward_session,
                                &forward_keys,
                                dst,
                                &env,
                                &forward_rejects,
                                move |f| {
                                    let _ = s.send(Event::forwarded(f));
                                },
                            )
                            .wait();
                        }
                        Delivery::Reply(query) => {
                            let _ = query.reply(query.key_expr().clone(), encode_envelope_zbytes(&env)).wait();
                        }
                    }
                    let published = Instant::now();
                    let modelled = start + Duration::from_nanos(env_due.as_nanos());
                    let error_ns = match published.checked_duration_since(modelled) {
                        Some(late) => late.as_nanos() as i64,
                        None => -(modelled.duration_since(published).as_nanos() as i64),
                    };
                    record_errors.lock().expect("errors lock").entry((env.src, dst)).or_default().push(error_ns);
                }
            }
        },
    )?;
    let mut report = WallReport { start_unix_ns: start_unix, ..WallReport::default() };
    match scheduler.realtime() {
        Some(Ok(())) => report.realtime = true,
        Some(Err(why)) => eprintln!(
            "netem: the delivery thread keeps the normal scheduling policy (SCHED_FIFO {DELIVERY_PRIORITY} refused: \
             {why}); delivery delays will be less accurate under load"
        ),
        None => {}
    }
    report.start_published_unix_ns =
        SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0);
    session.put(keys.start(), encode_start(start_unix)).await.map_err(DriverError::zenoh)?;

    let end_instant = start + Duration::from_nanos(opts.end.as_nanos());
    let stop = end_instant + Duration::from_millis(50);
    loop {
        match tokio::time::timeout_at(stop.into(), events.recv()).await {
            Err(_) | Ok(None) => break,
            Ok(Some(Event::Tx(dst, env, route))) => {
                let key = (env.src, env.seq);
                let family = if matches!(route, Route::Publish) { KeyFamily::Tx } else { KeyFamily::Net };
                // Held before the relay has it, so that the delivery thread finds it.
                proxies.lock().expect("proxies lock").hold(key, route);
                let submitted = relay.lock().expect("relay lock").submit(dst, env);
                match submitted {
                    Submitted::Queued { due } => {
                        let _ = scheduler.schedule(start + Duration::from_nanos(due.as_nanos()), due);
                        report.conductor.relayed += 1;
                    }
                    Submitted::Lost | Submitted::DroppedByFault => {
                        proxies.lock().expect("proxies lock").drop_undelivered(key);
                    }
                    Submitted::Rejected => {
                        proxies.lock().expect("proxies lock").drop_undelivered(key);
                        rejects.count(family, Cause::WrongKey);
                    }
                }
            }
            Ok(Some(Event::ForwardEnded(request, replied))) => {
                proxies.lock().expect("proxies lock").forward_ended(request, replied);
            }
            // A peer the scenario kills: its token is gone, the others hear of it one step later.
            Ok(Some(Event::Alive(p, false)))
                if opts.kills.iter().any(|k| k.peer == p) && Instant::now() < end_instant =>
            {
                let now = SimTime::from_nanos(Instant::now().saturating_duration_since(start).as_nanos() as u64);
                let due = now + opts.step;
                relay.lock().expect("relay lock").lose_peer(p, now, due, run_id, peers);
                let _ = scheduler.schedule(start + Duration::from_nanos(due.as_nanos()), due);
            }
            // Peers stop on their own after their last tick; only a departure before that is a loss.
            Ok(Some(Event::Alive(p, false))) if peers.contains(&p) && Instant::now() < end_instant => {
                return Err(DriverError::Protocol(format!("{p} left the run")));
            }
            Ok(Some(Event::Alive(..))) => {}
        }
    }
    let stopped = scheduler.shutdown(ShutdownMode::Discard);
    report.lateness = stopped.stats;
    session.put(keys.end(), Vec::<u8>::new()).await.map_err(DriverError::zenoh)?;
    // Let the end reach every peer before netem's liveliness token goes away with its session.
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let mut relay = relay.lock().expect("relay lock");
    relay.take_events(opts.end, &mut report.conductor.events);
    report.conductor.rejects = rejects.snapshot();
    report.conductor.rejected = report.conductor.rejects.total;
    report.conductor.links = relay.stats();
    report.conductor.fault_messages = relay.fault_messages();
    report.conductor.queries = proxies.lock().expect("proxies lock").counts();
    let mut errors = errors.lock().expect("errors lock");
    for (from, to, stats) in &mut report.conductor.links {
        stats.wall_delay_error_ms = errors.get_mut(&(*from, *to)).and_then(|e| DelayError::from_errors_ns(e));
    }
    Ok(report)
}
