//! The in-process lockstep driver: every peer and every link model in one process, stepped
//! together on the physics grid. Deterministic from the seed: peers are stepped in a fixed order,
//! deliveries come out of the relay ordered by (due time, source, sequence).

use crate::metrics::MetricsRecorder;
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::Path;
use teleswarm_agents::AgentPeer;
use teleswarm_config::Scenario;
use teleswarm_netem::proxy::{Delivery, MessageKey, Proxies, QueryCounts, Route};
use teleswarm_netem::{LinkStats, Relay, Submitted};
use teleswarm_operator::OperatorPeer;
use teleswarm_proto::reject::Rejects;
use teleswarm_proto::trace::TraceWriter;
use teleswarm_proto::{Body, Envelope, Outgoing, PROTOCOL_VERSION, Peer, PeerEvent, PeerId, RateSchedule, SimTime};

pub struct RunResult {
    pub metrics: MetricsRecorder,
    pub link_stats: Vec<(PeerId, PeerId, LinkStats)>,
    /// Per fault, in scenario order: the messages sent in its window and their fates.
    pub fault_messages: Vec<teleswarm_netem::WindowMessages>,
    /// (source, event): a peer id, or `recorder` for the metrics' own events.
    pub events: Vec<(String, PeerEvent)>,
    pub sim_time: SimTime,
    /// Peers killed by a fault, with when: their traces stop there and are not hashed.
    pub killed: Vec<(PeerId, SimTime)>,
    /// What each receiver dropped from the wire (`netem`, `operator`, `uav<N>`, `recorder`), by key
    /// and cause. In process nothing crosses a wire, so every count is zero.
    pub rejected: BTreeMap<String, Rejects>,
    /// The negotiation's requests and replies as netem's proxies carried them (over Zenoh) or as
    /// the same bookkeeping counts them here.
    pub queries: QueryCounts,
    /// Wall time only (so never in process): how the run kept to the clock.
    pub wall_clock: Option<crate::summary::WallClock>,
}

/// Every receiver of a run with no rejects: what the in-process driver reports.
pub fn no_rejects(s: &Scenario) -> BTreeMap<String, Rejects> {
    std::iter::once(PeerId::Operator)
        .chain(s.uav_ids().into_iter().map(PeerId::Uav))
        .map(|p| p.to_string())
        .chain(["netem".to_string(), "recorder".to_string()])
        .map(|p| (p, Rejects::default()))
        .collect()
}

