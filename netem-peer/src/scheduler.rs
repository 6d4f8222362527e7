//! Wall-clock delivery: releases each item at its due [`Instant`] with sub-millisecond accuracy.
//!
//! In wall-clock mode the netem peer knows, for every message it relays, the instant at which the
//! link model says the message arrives. Tokio's timer wheel has a 1 ms resolution, which is too
//! coarse for the delays being emulated, so a [`DeliveryScheduler`] owns one dedicated OS thread
//! holding a min-heap ordered by (due instant, submission sequence):
//!
//! * while the earliest item is more than the spin window away, the thread sleeps on a condition
//!   variable with a timeout ending one spin window before the due instant; a submission that
//!   becomes the new earliest item wakes it early;
//! * inside the spin window it releases the lock and busy-waits with [`std::hint::spin_loop`]
//!   until the due instant (it re-evaluates at once if an earlier item or a shutdown arrives);
//! * due items are popped in (due, sequence) order and handed, outside the lock, to the delivery
//!   callback with their lateness (actual delivery instant minus due instant, never negative).
//!
//! Items already due when submitted are delivered immediately, after the items that are already
//! due and have an earlier (due, sequence). Items with equal due instants keep submission order.
//! [`schedule`](DeliveryScheduler::schedule) only takes a mutex for one heap push (plus, when the
//! item becomes the earliest, one condition-variable notification); the worker never holds that
//! mutex while it sleeps, spins or runs the callback, so a submitter (a Zenoh callback, say) is
//! never blocked for more than a few heap operations.
//!
//! Every delivery's lateness goes into a fixed-bin histogram ([`LATENESS_BIN`] bins up to
//! [`LATENESS_RANGE`], then [`COARSE_BIN`] bins up to [`COARSE_RANGE`], then an overflow bin, and
//! the exact maximum), read with [`stats`](DeliveryScheduler::stats).

use std::cmp::{Ordering as CmpOrdering, Reverse};
use std::collections::BinaryHeap;
use std::fmt;
use std::io;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

/// Width of one lateness histogram bin.
pub const LATENESS_BIN: Duration = Duration::from_micros(10);
/// End of the fine bins; lateness at and above this is binned at [`COARSE_BIN`] resolution.
pub const LATENESS_RANGE: Duration = Duration::from_millis(10);
/// Width of the coarse bins, from [`LATENESS_RANGE`] to [`COARSE_RANGE`].
pub const COARSE_BIN: Duration = Duration::from_millis(1);
/// Lateness at and above this lands in the overflow bin (the exact maximum is still kept).
pub const COARSE_RANGE: Duration = Duration::from_secs(1);
const FINE_BIN_NS: u64 = LATENESS_BIN.as_nanos() as u64;
const FINE_RANGE_NS: u64 = LATENESS_RANGE.as_nanos() as u64;
const COARSE_BIN_NS: u64 = COARSE_BIN.as_nanos() as u64;
const COARSE_RANGE_NS: u64 = COARSE_RANGE.as_nanos() as u64;
const FINE_BINS: usize = (FINE_RANGE_NS / FINE_BIN_NS) as usize;
const BINS: usize = FINE_BINS + ((COARSE_RANGE_NS - FINE_RANGE_NS) / COARSE_BIN_NS) as usize;
/// At most this many due items are popped under one lock acquisition.
const MAX_BATCH: usize = 256;

/// How the worker thread is configured.
#[derive(Clone, Debug)]
pub struct SchedulerConfig {
    /// Name of the worker thread (Linux shows the first 15 bytes).
    pub thread_name: String,
    /// How long before a due instant the worker stops sleeping and starts spinning. It must
    /// cover the OS wake-up latency (timer slack, 50 us by default on Linux, plus scheduling
    /// delay); a larger window is more robust under load and costs more CPU.
    pub spin_window: Duration,
    /// Run the worker under SCHED_FIFO at this priority (1..=99; crate::realtime), if the process
    /// may; `None` keeps the normal policy.
    pub realtime_priority: Option<i32>,
}

impl Default for SchedulerConfig {
    fn default() -> Self {
        Self {
            thread_name: "netem-delivery".to_owned(),
            spin_window: Duration::from_micros(300),
            realtime_priority: None,
        }
    }
}

