//! Runs one peer state machine behind Zenoh, in virtual time (conducted by netem) or wall time.
//!
//! Virtual time: netem sends a Grant on `clock/tick/<me>`: a window of instants and its deliveries
//! in order, each with its instant. Ordinary envelopes travel inside the Grant; the negotiation's
//! requests and replies travel as Zenoh queries through netem's proxies ([`super::queries`]) and
//! the Grant names them (source, sequence). The runner waits until it holds every named one, steps
//! the peer through every instant of the window, handing each delivery at its instant, and answers
//! with a Done on `clock/done/<me>` that carries the window's ordinary envelopes (with their
//! destinations), the count of those it sent as queries or replies, and its next send instant. A
//! copy of the Done goes to `view/done/<me>` for observers, with Drop congestion control.
//!
//! Wall time: the runner steps the peer on the physics grid of a monotonic clock whose zero is the
//! start instant netem announces, publishing each envelope on `tx/<me>/<dst>` as it is sent and
//! handing the peer everything that arrived on `rx/<me>` since the last tick; a
//! [`super::metronome`] thread wakes it at each step's due instant.

use super::DriverError;
use super::queries::{self, HeldRequest};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use teleswarm_proto::keys::Keys;
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter, Rejects};
use teleswarm_proto::trace::TraceWriter;
use teleswarm_proto::{Envelope, Outgoing, PROTOCOL_VERSION, Peer, PeerId, RateSchedule, SimTime};
use teleswarm_wire::clock::{Done, Grant, Handed, decode_grant, decode_start, encode_done, encode_obs_sample};
use teleswarm_wire::{accept_envelope, encode_envelope_zbytes};
use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender, unbounded_channel};
use zenoh::Session;
use zenoh::bytes::ZBytes;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::sample::SampleKind;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockMode {
    Virtual,
    Wall,
}

#[derive(Clone, Debug)]
pub struct PeerRunOptions {
    pub clock: ClockMode,
    pub run_id: u64,
    pub step: SimTime,
    pub end: SimTime,
    pub control_rate_hz: u32,
    pub trace_rate_hz: u32,
    pub trace_dir: PathBuf,
    /// Where to write every observation sample too (`--obs-log`, runner/src/process.rs).
    pub obs_log: Option<PathBuf>,
    /// Where to write every event too, as it is raised (`--events-log`).
    pub events_log: Option<PathBuf>,
    /// Give up when netem has not been seen for this long.
    pub netem_timeout: Duration,
}

enum Event {
    Rx(Envelope),
    /// A negotiation request netem forwarded to `ctl/<me>/topology`, with its open query.
    Request(Envelope, Query),
    Grant(Grant),
    Start(u64),
    End,
    NetemLost,
    /// Wall time, a live-steered peer: a payload from `input/operator` (at most one byte longer
    /// than a valid sample, enough for the peer to refuse a wrong length).
    Input(Vec<u8>),
}

/// What a finished run reports.
#[derive(Clone, Debug, Default)]
pub struct PeerReport {
    pub ticks: u64,
    pub sent: u64,
    pub received: u64,
    /// Observation samples published on `obs` (the recorder checks it got them all).
    pub observed: u64,
    /// What the peer dropped from the wire, by key and cause (docs/wire.md, "Bad input").
    pub rejected: Rejects,
    /// What the peer raised for `events.csv`, in order.
    pub events: Vec<teleswarm_proto::PeerEvent>,
    /// Wall time only: steps taken after the next one was already due (the peer fell behind the
    /// clock and caught up without deliveries), and the largest lag of a step's start behind its
    /// due instant.
    pub late_steps: u64,
    pub max_step_lag: Duration,
    /// The age of the samples the peer's controller used, per source (`Peer::information_age`).
    pub information_age: teleswarm_proto::InformationAge,
    /// Wall time only: when the peer heard netem's `clock/start`, by its own clock (ns since the
    /// UNIX epoch), for the recorder's clock offsets.
    pub start_heard_unix_ns: Option<u64>,
    /// A live-steered peer: what became of the samples on `input/operator`.
    pub live_input: Option<teleswarm_proto::LiveTally>,
}