pub struct InProcessDriver {
    scenario: Scenario,
    peers: Vec<Box<dyn Peer>>,
    relay: Relay,
    next_seq: Vec<u64>,
    run_id: u64,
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
        let mut peers: Vec<Box<dyn Peer>> =
            vec![Box::new(OperatorPeer::new(scenario).context("cannot build the operator peer")?)];
        for id in scenario.uav_ids() {
            peers.push(Box::new(AgentPeer::new(scenario, id).with_context(|| format!("cannot build uav{id}"))?));
        }
        let relay = Relay::new(scenario).context("cannot build the network emulator")?;
        let next_seq = vec![0; peers.len()];
        Ok(InProcessDriver {
            scenario: scenario.clone(),
            peers,
            relay,
            next_seq,
            run_id: teleswarm_proto::stream_seed(scenario.seed, &scenario.name),
        })
    }

    /// Runs the whole scenario, writing one trace per peer into `trace_dir` (as `<peer>.csv`).
    /// `progress` is called with the fraction done, about a hundred times.
    pub fn run(mut self, trace_dir: &Path, mut progress: impl FnMut(f64)) -> Result<RunResult> {
        let s = &self.scenario;
        let h = SimTime::from_millis(s.time.physics_step_ms as u64);
        let end = SimTime::from_secs_f64(s.duration_s);
        let mut traces = Vec::new();
        for p in &self.peers {
            traces.push(
                TraceWriter::create(trace_dir, p.as_ref())
                    .with_context(|| format!("cannot create the trace of {} in {}", p.id(), trace_dir.display()))?,
            );
        }
        let mut metrics = MetricsRecorder::new(s)?;
        let mut trace_sched = RateSchedule::new(s.time.trace_rate_hz, h);
        let mut metric_sched = RateSchedule::new(s.time.control_rate_hz, h);
        let index_of = |id: PeerId| match id {
            PeerId::Operator => Some(0),
            PeerId::Uav(i) => Some(i as usize),
            PeerId::Netem => None,
        };
        let mut inboxes: Vec<Vec<Envelope>> = vec![Vec::new(); self.peers.len()];
        // The negotiation's requests: what netem's proxies do over Zenoh, without the queries.
        let mut proxies: Proxies<()> = Proxies::default();
        // Per peer, the requests delivered this step: (sender, request, its key).
        let mut held: Vec<Vec<(PeerId, Body, MessageKey)>> = vec![Vec::new(); self.peers.len()];
        let mut due = Vec::new();
        let mut out: Vec<Outgoing> = Vec::new();
        let mut events = Vec::new();
        let steps = end.as_nanos() / h.as_nanos();
        let report_every = (steps / 100).max(1);
        // Kills land on the first tick at or after their time, as in the Zenoh driver.
        let mut kills: Vec<(SimTime, PeerId, String)> = s
            .faults
            .iter()
            .filter_map(|f| match f {
                teleswarm_config::Fault::Kill { peer, at_s } => {
                    let at = SimTime::from_secs_f64(*at_s).as_nanos().div_ceil(h.as_nanos()) * h.as_nanos();
                    Some((SimTime::from_nanos(at), peer.parse().ok()?, f.describe()))
                }
                _ => None,
            })
            .collect();
        kills.sort();
        let all: Vec<PeerId> = self.peers.iter().map(|p| p.id()).collect();
        let mut dead = vec![false; self.peers.len()];
        let mut killed = Vec::new();
        for k in 0..=steps {
            let now = SimTime::from_nanos(k * h.as_nanos());
            for (_, victim, what) in kills.iter().filter(|(at, _, _)| *at == now) {
                let Some(i) = self.peers.iter().position(|p| p.id() == *victim) else { continue };
                if dead[i] {
                    continue;
                }
                // The process is gone at once; netem sees its token go and tells the others at
                // the next tick (what the Zenoh driver does in virtual time).
                dead[i] = true;
                killed.push((*victim, now));
                self.relay.lose_peer(*victim, now, now + h, self.run_id, &all);
                metrics.lose(*victim, now);
                events.push((
                    "driver".to_string(),
                    PeerEvent { time: now, kind: "fault_start".into(), detail: what.clone() },
                ));
            }
            due.clear();
            self.relay.deliver_due(now, &mut due);
            for (dst, env) in due.drain(..) {
                if let Some(i) = index_of(dst).filter(|&i| i < inboxes.len()) {
                    let key = (env.src, env.seq);
                    if dead[i] {
                        proxies.drop_undelivered(key);
                        continue;
                    }
                    if let Delivery::Forward = proxies.deliver(key) {
                        held[i].push((env.src, env.body.clone(), key));
                    }
                    inboxes[i].push(env);
                }
            }
            for (i, peer) in self.peers.iter_mut().enumerate() {
                if dead[i] {
                    continue;
                }
                out.clear();
                peer.step(now, &inboxes[i], &mut out);
                inboxes[i].clear();
                for o in out.drain(..) {
                    let env = Envelope {
                        version: PROTOCOL_VERSION,
                        run_id: self.run_id,
                        src: peer.id(),
                        seq: self.next_seq[i],
                        sent_at: now,
                        body: o.body,
                    };
                    self.next_seq[i] += 1;
                    let key = (env.src, env.seq);
                    let route = if env.body.is_request() {
                        Route::Request(())
                    } else if let Some(r) =
                        held[i].iter().position(|(src, req, _)| *src == o.dst && env.body.answers(req))
                    {
                        Route::Reply { answers: held[i].remove(r).2 }
                    } else {
                        Route::Publish
                    };
                    proxies.hold(key, route);
                    if !matches!(self.relay.submit(o.dst, env), Submitted::Queued { .. }) {
                        proxies.drop_undelivered(key);
                    }
                }
                for (_, _, key) in held[i].drain(..) {
                    proxies.forward_ended(key, false);
                }
                let mut evs = Vec::new();
                peer.drain_events(&mut evs);
                events.extend(evs.into_iter().map(|e| (peer.id().to_string(), e)));
            }
            if metric_sched.fire(now) {
                metrics.record(now, self.peers.iter().zip(&dead).filter(|(_, d)| !**d).map(|(p, _)| p.observe()));
            }
            if trace_sched.fire(now) {
                for ((p, w), d) in self.peers.iter().zip(traces.iter_mut()).zip(&dead) {
                    if !*d {
                        w.write(now, p.as_ref())?;
                    }
                }
            }
            if k % report_every == 0 {
                progress(k as f64 / steps.max(1) as f64);
            }
        }
        for w in traces.iter_mut() {
            w.flush()?;
        }
        // Within one instant: the peers, then netem (link faults), then the recorder, as the Zenoh driver orders them.
        let mut link_events = Vec::new();
        self.relay.take_events(end, &mut link_events);
        events.extend(link_events.into_iter().map(|e| ("netem".to_string(), e)));
        events.extend(metrics.take_events().into_iter().map(|e| ("recorder".to_string(), e)));
        events.sort_by_key(|(_, e)| e.time);
        Ok(RunResult {
            metrics,
            link_stats: self.relay.stats(),
            fault_messages: self.relay.fault_messages(),
            events,
            sim_time: end,
            killed,
            rejected: no_rejects(s),
            queries: proxies.counts(),
            wall_clock: None,
        })
    }
}
