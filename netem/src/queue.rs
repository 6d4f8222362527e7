//! What is on its way to each peer, in delivery order, the envelopes themselves in a slab.
//!
//! A conductor takes a peer's deliveries a window at a time: every envelope delivered at or
//! before the window's last instant, in order, and about as many as are queued for the peer. So
//! each destination keeps its envelopes' keys in two lists instead of a heap: `rest`, in no
//! order, where a push appends, and `ready`, sorted, which holds the least keys. When `ready` is
//! empty, a pop moves every key of `rest` delivered by its instant into `ready` and sorts them:
//! one pass and one sort of mostly ordered keys per window, where a heap sifted every key on the
//! way in and out. A key below the greatest of `ready` (a message sent to a window being taken
//! one by one, as the wall-time netem does) is inserted in its place, so every key in `ready`
//! stays below every key in `rest`, and `ready`'s least is the least of all.

use crate::link_table::LinkId;
use teleswarm_proto::{Envelope, PeerId};

/// (delivery instant ns, due ns, source order key, sequence, submission index): the order of
/// one destination's deliveries. Off the physics grid the delivery instant is the due time.
pub(crate) type OrderKey = (u64, u64, u32, u64, u64);

#[derive(Clone, Copy, Debug)]
struct Entry {
    key: OrderKey,
    slot: u32,
    /// A control message ([`teleswarm_proto::Body::is_control`]).
    control: bool,
}

#[derive(Debug, Default)]
struct ForOne {
    /// The least keys, greatest first (popped from the end).
    ready: Vec<Entry>,
    /// The others, each above every key of `ready`, in no order.
    rest: Vec<Entry>,
    /// The least delivery instant in `rest` (`u64::MAX` when it is empty).
    rest_first: u64,
    controls: usize,
}

impl ForOne {
    fn push(&mut self, e: Entry) {
        self.controls += e.control as usize;
        if self.ready.first().is_some_and(|greatest| e.key < greatest.key) {
            let at = self.ready.partition_point(|r| r.key > e.key);
            self.ready.insert(at, e);
        } else {
            self.rest_first = self.rest_first.min(e.key.0);
            self.rest.push(e);
        }
    }

    /// The least delivery instant queued.
    fn first_at(&self) -> Option<u64> {
        match self.ready.last() {
            Some(e) => Some(e.key.0),
            None => (!self.rest.is_empty()).then_some(self.rest_first),
        }
    }

    /// Moves every key of `rest` delivered at or before `until_ns` into `ready`, sorted.
    fn refill(&mut self, until_ns: u64) {
        debug_assert!(self.ready.is_empty());
        if self.rest_first > until_ns {
            return;
        }
        let mut first = u64::MAX;
        let mut i = 0;
        while i < self.rest.len() {
            if self.rest[i].key.0 <= until_ns {
                self.ready.push(self.rest.swap_remove(i));
            } else {
                first = first.min(self.rest[i].key.0);
                i += 1;
            }
        }
        self.rest_first = first;
        // Keys are unique (the submission index), so the order is the same however it is sorted.
        self.ready.sort_unstable_by_key(|e| std::cmp::Reverse(e.key));
    }

    fn pop_until(&mut self, until_ns: u64) -> Option<Entry> {
        if self.ready.is_empty() {
            self.refill(until_ns);
        }
        let e = self.ready.pop_if(|e| e.key.0 <= until_ns)?;
        self.controls -= e.control as usize;
        Some(e)
    }
}

/// Queued envelopes by destination ([`PeerId::order_key`]; netem is never a destination).
#[derive(Debug, Default)]
pub(crate) struct DeliveryQueues {
    by_dst: Vec<ForOne>,
    /// Each envelope with the id of the link it crosses (any value for netem's own notices).
    slab: Vec<Option<(Envelope, LinkId)>>,
    free: Vec<u32>,
    len: usize,
}

fn index(dst: PeerId) -> usize {
    debug_assert!(dst != PeerId::Netem, "nothing is delivered to netem");
    dst.order_key() as usize
}

/// The destination of index `i` (the inverse of [`index`]).
fn peer_at(i: usize) -> PeerId {
    if i == 0 { PeerId::Operator } else { PeerId::Uav((i - 1) as u16) }
}

