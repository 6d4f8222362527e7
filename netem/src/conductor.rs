//! The conductor of virtual time: one sans-IO state machine that every virtual-time driver runs
//! (DESIGN.md, "Time"). It owns the clock, the relay and its link models, the negotiation
//! proxies' bookkeeping, the scheduled kills and the order of every delivery; it does no I/O and
//! holds no thread, socket or clock. The in-process driver runs it with the peers in a loop; the
//! Zenoh virtual driver (netem-peer/src/shuttle.rs) carries its grants and the peers' answers over Zenoh.
//!
//! # Call protocol
//!
//! The conductor works in rounds. A driver repeats:
//!
//! 1. [`Conductor::poll_round`]. [`Next::Finished`]: every peer has stepped to the end; call
//!    [`Conductor::finish`]. [`Next::Round`]: the round's kills first (the driver stops each victim
//!    and calls [`Conductor::peer_gone`] once it is gone), then one [`Grant`] per peer that may
//!    advance: step every physics instant from `from` to `to` (both included), handing the
//!    peer each of the grant's deliveries at its instant `at`, in the grant's order.
//!    Or, to start stepping some peers before every grant is built: [`Conductor::poll_plan`], whose
//!    [`Plan`] has the kills and one [`Opening`] per grant, and [`Conductor::open`] on each opening
//!    to take its grant. Openings may be opened in any order, before or after the `done` of other
//!    grants of the round: a grant's deliveries were all sent before the round, so the order
//!    cannot change them (nothing sent in a round reaches a peer within its window).
//! 2. For every grant, [`Conductor::done`] with everything the peer sent in its window (each
//!    envelope stamped with the instant it was sent at, in `from..=to`, and the [`Route`] it came
//!    by) and the peer's next spontaneous send instant ([`teleswarm_proto::Peer::next_send`]).
//!    Grants of one round may be run in any order or all at once.
//! 3. Whenever a forwarded negotiation request ends (Zenoh only: its query closed), call
//!    [`Conductor::forward_ended`]; a peer that leaves unannounced is reported with
//!    [`Conductor::peer_gone`], which is an error unless the conductor killed it.
//!
//! `poll_round` returns [`Next::Wait`] while a grant is unanswered or a victim is not gone.
//!
//! # Windows
//!
//! With [`Window::Step`] every grant is one physics step, the lockstep of every peer. With
//! [`Window::Lookahead`] a peer is granted every instant before the earliest delivery of a
//! message not sent yet ([`crate::lookahead`]), capped by the end and by the next kill (every
//! peer reaches a kill's instant before the kill is applied, as in the lockstep). The messages a
//! peer is handed are the same either way, at the same instants and in the same order: a message
//! is delivered at `max(sent + h, ceil_h(due))` and ordered by (that instant, due, source,
//! sequence) ([`Relay::on_grid`]), whatever the windows. [`Conductor::done`] checks it: a message
//! that would reach a peer at an instant it was already granted is an error, never a silent change.

mod declared;
mod kill;
mod round;

pub use declared::Declared;
pub use kill::Kill;
pub use round::{Delivered, Grant, Next, Opening, Plan, Round, Sent, Window};

use crate::lookahead::{Lookahead, Sender};
use crate::proxy::{MessageKey, Proxies, QueryCounts, Route};
use crate::{LinkStats, Relay, Submitted, WindowMessages};
use std::collections::{BTreeSet, VecDeque};
use teleswarm_proto::{Destinations, PeerEvent, PeerId, SimTime};

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ConductorError {
    #[error("{peer} answered a grant it does not hold")]
    NotGranted { peer: PeerId },
    #[error("{peer} sent an envelope stamped {sent_at} s outside its window {from} s ..= {to} s")]
    OutsideWindow { peer: PeerId, sent_at: SimTime, from: SimTime, to: SimTime },
    #[error(
        "lookahead violated: {src} sent at {sent_at} s a message delivered to {dst} at {at} s, an instant {dst} \
         was already granted (up to {granted} s); the peer sent before the instant it announced"
    )]
    Lookahead { src: PeerId, dst: PeerId, sent_at: SimTime, at: SimTime, granted: SimTime },
    #[error(
        "{peer} sent {what} at {sent_at} s, which it had not declared (it declared {declared}), and no control \
         message had been handed to it in that window before"
    )]
    Undeclared { peer: PeerId, sent_at: SimTime, what: String, declared: String },
    #[error("{peer} left the run at t = {at} s")]
    Left { peer: PeerId, at: SimTime },
}