/// What [`DeliveryScheduler::shutdown`] does with items still pending.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShutdownMode {
    /// Stop now; pending items are not delivered and are returned by `shutdown` in
    /// (due, sequence) order. This is what dropping the scheduler does (and drops them).
    Discard,
    /// Refuse new items, keep delivering each pending item at its due instant, and stop when
    /// the heap is empty. `shutdown` then blocks until the last due instant has passed.
    Drain,
}

/// Returned by `schedule` once the scheduler is shutting down (or its thread has died): the
/// item is handed back undelivered.
#[derive(Debug, PartialEq, Eq)]
pub struct Closed<T>(pub T);

impl<T> fmt::Display for Closed<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("delivery scheduler is shut down")
    }
}

impl<T: fmt::Debug> std::error::Error for Closed<T> {}

/// Lateness summary of the deliveries so far. Percentiles are by nearest rank at bin resolution:
/// the upper edge of the bin holding the rank, clamped to `max` (so never below the true value
/// and at most one bin above it: [`LATENESS_BIN`] below [`LATENESS_RANGE`], [`COARSE_BIN`] above);
/// a rank in the overflow bin (at or above [`COARSE_RANGE`]) reports `max`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SchedulerStats {
    /// Items delivered.
    pub delivered: u64,
    /// Mean lateness.
    pub mean: Duration,
    /// Median lateness.
    pub p50: Duration,
    /// 99th percentile of lateness.
    pub p99: Duration,
    /// 99.9th percentile of lateness.
    pub p999: Duration,
    /// Largest lateness.
    pub max: Duration,
    /// Deliveries at least [`LATENESS_RANGE`] late (binned coarsely, or not at all from
    /// [`COARSE_RANGE`] on).
    pub overflow: u64,
}

/// What [`DeliveryScheduler::shutdown`] leaves behind.
#[derive(Debug)]
pub struct Stopped<T> {
    /// Lateness of every delivery made, including those of a drain.
    pub stats: SchedulerStats,
    /// Items not delivered, in (due, sequence) order (always empty after a drain).
    pub undelivered: Vec<(Instant, T)>,
}

struct Entry<T> {
    due: Instant,
    seq: u64,
    item: T,
}

impl<T> PartialEq for Entry<T> {
    fn eq(&self, other: &Self) -> bool {
        (self.due, self.seq) == (other.due, other.seq)
    }
}

impl<T> Eq for Entry<T> {}

impl<T> PartialOrd for Entry<T> {
    fn partial_cmp(&self, other: &Self) -> Option<CmpOrdering> {
        Some(self.cmp(other))
    }
}

impl<T> Ord for Entry<T> {
    fn cmp(&self, other: &Self) -> CmpOrdering {
        (self.due, self.seq).cmp(&(other.due, other.seq))
    }
}

struct State<T> {
    heap: BinaryHeap<Reverse<Entry<T>>>,
    next_seq: u64,
    /// Set by shutdown (or by the worker when it exits); no new item is accepted.
    closed: bool,
    mode: Option<ShutdownMode>,
}

/// Lateness histogram written by the worker only, readable from anywhere without locking.
struct Histogram {
    bins: Box<[AtomicU64]>,
    overflow: AtomicU64,
    sum_ns: AtomicU64,
    max_ns: AtomicU64,
}

impl Histogram {
    fn new() -> Self {
        Self {
            bins: (0..BINS).map(|_| AtomicU64::new(0)).collect(),
            overflow: AtomicU64::new(0),
            sum_ns: AtomicU64::new(0),
            max_ns: AtomicU64::new(0),
        }
    }

    fn record(&self, lateness: Duration) {
        let ns = u64::try_from(lateness.as_nanos()).unwrap_or(u64::MAX);
        let bin = if ns < FINE_RANGE_NS {
            (ns / FINE_BIN_NS) as usize
        } else {
            FINE_BINS + (ns.saturating_sub(FINE_RANGE_NS) / COARSE_BIN_NS).min(BINS as u64) as usize
        };
        match self.bins.get(bin) {
            Some(b) => b.fetch_add(1, Ordering::Relaxed),
            None => self.overflow.fetch_add(1, Ordering::Relaxed),
        };
        self.sum_ns.fetch_add(ns, Ordering::Relaxed);
        self.max_ns.fetch_max(ns, Ordering::Relaxed);
    }