impl DeliveryQueues {
    pub(crate) fn push(&mut self, key: OrderKey, dst: PeerId, env: Envelope, link: LinkId) {
        let i = index(dst);
        if self.by_dst.len() <= i {
            self.by_dst.resize_with(i + 1, || ForOne { rest_first: u64::MAX, ..ForOne::default() });
        }
        let control = env.body.is_control();
        let slot = match self.free.pop() {
            Some(s) => {
                self.slab[s as usize] = Some((env, link));
                s
            }
            None => {
                self.slab.push(Some((env, link)));
                (self.slab.len() - 1) as u32
            }
        };
        self.by_dst[i].push(Entry { key, slot, control });
        self.len += 1;
    }

    fn of(&self, dst: PeerId) -> Option<&ForOne> {
        self.by_dst.get(index(dst))
    }

    /// The delivery instant of the next envelope for `dst`.
    pub(crate) fn first_at(&self, dst: PeerId) -> Option<u64> {
        self.of(dst)?.first_at()
    }

    /// The delivery instant of the next control message for `dst`.
    pub(crate) fn first_control_at(&self, dst: PeerId) -> Option<u64> {
        let q = self.of(dst).filter(|q| q.controls > 0)?;
        q.ready.iter().chain(&q.rest).filter(|e| e.control).map(|e| e.key.0).min()
    }

    /// The next envelope for `dst`, with its key and its link's id, if its delivery instant is
    /// at or before `until_ns`.
    pub(crate) fn pop_until(&mut self, dst: PeerId, until_ns: u64) -> Option<(OrderKey, Envelope, LinkId)> {
        let e = self.by_dst.get_mut(index(dst))?.pop_until(until_ns)?;
        let (env, link) = self.slab[e.slot as usize].take().expect("a queued slot holds its envelope");
        self.free.push(e.slot);
        self.len -= 1;
        Some((e.key, env, link))
    }

    /// Everything queued for `dst`, taken out.
    pub(crate) fn take_all(&mut self, dst: PeerId) -> Vec<Envelope> {
        let Some(q) = self.by_dst.get_mut(index(dst)) else { return Vec::new() };
        let q = std::mem::replace(q, ForOne { rest_first: u64::MAX, ..ForOne::default() });
        let mut out = Vec::with_capacity(q.ready.len() + q.rest.len());
        for e in q.ready.into_iter().chain(q.rest) {
            out.push(self.slab[e.slot as usize].take().expect("a queued slot holds its envelope").0);
            self.free.push(e.slot);
        }
        self.len -= out.len();
        out
    }

    /// The least delivery instant queued for anyone.
    pub(crate) fn first_at_any(&self) -> Option<u64> {
        self.by_dst.iter().filter_map(ForOne::first_at).min()
    }

    /// The destination of the next delivery at or before `until_ns` of all, in (delivery instant,
    /// due, source, sequence, destination, submission) order.
    pub(crate) fn first_due(&mut self, until_ns: u64) -> Option<PeerId> {
        let mut best: Option<(OrderKey, usize)> = None;
        for (i, q) in self.by_dst.iter_mut().enumerate() {
            if q.ready.is_empty() {
                q.refill(until_ns);
            }
            // The least of `ready` is the least of all this destination's keys.
            let Some(&Entry { key: k, .. }) = q.ready.last().filter(|e| e.key.0 <= until_ns) else { continue };
            let order = |k: OrderKey, i: usize| (k.0, k.1, k.2, k.3, i, k.4);
            if best.is_none_or(|(b, j)| order(k, i) < order(b, j)) {
                best = Some((k, i));
            }
        }
        best.map(|(_, i)| peer_at(i))
    }

    pub(crate) fn len(&self) -> usize {
        self.len
    }
}

#[cfg(test)]
mod tests {
    //! The queues against a brute-force oracle: a flat list searched for its least key at every
    //! question.
    use super::*;
    use proptest::prelude::*;
    use teleswarm_proto::{Body, PROTOCOL_VERSION, PeerLost, SimTime, UavState};