/// Counts of the conductor's work, for benchmarks and reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct WindowStats {
    pub rounds: u64,
    pub grants: u64,
    /// Physics steps granted, over all grants (the mean window is `steps / grants`).
    pub steps: u64,
    pub deliveries: u64,
    /// Envelopes the peers sent.
    pub sent: u64,
}

/// What is left when the run is over.
pub struct Finished {
    pub links: Vec<(PeerId, PeerId, LinkStats)>,
    pub fault_messages: Vec<WindowMessages>,
    /// The link faults' start and end events up to the end (events.csv, source `netem`).
    pub events: Vec<PeerEvent>,
    pub queries: QueryCounts,
    pub stats: WindowStats,
    /// Envelopes still on their links at the end.
    pub in_flight: usize,
}

struct Slot {
    peer: PeerId,
    /// The next instant the peer steps: it has stepped every instant before.
    at: SimTime,
    next_send: SimTime,
    next_control: SimTime,
    destinations: Destinations,
    /// The instant of the first control message of the outstanding grant's deliveries.
    widened_at: Option<SimTime>,
    /// The last instant of its outstanding grant.
    granted: Option<SimTime>,
    /// Whether the outstanding grant's deliveries were taken ([`Conductor::open`]).
    opened: bool,
    /// How many deliveries its last grant had: the next one's first guess, so that a grant's
    /// list is not regrown from nothing.
    last_deliveries: usize,
    alive: bool,
}

impl Slot {
    /// The first instant a new delivery may still reach this peer at.
    fn open_from(&self, step: SimTime) -> SimTime {
        self.granted.map_or(self.at, |to| to + step)
    }
}

/// The sans-IO conductor; `Q` is the driver's handle of an open query (`()` in process).
pub struct Conductor<Q> {
    relay: Relay,
    proxies: Proxies<Q>,
    lookahead: Lookahead,
    run_id: u64,
    step: SimTime,
    end: SimTime,
    window: Window,
    kills: VecDeque<Kill>,
    slots: Vec<Slot>,
    /// The slot of each peer, by [`PeerId::order_key`] (a lookup per envelope, not a search).
    slot_of: Vec<Option<usize>>,
    all: Vec<PeerId>,
    dying: BTreeSet<PeerId>,
    outstanding: usize,
    stats: WindowStats,
}

impl<Q> Conductor<Q> {
    /// Conducts `peers` (in their fixed order) over `relay` from t = 0 to `end` inclusive, on the
    /// grid of `step`.
    pub fn new(
        relay: Relay,
        peers: &[PeerId],
        run_id: u64,
        step: SimTime,
        end: SimTime,
        kills: Vec<Kill>,
        window: Window,
    ) -> Self {
        let slots = peers
            .iter()
            .map(|&peer| Slot {
                peer,
                at: SimTime::ZERO,
                next_send: SimTime::ZERO,
                next_control: SimTime::ZERO,
                destinations: Destinations::Any,
                widened_at: None,
                granted: None,
                opened: false,
                last_deliveries: 0,
                alive: true,
            })
            .collect();
        let mut slot_of = Vec::new();
        for (i, p) in peers.iter().enumerate().filter(|(_, p)| **p != PeerId::Netem) {
            let k = p.order_key() as usize;
            if slot_of.len() <= k {
                slot_of.resize(k + 1, None);
            }
            slot_of[k] = Some(i);
        }
        let mut kills = kills;
        kills.sort();
        // The last instant stepped is the last one of the grid at or before `end`.
        let end = SimTime::from_nanos(end.as_nanos() / step.as_nanos() * step.as_nanos());
        Conductor {
            relay: relay.on_grid(step),
            proxies: Proxies::default(),
            lookahead: Lookahead::default(),
            run_id,
            step,
            end,
            window,
            kills: kills.into(),
            slots,
            slot_of,
            all: peers.to_vec(),
            dying: BTreeSet::new(),
            outstanding: 0,
            stats: WindowStats::default(),
        }
    }

