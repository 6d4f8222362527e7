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

mod virtual_clock;
mod wall_clock;

use virtual_clock::run_virtual;
use wall_clock::{run_wall, unix_now_ns};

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