struct Wiring {
    events: UnboundedReceiver<Event>,
    /// For the reply callbacks of the requests this peer sends.
    send: UnboundedSender<Event>,
    _ctl: zenoh::query::Queryable<()>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _liveliness: zenoh::pubsub::Subscriber<()>,
    _token: zenoh::liveliness::LivelinessToken,
    tx: HashMap<PeerId, Publisher<'static>>,
    done: Publisher<'static>,
    /// Virtual time: the observers' copy of each Done.
    view: Option<Publisher<'static>>,
    obs: Publisher<'static>,
    /// A live-steered peer in wall time: the publisher of `feedback/operator`.
    feedback: Option<Publisher<'static>>,
    /// The `--obs-log` file: each sample is written before it is published, unbuffered, so that
    /// what a killed peer published before its kill is on disk.
    obs_log: Option<std::fs::File>,
    /// The `--events-log` file, one JSON line per event, unbuffered like the obs log.
    events_log: Option<std::fs::File>,
    rejects: Arc<RejectCounter>,
}

/// Subscribes `key`: what `decode` accepts goes into the channel, what it rejects is counted
/// under `family` and dropped.
async fn subscribe(
    session: &Session,
    key: String,
    send: &UnboundedSender<Event>,
    rejects: &Arc<RejectCounter>,
    family: KeyFamily,
    decode: impl Fn(&ZBytes) -> Result<Event, Cause> + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>, DriverError> {
    let s = send.clone();
    let rejects = Arc::clone(rejects);
    session
        .declare_subscriber(key)
        .callback(move |sample| match decode(sample.payload()) {
            Ok(ev) => {
                let _ = s.send(ev);
            }
            Err(cause) => rejects.count(family, cause),
        })
        .await
        .map_err(DriverError::zenoh)
}

async fn wire_up(
    session: &Session,
    keys: &Keys,
    me: PeerId,
    clock: ClockMode,
    run_id: u64,
    live: bool,
) -> Result<Wiring, DriverError> {
    let (send, events) = unbounded_channel();
    let rejects = Arc::new(RejectCounter::default());
    let r = &rejects;
    // Each subscription only decodes, checks and pushes into the channel or counts: callbacks never
    // block. An envelope must be of this run and not from `me` (netem never hands a peer its own);
    // in virtual time netem delivers inside the Grant, so nothing belongs on rx.
    let rx = move |p: &ZBytes| match accept_envelope(p, run_id) {
        Ok(env) if env.src == me || clock == ClockMode::Virtual => Err(Cause::WrongKey),
        Ok(env) => Ok(Event::Rx(env)),
        Err(cause) => Err(cause),
    };
    let wire = |e: teleswarm_proto::WireError| Cause::of(&e);
    let mut subs = vec![
        subscribe(session, keys.rx(me), &send, r, KeyFamily::Rx, rx).await?,
        subscribe(session, keys.tick(me), &send, r, KeyFamily::Tick, move |p| {
            decode_grant(p).map(Event::Grant).map_err(wire)
        })
        .await?,
        subscribe(session, keys.start(), &send, r, KeyFamily::Start, move |p| {
            decode_start(p).map(Event::Start).map_err(wire)
        })
        .await?,
        // The end is an empty payload; anything else on the key is not the end.
        subscribe(session, keys.end(), &send, r, KeyFamily::End, |p| {
            if p.is_empty() { Ok(Event::End) } else { Err(Cause::Malformed) }
        })
        .await?,
    ];
    let mut feedback = None;
    if live {
        subs.push(subscribe_live_input(session, keys, &send).await?);
        feedback = Some(observer_publisher(session, keys.feedback_operator()).await?);
    }
    let s = send.clone();
    let ctl = queries::declare_ctl_queryable(session, keys, me, run_id, r, move |env, query| {
        let _ = s.send(Event::Request(env, query));
    })
    .await?;
    let s = send.clone();
    let liveliness = session
        .liveliness()
        .declare_subscriber(keys.alive(PeerId::Netem))
        .callback(move |sample| {
            if sample.kind() == SampleKind::Delete {
                let _ = s.send(Event::NetemLost);
            }
        })
        .await
        .map_err(DriverError::zenoh)?;
    let token = session.liveliness().declare_token(keys.alive(me)).await.map_err(DriverError::zenoh)?;
    let tx = HashMap::new();
    let done = session
        .declare_publisher(keys.done(me))
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .await
        .map_err(DriverError::zenoh)?;
    // Ground truth drops rather than blocks in both clocks: the figures come from the obs log, and
    // a slow observer of `obs/*` must not hold the run back.
    let obs = session
        .declare_publisher(keys.obs(me))
        .congestion_control(CongestionControl::Drop)
        .await
        .map_err(DriverError::zenoh)?;
    let view = match clock {
        ClockMode::Virtual => Some(observer_publisher(session, keys.view_done(me)).await?),
        ClockMode::Wall => None,
    };
    Ok(Wiring {
        events,
        send,
        _ctl: ctl,
        _subscribers: subs,
        _liveliness: liveliness,
        _token: token,
        tx,
        done,
        view,
        obs,
        feedback,
        obs_log: None,
        events_log: None,
        rejects,
    })
}

/// The live input's subscription: every payload goes into the channel as it is (cut to one byte
/// past a valid sample's length), for the peer to check; nothing is decoded or refused here.
async fn subscribe_live_input(
    session: &Session,
    keys: &Keys,
    send: &UnboundedSender<Event>,
) -> Result<zenoh::pubsub::Subscriber<()>, DriverError> {
    let s = send.clone();
    session
        .declare_subscriber(keys.input_operator())
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            let kept = bytes.len().min(teleswarm_proto::live_input::LIVE_SAMPLE_LEN + 1);
            let _ = s.send(Event::Input(bytes[..kept].to_vec()));
        })
        .await
        .map_err(DriverError::zenoh)
}

