//! The channels served and the clients connected: what each client subscribed to, and its outbox
//! (a [`DropOldest`] queue, so that publishing never waits for a client). Every method holds the
//! hub's lock only while it copies into outboxes.

use crate::protocol::{self, Channel, ClientOp};
use crate::ring::{DropOldest, Lossy};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// A client's outbox holds at most this many frames; past that the oldest data frame is dropped.
pub const OUTBOX_FRAMES: usize = 8192;

/// A WebSocket message to one client.
#[derive(Clone, Debug)]
pub enum Frame {
    /// A JSON operation (`serverInfo`, `advertise`, `status`): never dropped.
    Text(String),
    /// Message Data or Time: dropped first when the client is slow.
    Binary(Vec<u8>),
}

impl Lossy for Frame {
    fn may_drop(&self) -> bool {
        matches!(self, Frame::Binary(_))
    }
}

struct Client {
    /// Subscription id -> channel id.
    subscriptions: BTreeMap<u32, u32>,
    outbox: Arc<DropOldest<Frame>>,
}

#[derive(Default)]
struct State {
    channels: Vec<Channel>,
    /// A channel's last message kept for late subscribers (the obstacles, sent once).
    latched: BTreeMap<u32, (u64, Vec<u8>)>,
    clients: BTreeMap<u64, Client>,
    next_client: u64,
    /// Frames dropped by clients already gone.
    dropped_by_gone: u64,
}

/// The live view's channels and clients.
pub struct Hub {
    name: String,
    metadata: serde_json::Map<String, serde_json::Value>,
    state: Mutex<State>,
    sent: AtomicU64,
}

/// What the hub did: data frames queued to clients, and dropped because a client was slow.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HubStats {
    pub queued: u64,
    pub dropped: u64,
    pub clients: usize,
}