    fn stats(&self) -> SchedulerStats {
        let counts: Vec<u64> = self.bins.iter().map(|b| b.load(Ordering::Relaxed)).collect();
        let beyond = self.overflow.load(Ordering::Relaxed);
        let delivered = counts.iter().sum::<u64>() + beyond;
        if delivered == 0 {
            return SchedulerStats::default();
        }
        let max = Duration::from_nanos(self.max_ns.load(Ordering::Relaxed));
        let percentile = |q: f64| {
            let rank = ((q * delivered as f64).ceil() as u64).clamp(1, delivered);
            let mut seen = 0;
            for (i, &c) in counts.iter().enumerate() {
                seen += c;
                if seen >= rank {
                    let upper_ns = match i.checked_sub(FINE_BINS) {
                        None => (i as u64 + 1) * FINE_BIN_NS,
                        Some(j) => FINE_RANGE_NS + (j as u64 + 1) * COARSE_BIN_NS,
                    };
                    return Duration::from_nanos(upper_ns).min(max);
                }
            }
            max
        };
        SchedulerStats {
            delivered,
            mean: Duration::from_nanos(self.sum_ns.load(Ordering::Relaxed) / delivered),
            p50: percentile(0.50),
            p99: percentile(0.99),
            p999: percentile(0.999),
            max,
            overflow: counts[FINE_BINS..].iter().sum::<u64>() + beyond,
        }
    }
}

struct Shared<T> {
    state: Mutex<State<T>>,
    wake: Condvar,
    /// Bumped (under the lock) whenever a submission becomes the earliest item or a shutdown is
    /// requested, so that a spinning worker re-evaluates without taking the lock.
    head_generation: AtomicU64,
    /// Set by a Discard shutdown: a spinning worker stops at once.
    stop_now: AtomicBool,
    histogram: Histogram,
}

impl<T> Shared<T> {
    fn lock(&self) -> MutexGuard<'_, State<T>> {
        // The worker runs the callback outside the lock, so a poisoned lock still holds a
        // consistent heap.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn schedule_many(&self, items: impl IntoIterator<Item = (Instant, T)>) -> Result<u64, Closed<Vec<T>>> {
        let mut state = self.lock();
        if state.closed {
            return Err(Closed(items.into_iter().map(|(_, item)| item).collect()));
        }
        let first_seq = state.next_seq;
        let mut new_head = false;
        for (due, item) in items {
            let seq = state.next_seq;
            state.next_seq += 1;
            new_head |= state.heap.peek().is_none_or(|Reverse(head)| due < head.due);
            state.heap.push(Reverse(Entry { due, seq, item }));
        }
        if new_head {
            self.head_generation.fetch_add(1, Ordering::Release);
            self.wake.notify_one();
        }
        Ok(first_seq)
    }
}

/// A cloneable, `Send + Sync` submitter for a [`DeliveryScheduler`] (e.g. for a Zenoh callback).
pub struct SchedulerHandle<T> {
    shared: Arc<Shared<T>>,
}

impl<T> Clone for SchedulerHandle<T> {
    fn clone(&self) -> Self {
        Self { shared: Arc::clone(&self.shared) }
    }
}

impl<T: Send + 'static> SchedulerHandle<T> {
    /// See [`DeliveryScheduler::schedule`].
    pub fn schedule(&self, due: Instant, item: T) -> Result<u64, Closed<T>> {
        self.shared
            .schedule_many(std::iter::once((due, item)))
            .map_err(|Closed(mut v)| Closed(v.pop().expect("one item")))
    }

    /// See [`DeliveryScheduler::schedule_all`].
    pub fn schedule_all(&self, items: impl IntoIterator<Item = (Instant, T)>) -> Result<u64, Closed<Vec<T>>> {
        self.shared.schedule_many(items)
    }

    /// See [`DeliveryScheduler::stats`].
    pub fn stats(&self) -> SchedulerStats {
        self.shared.histogram.stats()
    }

    /// Number of items waiting for their due instant.
    pub fn pending(&self) -> usize {
        self.shared.lock().heap.len()
    }
}