/// A publisher for observers only: what it sends is dropped rather than waited for when an
/// observer's queue is full, at low priority, so that a slow observer never slows the run.
pub async fn observer_publisher(session: &Session, key: String) -> Result<Publisher<'static>, DriverError> {
    session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::DataLow)
        .await
        .map_err(DriverError::zenoh)
}

/// Wall time: the publisher of `tx/<me>/<dst>`. It drops rather than blocks, as a radio does: a
/// dead link must not stall a sender.
async fn publisher_for<'a>(
    tx: &'a mut HashMap<PeerId, Publisher<'static>>,
    session: &Session,
    keys: &Keys,
    me: PeerId,
    dst: PeerId,
) -> Result<&'a Publisher<'static>, DriverError> {
    use std::collections::hash_map::Entry;
    match tx.entry(dst) {
        Entry::Occupied(e) => Ok(e.into_mut()),
        Entry::Vacant(e) => {
            let p = session
                .declare_publisher(keys.tx(me, dst))
                .congestion_control(CongestionControl::Drop)
                .await
                .map_err(DriverError::zenoh)?;
            Ok(e.insert(p))
        }
    }
}

/// Runs `peer` until netem ends the run (or the end time in wall mode). Writes `<peer>.csv` into
/// `trace_dir` and flushes it whatever happens.
pub async fn run_peer(
    session: &Session,
    keys: &Keys,
    mut peer: Box<dyn Peer + Send>,
    opts: &PeerRunOptions,
) -> Result<PeerReport, DriverError> {
    let me = peer.id();
    let live = peer.live_input().is_some();
    if live && opts.clock == ClockMode::Virtual {
        return Err(DriverError::Protocol(format!(
            "{me}: a live input (operator.input = \"zenoh\") runs in wall time only, not in virtual time"
        )));
    }
    let mut w = wire_up(session, keys, me, opts.clock, opts.run_id, live).await?;
    w.obs_log = opts.obs_log.as_ref().map(std::fs::File::create).transpose()?;
    w.events_log = opts.events_log.as_ref().map(std::fs::File::create).transpose()?;
    let mut trace = TraceWriter::create(&opts.trace_dir, peer.as_ref())?;
    let result = match opts.clock {
        ClockMode::Virtual => run_virtual(session, keys, peer.as_mut(), opts, &mut w, &mut trace).await,
        ClockMode::Wall => run_wall(session, keys, peer.as_mut(), opts, &mut w, &mut trace).await,
    };
    trace.flush()?;
    let rejected = w.rejects.snapshot();
    let information_age = peer.information_age();
    let live_input = peer.live_input().map(|l| l.tally());
    result.map(|report| PeerReport { rejected, information_age, live_input, ..report })
}

struct Stamper {
    src: PeerId,
    run_id: u64,
    seq: u64,
}

impl Stamper {
    fn stamp(&mut self, now: SimTime, o: Outgoing) -> (PeerId, Envelope) {
        let env = Envelope {
            version: PROTOCOL_VERSION,
            run_id: self.run_id,
            src: self.src,
            seq: self.seq,
            sent_at: now,
            body: o.body,
        };
        self.seq += 1;
        (o.dst, env)
    }
}