impl Hub {
    /// A hub that introduces itself as `name`, with `metadata` in its serverInfo.
    pub fn new(name: &str, metadata: serde_json::Map<String, serde_json::Value>) -> Self {
        Hub { name: name.to_string(), metadata, state: Mutex::default(), sent: AtomicU64::new(0) }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Adds a channel and advertises it to every client; returns its id.
    pub fn advertise(&self, topic: &str, schema_name: &str, schema: String) -> u32 {
        let mut s = self.lock();
        let id = s.channels.len() as u32 + 1;
        let channel = Channel { id, topic: topic.to_string(), schema_name: schema_name.to_string(), schema };
        let text = protocol::advertise(std::slice::from_ref(&channel));
        for c in s.clients.values() {
            c.outbox.push(Frame::Text(text.clone()));
        }
        s.channels.push(channel);
        id
    }

    /// The channels advertised so far.
    pub fn channels(&self) -> Vec<Channel> {
        self.lock().channels.clone()
    }

    /// Whether any client subscribes to `channel` (messages nobody takes are not even built).
    pub fn wanted(&self, channel: u32) -> bool {
        self.lock().clients.values().any(|c| c.subscriptions.values().any(|&ch| ch == channel))
    }

    /// Whether any client is connected (the Time frames go to every one).
    pub fn has_clients(&self) -> bool {
        !self.lock().clients.is_empty()
    }

    /// Queues one message of `channel` at `log_time_ns` to every subscriber; with `latch`, it is
    /// also kept and sent to whoever subscribes later.
    pub fn publish(&self, channel: u32, log_time_ns: u64, payload: &[u8], latch: bool) {
        let mut s = self.lock();
        if latch {
            s.latched.insert(channel, (log_time_ns, payload.to_vec()));
        }
        for c in s.clients.values() {
            for (&sub, _) in c.subscriptions.iter().filter(|(_, ch)| **ch == channel) {
                c.outbox.push(Frame::Binary(protocol::message_data(sub, log_time_ns, payload)));
                self.sent.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Tells every client the simulated time.
    pub fn time(&self, ns: u64) {
        let frame = protocol::time(ns);
        for c in self.lock().clients.values() {
            c.outbox.push(Frame::Binary(frame.clone()));
        }
    }

    /// A new client: its id and outbox, which already holds the serverInfo and the advertisement.
    pub fn connect(&self) -> (u64, Arc<DropOldest<Frame>>) {
        let mut s = self.lock();
        let outbox = Arc::new(DropOldest::new(OUTBOX_FRAMES));
        outbox.push(Frame::Text(protocol::server_info(&self.name, &self.metadata)));
        outbox.push(Frame::Text(protocol::advertise(&s.channels)));
        let id = s.next_client;
        s.next_client += 1;
        s.clients.insert(id, Client { subscriptions: BTreeMap::new(), outbox: Arc::clone(&outbox) });
        (id, outbox)
    }

    /// A client is gone.
    pub fn disconnect(&self, client: u64) {
        let mut s = self.lock();
        if let Some(c) = s.clients.remove(&client) {
            s.dropped_by_gone += c.outbox.dropped();
        }
    }

    /// Acts on a client's text message; what it gets wrong is answered with a `status` error.
    pub fn handle(&self, client: u64, text: &str) {
        let mut s = self.lock();
        let State { channels, latched, clients, .. } = &mut *s;
        let Some(c) = clients.get_mut(&client) else { return };
        let mut errors = Vec::new();
        match protocol::parse_client(text) {
            Ok(ClientOp::Subscribe { subscriptions }) => {
                for sub in subscriptions {
                    if !channels.iter().any(|ch| ch.id == sub.channel_id) {
                        errors.push(format!("subscribe: no channel {} (see the advertisements)", sub.channel_id));
                    } else if let std::collections::btree_map::Entry::Vacant(e) = c.subscriptions.entry(sub.id) {
                        e.insert(sub.channel_id);
                        if let Some((t, payload)) = latched.get(&sub.channel_id) {
                            c.outbox.push(Frame::Binary(protocol::message_data(sub.id, *t, payload)));
                            self.sent.fetch_add(1, Ordering::Relaxed);
                        }
                    } else {
                        errors.push(format!("subscribe: subscription id {} is already in use", sub.id));
                    }
                }
            }
            Ok(ClientOp::Unsubscribe { subscription_ids }) => {
                for id in subscription_ids {
                    c.subscriptions.remove(&id);
                }
            }
            Err(e) => errors.push(e),
        }
        for e in errors {
            c.outbox.push(Frame::Text(protocol::status(2, &e)));
        }
    }

    /// The counts so far.
    pub fn stats(&self) -> HubStats {
        let s = self.lock();
        let dropped = s.dropped_by_gone + s.clients.values().map(|c| c.outbox.dropped()).sum::<u64>();
        HubStats { queued: self.sent.load(Ordering::Relaxed), dropped, clients: s.clients.len() }
    }

    /// Closes every outbox: the connections end once they have sent what is queued.
    pub fn close_all(&self) {
        for c in self.lock().clients.values() {
            c.outbox.close();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(q: &DropOldest<Frame>) -> Vec<Frame> {
        let mut out = Vec::new();
        q.drain_into(&mut out);
        out
    }

    #[test]
    fn only_subscribers_get_a_channel_and_late_ones_get_its_latched_message() {
        let hub = Hub::new("test", Default::default());
        let a = hub.advertise("/a", "A", "{}".into());
        let b = hub.advertise("/b", "B", "{}".into());
        let (client, outbox) = hub.connect();
        let hello = frames(&outbox);
        assert!(matches!(&hello[0], Frame::Text(t) if t.contains("serverInfo")));
        assert!(matches!(&hello[1], Frame::Text(t) if t.contains("\"/a\"") && t.contains("\"/b\"")));
        hub.publish(b, 5, b"obstacles", true);
        assert!(!hub.wanted(a));
        hub.handle(
            client,
            &format!(
                r#"{{"op":"subscribe","subscriptions":[{{"id":9,"channelId":{a}}},{{"id":10,"channelId":{b}}}]}}"#
            ),
        );
        assert!(hub.wanted(a));
        // The latched message of b, at its own time, under the client's subscription id.
        let got = frames(&outbox);
        assert!(matches!(&got[..], [Frame::Binary(f)] if f == &protocol::message_data(10, 5, b"obstacles")), "{got:?}");
        hub.publish(a, 7, b"x", false);
        let got = frames(&outbox);
        assert!(matches!(&got[..], [Frame::Binary(f)] if f == &protocol::message_data(9, 7, b"x")), "{got:?}");
        hub.handle(client, r#"{"op":"unsubscribe","subscriptionIds":[9]}"#);
        hub.publish(a, 8, b"y", false);
        assert!(frames(&outbox).is_empty(), "unsubscribed");
        hub.handle(client, r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":99}]}"#);
        assert!(matches!(&frames(&outbox)[..], [Frame::Text(t)] if t.contains("no channel 99")));
    }

    #[test]
    fn a_client_that_never_reads_loses_the_oldest_frames_and_they_are_counted() {
        let hub = Hub::new("test", Default::default());
        let a = hub.advertise("/a", "A", "{}".into());
        let (client, outbox) = hub.connect();
        hub.handle(client, &format!(r#"{{"op":"subscribe","subscriptions":[{{"id":0,"channelId":{a}}}]}}"#));
        let n = OUTBOX_FRAMES as u64 + 100;
        for t in 0..n {
            hub.publish(a, t, b"m", false);
        }
        // The two text frames stay: room for OUTBOX_FRAMES - 2 data frames, the 102 oldest dropped.
        assert_eq!(hub.stats().dropped, 102);
        let got = frames(&outbox);
        let Frame::Binary(last) = got.last().unwrap() else { panic!("a data frame last") };
        assert_eq!(last, &protocol::message_data(0, n - 1, b"m"), "the newest is kept");
        let Frame::Binary(first_data) = &got[2] else { panic!("{:?}", got[2]) };
        assert_eq!(first_data, &protocol::message_data(0, 102, b"m"), "the oldest went");
        hub.disconnect(client);
        assert_eq!(hub.stats().dropped, 102, "still counted once the client is gone");
    }
}