/// Delivers items at their due instants from one dedicated thread; see the module docs.
pub struct DeliveryScheduler<T: Send + 'static> {
    handle: SchedulerHandle<T>,
    thread: Option<JoinHandle<()>>,
    /// What became of [`SchedulerConfig::realtime_priority`]: `None` if none was asked for.
    realtime: Option<Result<(), String>>,
}

impl<T: Send + 'static> DeliveryScheduler<T> {
    /// Starts the worker thread. `deliver(item, lateness)` runs on that thread for every item,
    /// in (due, sequence) order; it should be short (a publish), since it delays the next item.
    pub fn new<F>(config: SchedulerConfig, deliver: F) -> io::Result<Self>
    where
        F: FnMut(T, Duration) + Send + 'static,
    {
        let shared = Arc::new(Shared {
            state: Mutex::new(State { heap: BinaryHeap::new(), next_seq: 0, closed: false, mode: None }),
            wake: Condvar::new(),
            head_generation: AtomicU64::new(0),
            stop_now: AtomicBool::new(false),
            histogram: Histogram::new(),
        });
        let worker_shared = Arc::clone(&shared);
        let spin_window = config.spin_window;
        let priority = config.realtime_priority;
        let (told, policy) = std::sync::mpsc::sync_channel(1);
        let thread = thread::Builder::new().name(config.thread_name).spawn(move || {
            let _ =
                told.send(priority.map(|p| crate::realtime::make_current_thread_fifo(p).map_err(|e| e.to_string())));
            run(&worker_shared, spin_window, deliver)
        })?;
        let realtime = policy.recv().unwrap_or(None);
        Ok(Self { handle: SchedulerHandle { shared }, thread: Some(thread), realtime })
    }

    /// Queues `item` for delivery at `due` (at once if `due` has passed) and returns its
    /// sequence number, the tiebreak among equal due instants. Never waits for a delivery.
    pub fn schedule(&self, due: Instant, item: T) -> Result<u64, Closed<T>> {
        self.handle.schedule(due, item)
    }

    /// Queues several items atomically (consecutive sequence numbers, the first one returned):
    /// the worker sees all of them or none, so already-due items among them come out in
    /// (due, sequence) order. The iterator is consumed under the scheduler's lock: pass a
    /// collection, not a lazy computation.
    pub fn schedule_all(&self, items: impl IntoIterator<Item = (Instant, T)>) -> Result<u64, Closed<Vec<T>>> {
        self.handle.schedule_all(items)
    }

    /// A cloneable submitter sharing this scheduler.
    pub fn handle(&self) -> SchedulerHandle<T> {
        self.handle.clone()
    }

    /// Lateness of the deliveries so far.
    pub fn stats(&self) -> SchedulerStats {
        self.handle.stats()
    }

    /// Number of items waiting for their due instant.
    pub fn pending(&self) -> usize {
        self.handle.pending()
    }

    /// Whether the worker runs under SCHED_FIFO: `None` if it was not asked to, else the
    /// outcome (the error says why the normal policy was kept).
    pub fn realtime(&self) -> Option<&Result<(), String>> {
        self.realtime.as_ref()
    }

    /// Stops and joins the worker thread. With [`ShutdownMode::Drain`] this blocks until every
    /// pending item has been delivered at its due instant.
    ///
    /// # Panics
    /// Re-raises a panic of the delivery callback.
    pub fn shutdown(mut self, mode: ShutdownMode) -> Stopped<T> {
        if let Err(panic) = self.stop(mode) {
            std::panic::resume_unwind(panic);
        }
        let mut state = self.handle.shared.lock();
        let mut undelivered = Vec::with_capacity(state.heap.len());
        while let Some(Reverse(e)) = state.heap.pop() {
            undelivered.push((e.due, e.item));
        }
        drop(state);
        Stopped { stats: self.stats(), undelivered }
    }

    fn stop(&mut self, mode: ShutdownMode) -> thread::Result<()> {
        {
            let mut state = self.handle.shared.lock();
            state.closed = true;
            state.mode = Some(mode);
            if mode == ShutdownMode::Discard {
                self.handle.shared.stop_now.store(true, Ordering::Release);
            }
            self.handle.shared.head_generation.fetch_add(1, Ordering::Release);
            self.handle.shared.wake.notify_all();
        }
        self.thread.take().map_or(Ok(()), JoinHandle::join)
    }
}