/// Steps the peer at `now`, sends what it sends (into `batch` in virtual time, except queries and
/// replies), publishes its observation and writes its trace row when due.
#[allow(clippy::too_many_arguments)]
async fn step_and_publish(
    session: &Session,
    keys: &Keys,
    peer: &mut (dyn Peer + Send),
    w: &mut Wiring,
    trace: &mut TraceWriter,
    stamper: &mut Stamper,
    schedules: &mut (RateSchedule, RateSchedule),
    now: SimTime,
    inbox: &[Envelope],
    held: &mut Vec<HeldRequest>,
    out: &mut Vec<Outgoing>,
    mut batch: Option<&mut Vec<(PeerId, Envelope)>>,
    report: &mut PeerReport,
) -> Result<u32, DriverError> {
    out.clear();
    peer.step(now, inbox, out);
    if let Some(feedback) = &w.feedback
        && let Some(sample) = peer.live_input().and_then(|l| l.feedback_due(unix_now_ns()))
    {
        feedback.put(sample.to_vec()).await.map_err(DriverError::zenoh)?;
    }
    let raised = report.events.len();
    peer.drain_events(&mut report.events);
    if let Some(f) = w.events_log.as_mut() {
        use std::io::Write;
        for e in &report.events[raised..] {
            let mut line = serde_json::to_vec(e).map_err(|e| DriverError::Protocol(e.to_string()))?;
            line.push(b'\n');
            f.write_all(&line)?;
        }
    }
    report.ticks += 1;
    report.received += inbox.len() as u64;
    let mut sent = 0u32;
    for o in out.drain(..) {
        let (dst, env) = stamper.stamp(now, o);
        if env.body.is_request() {
            let s = w.send.clone();
            queries::send_request(session, keys, dst, &env, &w.rejects, move |answer| {
                let _ = s.send(Event::Rx(answer));
            })
            .await?;
        } else if let Some(query) = queries::take_answered(held, dst, &env.body) {
            queries::reply(&query, &env).await?;
        } else if let Some(batch) = batch.as_deref_mut() {
            batch.push((dst, env));
        } else {
            let p = publisher_for(&mut w.tx, session, keys, stamper.src, dst).await?;
            p.put(encode_envelope_zbytes(&env)).await.map_err(DriverError::zenoh)?;
        }
        sent += 1;
    }
    // Requests the state machine did not answer: their queries end here, without a reply.
    held.clear();
    report.sent += sent as u64;
    if schedules.0.fire(now) {
        let sample = encode_obs_sample(now, &peer.observe());
        if let Some(f) = w.obs_log.as_mut() {
            use std::io::Write;
            let bytes = sample.to_bytes();
            f.write_all(&(bytes.len() as u32).to_le_bytes())?;
            f.write_all(&bytes)?;
        }
        w.obs.put(sample).await.map_err(DriverError::zenoh)?;
        report.observed += 1;
    }
    if schedules.1.fire(now) {
        trace.write(now, peer)?;
    }
    Ok(sent)
}

async fn run_virtual(
    session: &Session,
    keys: &Keys,
    peer: &mut (dyn Peer + Send),
    opts: &PeerRunOptions,
    w: &mut Wiring,
    trace: &mut TraceWriter,
) -> Result<PeerReport, DriverError> {
    let me = peer.id();
    let mut state = VirtualState {
        stamper: Stamper { src: me, run_id: opts.run_id, seq: 0 },
        schedules: (
            RateSchedule::new(opts.control_rate_hz, opts.step),
            RateSchedule::new(opts.trace_rate_hz, opts.step),
        ),
        pending: BTreeMap::new(),
        open: HashMap::new(),
        window_end: SimTime::ZERO,
        report: PeerReport::default(),
    };
    // The last instant of the grid at or before the end, as the conductor steps it.
    let last = SimTime::from_nanos(opts.end.as_nanos() / opts.step.as_nanos() * opts.step.as_nanos());
    let mut last_tick: Option<SimTime> = None;
    loop {
        let ev = tokio::time::timeout(opts.netem_timeout, w.events.recv())
            .await
            .map_err(|_| DriverError::Timeout(format!("{me}: no grant from netem for {:?}", opts.netem_timeout)))?;
        let Some(ev) = ev else { return Ok(state.report) };
        match state.arrived(ev) {
            None => {}
            Some(Event::End) => return Ok(state.report),
            // Netem leaving after the last grant is the end of the run, whichever news comes first.
            Some(Event::NetemLost) if last_tick == Some(last) => return Ok(state.report),
            Some(Event::NetemLost) => {
                return Err(DriverError::LostNetem(format!("{me} lost netem's liveliness token")));
            }
            Some(Event::Start(_)) | Some(Event::Rx(_)) | Some(Event::Request(..)) | Some(Event::Input(_)) => {}
            Some(Event::Grant(grant)) => {
                let mut batch = Vec::new();
                let sent = step_window(session, keys, peer, opts, w, trace, &mut state, grant, &mut batch).await?;
                let to = state.window_end;
                let queried = sent - batch.len() as u32;
                let done = encode_done(&Done { t: to, next_send: peer.next_send(), queried, sent: batch });
                w.done.put(done.clone()).await.map_err(DriverError::zenoh)?;
                if let Some(view) = &w.view {
                    view.put(done).await.map_err(DriverError::zenoh)?;
                }
                last_tick = Some(to);
            }
        }
    }
}