    /// The next round, if every grant of the last one was answered and every victim is gone.
    pub fn poll_round(&mut self) -> Next<Round<Q>> {
        match self.poll_plan() {
            Next::Round(plan) => {
                let grants = plan.openings.into_iter().map(|o| self.open(o)).collect();
                Next::Round(Round { kills: plan.kills, grants })
            }
            Next::Wait => Next::Wait,
            Next::Finished => Next::Finished,
        }
    }

    /// The next round as [`Self::poll_round`] gives it, with every grant still to be opened.
    pub fn poll_plan(&mut self) -> Next<Plan> {
        if self.outstanding > 0 || !self.dying.is_empty() {
            return Next::Wait;
        }
        let Some(low) = self.slots.iter().filter(|s| s.alive).map(|s| s.at).min() else { return Next::Finished };
        if low > self.end {
            return Next::Finished;
        }
        let kills = self.apply_kills(low);
        let cap = self.cap();
        let live: Vec<usize> = (0..self.slots.len()).filter(|&i| self.slots[i].alive).collect();
        // Every bound is at least one step past its peer's instant: the lockstep needs none.
        let bounds = match self.window {
            Window::Lookahead => {
                let senders: Vec<Sender> = live
                    .iter()
                    .map(|&i| {
                        let s = &self.slots[i];
                        Sender {
                            peer: s.peer,
                            next_send: s.next_send.max(s.at),
                            next_control: s.next_control.max(s.at),
                            destinations: &s.destinations,
                        }
                    })
                    .collect();
                self.lookahead.bounds(&mut self.relay, &senders, cap)
            }
            Window::Step => vec![cap; live.len()],
        };
        let mut openings = Vec::new();
        for (&i, bound) in live.iter().zip(bounds) {
            let at = self.slots[i].at;
            let mut to = bound.min(cap) - self.step;
            if self.window == Window::Step {
                to = to.min(at);
            }
            if to < at {
                continue;
            }
            // Granted now, so that a message sent this round into the window is refused by `done`
            // whether or not the window's deliveries were taken yet.
            self.slots[i].granted = Some(to);
            openings.push(Opening { peer: self.slots[i].peer, from: at, to, slot: i });
        }
        self.outstanding = openings.len();
        self.stats.rounds += 1;
        self.stats.grants += openings.len() as u64;
        Next::Round(Plan { kills, openings })
    }

    /// Kills due by `low` (every live peer is at `low` then: the cap stops them there).
    fn apply_kills(&mut self, low: SimTime) -> Vec<Kill> {
        let mut applied = Vec::new();
        while self.kills.front().is_some_and(|k| k.at <= low) {
            let kill = self.kills.pop_front().expect("checked");
            let Some(slot) = self.slots.iter_mut().find(|s| s.peer == kill.peer && s.alive) else { continue };
            slot.alive = false;
            // The process is gone at once; netem tells the others one step later.
            self.relay.lose_peer(kill.peer, kill.at, kill.at + self.step, self.run_id, &self.all);
            self.dying.insert(kill.peer);
            applied.push(kill);
        }
        applied
    }

