//! The lookahead of conservative synchronization: how far each peer may step before something
//! not yet sent could reach it.
//!
//! Every peer p is at its own instant a_p (it has stepped every instant before it). It may send
//! at its next spontaneous send instant S_p (what [`teleswarm_proto::Peer::next_send`] says), or
//! at any instant something is delivered to it, since a peer may answer at once. The earliest
//! instant at which p can send, E_p, is therefore the least of S_p, the first delivery already
//! on its way to p, and the earliest delivery at p of what any other peer q may send from E_q on.
//! The latter is a link's arrival function arr_qp(t) = min over sends t' >= t of their delivery
//! instant ([`crate::DelayModel::earliest_delivery`]), non-decreasing in t and at least t + h, so
//! the E_p are shortest-path distances and Dijkstra's algorithm computes them, settling peers in
//! increasing E. The bound of p, the earliest delivery at p of a message not sent yet, is
//! H_p = min over q != p of arr_qp(E_q): p may step every instant before H_p (the conductor hands
//! it the deliveries already queued before then).
//!
//! # Declared destinations
//!
//! A peer that declares its destinations D_p ([`teleswarm_proto::Peer::destinations`]) sends to
//! no other peer until a control message ([`teleswarm_proto::Body::is_control`]) is delivered to
//! it; from then on, until it declares again, it may send to anyone. It also declares K_p, the
//! earliest instant it may send a control message unprompted
//! ([`teleswarm_proto::Peer::next_control_send`]). So three instants per peer, each the least
//! over what could cause it:
//!
//! - W_p, the earliest delivery at p of a control message: the first one queued, arr_qp(K_q) for
//!   every q with p in D_q, and what a widened q may send anywhere;
//! - K_p <= W_p, the earliest control send: its own K_p, and W_p (it may answer one at once);
//! - E_p <= K_p, the earliest send of anything: S_p, the first delivery queued, arr_qp(E_q) for
//!   q with p in D_q, and what a widened q may send anywhere;
//!
//! and H_p = min(arr_qp(E_q) over q with p in D_q, what a widened q may send to p). What a
//! widened q sends to a peer it did not declare arrives at arr_qp(W_q) >= W_q + h; the lookahead
//! takes W_q + h, the same for every peer, so that a widening costs one walk over the peers and
//! no arrival per pair (a W is the arrival of a negotiation message, rare and usually far ahead).
//! Only the two least W of declaring peers can lower anything that way (the least one's own
//! peer excepted), so only they walk. The instants are again shortest-path distances, over 3N
//! nodes, and one Dijkstra settles them all, walking from each E and K node the declared links.
//! A peer that declares nothing declares every peer, and K = its next send: the walk is then
//! the dense one of old.
//!
//! Faults only delay or drop messages (spikes add delay, outages and bursts drop), so ignoring
//! them keeps the bound conservative; peers no longer in the run send nothing.

use crate::Relay;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use teleswarm_proto::{Destinations, PeerId, SimTime};

/// One peer as the lookahead sees it.
#[derive(Clone, Copy, Debug)]
pub struct Sender<'a> {
    pub peer: PeerId,
    /// The earliest instant it may send without new input, at or after its own instant.
    pub next_send: SimTime,
    /// The earliest instant it may send a control message unprompted, at or after its instant.
    pub next_control: SimTime,
    /// The peers it may send to until a control message reaches it.
    pub destinations: &'a Destinations,
}

/// The lookahead's working memory, kept from round to round so that a round allocates nothing.
/// (The arrival functions' draws are the links' own: [`crate::LinkModel::earliest_delivery`].)
#[derive(Debug, Default)]
pub struct Lookahead {
    search: Search,
    slots: SenderSlots,
}

/// The three instants of a peer (module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Layer {
    /// E: any send.
    Any = 0,
    /// K: a control send.
    Control = 1,
    /// W: a control delivery (from then on, sends to anyone).
    Widened = 2,
}

const LAYERS: [Layer; 3] = [Layer::Any, Layer::Control, Layer::Widened];

/// The Dijkstra's state over the 3N nodes.
#[derive(Debug, Default)]
struct Search {
    /// `at[3 q + layer]`: the node's instant so far.
    at: Vec<SimTime>,
    settled: Vec<bool>,
    bound: Vec<SimTime>,
    heap: BinaryHeap<Reverse<(SimTime, usize)>>,
}

impl Search {
    /// Every node at `cap`, nothing settled, for `n` senders.
    fn reset(&mut self, n: usize, cap: SimTime) {
        self.at.clear();
        self.at.resize(3 * n, cap);
        self.settled.clear();
        self.settled.resize(3 * n, false);
        self.bound.clear();
        self.bound.resize(n, cap);
        self.heap.clear();
    }