/// What a virtual-time runner keeps between grants.
struct VirtualState {
    stamper: Stamper,
    schedules: (RateSchedule, RateSchedule),
    /// Deliveries that arrived as queries or replies, by (source, sequence), until their grant
    /// hands them over.
    pending: BTreeMap<(PeerId, u64), Envelope>,
    /// The open queries of forwarded requests in `pending`, by the same key.
    open: HashMap<(PeerId, u64), Query>,
    /// The last instant of the latest grant.
    window_end: SimTime,
    report: PeerReport,
}

impl VirtualState {
    fn arrived(&mut self, ev: Event) -> Option<Event> {
        match ev {
            Event::Rx(env) => {
                self.pending.insert((env.src, env.seq), env);
                None
            }
            Event::Request(env, query) => {
                self.open.insert((env.src, env.seq), query);
                self.pending.insert((env.src, env.seq), env);
                None
            }
            other => Some(other),
        }
    }
}

/// Waits for a grant's queried deliveries, then steps the peer through its window; returns how
/// many envelopes it sent (those not sent as queries or replies are in `batch`).
#[allow(clippy::too_many_arguments)]
async fn step_window(
    session: &Session,
    keys: &Keys,
    peer: &mut (dyn Peer + Send),
    opts: &PeerRunOptions,
    w: &mut Wiring,
    trace: &mut TraceWriter,
    st: &mut VirtualState,
    grant: Grant,
    batch: &mut Vec<(PeerId, Envelope)>,
) -> Result<u32, DriverError> {
    let me = peer.id();
    st.window_end = grant.to;
    let queried = |what: &Handed| match what {
        Handed::Queried { src, seq } => Some((*src, *seq)),
        Handed::Carried(_) => None,
    };
    // The queried deliveries may still be on their way as forwarded requests or replies.
    while !grant.deliveries.iter().filter_map(|d| queried(&d.what)).all(|k| st.pending.contains_key(&k)) {
        let ev = tokio::time::timeout(opts.netem_timeout, w.events.recv()).await.map_err(|_| {
            DriverError::Timeout(format!("{me}: deliveries of the grant from {} s never came", grant.from))
        })?;
        let Some(ev) = ev else { return Err(DriverError::Protocol(format!("{me}: the event channel closed"))) };
        match st.arrived(ev) {
            None => {}
            Some(Event::NetemLost) => {
                return Err(DriverError::LostNetem(format!("{me} lost netem during the grant from {} s", grant.from)));
            }
            Some(Event::End) => return Err(DriverError::Protocol(format!("{me}: the run ended inside a grant"))),
            Some(_) => {}
        }
    }
    let (mut inbox, mut held, mut out) = (Vec::new(), Vec::new(), Vec::new());
    let mut deliveries = grant.deliveries.into_iter().peekable();
    let mut sent = 0;
    let mut now = grant.from;
    while now <= grant.to {
        inbox.clear();
        while let Some(d) = deliveries.next_if(|d| d.at == now) {
            match d.what {
                Handed::Carried(env) => match carried_cause(&env, me, opts.run_id) {
                    None => inbox.push(env),
                    Some(cause) => w.rejects.count(KeyFamily::Tick, cause),
                },
                Handed::Queried { src, seq } => {
                    let env = st.pending.remove(&(src, seq)).expect("waited for above");
                    if let Some(query) = st.open.remove(&(src, seq)) {
                        held.push(HeldRequest { src, request: env.body.clone(), query });
                    }
                    inbox.push(env);
                }
            }
        }
        sent += step_and_publish(
            session,
            keys,
            peer,
            w,
            trace,
            &mut st.stamper,
            &mut st.schedules,
            now,
            &inbox,
            &mut held,
            &mut out,
            Some(batch),
            &mut st.report,
        )
        .await?;
        now = now + opts.step;
    }
    Ok(sent)
}

