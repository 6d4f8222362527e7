//! The relay: every envelope crosses its directed link's model and waits in one queue until due.
//!
//! Deliveries leave in the order (due time, source, sequence, destination), integers all, never
//! in the order envelopes arrived at netem (DESIGN.md, "Time"): the same submissions give the same
//! deliveries whatever the hosts and the scheduling.
//!
//! On a physics grid ([`Relay::on_grid`], virtual time) an envelope is delivered at the first step
//! after its send step whose time is at or after its due time: `max(sent + h, ceil_h(due))`, which
//! is where a lockstep driver that submits a step's sends after that step's deliveries hands it
//! over. The queue is kept per destination and ordered by that delivery step first, so a conductor
//! can release one peer's deliveries up to the end of its window while other peers are elsewhere in
//! time, in exactly the order and with exactly the link statistics of the lockstep.

use crate::link_book::LinkBook;
use crate::link_table::{LinkId, LinkTable};
use crate::queue::{DeliveryQueues, OrderKey};
use crate::{Fate, FaultTally, LinkFaults, LinkModel, LinkStats, NetemError, Tally, WindowMessages};
use std::collections::BTreeSet;
use teleswarm_config::{Fault, Scenario};
use teleswarm_proto::{Body, Envelope, PROTOCOL_VERSION, PeerEvent, PeerId, PeerLost, SimTime};

/// The link id queued with netem's own notices, which cross no link.
const NO_LINK: LinkId = LinkId::MAX;

/// What became of a submitted envelope.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Submitted {
    /// Queued; delivered by the first `deliver_due(now)` with now >= due.
    Queued { due: SimTime },
    /// Lost on its link (counted in the link's stats).
    Lost,
    /// Dropped by a link fault in force at its send time (counted in the link's stats).
    DroppedByFault,
    /// Not on a known link (unknown peer, self, netem, operator <-> follower): counted, dropped.
    Rejected,
}

#[derive(Debug)]
pub struct Relay {
    /// The links' models built so far (netem/src/link_book.rs): on first use.
    links: LinkTable,
    /// The scenario's links, for a relay of a scenario; `None`: exactly the links given.
    book: Option<LinkBook>,
    /// The scenario's link faults (netem/src/faults.rs).
    faults: LinkFaults,
    /// Per destination: what is on its way there, by [`OrderKey`].
    queue: DeliveryQueues,
    /// The physics step when deliveries happen on its grid (virtual time), else `None` (wall time).
    grid: Option<u64>,
    rejected: u64,
    /// Breaks ties between otherwise identical keys (a source reusing a sequence number).
    submissions: u64,
    /// Peers whose liveliness token is gone: nothing is taken from them or delivered to them.
    lost: BTreeSet<PeerId>,
    /// Envelopes dropped because their source or destination was lost.
    to_lost: u64,
    /// Sequence of netem's own envelopes (the loss notices).
    notices: u64,
    /// Messages per fault window (netem/src/fault_tally.rs).
    tally: FaultTally,
}

impl Relay {
    /// A relay of every directed link of the scenario: operator -> UAV, UAV -> operator and every
    /// ordered pair of distinct UAVs, each with `scenario.link_spec(from, to)`. The operator has a
    /// link to every UAV, not only to the first leader: after a hand-over it commands another one.
    /// A link's model is made on its first use (netem/src/link_book.rs), and every distinct
    /// specification is checked here (bounds, trace files), so a bad link fails before the run.
    pub fn new(scenario: &Scenario) -> Result<Self, NetemError> {
        let book = LinkBook::new(scenario)?;
        let mut relay = Relay::from_links([]);
        relay.faults = LinkFaults::new(&scenario.faults, book.pairs(), scenario.seed)?;
        relay.tally = FaultTally::new(&scenario.faults);
        relay.book = Some(book);
        Ok(relay)
    }

    /// A relay over the given links only (each keyed by its own endpoints).
    pub fn from_links(links: impl IntoIterator<Item = LinkModel>) -> Self {
        let mut table = LinkTable::default();
        for l in links {
            table.insert(l);
        }
        Relay {
            links: table,
            book: None,
            faults: LinkFaults::default(),
            queue: DeliveryQueues::default(),
            grid: None,
            rejected: 0,
            submissions: 0,
            lost: BTreeSet::new(),
            to_lost: 0,
            notices: 0,
            tally: FaultTally::default(),
        }
    }

    /// Deliveries on the physics grid of step `step` (virtual time; see the module doc).
    pub fn on_grid(mut self, step: SimTime) -> Self {
        assert!(step > SimTime::ZERO, "the physics step must be positive");
        self.grid = Some(step.as_nanos());
        self
    }

