//! The coordinator side of the negotiation, run by the leader (DESIGN.md "Topology").
//!
//! Every report period it takes the newest report of every member, screens the edges by the
//! environment, computes the minimum-weight minimally rigid graph ([`Topology::compute`]: dense up
//! to [`crate::topology::DENSE_MAX_UAVS`] UAVs, the large-swarm computation above; oriented into
//! the minimally persistent one in `persistent` mode) and decides whether to switch:
//!
//! - `initial`: no graph yet (the first decision, at t = 0, uses the planned initial positions);
//! - `peer-loss`: a member of the current graph stopped reporting or did not vote in time;
//! - `peer-rejoin`: a member outside the current graph reports again;
//! - `link-failure`: a member reports a link of the current graph silent;
//! - `obstacle`: an edge of the current graph lost its line of sight (or left the radio range);
//! - `re-optimization`: the new graph is lighter by more than the hysteresis fraction.
//!
//! A switch is one round: prepare{epoch, arcs, switch time} to every member of the new graph, a
//! vote from each, and a commit once all said yes. Everyone switches at the agreed time. A member
//! that does not vote within the vote timeout is treated as failed and the graph is recomputed at
//! once without it; a refusal aborts the round until the next period.

use super::Reason;
use crate::obstacles::ObstacleWorld;
use crate::topology::{Screen, Topology, TopologyError};
use nalgebra::Vector3;
use std::collections::{BTreeMap, BTreeSet};
use teleswarm_config::{Negotiation, TopologyMode};
use teleswarm_proto::{
    Arc, Body, Outgoing, PeerEvent, PeerId, SimTime, TopologyCommit, TopologyPrepare, TopologyReport, TopologyVote,
};

/// What the coordinator knows of one member from its newest report.
#[derive(Clone, Debug)]
struct Known {
    position: Vector3<f64>,
    /// When the newest report arrived (for the planned initial positions: t = 0).
    received: SimTime,
    silent: Vec<u16>,
    /// The epoch the member said it flies.
    epoch: u64,
}

/// A switch being agreed.
#[derive(Clone, Debug)]
struct Round {
    epoch: u64,
    reason: Reason,
    started: SimTime,
    /// When the prepare was last sent (the vote timeout runs from here) and how often it was resent.
    sent: SimTime,
    retries: u32,
    switch_at: SimTime,
    arcs: BTreeSet<Arc>,
    members: BTreeSet<u16>,
    votes: BTreeSet<u16>,
    weight_m: f64,
    /// Whether the graph is certified minimal ([`crate::topology::CandidateSet::certified`]).
    certified: bool,
}

/// The graph the coordinator last committed.
#[derive(Clone, Debug)]
struct Committed {
    epoch: u64,
    arcs: BTreeSet<Arc>,
    members: BTreeSet<u16>,
    switch_at: SimTime,
}

impl Committed {
    /// The commit of this graph, as first sent (a catch-up resends it).
    fn commit(&self) -> TopologyCommit {
        TopologyCommit { epoch: self.epoch, switch_at: self.switch_at, arcs: self.arcs.iter().copied().collect() }
    }
}

pub struct Coordinator {
    leader: u16,
    mode: TopologyMode,
    world: ObstacleWorld,
    range_m: Option<f64>,
    period: SimTime,
    member_timeout: SimTime,
    vote_timeout: SimTime,
    vote_retries: u32,
    switch_delay: SimTime,
    hysteresis: f64,
    known: BTreeMap<u16, Known>,
    /// Members that missed a vote, with when: excluded until a report newer than that arrives.
    failed: BTreeMap<u16, SimTime>,
    committed: Option<Committed>,
    round: Option<Round>,
    next_epoch: u64,
    next_decision: SimTime,
    /// Members whose liveliness token is gone: their late reports and votes are ignored for good.
    gone: BTreeSet<u16>,
    /// The last reason no graph could be computed, so that it is reported once, not every period.
    last_unavailable: Option<String>,
    events: Vec<PeerEvent>,
}

