//! A bounded queue that never makes its producer wait: when it is full, the oldest item that may
//! be dropped is dropped and counted. The run hands its observations to the live view through one,
//! and the view hands each Foxglove client its messages through another, so that neither a slow
//! view nor a slow client can slow the run.

use std::collections::VecDeque;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use tokio::sync::Notify;

/// What a full queue may drop (by default anything).
pub trait Lossy {
    /// Whether this item may be dropped to make room.
    fn may_drop(&self) -> bool {
        true
    }
}

/// A bounded multi-producer queue with one consumer, which waits for items asynchronously.
pub struct DropOldest<T> {
    items: Mutex<VecDeque<T>>,
    capacity: usize,
    dropped: AtomicU64,
    closed: AtomicBool,
    ready: Notify,
}

impl<T: Lossy> DropOldest<T> {
    /// A queue of at most `capacity` items (at least one).
    pub fn new(capacity: usize) -> Self {
        DropOldest {
            items: Mutex::new(VecDeque::with_capacity(capacity.clamp(1, 1024))),
            capacity: capacity.max(1),
            dropped: AtomicU64::new(0),
            closed: AtomicBool::new(false),
            ready: Notify::new(),
        }
    }

    /// Appends `item` without waiting; when full, drops the oldest item that may be dropped (an
    /// item that may not is kept, over the capacity: those are few, e.g. channel announcements).
    pub fn push(&self, item: T) {
        {
            let mut items = self.items.lock().unwrap_or_else(|e| e.into_inner());
            if items.len() >= self.capacity
                && let Some(k) = items.iter().position(Lossy::may_drop)
            {
                items.remove(k);
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            items.push_back(item);
        }
        // Stores a permit if the consumer is not waiting yet: no wake-up is lost.
        self.ready.notify_one();
    }

    /// Moves every queued item into `out`, oldest first.
    pub fn drain_into(&self, out: &mut Vec<T>) {
        out.extend(self.items.lock().unwrap_or_else(|e| e.into_inner()).drain(..));
    }

    /// Waits until something was pushed (or the queue closed) since the last wait.
    pub async fn wait(&self) {
        self.ready.notified().await;
    }

    /// No more items will come: the consumer stops once it has drained the queue.
    pub fn close(&self) {
        self.closed.store(true, Ordering::SeqCst);
        self.ready.notify_one();
    }

    /// Whether [`close`](Self::close) was called.
    pub fn is_closed(&self) -> bool {
        self.closed.load(Ordering::SeqCst)
    }

    /// Items dropped so far to make room.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    impl Lossy for u32 {
        fn may_drop(&self) -> bool {
            *self != 0
        }
    }

    #[test]
    fn a_full_queue_drops_the_oldest_droppable_and_counts_it() {
        let q = DropOldest::new(3);
        for i in [0, 1, 2, 3, 4] {
            q.push(i);
        }
        let mut out = Vec::new();
        q.drain_into(&mut out);
        // 0 may not be dropped: 1 and 2 went, the newest stayed.
        assert_eq!(out, [0, 3, 4]);
        assert_eq!(q.dropped(), 2);
        q.drain_into(&mut out);
        assert_eq!(out.len(), 3, "drained once");
    }
}
