//! The in-process driver: the conductor (netem/src/conductor.rs) and every peer in one loop, with
//! no network. Each round, every granted peer steps through its window with its deliveries at
//! their instants; what it sends goes back to the conductor. Deterministic from the seed: the
//! conductor orders every delivery, and the figures are assembled instant by instant in peer order
//! once every peer has passed the instant.

use crate::metrics::MetricsRecorder;
pub use crate::run_result::RunResult;
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::Path;
use teleswarm_agents::{AgentPeer, SwarmSetup};
use teleswarm_config::Scenario;
use teleswarm_live::LiveSink;
use teleswarm_netem::Relay;
use teleswarm_netem::conductor::{Conductor, Declared, Grant, Kill, Next, Opening, Sent, Window};
use teleswarm_netem::proxy::{Delivery, MessageKey, Route};
use teleswarm_operator::OperatorPeer;
use teleswarm_proto::reject::Rejects;
use teleswarm_proto::trace::TraceWriter;
use teleswarm_proto::{
    Body, Envelope, Observation, Outgoing, PROTOCOL_VERSION, Peer, PeerEvent, PeerId, RateSchedule, SimTime,
};

/// Every receiver of a run with no rejects: what the in-process driver reports.
pub fn no_rejects(s: &Scenario) -> BTreeMap<String, Rejects> {
    std::iter::once(PeerId::Operator)
        .chain(s.uav_ids().into_iter().map(PeerId::Uav))
        .map(|p| p.to_string())
        .chain(["netem".to_string(), "recorder".to_string()])
        .map(|p| (p, Rejects::default()))
        .collect()
}

/// One peer as the in-process loop runs it.
struct Running {
    peer: Box<dyn Peer + Send>,
    trace: TraceWriter,
    trace_sched: RateSchedule,
    metric_sched: RateSchedule,
    next_seq: u64,
    events: Vec<PeerEvent>,
    dead: bool,
}

pub struct InProcessDriver {
    scenario: Scenario,
    peers: Vec<Box<dyn Peer + Send>>,
    relay: Relay,
    run_id: u64,
    window: Window,
    live: Option<LiveSink>,
}

/// Observations at metric instants, waiting until every live peer has passed the instant.
type PendingSamples = BTreeMap<SimTime, Vec<Option<Observation>>>;

/// The driver's side of the rounds: the conductor, and the observations waiting until every live
/// peer has passed their instant.
struct Host<'a> {
    conductor: Conductor<()>,
    pending: PendingSamples,
    metrics: MetricsRecorder,
    live: Option<&'a LiveSink>,
    /// The peers in their fixed order (an outcome's index is into it).
    ids: &'a [PeerId],
    /// Every live peer has stepped every instant before it.
    passed: SimTime,
}

impl Host<'_> {
    /// The conductor hears peer `i`'s window; its observations wait for the other peers.
    fn take(&mut self, i: usize, outcome: Outcome) -> Result<()> {
        for key in outcome.unanswered {
            self.conductor.forward_ended(key, false);
        }
        let n = self.ids.len();
        for (t, obs) in outcome.samples {
            self.pending.entry(t).or_insert_with(|| vec![None; n])[i] = Some(obs);
        }
        self.conductor.done(self.ids[i], outcome.sent, outcome.declared)?;
        Ok(())
    }

    /// Hands the metrics (and the live view) every instant before `passed`, in time order.
    fn record_passed(&mut self) {
        while self.pending.first_key_value().is_some_and(|(&t, _)| t < self.passed) {
            let (t, samples) = self.pending.pop_first().expect("checked");
            show_live(self.live, t, &samples);
            self.metrics.record(t, samples.into_iter().flatten());
        }
    }
}

impl InProcessDriver {
    pub fn new(scenario: &Scenario) -> Result<Self> {
        for f in &scenario.faults {
            match f {
                teleswarm_config::Fault::Freeze { .. } => anyhow::bail!(
                    "`{}`: a freeze stops a process, and in process there is none to stop: run it with --transport zenoh",
                    f.describe()
                ),
                teleswarm_config::Fault::Kill { peer, .. } if peer == "netem" => anyhow::bail!(
                    "`{}`: in process netem is no peer of its own: run it with --transport zenoh",
                    f.describe()
                ),
                _ => {}
            }
        }
        // In process is virtual time: no live input.
        scenario.operator.input.check_clock(false).map_err(anyhow::Error::msg)?;
        let mut peers: Vec<Box<dyn Peer + Send>> =
            vec![Box::new(OperatorPeer::new(scenario).context("cannot build the operator peer")?)];
        let setup = SwarmSetup::new(scenario).context("cannot build the UAVs' obstacle field and bootstrap graph")?;
        for id in scenario.uav_ids() {
            let uav = AgentPeer::with_setup(scenario, id, &setup).with_context(|| format!("cannot build uav{id}"))?;
            peers.push(Box::new(uav));
        }
        let relay = Relay::new(scenario).context("cannot build the network emulator")?;
        Ok(InProcessDriver {
            scenario: scenario.clone(),
            peers,
            relay,
            run_id: teleswarm_proto::stream_seed(scenario.seed, &scenario.name),
            window: Window::default(),
            live: None,
        })
    }