    /// The physics step of the grid, if deliveries are on one.
    pub fn grid(&self) -> Option<SimTime> {
        self.grid.map(SimTime::from_nanos)
    }

    /// The instant at which an envelope sent at `sent` and due at `due` is delivered.
    pub fn delivery_instant(&self, sent: SimTime, due: SimTime) -> SimTime {
        match self.grid {
            Some(h) => SimTime::from_nanos((sent.as_nanos() + h).max(due.as_nanos().div_ceil(h) * h)),
            None => due,
        }
    }

    /// Queues `env` for `dst`; `link` is the id of the link it crosses, `None` for netem's own.
    fn enqueue(&mut self, due: SimTime, dst: PeerId, env: Envelope, link: Option<LinkId>) {
        let at = self.delivery_instant(env.sent_at, due);
        let key = (at.as_nanos(), due.as_nanos(), env.src.order_key(), env.seq, self.submissions);
        self.submissions += 1;
        self.queue.push(key, dst, env, link.unwrap_or(NO_LINK));
    }

    /// The relay with the link faults among `faults` (process faults are left to the driver),
    /// their random streams seeded from `scenario_seed`. Replaces any faults it had.
    pub fn with_faults(mut self, faults: &[Fault], scenario_seed: u64) -> Result<Self, NetemError> {
        self.faults = match &self.book {
            Some(book) => LinkFaults::new(faults, book.pairs(), scenario_seed)?,
            None => LinkFaults::new(faults, self.links(), scenario_seed)?,
        };
        self.tally = FaultTally::new(faults);
        Ok(self)
    }

    /// Appends the link faults' `fault_start` / `fault_end` events at or before `now` that were not
    /// handed out yet (for events.csv, source `netem`). A driver calls it with the run's end time.
    pub fn take_events(&mut self, now: SimTime, out: &mut Vec<PeerEvent>) {
        self.faults.take_events(now, out);
    }

    /// Whether `from -> to` is a link of this relay (built or not).
    pub fn is_link(&self, from: PeerId, to: PeerId) -> bool {
        match &self.book {
            Some(book) => book.is_link(from, to),
            None => self.links.get(from, to).is_some(),
        }
    }

    /// The model of the link `from -> to` if it was built (by a message or the lookahead).
    pub fn link(&self, from: PeerId, to: PeerId) -> Option<&LinkModel> {
        self.links.get(from, to)
    }

    /// The model of the link `from -> to`, built now if it is a link and was not yet.
    pub fn link_mut(&mut self, from: PeerId, to: PeerId) -> Option<&mut LinkModel> {
        self.link_entry(from, to).map(|(_, link)| link)
    }

    /// [`Self::link_mut`], with the link's id in the table.
    fn link_entry(&mut self, from: PeerId, to: PeerId) -> Option<(LinkId, &mut LinkModel)> {
        let book = &mut self.book;
        self.links.get_or_insert_with(from, to, || {
            let book = book.as_mut().filter(|b| b.is_link(from, to))?;
            // Every specification was built once in `Relay::new`: a second build cannot fail.
            Some(book.build(from, to).expect("a link specification checked when the relay was made"))
        })
    }

    /// The directed links (built or not), in (source, destination) order.
    pub fn links(&self) -> Vec<(PeerId, PeerId)> {
        let mut all: Vec<(PeerId, PeerId)> = match &self.book {
            Some(book) => book.pairs().collect(),
            None => self.links.iter().map(|l| (l.from(), l.to())).collect(),
        };
        all.sort_unstable();
        all
    }

    /// Decides the fate of `env` on the link `env.src -> dst` and queues it if it is delivered.
    pub fn submit(&mut self, dst: PeerId, env: Envelope) -> Submitted {
        if self.lost.contains(&env.src) || self.lost.contains(&dst) {
            self.to_lost += 1;
            self.tally.count(env.sent_at, Tally::Sent);
            self.tally.count(env.sent_at, Tally::ToLostPeer);
            return Submitted::Rejected;
        }
        let faults = self.faults.on_send(env.src, dst, env.sent_at, env.seq);
        let Some((id, link)) = self.link_entry(env.src, dst) else {
            self.rejected += 1;
            return Submitted::Rejected;
        };
        let fate = link.fate_under(env.sent_at, env.seq, faults);
        self.tally.count(env.sent_at, Tally::Sent);
        match fate {
            Fate::Lost => {
                self.tally.count(env.sent_at, Tally::Lost);
                Submitted::Lost
            }
            Fate::DroppedByFault => {
                self.tally.count(env.sent_at, Tally::DroppedByFault);
                Submitted::DroppedByFault
            }
            Fate::Delivered { due } => {
                self.enqueue(due, dst, env, Some(id));
                Submitted::Queued { due }
            }
        }
    }