    /// No grant reaches past the end, nor past a kill still to come (exclusive bound).
    fn cap(&self) -> SimTime {
        let end = self.end + self.step;
        self.kills
            .iter()
            .find(|k| self.slots.iter().any(|s| s.alive && s.peer == k.peer))
            .map_or(end, |k| k.at.min(end))
    }

    /// The grant of `opening`: its deliveries, taken from the relay. Each opening of the last
    /// plan is opened once, before its peer's `done`.
    pub fn open(&mut self, opening: Opening) -> Grant<Q> {
        let Opening { peer, from, to, slot: i } = opening;
        let slot = &self.slots[i];
        assert!(
            slot.granted == Some(to) && slot.at == from && !slot.opened,
            "{peer}: an opening opened twice or not of the last plan"
        );
        let mut deliveries = Vec::with_capacity(slot.last_deliveries + 4);
        while let Some((_, env, due)) = self.relay.pop_due_for(peer, to) {
            let at = self.relay.delivery_instant(env.sent_at, due);
            debug_assert!(at >= from, "a delivery to {peer} at {at} s before its window from {from} s");
            let how = self.proxies.deliver((env.src, env.seq));
            deliveries.push(Delivered { at, env, how });
        }
        let slot = &mut self.slots[i];
        slot.opened = true;
        slot.last_deliveries = deliveries.len();
        slot.widened_at = deliveries.iter().find(|d| d.env.body.is_control()).map(|d| d.at);
        self.stats.steps += (to - from).as_nanos() / self.step.as_nanos() + 1;
        self.stats.deliveries += deliveries.len() as u64;
        Grant { peer, from, to, deliveries }
    }

    /// `peer` stepped through its grant and sent `sent`; `declared` is what it may send from its
    /// next instant on. Returns the routes of what the relay refused (off the known links, or to or
    /// from a peer no longer in the run), for the driver's reject counts. A message the peer had
    /// not declared (to an undeclared peer, or a control message before its declared instant,
    /// with no control message handed to it earlier in the window) is an error.
    pub fn done(
        &mut self,
        peer: PeerId,
        mut sent: Vec<Sent<Q>>,
        declared: Declared,
    ) -> Result<Vec<Route<()>>, ConductorError> {
        let i = self.slot(peer).ok_or(ConductorError::NotGranted { peer })?;
        let (from, to) = match self.slots[i].granted {
            Some(to) if self.slots[i].opened => (self.slots[i].at, to),
            _ => return Err(ConductorError::NotGranted { peer }),
        };
        if let Some(s) = sent.iter().find(|s| s.env.sent_at < from || s.env.sent_at > to) {
            return Err(ConductorError::OutsideWindow { peer, sent_at: s.env.sent_at, from, to });
        }
        // The lockstep trusts no declaration, so it has none to check.
        if self.window == Window::Lookahead {
            self.check_declared(i, &sent)?;
        }
        // Per link, the sequence order that a Gilbert-Elliott chain is stepped in.
        sent.sort_by_key(|s| s.env.seq);
        self.stats.sent += sent.len() as u64;
        let mut refused = Vec::new();
        for Sent { dst, env, route } in sent {
            let key: MessageKey = (env.src, env.seq);
            let sent_at = env.sent_at;
            let kind = match &route {
                Route::Publish => Route::Publish,
                Route::Request(_) => Route::Request(()),
                Route::Reply { answers } => Route::Reply { answers: *answers },
            };
            self.proxies.hold(key, route);
            match self.relay.submit(dst, env) {
                Submitted::Queued { due } => {
                    let at = self.relay.delivery_instant(sent_at, due);
                    if let Some(r) = self.slot(dst).filter(|_| dst != peer).map(|r| &self.slots[r]) {
                        let open = r.open_from(self.step);
                        if at < open {
                            return Err(ConductorError::Lookahead {
                                src: peer,
                                dst,
                                sent_at,
                                at,
                                granted: open - self.step,
                            });
                        }
                    }
                }
                Submitted::Lost | Submitted::DroppedByFault => self.proxies.drop_undelivered(key),
                Submitted::Rejected => {
                    self.proxies.drop_undelivered(key);
                    refused.push(kind);
                }
            }
        }
        let slot = &mut self.slots[i];
        slot.at = to + self.step;
        slot.next_send = declared.next_send.max(slot.at);
        // A control message is a message: none comes before the next send either.
        slot.next_control = declared.next_control_send.max(declared.next_send).max(slot.at);
        slot.destinations = declared.destinations;
        slot.granted = None;
        slot.opened = false;
        slot.widened_at = None;
        self.outstanding -= 1;
        Ok(refused)
    }