    /// Grants of one physics step each (the lockstep) or up to the lookahead (the default).
    pub fn with_window(mut self, window: Window) -> Self {
        self.window = window;
        self
    }

    /// Also hands each instant's observations to a live view, once every peer has passed it.
    pub fn with_live(mut self, live: Option<LiveSink>) -> Self {
        self.live = live;
        self
    }

    /// Runs the whole scenario, writing one trace per peer into `trace_dir` (as `<peer>.csv`).
    /// `progress` is called with the fraction done: 0 once the peers are built, then after every
    /// round that moved the time every peer has passed (so a large swarm reports as often as it
    /// makes progress, not once per hundredth of the run), ending with 1.
    pub fn run(self, trace_dir: &Path, mut progress: impl FnMut(f64)) -> Result<RunResult> {
        let s = &self.scenario;
        let h = s.physics_step();
        let end = s.end_time();
        let ids: Vec<PeerId> = self.peers.iter().map(|p| p.id()).collect();
        let index: BTreeMap<PeerId, usize> = ids.iter().enumerate().map(|(i, &p)| (p, i)).collect();
        let mut running = Vec::new();
        for peer in self.peers {
            let trace = TraceWriter::create(trace_dir, peer.as_ref())
                .with_context(|| format!("cannot create the trace of {} in {}", peer.id(), trace_dir.display()))?;
            running.push(Running {
                peer,
                trace,
                trace_sched: RateSchedule::new(s.time.trace_rate_hz, h),
                metric_sched: RateSchedule::new(s.time.control_rate_hz, h),
                next_seq: 0,
                events: Vec::new(),
                dead: false,
            });
        }
        let conductor = Conductor::new(self.relay, &ids, self.run_id, h, end, Kill::of_scenario(s), self.window);
        let mut host = Host {
            conductor,
            pending: BTreeMap::new(),
            metrics: MetricsRecorder::new(s)?,
            live: self.live.as_ref(),
            ids: &ids,
            passed: SimTime::ZERO,
        };
        progress(0.0);
        let mut rounds = Rounds {
            running: &mut running,
            host: &mut host,
            index: &index,
            run_id: self.run_id,
            h,
            end,
            driver_events: Vec::new(),
            killed: Vec::new(),
            reported: 0.0,
        };
        rounds.run_on_the_pool(&mut progress)?;
        let Rounds { driver_events, killed, reported, .. } = rounds;
        if reported < 1.0 {
            progress(1.0);
        }
        host.passed = SimTime::MAX;
        host.record_passed();
        for r in running.iter_mut() {
            r.trace.flush()?;
        }
        let Host { conductor, mut metrics, .. } = host;
        let finished = conductor.finish();
        // Within one instant: the driver, the peers in order, then netem (link faults), then the
        // recorder, as the Zenoh driver orders them.
        let mut events: Vec<(String, PeerEvent)> =
            driver_events.into_iter().map(|e| ("driver".to_string(), e)).collect();
        for r in running.iter_mut() {
            let id = r.peer.id().to_string();
            events.extend(r.events.drain(..).map(|e| (id.clone(), e)));
        }
        events.extend(finished.events.into_iter().map(|e| ("netem".to_string(), e)));
        events.extend(metrics.take_events().into_iter().map(|e| ("recorder".to_string(), e)));
        events.sort_by_key(|(_, e)| e.time);
        // A killed peer's report is lost over Zenoh: here too.
        let information_age = running
            .iter()
            .map(|r| r.peer.id())
            .zip(running.iter().map(|r| r.peer.information_age()))
            .filter(|(p, _)| !killed.iter().any(|(k, _)| k == p))
            .collect();
        Ok(RunResult {
            metrics,
            link_stats: finished.links,
            fault_messages: finished.fault_messages,
            events,
            sim_time: end,
            killed,
            rejected: no_rejects(s),
            queries: finished.queries,
            wall_clock: None,
            windows: Some(finished.stats),
            information_age,
        })
    }
}

/// The rounds of a run: the peers, the host, and what the driver itself records.
struct Rounds<'a, 'h> {
    running: &'a mut Vec<Running>,
    host: &'a mut Host<'h>,
    index: &'a BTreeMap<PeerId, usize>,
    run_id: u64,
    h: SimTime,
    end: SimTime,
    /// The kills as events (source `driver`).
    driver_events: Vec<PeerEvent>,
    killed: Vec<(PeerId, SimTime)>,
    /// The last fraction done reported.
    reported: f64,
}