    /// `peer` is gone (its liveliness token disappeared): from now on nothing from or to it is
    /// relayed, what is queued for it is dropped, and every other peer in `notify` gets a
    /// [`Body::PeerLost`] from netem, due at `due` (delivered without impairment: liveliness is
    /// a fact of the session, not a message on an emulated link).
    pub fn lose_peer(&mut self, peer: PeerId, now: SimTime, due: SimTime, run_id: u64, notify: &[PeerId]) {
        if !self.lost.insert(peer) {
            return;
        }
        for env in self.queue.take_all(peer) {
            self.tally.count(env.sent_at, Tally::ToLostPeer);
            self.to_lost += 1;
        }
        let told: Vec<PeerId> = notify.iter().copied().filter(|&d| d != peer && !self.lost.contains(&d)).collect();
        for dst in told {
            let env = Envelope {
                version: PROTOCOL_VERSION,
                run_id,
                src: PeerId::Netem,
                seq: self.notices,
                sent_at: now,
                body: Body::PeerLost(PeerLost { peer }),
            };
            self.notices += 1;
            self.enqueue(due, dst, env, None);
        }
    }

    /// The peers lost so far.
    pub fn lost_peers(&self) -> &BTreeSet<PeerId> {
        &self.lost
    }

    /// Envelopes dropped because their source or destination was lost.
    pub fn dropped_to_lost(&self) -> u64 {
        self.to_lost
    }

    /// What happened to the messages sent in each fault's window, in scenario order.
    pub fn fault_messages(&self) -> Vec<WindowMessages> {
        self.tally.per_fault().to_vec()
    }

    /// Appends to `out` every queued envelope due at or before `now`, in (due, source, sequence,
    /// destination) order, and counts them delivered on their links.
    pub fn deliver_due(&mut self, now: SimTime, out: &mut Vec<(PeerId, Envelope)>) {
        while let Some((dst, env, _)) = self.pop_due(now) {
            out.push((dst, env));
        }
    }

    /// Like [`Self::deliver_due`], with each envelope's due time (the wall-time netem measures
    /// its deliveries against it).
    pub fn deliver_due_timed(&mut self, now: SimTime, out: &mut Vec<(PeerId, Envelope, SimTime)>) {
        while let Some(d) = self.pop_due(now) {
            out.push(d);
        }
    }

    fn pop_due(&mut self, now: SimTime) -> Option<(PeerId, Envelope, SimTime)> {
        // The destination whose next delivery comes first, of those due by `now`.
        let dst = self.queue.first_due(now.as_nanos())?;
        self.pop_due_for(dst, now)
    }

    /// The next envelope for `dst` delivered at or before `until`, with its due time, counted as
    /// delivered on its link.
    pub fn pop_due_for(&mut self, dst: PeerId, until: SimTime) -> Option<(PeerId, Envelope, SimTime)> {
        let (key, env, link): (OrderKey, Envelope, LinkId) = self.queue.pop_until(dst, until.as_nanos())?;
        let delay = SimTime::from_nanos(key.1 - env.sent_at.as_nanos());
        // netem's own notices cross no link.
        if link != NO_LINK {
            self.links.by_id_mut(link).record_delivery(env.seq, delay);
        }
        Some((dst, env, SimTime::from_nanos(key.1)))
    }

    /// The earliest delivery instant in the queue: a conductor may skip idle time up to it.
    pub fn next_due(&self) -> Option<SimTime> {
        self.queue.first_at_any().map(SimTime::from_nanos)
    }

    /// The earliest delivery instant of what is on its way to `dst`.
    pub fn next_due_for(&self, dst: PeerId) -> Option<SimTime> {
        self.queue.first_at(dst).map(SimTime::from_nanos)
    }

    /// The earliest delivery instant of a control message ([`Body::is_control`]) on its way to `dst`.
    pub fn next_control_due_for(&self, dst: PeerId) -> Option<SimTime> {
        self.queue.first_control_at(dst).map(SimTime::from_nanos)
    }

    /// Envelopes queued and not yet delivered.
    pub fn in_flight(&self) -> usize {
        self.queue.len()
    }

    /// Envelopes submitted to a destination that is not on a known link from their source.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The account of every link a message was sent on, in (source, destination) order. A
    /// link that carried nothing has nothing to say, and whether its model was built (the
    /// lookahead builds the links it asks) depends on the windows, which change nothing else.
    pub fn stats(&self) -> Vec<(PeerId, PeerId, LinkStats)> {
        self.links.iter().filter(|l| l.sent() > 0).map(|l| (l.from(), l.to(), l.stats())).collect()
    }
}