    fn slot(&self, peer: PeerId) -> Option<usize> {
        (peer != PeerId::Netem).then(|| self.slot_of.get(peer.order_key() as usize).copied().flatten()).flatten()
    }

    /// Every message of `sent` within what slot `i` declared before its window (see `done`).
    fn check_declared(&self, i: usize, sent: &[Sent<Q>]) -> Result<(), ConductorError> {
        let slot = &self.slots[i];
        let widened = |t: SimTime| slot.widened_at.is_some_and(|w| t >= w);
        for s in sent.iter().filter(|s| !widened(s.env.sent_at)) {
            let (t, peer) = (s.env.sent_at, slot.peer);
            if !slot.destinations.contains(s.dst) {
                let declared = format!("{:?}", slot.destinations);
                return Err(ConductorError::Undeclared {
                    peer,
                    sent_at: t,
                    what: format!("a message to {}", s.dst),
                    declared,
                });
            }
            if s.env.body.is_control() && t < slot.next_control {
                let declared = format!("no control message before {} s", slot.next_control);
                return Err(ConductorError::Undeclared {
                    peer,
                    sent_at: t,
                    what: "a control message".into(),
                    declared,
                });
            }
        }
        Ok(())
    }

    /// A forwarded request's query ended; `replied` says whether its receiver answered.
    pub fn forward_ended(&mut self, request: MessageKey, replied: bool) {
        self.proxies.forward_ended(request, replied);
    }

    /// `peer` is gone: expected for a peer the conductor killed, an error for any other peer
    /// still in the run.
    pub fn peer_gone(&mut self, peer: PeerId) -> Result<(), ConductorError> {
        if self.dying.remove(&peer) {
            return Ok(());
        }
        match self.slots.iter().find(|s| s.peer == peer && s.alive) {
            Some(s) if s.at <= self.end => Err(ConductorError::Left { peer, at: s.at }),
            _ => Ok(()),
        }
    }

    /// Peers killed whose departure has not been reported yet.
    pub fn dying(&self) -> impl Iterator<Item = PeerId> + '_ {
        self.dying.iter().copied()
    }

    /// Whether `peer` is still in the run (not killed).
    pub fn is_alive(&self, peer: PeerId) -> bool {
        self.slots.iter().any(|s| s.peer == peer && s.alive)
    }

    /// The instant `peer` steps next (every instant before it is stepped), if it is a peer.
    pub fn position(&self, peer: PeerId) -> Option<SimTime> {
        self.slots.iter().find(|s| s.peer == peer).map(|s| s.at)
    }

    /// The least instant any live peer steps next: everything before it is final.
    pub fn low_water(&self) -> SimTime {
        self.slots.iter().filter(|s| s.alive).map(|s| s.at).min().unwrap_or(self.end + self.step)
    }

    pub fn stats(&self) -> WindowStats {
        self.stats
    }

    /// Counts and events of the finished run.
    pub fn finish(mut self) -> Finished {
        let mut events = Vec::new();
        self.relay.take_events(self.end, &mut events);
        Finished {
            links: self.relay.stats(),
            fault_messages: self.relay.fault_messages(),
            events,
            queries: self.proxies.counts(),
            stats: self.stats,
            in_flight: self.relay.in_flight(),
        }
    }
}