impl Rounds<'_, '_> {
    /// [`Self::run`] on a thread of rayon's pool, which steps windows itself while it waits for
    /// outcomes: one thread per core, none of them idle while the conductor works. From outside
    /// the pool this thread only hands `progress` what the rounds report.
    fn run_on_the_pool(&mut self, progress: &mut impl FnMut(f64)) -> Result<()> {
        if rayon::current_thread_index().is_some() {
            return self.run(progress);
        }
        let (tx, rx) = std::sync::mpsc::channel();
        let mut ran = Ok(());
        let (ran_into, rounds) = (&mut ran, self);
        rayon::in_place_scope(|scope| {
            // `tx` goes with the rounds: the channel closes when they end (or panic).
            scope.spawn(move |_| {
                *ran_into = rounds.run(&mut |f| {
                    let _ = tx.send(f);
                })
            });
            for f in &rx {
                progress(f);
            }
        });
        ran
    }

    /// Every round until the conductor is finished; `report` hears the fraction done after every
    /// round that moved the time every peer has passed.
    fn run(&mut self, report: &mut dyn FnMut(f64)) -> Result<()> {
        let host = &mut *self.host;
        let mut passed = SimTime::ZERO;
        loop {
            let plan = match host.conductor.poll_plan() {
                Next::Round(plan) => plan,
                Next::Finished => return Ok(()),
                Next::Wait => anyhow::bail!("the conductor waits for nothing in process: a driver bug"),
            };
            if !plan.kills.is_empty() {
                // What was passed before a kill is recorded before the metrics hear of it.
                host.record_passed();
            }
            for kill in plan.kills {
                self.running[self.index[&kill.peer]].dead = true;
                self.killed.push((kill.peer, kill.at));
                host.metrics.lose(kill.peer, kill.at);
                self.driver_events.push(PeerEvent { time: kill.at, kind: "fault_start".into(), detail: kill.what });
                host.conductor.peer_gone(kill.peer)?;
            }
            let order: Vec<usize> = plan.openings.iter().map(|o| self.index[&o.peer]).collect();
            run_grants(self.running, &order, plan.openings, host, self.run_id, self.h)?;
            host.passed = host.conductor.low_water();
            if host.passed > passed {
                passed = host.passed;
                self.reported = (passed.as_nanos() as f64 / (self.end + self.h).as_nanos().max(1) as f64).min(1.0);
                report(self.reported);
            }
        }
    }
}

/// The observations of instant `t` to the live view, if there is one and `t` is one of its instants.
fn show_live(live: Option<&LiveSink>, t: SimTime, samples: &[Option<Observation>]) {
    if let Some(live) = live.filter(|l| l.wants(t)) {
        for obs in samples.iter().flatten() {
            live.offer(t, obs.clone());
        }
    }
}

/// What one peer did in its window, for the conductor and the metrics.
struct Outcome {
    sent: Vec<Sent<()>>,
    /// Requests the peer was handed and did not answer: their queries end without a reply.
    unanswered: Vec<MessageKey>,
    /// Its observations at the metric instants of the window.
    samples: Vec<(SimTime, Observation)>,
    /// What it may send next (the conductor's windows).
    declared: Declared,
}

/// Below this many physics steps in all, a round's windows are stepped on the driver's own
/// thread, one after the other: the default scenario's lockstep has 6 a round.
const SMALL_ROUND_STEPS: u64 = 32;