    /// Lowers node (q, l) and the layers it implies below it (a control delivery is a control
    /// send opportunity and a send opportunity).
    fn lower(&mut self, q: usize, top: Layer, t: SimTime) {
        for l in LAYERS.into_iter().filter(|&l| l <= top) {
            let i = 3 * q + l as usize;
            if !self.settled[i] && t < self.at[i] {
                self.at[i] = t;
                self.heap.push(Reverse((t, i)));
            }
        }
    }

    /// The instant past which an arrival at r from layer `l` can lower nothing.
    fn limit(&self, r: usize, l: Layer) -> SimTime {
        let mut limit = if l == Layer::Control { SimTime::ZERO } else { self.bound[r] };
        let top = if l == Layer::Any { Layer::Any } else { Layer::Widened };
        for m in LAYERS.into_iter().filter(|&m| m <= top) {
            let i = 3 * r + m as usize;
            if !self.settled[i] {
                limit = limit.max(self.at[i]);
            }
        }
        limit
    }
}

impl Lookahead {
    /// H_p for every sender, in the order given, each at most `cap`: the earliest delivery
    /// instant at p of a message that is not in `relay` yet. `relay` must be on a grid. Links are
    /// built as they are first asked.
    pub fn bounds(&mut self, relay: &mut Relay, senders: &[Sender<'_>], cap: SimTime) -> Vec<SimTime> {
        let h = relay.grid().expect("the lookahead needs a relay on the physics grid");
        let n = senders.len();
        self.slots.fill(senders);
        let (s, slot) = (&mut self.search, &self.slots);
        s.reset(n, cap);
        for (q, x) in senders.iter().enumerate() {
            let queued = |d: Option<SimTime>| d.unwrap_or(cap).min(cap);
            s.lower(q, Layer::Widened, queued(relay.next_control_due_for(x.peer)));
            s.lower(q, Layer::Control, x.next_control.min(cap));
            s.lower(q, Layer::Any, queued(relay.next_due_for(x.peer)).min(x.next_send).min(cap));
        }
        // At least every bound: once t + h reaches it, no arrival can lower a bound.
        let mut latest_bound = cap;
        let mut widenings = 0;
        while let Some(Reverse((t, i))) = s.heap.pop() {
            if s.settled[i] || t != s.at[i] {
                continue;
            }
            s.settled[i] = true;
            let (q, layer) = (i / 3, LAYERS[i % 3]);
            if t + h >= latest_bound {
                latest_bound = s.bound.iter().copied().max().unwrap_or(cap);
            }
            if t >= cap || t + h >= latest_bound {
                break;
            }
            let declared: &[PeerId] = match senders[q].destinations {
                Destinations::Only(d) => d,
                Destinations::Any => &[],
            };
            let every = matches!(senders[q].destinations, Destinations::Any);
            if layer == Layer::Widened {
                // A peer that declared every peer has walked all its links from K <= W already.
                if !every && widenings < 2 {
                    widenings += 1;
                    for r in (0..n).filter(|&r| r != q) {
                        s.bound[r] = s.bound[r].min(t + h);
                        s.lower(r, Layer::Widened, t + h);
                    }
                }
                continue;
            }
            let from = senders[q].peer;
            let count = if every { n } else { declared.len() };
            // k is a destination's index itself when every peer is one, else a declared one's.
            #[allow(clippy::needless_range_loop)]
            for k in 0..count {
                let Some(r) = (if every { Some(k) } else { slot.of(declared[k]) }) else { continue };
                if r == q {
                    continue;
                }
                let limit = s.limit(r, layer).min(latest_bound);
                if t + h >= limit {
                    continue;
                }
                let to = senders[r].peer;
                let Some(link) = relay.link_mut(from, to) else { continue };
                let arrival = link.earliest_delivery(t, h, limit);
                if layer == Layer::Any {
                    s.bound[r] = s.bound[r].min(arrival);
                    s.lower(r, Layer::Any, arrival);
                } else {
                    s.lower(r, Layer::Widened, arrival);
                }
            }
        }
        s.bound.clone()
    }
}

/// Which sender a peer is, by [`PeerId::order_key`] (netem itself sends nothing here).
#[derive(Debug, Default)]
struct SenderSlots(Vec<Option<usize>>);

impl SenderSlots {
    fn fill(&mut self, senders: &[Sender<'_>]) {
        let key = |p: PeerId| (p != PeerId::Netem).then(|| p.order_key() as usize);
        let len = senders.iter().filter_map(|s| key(s.peer)).max().map_or(0, |k| k + 1);
        self.0.clear();
        self.0.resize(len, None);
        for (i, s) in senders.iter().enumerate() {
            if let Some(k) = key(s.peer) {
                self.0[k] = Some(i);
            }
        }
    }

    fn of(&self, peer: PeerId) -> Option<usize> {
        (peer != PeerId::Netem).then(|| self.0.get(peer.order_key() as usize).copied().flatten()).flatten()
    }
}