impl<T: Send + 'static> Drop for DeliveryScheduler<T> {
    /// Discards pending items and joins the thread (a callback panic is swallowed here).
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.stop(ShutdownMode::Discard);
        }
    }
}

/// Marks the scheduler closed when the worker exits, even by a callback panic, so that
/// submitters get their items back instead of queueing them forever.
struct CloseOnExit<'a, T>(&'a Shared<T>);

impl<T> Drop for CloseOnExit<'_, T> {
    fn drop(&mut self) {
        self.0.lock().closed = true;
    }
}

fn run<T, F>(shared: &Shared<T>, spin_window: Duration, mut deliver: F)
where
    F: FnMut(T, Duration),
{
    let _close = CloseOnExit(shared);
    let mut batch: Vec<Entry<T>> = Vec::with_capacity(MAX_BATCH);
    let mut state = shared.lock();
    loop {
        match state.mode {
            Some(ShutdownMode::Discard) => return,
            Some(ShutdownMode::Drain) if state.heap.is_empty() => return,
            _ => {}
        }
        let Some(due) = state.heap.peek().map(|Reverse(head)| head.due) else {
            state = shared.wake.wait(state).unwrap_or_else(PoisonError::into_inner);
            continue;
        };
        let now = Instant::now();
        if due <= now {
            while batch.len() < MAX_BATCH && state.heap.peek().is_some_and(|Reverse(e)| e.due <= now) {
                let Reverse(entry) = state.heap.pop().expect("peeked");
                batch.push(entry);
            }
            drop(state);
            for entry in batch.drain(..) {
                let lateness = Instant::now().saturating_duration_since(entry.due);
                shared.histogram.record(lateness);
                deliver(entry.item, lateness);
            }
            state = shared.lock();
            continue;
        }
        let remaining = due - now;
        if remaining > spin_window {
            // Woken early by a new earliest item or a shutdown; spurious wake-ups just loop.
            state = shared.wake.wait_timeout(state, remaining - spin_window).unwrap_or_else(PoisonError::into_inner).0;
            continue;
        }
        let generation = shared.head_generation.load(Ordering::Acquire);
        drop(state);
        while Instant::now() < due
            && shared.head_generation.load(Ordering::Acquire) == generation
            && !shared.stop_now.load(Ordering::Acquire)
        {
            std::hint::spin_loop();
        }
        state = shared.lock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_percentiles_are_bin_upper_edges_clamped_to_max() {
        let h = Histogram::new();
        assert_eq!(h.stats(), SchedulerStats::default());
        for us in 0..100u64 {
            h.record(Duration::from_micros(us));
        }
        let s = h.stats();
        assert_eq!(s.delivered, 100);
        assert_eq!(s.p50, Duration::from_micros(50));
        assert_eq!(s.p99, Duration::from_micros(99));
        assert_eq!(s.max, Duration::from_micros(99));
        // Coarse bins: 10 items 20.5 ms late, at 1 ms resolution.
        for _ in 0..10 {
            h.record(Duration::from_micros(20_500));
        }
        let s = h.stats();
        assert_eq!((s.delivered, s.overflow), (110, 10));
        assert_eq!(s.p99, Duration::from_micros(20_500), "upper edge 21 ms, clamped to max");
        h.record(Duration::from_millis(15));
        h.record(Duration::from_millis(30));
        assert_eq!(h.stats().p99, Duration::from_millis(21), "the 111th of 112 is in the [20, 21) ms bin");
        // Overflow: beyond the coarse range only the maximum is known.
        for _ in 0..10 {
            h.record(Duration::from_secs(2));
        }
        let s = h.stats();
        assert_eq!((s.overflow, s.max), (22, Duration::from_secs(2)));
        assert_eq!(s.p999, Duration::from_secs(2));
    }
}