impl Coordinator {
    /// `planned`: every UAV's planned initial position, used for the first decision.
    pub fn new(
        leader: u16,
        mode: TopologyMode,
        world: ObstacleWorld,
        range_m: Option<f64>,
        cfg: &Negotiation,
        planned: &[(u16, Vector3<f64>)],
    ) -> Self {
        let known = planned
            .iter()
            .map(|&(id, position)| (id, Known { position, received: SimTime::ZERO, silent: Vec::new(), epoch: 0 }))
            .collect();
        Coordinator {
            leader,
            mode,
            world,
            range_m,
            period: SimTime::from_secs_f64(cfg.report_period_s),
            member_timeout: SimTime::from_secs_f64(cfg.member_timeout_s),
            vote_timeout: SimTime::from_secs_f64(cfg.vote_timeout_s),
            vote_retries: cfg.vote_retries,
            switch_delay: SimTime::from_secs_f64(cfg.switch_delay_s),
            hysteresis: cfg.hysteresis,
            known,
            failed: BTreeMap::new(),
            committed: None,
            round: None,
            next_epoch: 1,
            next_decision: SimTime::ZERO,
            gone: BTreeSet::new(),
            last_unavailable: None,
            events: Vec::new(),
        }
    }

    /// A coordinator that takes over after the leader was lost (hand-over): it starts from the
    /// graph the members fly (`flown`, arcs of the lost leader removed), numbers its epochs above
    /// `highest_epoch`, knows only the positions in `known`, and makes its first decision at
    /// `first_decision`, once the members' reports to it have had time to arrive.
    #[allow(clippy::too_many_arguments)]
    pub fn take_over(
        leader: u16,
        mode: TopologyMode,
        world: ObstacleWorld,
        range_m: Option<f64>,
        cfg: &Negotiation,
        known: &[(u16, Vector3<f64>)],
        flown: BTreeSet<Arc>,
        gone: &BTreeSet<u16>,
        highest_epoch: u64,
        now: SimTime,
        first_decision: SimTime,
    ) -> Self {
        let mut c = Coordinator::new(leader, mode, world, range_m, cfg, &[]);
        for &(id, position) in known {
            c.known.insert(id, Known { position, received: now, silent: Vec::new(), epoch: highest_epoch });
        }
        // The members include the lost: the first decision sees a peer loss and switches.
        let mut members: BTreeSet<u16> = flown.iter().flat_map(|a| [a.listener, a.source]).collect();
        members.insert(leader);
        let arcs: BTreeSet<Arc> =
            flown.into_iter().filter(|a| !gone.contains(&a.listener) && !gone.contains(&a.source)).collect();
        c.committed = Some(Committed { epoch: highest_epoch, arcs, members, switch_at: now });
        c.gone = gone.clone();
        c.next_epoch = highest_epoch + 1;
        c.next_decision = first_decision;
        c
    }

    /// `id`'s liveliness token is gone: it is out of every graph from now on, a round waiting
    /// for its vote is abandoned, and the graph is recomputed at once.
    pub fn lose(&mut self, id: u16, now: SimTime) {
        if id == self.leader || !self.gone.insert(id) {
            return;
        }
        self.known.remove(&id);
        self.failed.remove(&id);
        if let Some(round) = self.round.take_if(|r| r.members.contains(&id)) {
            self.events.push(PeerEvent {
                time: now,
                kind: "topology_abort".to_string(),
                detail: format!("epoch={} lost=uav{id}", round.epoch),
            });
        }
        if self.round.is_none() {
            self.next_decision = self.next_decision.min(now);
        }
    }

