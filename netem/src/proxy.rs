//! Netem's proxies for the topology negotiation (DESIGN.md, "The network path": `net/<src>/<dst>`).
//!
//! A peer sends a negotiation request (a prepare, a commit) as a query on `net/<src>/<dst>`. Netem
//! submits the request's envelope to the link model src -> dst like any other message and keeps
//! the query open. At the delivery instant it forwards the request as a query to
//! `ctl/<dst>/topology`; the receiver's reply (a vote) is submitted to the link dst -> src, and at
//! its delivery instant it becomes the reply to the sender's query. A request or a reply that the
//! link loses, or that a fault drops, ends the sender's query without a reply: the emulated links
//! apply to the negotiation exactly as to the state streams, and the relay decides the same fates
//! in the same order as when the negotiation travelled on `tx`.
//!
//! [`Proxies`] is the bookkeeping, generic over the query handle: the conductor (virtual time) and
//! the wall-time relay hold Zenoh queries and do the Zenoh calls; the in-process driver holds `()`
//! and runs the same bookkeeping, so both report the same [`QueryCounts`].
//!
//! This file is sans-IO: the Zenoh side (declaring the proxies, checking a request, forwarding
//! it) is teleswarm-netem-peer's `zenoh_proxy.rs`, which holds `Box<zenoh::query::Query>` as the handle.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use teleswarm_proto::PeerId;

/// A message by its source and sequence number, as the relay and the ticks name it.
pub type MessageKey = (PeerId, u64);

/// How a message came to netem, so that it leaves the same way; `Q` is the sender's open query.
pub enum Route<Q> {
    /// Published on `tx/<src>/<dst>`; delivered on `rx/<dst>`.
    Publish,
    /// A request, with the sender's open query on `net/<src>/<dst>`.
    Request(Q),
    /// The reply to the request `answers`, brought back by the query netem forwarded.
    Reply { answers: MessageKey },
}

/// What to do with a message at its delivery instant.
pub enum Delivery<Q> {
    /// Publish it on `rx/<dst>`.
    Publish,
    /// Forward the request to `ctl/<dst>/topology` (teleswarm-netem-peer's `zenoh_proxy::forward`).
    Forward,
    /// Reply it on the sender's query of the request it answers.
    Reply(Q),
}

/// What the proxies carried in a run (`summary.json` `negotiation_queries`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct QueryCounts {
    /// Requests received on `net/<src>/<dst>` and submitted to their link.
    pub requests: u64,
    /// Requests delivered: forwarded to `ctl/<dst>/topology`.
    pub forwarded: u64,
    /// Replies delivered on the sender's query.
    pub replied: u64,
    /// Forwarded requests their receiver did not answer (every commit; a prepare of a member
    /// that was no longer listening to the sender).
    pub unanswered: u64,
    /// Requests and replies the link lost or a fault dropped, or to a peer no longer in the run.
    pub dropped: u64,
}

/// Ordered maps, not hash maps: the conductor asks [`Proxies::deliver`] for every delivery, and
/// the maps are empty but for the few negotiation messages on their way, so a lookup that finds
/// an empty tree at once beats hashing the key.
pub struct Proxies<Q> {
    /// Requests on their link: the sender's open query.
    in_flight: BTreeMap<MessageKey, Q>,
    /// Requests forwarded to their receiver: the sender's query, waiting for the reply.
    forwarded: BTreeMap<MessageKey, Q>,
    /// Replies on their link: the request each answers.
    replies: BTreeMap<MessageKey, MessageKey>,
    counts: QueryCounts,
}

impl<Q> Default for Proxies<Q> {
    fn default() -> Self {
        Proxies {
            in_flight: BTreeMap::new(),
            forwarded: BTreeMap::new(),
            replies: BTreeMap::new(),
            counts: QueryCounts::default(),
        }
    }
}

impl<Q> Proxies<Q> {
    /// Keeps what `route` needs until the message `key` is delivered or dropped.
    pub fn hold(&mut self, key: MessageKey, route: Route<Q>) {
        match route {
            Route::Publish => {}
            Route::Request(query) => {
                self.counts.requests += 1;
                self.in_flight.insert(key, query);
            }
            Route::Reply { answers } => {
                self.replies.insert(key, answers);
            }
        }
    }

    /// The link lost `key`, a fault dropped it, or its receiver is gone: the sender's query ends
    /// without a reply.
    pub fn drop_undelivered(&mut self, key: MessageKey) {
        let request = self.in_flight.remove(&key).is_some();
        let reply = self.replies.remove(&key).inspect(|r| drop(self.forwarded.remove(r))).is_some();
        if request || reply {
            self.counts.dropped += 1;
        }
    }

    /// `key` is due for delivery now.
    pub fn deliver(&mut self, key: MessageKey) -> Delivery<Q> {
        if let Some(query) = self.in_flight.remove(&key) {
            self.counts.forwarded += 1;
            self.forwarded.insert(key, query);
            return Delivery::Forward;
        }
        match self.replies.remove(&key).and_then(|request| self.forwarded.remove(&request)) {
            Some(query) => {
                self.counts.replied += 1;
                Delivery::Reply(query)
            }
            // A reply whose sender's query is gone (it timed out): it is delivered on rx instead.
            None => Delivery::Publish,
        }
    }

    /// A forwarded query ended: without a reply (a commit, an unanswered prepare) the sender's
    /// query ends too; with one, the reply is on its link and [`Self::deliver`] ends it.
    pub fn forward_ended(&mut self, request: MessageKey, replied: bool) {
        if !replied && self.forwarded.remove(&request).is_some() {
            self.counts.unanswered += 1;
        }
    }

    pub fn counts(&self) -> QueryCounts {
        self.counts
    }
}