    #[derive(Clone, Debug)]
    enum Op {
        /// (destination index, delivery instant, due - instant, source, control)
        Push(usize, u64, u64, u32, bool),
        PopFor(usize, u64),
        PopAny(u64),
        TakeAll(usize),
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            4 => (0..4usize, 0..40u64, 0..3u64, 0..3u32, proptest::bool::weighted(0.2)).prop_map(|(d, at, due, src, c)| Op::Push(d, at, due, src, c)),
            3 => (0..4usize, 0..45u64).prop_map(|(d, u)| Op::PopFor(d, u)),
            1 => (0..45u64).prop_map(Op::PopAny),
            1 => (0..4usize).prop_map(Op::TakeAll),
        ]
    }

    fn envelope(seq: u64, control: bool) -> Envelope {
        let body = if control {
            Body::PeerLost(PeerLost { peer: PeerId::Uav(9) })
        } else {
            Body::UavState(UavState {
                id: 1,
                position_m: [0.0; 3],
                velocity_m_s: [0.0; 3],
                reference_velocity_m_s: [0.0; 3],
                yaw_rad: 0.0,
            })
        };
        Envelope { version: PROTOCOL_VERSION, run_id: 1, src: PeerId::Operator, seq, sent_at: SimTime::ZERO, body }
    }

    /// (destination index, key, control)
    type Oracle = Vec<(usize, OrderKey, bool)>;

    fn least(o: &Oracle, mut keep: impl FnMut(&(usize, OrderKey, bool)) -> bool) -> Option<usize> {
        let order = |&(d, k, _): &(usize, OrderKey, bool)| (k.0, k.1, k.2, k.3, d, k.4);
        (0..o.len()).filter(|&i| keep(&o[i])).min_by_key(|&i| order(&o[i]))
    }

    fn check_firsts(q: &DeliveryQueues, o: &Oracle) -> Result<(), TestCaseError> {
        for d in 0..4 {
            let first = least(o, |e| e.0 == d).map(|i| o[i].1.0);
            prop_assert_eq!(q.first_at(peer_at(d)), first);
            let control = least(o, |e| e.0 == d && e.2).map(|i| o[i].1.0);
            prop_assert_eq!(q.first_control_at(peer_at(d)), control);
        }
        prop_assert_eq!(q.first_at_any(), least(o, |_| true).map(|i| o[i].1.0));
        prop_assert_eq!(q.len(), o.len());
        Ok(())
    }

    proptest! {
        #[test]
        fn every_answer_is_the_brute_force_one(ops in proptest::collection::vec(op(), 1..300)) {
            let (mut q, mut o) = (DeliveryQueues::default(), Oracle::new());
            for (n, op) in ops.into_iter().enumerate() {
                match op {
                    Op::Push(d, at, due, src, control) => {
                        // Sequence numbers repeat across sources; the submission index `n` breaks ties.
                        let key = (at, at + due, src, (n % 5) as u64, n as u64);
                        q.push(key, peer_at(d), envelope(n as u64, control), n as LinkId);
                        o.push((d, key, control));
                    }
                    Op::PopFor(d, until) => {
                        let want = least(&o, |e| e.0 == d && e.1.0 <= until).map(|i| o.swap_remove(i));
                        let got = q.pop_until(peer_at(d), until);
                        prop_assert_eq!(got.as_ref().map(|g| (g.0, g.1.seq, g.2)), want.map(|w| (w.1, w.1.4, w.1.4 as LinkId)));
                        if let Some((_, env, _)) = got {
                            prop_assert_eq!(env.body.is_control(), want.unwrap().2);
                        }
                    }
                    Op::PopAny(until) => {
                        let want = least(&o, |e| e.1.0 <= until);
                        let got = q.first_due(until);
                        prop_assert_eq!(got, want.map(|i| peer_at(o[i].0)));
                        if let Some(i) = want {
                            let (d, key, _) = o.swap_remove(i);
                            prop_assert_eq!(q.pop_until(peer_at(d), until).map(|g| g.0), Some(key));
                        }
                    }
                    Op::TakeAll(d) => {
                        let mut got: Vec<u64> = q.take_all(peer_at(d)).iter().map(|e| e.seq).collect();
                        let mut want: Vec<u64> = o.iter().filter(|e| e.0 == d).map(|e| e.1.4).collect();
                        o.retain(|e| e.0 != d);
                        got.sort_unstable();
                        want.sort_unstable();
                        prop_assert_eq!(got, want);
                    }
                }
                check_firsts(&q, &o)?;
            }
        }
    }
}
