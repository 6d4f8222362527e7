//! What is on its way to each peer, in delivery order: one heap per destination over small
//! (key, slot) pairs, the envelopes themselves in a slab. A heap of whole envelopes moved every
//! envelope several times per push and pop; a relay of 200 UAVs queues about 100 000 of them.

use crate::link_table::LinkId;
use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap};
use teleswarm_proto::{Envelope, PeerId};

/// (delivery instant ns, due ns, source order key, sequence, destination order key, submission
/// index). Off the physics grid the delivery instant is the due time.
pub(crate) type OrderKey = (u64, u64, u32, u64, u32, u64);

#[derive(Debug, Default)]
struct ForOne {
    heap: BinaryHeap<Reverse<(OrderKey, u32)>>,
    /// The keys of the control messages among them ([`teleswarm_proto::Body::is_control`]).
    control: BTreeSet<OrderKey>,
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

impl DeliveryQueues {
    pub(crate) fn push(&mut self, key: OrderKey, dst: PeerId, env: Envelope, link: LinkId) {
        let i = index(dst);
        if self.by_dst.len() <= i {
            self.by_dst.resize_with(i + 1, ForOne::default);
        }
        let q = &mut self.by_dst[i];
        if env.body.is_control() {
            q.control.insert(key);
        }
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
        q.heap.push(Reverse((key, slot)));
        self.len += 1;
    }

    fn of(&self, dst: PeerId) -> Option<&ForOne> {
        self.by_dst.get(index(dst))
    }

    /// The key of the next envelope for `dst`.
    pub(crate) fn peek(&self, dst: PeerId) -> Option<OrderKey> {
        self.of(dst)?.heap.peek().map(|Reverse((k, _))| *k)
    }

    /// The key of the next control message for `dst`.
    pub(crate) fn first_control(&self, dst: PeerId) -> Option<OrderKey> {
        self.of(dst)?.control.first().copied()
    }

    /// The next envelope for `dst`, with its link's id, if its delivery instant is at or before
    /// `until_ns`.
    pub(crate) fn pop_until(&mut self, dst: PeerId, until_ns: u64) -> Option<(OrderKey, Envelope, LinkId)> {
        let q = self.by_dst.get_mut(index(dst))?;
        if q.heap.peek().is_none_or(|Reverse((k, _))| k.0 > until_ns) {
            return None;
        }
        let Reverse((key, slot)) = q.heap.pop().expect("peeked");
        let (env, link) = self.slab[slot as usize].take().expect("a queued slot holds its envelope");
        self.free.push(slot);
        if env.body.is_control() {
            q.control.remove(&key);
        }
        self.len -= 1;
        Some((key, env, link))
    }

    /// Everything queued for `dst`, taken out.
    pub(crate) fn take_all(&mut self, dst: PeerId) -> Vec<Envelope> {
        let Some(q) = self.by_dst.get_mut(index(dst)) else { return Vec::new() };
        let q = std::mem::take(q);
        let mut out = Vec::with_capacity(q.heap.len());
        for Reverse((_, slot)) in q.heap {
            out.push(self.slab[slot as usize].take().expect("a queued slot holds its envelope").0);
            self.free.push(slot);
        }
        self.len -= out.len();
        out
    }

    /// The destination whose next delivery comes first, with its key.
    pub(crate) fn first(&self) -> Option<(OrderKey, PeerId)> {
        let dst = |i: usize| if i == 0 { PeerId::Operator } else { PeerId::Uav((i - 1) as u16) };
        self.by_dst.iter().enumerate().filter_map(|(i, q)| q.heap.peek().map(|Reverse((k, _))| (*k, dst(i)))).min()
    }

    pub(crate) fn len(&self) -> usize {
        self.len
    }
}