    pub fn on_report(&mut self, r: &TopologyReport, now: SimTime) {
        if r.id == self.leader || self.gone.contains(&r.id) {
            return; // the coordinator's own state is passed to `step`; the lost stay lost
        }
        self.known.insert(
            r.id,
            Known { position: Vector3::from(r.position_m), received: now, silent: r.silent.clone(), epoch: r.epoch },
        );
        // Silence is judged against the member's own epoch: a member still flying an older graph
        // (it missed a switch, e.g. behind a partition) misses sources that were told to stop.
        let current = self.committed.as_ref().map_or(0, |c| c.epoch);
        if r.epoch != current
            && let Some(k) = self.known.get_mut(&r.id)
        {
            k.silent.clear();
        }
        if self.failed.get(&r.id).is_some_and(|&at| now > at) {
            self.failed.remove(&r.id);
        }
    }

    /// A vote; returns the commit to send to every member once the last yes is in.
    pub fn on_vote(&mut self, v: &TopologyVote, now: SimTime, out: &mut Vec<Outgoing>) {
        let Some(round) = self.round.as_mut() else { return };
        if v.epoch != round.epoch || !round.members.contains(&v.id) {
            return;
        }
        if !v.accept {
            self.events.push(PeerEvent {
                time: now,
                kind: "topology_abort".to_string(),
                detail: format!("epoch={} refused_by=uav{}", round.epoch, v.id),
            });
            self.round = None;
            // A refusal from a member that flies an older graph is most likely judged against
            // that graph: send it the committed one now rather than after the next report.
            if let Some(c) = &self.committed
                && self.known.get(&v.id).is_some_and(|k| k.epoch < c.epoch)
            {
                out.push(Outgoing { dst: PeerId::Uav(v.id), body: Body::TopologyCommit(c.commit()) });
            }
            return;
        }
        round.votes.insert(v.id);
        if round.votes.len() == round.members.len() {
            let round = self.round.take().expect("checked above");
            let commit = TopologyCommit {
                epoch: round.epoch,
                switch_at: round.switch_at,
                arcs: round.arcs.iter().copied().collect(),
            };
            for &m in &round.members {
                out.push(Outgoing { dst: PeerId::Uav(m), body: Body::TopologyCommit(commit.clone()) });
            }
            self.events.push(PeerEvent {
                time: now,
                kind: "topology_epoch".to_string(),
                detail: format!(
                    "epoch={} reason={} links={} weight_m={:.3} agreement_s={} switch_at_s={} {}arcs={}",
                    round.epoch,
                    round.reason.name(),
                    round.arcs.len(),
                    round.weight_m,
                    now - round.started,
                    round.switch_at,
                    // Rigid, but the large-swarm computation could not certify it is the lightest.
                    if round.certified { "" } else { "minimal=not-certified " },
                    arcs_text(&round.arcs)
                ),
            });
            self.committed = Some(Committed {
                epoch: round.epoch,
                arcs: round.arcs,
                members: round.members,
                switch_at: round.switch_at,
            });
        }
    }

    /// Runs the period's decision and the vote timeout. `own_position`: the leader's position now.
    /// Prepares go to the other members; the leader's own vote is implicit, and the leader learns
    /// the commit through `out` like everyone else (the caller loops it back).
    pub fn step(&mut self, now: SimTime, own_position: Vector3<f64>, out: &mut Vec<Outgoing>) {
        let epoch = self.committed.as_ref().map_or(0, |c| c.epoch);
        self.known.insert(self.leader, Known { position: own_position, received: now, silent: Vec::new(), epoch });
        if let Some(round) = self.round.as_mut()
            && now >= round.sent + self.vote_timeout
            && round.retries < self.vote_retries
        {
            // Ask again whoever has not answered, with a switch time far enough ahead for the
            // new round trip; those who voted learn the new switch time from the commit.
            let missing: Vec<u16> = round.members.difference(&round.votes).copied().collect();
            round.retries += 1;
            round.sent = now;
            round.switch_at = now + self.switch_delay;
            let prepare = TopologyPrepare {
                epoch: round.epoch,
                switch_at: round.switch_at,
                arcs: round.arcs.iter().copied().collect(),
            };
            for &m in &missing {
                out.push(Outgoing { dst: PeerId::Uav(m), body: Body::TopologyPrepare(prepare.clone()) });
            }
            self.events.push(PeerEvent {
                time: now,
                kind: "topology_retry".to_string(),
                detail: format!("epoch={} retry={} to={}", round.epoch, round.retries, ids_text(&missing)),
            });
        }
        if let Some(round) = &self.round
            && now >= round.sent + self.vote_timeout
        {
            let missing: Vec<u16> = round.members.difference(&round.votes).copied().collect();
            self.events.push(PeerEvent {
                time: now,
                kind: "topology_timeout".to_string(),
                detail: format!("epoch={} no_vote_from={}", round.epoch, ids_text(&missing)),
            });
            for m in missing {
                self.failed.insert(m, now);
            }
            self.round = None;
            self.next_decision = now; // recompute without them at once
        }
        if self.round.is_some() || now < self.next_decision {
            return;
        }
        self.next_decision = now + self.period;
        self.decide(now, out);
    }

