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
//! Faults only delay or drop messages (spikes add delay, outages and bursts drop), so ignoring
//! them keeps the bound conservative; peers no longer in the run send nothing.

use crate::Relay;
use crate::delay::DrawCache;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use teleswarm_proto::{PeerId, SimTime};

/// One peer as the lookahead sees it.
#[derive(Clone, Copy, Debug)]
pub struct Sender {
    pub peer: PeerId,
    /// The earliest instant it may send without new input, at or after its own instant.
    pub next_send: SimTime,
}

/// The per-link draw caches of the arrival functions, by source then destination
/// ([`PeerId::order_key`]), grown as links are first asked.
#[derive(Debug, Default)]
pub struct Lookahead {
    caches: Vec<Vec<DrawCache>>,
}

impl Lookahead {
    /// H_p for every sender, in the order given, each at most `cap`: the earliest delivery
    /// instant at p of a message that is not in `relay` yet. `relay` must be on a grid.
    ///
    /// Each settled sender walks its own links once, so a round costs one arrival per link
    /// between live peers, and no map search per pair.
    pub fn bounds(&mut self, relay: &Relay, senders: &[Sender], cap: SimTime) -> Vec<SimTime> {
        let h = relay.grid().expect("the lookahead needs a relay on the physics grid");
        let n = senders.len();
        // E_p starts at min(S_p, the first delivery queued for p): p may answer a delivery.
        let mut earliest: Vec<SimTime> = senders
            .iter()
            .map(|s| relay.next_due_for(s.peer).map_or(s.next_send, |d| d.min(s.next_send)).min(cap))
            .collect();
        let slot = SenderSlots::new(senders);
        let mut bound = vec![cap; n];
        let mut settled = vec![false; n];
        // Dijkstra with lazy deletion: an entry whose E has since improved is skipped.
        let mut heap: BinaryHeap<Reverse<(SimTime, usize)>> = (0..n).map(|i| Reverse((earliest[i], i))).collect();
        while let Some(Reverse((e, q))) = heap.pop() {
            if settled[q] || e != earliest[q] {
                continue;
            }
            settled[q] = true;
            let from = senders[q].peer;
            for link in relay.links_from(from) {
                let Some(r) = slot.of(link.to()).filter(|&r| r != q) else { continue };
                // Only what improves the receiver's bound (or, unsettled, its E) is worth asking.
                let limit = if settled[r] { bound[r] } else { bound[r].max(earliest[r]) };
                let cache = self.cache(from, link.to());
                let arrival = link.delay_model().earliest_delivery(earliest[q], h, limit, cache);
                bound[r] = bound[r].min(arrival);
                if !settled[r] && arrival < earliest[r] {
                    earliest[r] = arrival;
                    heap.push(Reverse((arrival, r)));
                }
            }
        }
        bound
    }

    fn cache(&mut self, from: PeerId, to: PeerId) -> &mut DrawCache {
        let (f, t) = (from.order_key() as usize, to.order_key() as usize);
        if self.caches.len() <= f {
            self.caches.resize_with(f + 1, Vec::new);
        }
        let row = &mut self.caches[f];
        if row.len() <= t {
            row.resize_with(t + 1, DrawCache::default);
        }
        &mut row[t]
    }
}

/// Which sender a peer is, by [`PeerId::order_key`] (netem itself sends nothing here).
struct SenderSlots(Vec<Option<usize>>);

impl SenderSlots {
    fn new(senders: &[Sender]) -> Self {
        let key = |p: PeerId| (p != PeerId::Netem).then(|| p.order_key() as usize);
        let len = senders.iter().filter_map(|s| key(s.peer)).max().map_or(0, |k| k + 1);
        let mut slots = vec![None; len];
        for (i, s) in senders.iter().enumerate() {
            if let Some(k) = key(s.peer) {
                slots[k] = Some(i);
            }
        }
        SenderSlots(slots)
    }

    fn of(&self, peer: PeerId) -> Option<usize> {
        (peer != PeerId::Netem).then(|| self.0.get(peer.order_key() as usize).copied().flatten()).flatten()
    }
}