/// Why an envelope carried in a Grant is not for this peer, if it is not: another run's, or the
/// peer's own (netem never hands a peer its own).
fn carried_cause(env: &Envelope, me: PeerId, run_id: u64) -> Option<Cause> {
    if env.run_id != run_id {
        Some(Cause::WrongRun)
    } else if env.src == me {
        Some(Cause::WrongKey)
    } else {
        None
    }
}

async fn run_wall(
    session: &Session,
    keys: &Keys,
    peer: &mut (dyn Peer + Send),
    opts: &PeerRunOptions,
    w: &mut Wiring,
    trace: &mut TraceWriter,
) -> Result<PeerReport, DriverError> {
    let me = peer.id();
    let mut report = PeerReport::default();
    // Wait for netem's start instant (simulated time 0), in ns since the UNIX epoch.
    let start_unix = loop {
        match tokio::time::timeout(opts.netem_timeout, w.events.recv()).await {
            Ok(Some(Event::Start(t))) => break t,
            Ok(Some(Event::NetemLost)) => return Err(DriverError::LostNetem(format!("{me} lost netem before start"))),
            Ok(Some(Event::End)) | Ok(None) => return Ok(report),
            Ok(Some(_)) => {}
            Err(_) => return Err(DriverError::Timeout(format!("{me}: netem never announced the start"))),
        }
    };
    let now_unix = unix_now_ns() as i128;
    report.start_heard_unix_ns = u64::try_from(now_unix).ok();
    let offset = start_unix as i128 - now_unix;
    let start = if offset >= 0 {
        Instant::now() + Duration::from_nanos(offset as u64)
    } else {
        Instant::now().checked_sub(Duration::from_nanos((-offset) as u64)).unwrap_or_else(Instant::now)
    };
    let mut stamper = Stamper { src: me, run_id: opts.run_id, seq: 0 };
    let mut schedules =
        (RateSchedule::new(opts.control_rate_hz, opts.step), RateSchedule::new(opts.trace_rate_hz, opts.step));
    let h = opts.step.as_nanos();
    let steps = opts.end.as_nanos() / h;
    let mut out = Vec::new();
    let mut inbox = Vec::new();
    let mut held = Vec::new();
    let mut metronome = super::metronome::Metronome::start(start, Duration::from_nanos(h), steps)?;
    let mut k = 0u64;
    while k <= steps {
        let due = start + Duration::from_nanos(k * h);
        if !metronome.until(k).await {
            break;
        }
        report.max_step_lag = report.max_step_lag.max(Instant::now().saturating_duration_since(due));
        // Everything that arrived so far is handed at this tick; the rest waits for the next.
        inbox.clear();
        while let Ok(ev) = w.events.try_recv() {
            match ev {
                Event::Rx(env) => inbox.push(env),
                Event::Request(env, query) => {
                    held.push(HeldRequest { src: env.src, request: env.body.clone(), query });
                    inbox.push(env);
                }
                Event::Input(payload) => {
                    if let Some(live) = peer.live_input() {
                        live.offer_input(&payload);
                    }
                }
                Event::NetemLost => return Err(DriverError::LostNetem(format!("{me} lost netem at tick {k}"))),
                Event::End => return Ok(report),
                Event::Grant(_) | Event::Start(_) => {}
            }
        }
        // Catch up on ticks the scheduler made us miss (with nothing delivered), then step the
        // current one with everything that arrived.
        let elapsed = Instant::now().saturating_duration_since(start).as_nanos() as u64;
        let target = (elapsed / h).clamp(k, steps);
        while k <= target {
            // The requests go with their deliveries, to the last step.
            let mut none = Vec::new();
            let (delivered, requests): (&[Envelope], _) =
                if k == target { (&inbox, &mut held) } else { (&[], &mut none) };
            report.late_steps += u64::from(k < target);
            step_and_publish(
                session,
                keys,
                peer,
                w,
                trace,
                &mut stamper,
                &mut schedules,
                SimTime::from_nanos(k * h),
                delivered,
                requests,
                &mut out,
                None,
                &mut report,
            )
            .await?;
            k += 1;
        }
    }
    Ok(report)
}

/// Now, in ns since the UNIX epoch (0 before it).
fn unix_now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}