    /// The earliest instant `step` may send a prepare or commit with no vote or loss notice
    /// arriving first: the open round's vote timeout, else the next decision.
    pub fn next_control_send(&self) -> SimTime {
        self.round.as_ref().map_or(self.next_decision, |r| r.sent + self.vote_timeout)
    }

    pub fn drain_events(&mut self, events: &mut Vec<PeerEvent>) {
        events.append(&mut self.events);
    }

    /// Members alive now: reporting within the member timeout and not failed.
    fn alive(&self, now: SimTime) -> BTreeSet<u16> {
        self.known
            .iter()
            .filter(|(id, k)| {
                **id == self.leader
                    || (now.saturating_sub(k.received) <= self.member_timeout && !self.failed.contains_key(id))
            })
            .map(|(&id, _)| id)
            .collect()
    }

    /// A member that still flies an older graph than the committed one long after its switch (it
    /// was left out of the graph while it was cut off, or it missed the commit) is sent that
    /// commit again. Without it such a member judges silence against a graph the others have
    /// left, refuses every new graph that makes it hear them, and never rejoins (a livelock seen
    /// after burst loss in docs/experiments.md). A report received `vote_timeout` after the
    /// switch (longer than any one-way delay) was sent after it, so healthy members are never
    /// sent one.
    fn catch_up(&self, alive: &BTreeSet<u16>, out: &mut Vec<Outgoing>) {
        let Some(c) = &self.committed else { return };
        let behind = alive.iter().filter(|&&m| m != self.leader).filter(|m| {
            self.known.get(m).is_some_and(|k| k.epoch < c.epoch && k.received > c.switch_at + self.vote_timeout)
        });
        let commit = c.commit();
        for &m in behind {
            out.push(Outgoing { dst: PeerId::Uav(m), body: Body::TopologyCommit(commit.clone()) });
        }
    }