/// Opens every opening and steps its peer through the window on rayon's threads, and hands each
/// outcome to the host on this thread, in grant order, as soon as it and every one before it are
/// done: a window depends only on its own grant, so the peers of a round are independent, and the
/// conductor's work (opening the next grants, the earlier outcomes, the metrics of the instants
/// passed in the last round) overlaps the stepping. The order makes the run the same on any
/// number of threads. `order[k]` is the index in `running` of the peer of `openings[k]`. The
/// first error stops the handing over (the windows still running finish, and their outcomes are
/// dropped). A round of few steps is stepped here instead, in the same order.
fn run_grants(
    running: &mut [Running],
    order: &[usize],
    openings: Vec<Opening>,
    host: &mut Host,
    run_id: u64,
    h: SimTime,
) -> Result<()> {
    let mut slots: Vec<Option<&mut Running>> = running.iter_mut().map(Some).collect();
    let granted: Vec<(&mut Running, Opening)> = order
        .iter()
        .zip(openings)
        .map(|(&i, opening)| (slots[i].take().expect("one grant per peer and round"), opening))
        .collect();
    // A round of few physics steps (the lockstep of a small swarm) costs less here than handed to
    // other threads.
    let steps: u64 = granted.iter().map(|(_, o)| (o.to - o.from).as_nanos() / h.as_nanos() + 1).sum();
    if steps < SMALL_ROUND_STEPS {
        host.record_passed();
        for (k, (r, opening)) in granted.into_iter().enumerate() {
            let grant = host.conductor.open(opening);
            host.take(order[k], run_grant(r, grant, run_id, h)?)?;
        }
        return Ok(());
    }
    let (tx, rx) = std::sync::mpsc::channel();
    rayon::in_place_scope(|scope| {
        for (k, (r, opening)) in granted.into_iter().enumerate() {
            let grant = host.conductor.open(opening);
            let tx = tx.clone();
            // A closed channel means the caller stopped on an error: the outcome is not wanted.
            scope.spawn(move |_| drop(tx.send((k, run_grant(r, grant, run_id, h)))));
        }
        drop(tx);
        host.record_passed();
        let mut early: BTreeMap<usize, Result<Outcome>> = BTreeMap::new();
        let mut next = 0;
        while next < order.len() {
            let Some((k, outcome)) = next_outcome(&rx) else { break };
            early.insert(k, outcome);
            while let Some(outcome) = early.remove(&next) {
                host.take(order[next], outcome?)?;
                next += 1;
            }
        }
        Ok(())
    })
}

/// The next outcome a window sends, without ever blocking a thread of rayon's pool (a driver
/// run inside a pool, as tests/threads.rs runs it, would wait for work only it can do): a pool
/// thread runs pending windows while it waits. `None`: every window is gone (one panicked).
fn next_outcome<T>(rx: &std::sync::mpsc::Receiver<T>) -> Option<T> {
    use std::sync::mpsc::{RecvTimeoutError, TryRecvError};
    loop {
        match rx.try_recv() {
            Ok(m) => return Some(m),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) => {}
        }
        match rayon::yield_now() {
            // Not a pool thread: the pool does the work.
            None => return rx.recv().ok(),
            Some(rayon::Yield::Executed) => {}
            // The other pool threads hold the remaining windows.
            Some(rayon::Yield::Idle) => match rx.recv_timeout(std::time::Duration::from_micros(100)) {
                Ok(m) => return Some(m),
                Err(RecvTimeoutError::Disconnected) => return None,
                Err(RecvTimeoutError::Timeout) => {}
            },
        }
    }
}

/// Steps one peer through its grant: deliveries at their instants, what it sends stamped and
/// routed (a reply to a request it was handed that instant goes back as that request's reply),
/// its trace rows, and its observations at the metric instants.
fn run_grant(r: &mut Running, grant: Grant<()>, run_id: u64, h: SimTime) -> Result<Outcome> {
    let src = r.peer.id();
    let mut deliveries = grant.deliveries.into_iter().peekable();
    let mut inbox: Vec<Envelope> = Vec::new();
    // The requests handed at this instant: (sender, request, its key).
    let mut held: Vec<(PeerId, Body, MessageKey)> = Vec::new();
    let mut out: Vec<Outgoing> = Vec::new();
    let (mut sent, mut unanswered, mut samples) = (Vec::new(), Vec::new(), Vec::new());
    let mut now = grant.from;
    while now <= grant.to {
        inbox.clear();
        while let Some(d) = deliveries.next_if(|d| d.at == now) {
            if let Delivery::Forward = d.how {
                held.push((d.env.src, d.env.body.clone(), (d.env.src, d.env.seq)));
            }
            inbox.push(d.env);
        }
        out.clear();
        r.peer.step(now, &inbox, &mut out);
        for o in out.drain(..) {
            let env = Envelope { version: PROTOCOL_VERSION, run_id, src, seq: r.next_seq, sent_at: now, body: o.body };
            r.next_seq += 1;
            let route = if env.body.is_request() {
                Route::Request(())
            } else if let Some(k) = held.iter().position(|(from, req, _)| *from == o.dst && env.body.answers(req)) {
                Route::Reply { answers: held.remove(k).2 }
            } else {
                Route::Publish
            };
            sent.push(Sent { dst: o.dst, env, route });
        }
        unanswered.extend(held.drain(..).map(|(_, _, key)| key));
        r.peer.drain_events(&mut r.events);
        if r.metric_sched.fire(now) {
            samples.push((now, r.peer.observe()));
        }
        if r.trace_sched.fire(now) {
            r.trace.write(now, r.peer.as_ref())?;
        }
        now = now + h;
    }
    debug_assert!(deliveries.next().is_none(), "a delivery outside the grant");
    let declared = Declared {
        next_send: r.peer.next_send(),
        next_control_send: r.peer.next_control_send(),
        destinations: r.peer.destinations(),
    };
    Ok(Outcome { sent, unanswered, samples, declared })
}
