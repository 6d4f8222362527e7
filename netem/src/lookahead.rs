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
use std::collections::BTreeMap;
use teleswarm_proto::{PeerId, SimTime};

/// One peer as the lookahead sees it.
#[derive(Clone, Copy, Debug)]
pub struct Sender {
    pub peer: PeerId,
    /// The earliest instant it may send without new input, at or after its own instant.
    pub next_send: SimTime,
}

/// The per-link draw caches of the arrival functions.
#[derive(Debug, Default)]
pub struct Lookahead {
    caches: BTreeMap<(PeerId, PeerId), DrawCache>,
}

impl Lookahead {
    /// H_p for every sender, in the order given, each at most `cap`: the earliest delivery
    /// instant at p of a message that is not in `relay` yet. `relay` must be on a grid.
    pub fn bounds(&mut self, relay: &Relay, senders: &[Sender], cap: SimTime) -> Vec<SimTime> {
        let h = relay.grid().expect("the lookahead needs a relay on the physics grid");
        let n = senders.len();
        // E_p starts at min(S_p, the first delivery queued for p): p may answer a delivery.
        let mut earliest: Vec<SimTime> = senders
            .iter()
            .map(|s| relay.next_due_for(s.peer).map_or(s.next_send, |d| d.min(s.next_send)).min(cap))
            .collect();
        let mut bound = vec![cap; n];
        let mut settled = vec![false; n];
        for _ in 0..n {
            let Some(q) = (0..n).filter(|&i| !settled[i]).min_by_key(|&i| (earliest[i], i)) else { break };
            settled[q] = true;
            let from = senders[q].peer;
            for r in (0..n).filter(|&r| r != q) {
                let to = senders[r].peer;
                let Some(link) = relay.link(from, to) else { continue };
                // Only what improves the receiver's bound (or, unsettled, its E) is worth asking.
                let limit = if settled[r] { bound[r] } else { bound[r].max(earliest[r]) };
                let cache = self.caches.entry((from, to)).or_default();
                let arrival = link.delay_model().earliest_delivery(earliest[q], h, limit, cache);
                bound[r] = bound[r].min(arrival);
                if !settled[r] {
                    earliest[r] = earliest[r].min(arrival);
                }
            }
        }
        bound
    }
}