    fn decide(&mut self, now: SimTime, out: &mut Vec<Outgoing>) {
        let alive = self.alive(now);
        self.catch_up(&alive, out);
        let silent_pairs: BTreeSet<(u16, u16)> =
            alive.iter().flat_map(|&l| self.known[&l].silent.iter().map(move |&s| (l.min(s), l.max(s)))).collect();
        let down: BTreeSet<u16> = self.known.keys().filter(|id| !alive.contains(id)).copied().collect();
        let screen = Screen { world: &self.world, range_m: self.range_m, silent_pairs: &silent_pairs, down: &down };
        let positions: Vec<(u16, Vector3<f64>)> = alive.iter().map(|&id| (id, self.known[&id].position)).collect();
        let position = |id: u16| self.known[&id].position;

        let reason = match &self.committed {
            None => Some(Reason::Initial),
            Some(c) if !c.members.is_subset(&alive) => Some(Reason::PeerLoss),
            Some(c) if c.members != alive => Some(Reason::PeerRejoin),
            Some(c) => {
                let blocked = |why: crate::topology::Unusable| {
                    c.arcs.iter().any(|a| {
                        screen.check(a.listener, &position(a.listener), a.source, &position(a.source)) == Some(why)
                    })
                };
                if blocked(crate::topology::Unusable::SilentLink) {
                    Some(Reason::LinkFailure)
                } else if blocked(crate::topology::Unusable::LineOfSight)
                    || blocked(crate::topology::Unusable::OutOfRange)
                {
                    Some(Reason::Obstacle)
                } else {
                    None // re-optimization is judged on the candidate's weight below
                }
            }
        };
        let usable = |a: u16, b: u16| screen.check(a, &position(a), b, &position(b)).is_none();
        let candidate = match Topology::compute(&positions, self.leader, self.range_m, usable) {
            Ok(t) => {
                self.last_unavailable = None;
                t
            }
            Err(e) => {
                self.unavailable(now, &e);
                return;
            }
        };
        let arcs = self.arcs_of(&candidate);
        let reason = match reason {
            Some(r) => r,
            None => {
                let c = self.committed.as_ref().expect("reason None implies a committed graph");
                let current_weight =
                    undirected(&c.arcs).iter().map(|&(a, b)| (position(a) - position(b)).norm()).sum::<f64>();
                if arcs != c.arcs && candidate.total_weight_m < (1.0 - self.hysteresis) * current_weight {
                    Reason::Reoptimization
                } else {
                    return;
                }
            }
        };
        if self.committed.as_ref().is_some_and(|c| c.arcs == arcs) {
            return;
        }
        let epoch = self.next_epoch;
        self.next_epoch += 1;
        let switch_at = now + self.switch_delay;
        let prepare = TopologyPrepare { epoch, switch_at, arcs: arcs.iter().copied().collect() };
        for &m in alive.iter().filter(|&&m| m != self.leader) {
            out.push(Outgoing { dst: PeerId::Uav(m), body: Body::TopologyPrepare(prepare.clone()) });
        }
        let mut round = Round {
            epoch,
            reason,
            started: now,
            sent: now,
            retries: 0,
            switch_at,
            arcs,
            members: alive,
            votes: BTreeSet::new(),
            weight_m: candidate.total_weight_m,
            certified: candidate.candidates.certified,
        };
        round.votes.insert(self.leader);
        self.round = Some(round);
        // A coordinator alone (no other member) has its own vote: the round completes now.
        let own = TopologyVote { epoch, id: self.leader, accept: true };
        self.on_vote(&own, now, out);
    }

    fn unavailable(&mut self, now: SimTime, e: &TopologyError) {
        let cause = e.to_string();
        if self.last_unavailable.as_deref() != Some(cause.as_str()) {
            self.events.push(PeerEvent { time: now, kind: "topology_unavailable".to_string(), detail: cause.clone() });
            self.last_unavailable = Some(cause);
        }
    }

    /// The directed links of a computed topology under this coordinator's mode.
    fn arcs_of(&self, t: &Topology) -> BTreeSet<Arc> {
        match self.mode {
            TopologyMode::Persistent => {
                t.edges.iter().map(|e| Arc { listener: e.listener, source: e.source }).collect()
            }
            TopologyMode::MinWeighted | TopologyMode::Full => t
                .edges
                .iter()
                .flat_map(|e| {
                    [Arc { listener: e.listener, source: e.source }, Arc { listener: e.source, source: e.listener }]
                })
                .collect(),
        }
    }
}

fn undirected(arcs: &BTreeSet<Arc>) -> BTreeSet<(u16, u16)> {
    arcs.iter().map(|a| (a.listener.min(a.source), a.listener.max(a.source))).collect()
}

/// `1<2 3<1 ...`: listener<source, space-separated (events.csv is comma-separated).
pub fn arcs_text(arcs: &BTreeSet<Arc>) -> String {
    arcs.iter().map(|a| format!("{}<{}", a.listener, a.source)).collect::<Vec<_>>().join(" ")
}

fn ids_text(ids: &[u16]) -> String {
    ids.iter().map(|id| format!("uav{id}")).collect::<Vec<_>>().join(" ")
}
