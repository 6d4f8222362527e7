//! The wall-clock delivery scheduler: ordering, past-due items, wake-up and shutdown.
//!
//! No test asserts accuracy (that is the `scheduler_accuracy` example's job); the only timing
//! assertions are correctness properties (never delivered before the due instant) and generous
//! sanity bounds (an item is delivered at all within seconds).

use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Barrier};
use std::thread;
use std::time::{Duration, Instant};

use teleswarm_netem_peer::scheduler::{Closed, DeliveryScheduler, SchedulerConfig, ShutdownMode};

/// Generous bound for "delivered at all": far above any plausible scheduling hiccup.
const SANITY: Duration = Duration::from_secs(5);

/// What the callback saw for one item.
#[derive(Debug)]
struct Delivery<T> {
    item: T,
    at: Instant,
    lateness: Duration,
}

fn config(name: &str) -> SchedulerConfig {
    SchedulerConfig { thread_name: name.to_owned(), ..SchedulerConfig::default() }
}

/// A scheduler whose callback forwards every delivery to the returned receiver.
fn recording<T: Send + 'static>(name: &str) -> (DeliveryScheduler<T>, Receiver<Delivery<T>>) {
    let (tx, rx) = mpsc::channel();
    let scheduler = DeliveryScheduler::new(config(name), move |item, lateness| {
        let _ = tx.send(Delivery { item, at: Instant::now(), lateness });
    })
    .expect("spawn scheduler thread");
    (scheduler, rx)
}

fn collect<T>(rx: &Receiver<Delivery<T>>, n: usize) -> Vec<Delivery<T>> {
    (0..n).map(|i| rx.recv_timeout(SANITY).unwrap_or_else(|e| panic!("delivery {i} of {n}: {e}"))).collect()
}

/// Deterministic permutation of 0..n (a multiplicative step coprime with n).
fn shuffled(n: u64, step: u64) -> Vec<u64> {
    (0..n).map(|i| (i * step) % n).collect()
}

#[test]
fn items_come_out_by_due_then_submission_order_when_scheduled_out_of_order() {
    let (scheduler, rx) = recording::<(Instant, u64)>("sched-order");
    let t0 = Instant::now() + Duration::from_millis(300);
    // 200 items on 20 distinct due instants, submitted in a scrambled order: 10 items share
    // each due instant, and among those the submission order must be kept.
    let mut expected = Vec::new();
    for k in shuffled(200, 73) {
        let due = t0 + Duration::from_millis(k % 20);
        let seq = scheduler.schedule(due, (due, k)).expect("open");
        expected.push((due, seq, k));
    }
    assert!(Instant::now() < t0, "test set-up took longer than the margin before the first due instant");
    expected.sort();
    let got = collect(&rx, expected.len());
    let got_keys: Vec<u64> = got.iter().map(|d| d.item.1).collect();
    let want_keys: Vec<u64> = expected.iter().map(|&(_, _, k)| k).collect();
    assert_eq!(got_keys, want_keys);
    for d in &got {
        assert!(d.at >= d.item.0, "item {} delivered before its due instant", d.item.1);
        assert!(d.lateness <= d.at - d.item.0, "reported lateness exceeds what the callback saw");
    }
    let stats = scheduler.shutdown(ShutdownMode::Discard).stats;
    assert_eq!(stats.delivered, 200);
    assert!(stats.p50 <= stats.p99 && stats.p99 <= stats.p999 && stats.p999 <= stats.max);
}

#[test]
fn items_from_several_threads_come_out_by_due_then_sequence() {
    const THREADS: u64 = 4;
    const PER_THREAD: u64 = 250;
    let (scheduler, rx) = recording::<(Instant, u64, u64)>("sched-threads");
    let scheduler = Arc::new(scheduler);
    let t0 = Instant::now() + Duration::from_millis(500);
    let barrier = Arc::new(Barrier::new(THREADS as usize));
    let producers: Vec<_> = (0..THREADS)
        .map(|p| {
            let handle = scheduler.handle();
            let barrier = Arc::clone(&barrier);
            thread::spawn(move || {
                barrier.wait();
                // Each thread walks the due instants in a different scrambled order; all threads
                // share the same 50 due instants, so equal dues interleave across threads.
                shuffled(PER_THREAD, 7 + 10 * p)
                    .into_iter()
                    .map(|k| {
                        let due = t0 + Duration::from_micros(200 * (k % 50));
                        let seq = handle.schedule(due, (due, p, k)).expect("open");
                        (due, seq, p, k)
                    })
                    .collect::<Vec<_>>()
            })
        })
        .collect();
    let mut expected: Vec<_> = producers.into_iter().flat_map(|h| h.join().expect("producer")).collect();
    assert!(Instant::now() < t0, "test set-up took longer than the margin before the first due instant");
    expected.sort();
    let seqs: std::collections::HashSet<u64> = expected.iter().map(|e| e.1).collect();
    assert_eq!(seqs.len() as u64, THREADS * PER_THREAD, "sequence numbers are unique");

    let got = collect(&rx, expected.len());
    let got_keys: Vec<(u64, u64)> = got.iter().map(|d| (d.item.1, d.item.2)).collect();
    let want_keys: Vec<(u64, u64)> = expected.iter().map(|&(_, _, p, k)| (p, k)).collect();
    assert_eq!(got_keys, want_keys);
    assert!(got.iter().all(|d| d.at >= d.item.0), "an item was delivered before its due instant");
    let scheduler = Arc::into_inner(scheduler).expect("producers are gone");
    assert_eq!(scheduler.shutdown(ShutdownMode::Discard).stats.delivered, THREADS * PER_THREAD);
}

#[test]
fn past_due_items_come_out_immediately_in_due_then_sequence_order() {
    let (scheduler, rx) = recording::<u64>("sched-past");
    // A far-future item keeps the worker asleep on a long timeout: past-due items must not wait
    // for it.
    let far = Instant::now() + Duration::from_secs(3600);
    scheduler.schedule(far, u64::MAX).expect("open");

    // A batch submitted atomically, dues in the past and scrambled, several equal.
    let base = Instant::now();
    let batch: Vec<(Instant, u64)> = shuffled(60, 7)
        .into_iter()
        .map(|k| (base.checked_sub(Duration::from_millis(1 + k % 12)).expect("monotonic clock past 12 ms"), k))
        .collect();
    let first_seq = scheduler.schedule_all(batch.clone()).expect("open");
    let mut expected: Vec<(Instant, u64, u64)> =
        batch.iter().enumerate().map(|(i, &(due, k))| (due, first_seq + i as u64, k)).collect();
    expected.sort();
    let got = collect(&rx, expected.len());
    assert_eq!(got.iter().map(|d| d.item).collect::<Vec<_>>(), expected.iter().map(|e| e.2).collect::<Vec<_>>());
    assert!(got.iter().all(|d| d.at.duration_since(base) < SANITY));

    // One at a time with the same past due instant: submission order.
    let past = base.checked_sub(Duration::from_millis(50)).expect("monotonic clock past 50 ms");
    for k in 100..130 {
        scheduler.schedule(past, k).expect("open");
    }
    let got = collect(&rx, 30);
    assert_eq!(got.iter().map(|d| d.item).collect::<Vec<_>>(), (100..130).collect::<Vec<_>>());
    for d in &got {
        assert!(d.lateness >= Duration::from_millis(50), "lateness is measured from the due instant");
    }

    // The far item is still pending and comes back from a discarding shutdown.
    let stopped = scheduler.shutdown(ShutdownMode::Discard);
    assert_eq!(stopped.undelivered, vec![(far, u64::MAX)]);
    assert_eq!(stopped.stats.delivered, 90);
    assert!(rx.try_recv().is_err(), "nothing else was delivered");
}

#[test]
fn an_earlier_item_wakes_the_sleeping_thread() {
    let (scheduler, rx) = recording::<&'static str>("sched-wake");
    let late = Instant::now() + Duration::from_secs(30);
    scheduler.schedule(late, "late").expect("open");
    // Let the worker go to sleep on the 30 s item.
    thread::sleep(Duration::from_millis(50));
    let due = Instant::now() + Duration::from_millis(20);
    scheduler.schedule(due, "early").expect("open");
    let d = rx.recv_timeout(SANITY).expect("the early item is delivered long before the late one");
    assert_eq!(d.item, "early");
    assert!(d.at >= due, "delivered {:?} before its due instant", due - d.at);
    assert!(rx.try_recv().is_err());
    let stopped = scheduler.shutdown(ShutdownMode::Discard);
    assert_eq!(stopped.undelivered, vec![(late, "late")]);
}

#[test]
fn an_item_is_never_delivered_before_its_due_instant() {
    let (scheduler, rx) = recording::<u32>("sched-never-early");
    let now = Instant::now();
    let dues: Vec<Instant> = (0..40).map(|i| now + Duration::from_micros(500 * i + 20_000)).collect();
    for (i, &due) in dues.iter().enumerate() {
        scheduler.schedule(due, i as u32).expect("open");
    }
    for d in collect(&rx, dues.len()) {
        let due = dues[d.item as usize];
        assert!(d.at >= due, "item {} delivered {:?} early", d.item, due - d.at);
        assert!(d.lateness <= d.at - due);
    }
}

/// Names of this process's threads (Linux only; empty elsewhere).
fn thread_names() -> Vec<String> {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return Vec::new() };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
        .map(|s| s.trim_end().to_owned())
        .collect()
}

/// Whether `cond` holds within [`SANITY`] (thread names and /proc entries are updated by the
/// kernel asynchronously with respect to spawn and join).
fn eventually(cond: impl Fn() -> bool) -> bool {
    let deadline = Instant::now() + SANITY;
    while !cond() {
        if Instant::now() > deadline {
            return false;
        }
        thread::sleep(Duration::from_millis(2));
    }
    true
}

fn has_thread(name: &str) -> bool {
    thread_names().iter().any(|n| n == name)
}

#[test]
fn shutdown_joins_the_thread_and_closes_the_scheduler() {
    let token = Arc::new(());
    let in_callback = Arc::clone(&token);
    let scheduler = DeliveryScheduler::<u8>::new(config("sched-join"), move |_, _| {
        let _ = &in_callback;
    })
    .expect("spawn");
    let handle = scheduler.handle();
    handle.schedule(Instant::now() + Duration::from_secs(60), 1).expect("open");
    if cfg!(target_os = "linux") {
        assert!(eventually(|| has_thread("sched-join")), "worker thread is named");
    }
    let stopped = scheduler.shutdown(ShutdownMode::Discard);
    assert_eq!(stopped.undelivered.len(), 1);
    // The callback (owned by the thread) has been dropped: the thread has finished.
    assert_eq!(Arc::strong_count(&token), 1);
    assert!(eventually(|| !has_thread("sched-join")), "no thread left behind");
    assert_eq!(handle.schedule(Instant::now(), 2), Err(Closed(2)));
}

#[test]
fn drop_joins_the_thread() {
    let token = Arc::new(());
    let in_callback = Arc::clone(&token);
    let delivered = Arc::new(AtomicUsize::new(0));
    let counted = Arc::clone(&delivered);
    let scheduler = DeliveryScheduler::<u8>::new(config("sched-drop"), move |_, _| {
        let _ = &in_callback;
        counted.fetch_add(1, AtomicOrdering::SeqCst);
    })
    .expect("spawn");
    let handle = scheduler.handle();
    // Due soon: a drop that waited for its pending items would deliver it before returning.
    handle.schedule(Instant::now() + Duration::from_secs(2), 1).expect("open");
    drop(scheduler);
    assert_eq!(delivered.load(AtomicOrdering::SeqCst), 0, "drop does not wait for pending items");
    assert_eq!(Arc::strong_count(&token), 1);
    assert!(eventually(|| !has_thread("sched-drop")), "no thread left behind");
    assert_eq!(handle.pending(), 1, "a discarded item is dropped with the last handle, not delivered");
    assert!(handle.schedule(Instant::now(), 2).is_err());
}

#[test]
fn draining_shutdown_delivers_every_pending_item_at_its_due_instant() {
    let (scheduler, rx) = recording::<u32>("sched-drain");
    let now = Instant::now();
    let dues: Vec<Instant> = (0..10).map(|i| now + Duration::from_millis(30 + 5 * i)).collect();
    for (i, &due) in dues.iter().enumerate().rev() {
        scheduler.schedule(due, i as u32).expect("open");
    }
    let handle = scheduler.handle();
    let stopped = scheduler.shutdown(ShutdownMode::Drain);
    assert!(stopped.undelivered.is_empty());
    assert_eq!(stopped.stats.delivered, 10);
    assert!(Instant::now() >= *dues.last().expect("ten"), "shutdown waited for the last due instant");
    let got: Vec<_> = rx.try_iter().collect();
    assert_eq!(got.iter().map(|d| d.item).collect::<Vec<_>>(), (0..10).collect::<Vec<_>>());
    assert!(got.iter().all(|d| d.at >= dues[d.item as usize]));
    assert!(handle.schedule(Instant::now(), 99).is_err(), "no item is accepted after shutdown");
}

#[test]
fn a_panicking_callback_closes_the_scheduler() {
    let scheduler =
        DeliveryScheduler::<u8>::new(config("sched-panic"), |_, _| panic!("callback failed")).expect("spawn");
    let handle = scheduler.handle();
    handle.schedule(Instant::now(), 1).expect("open");
    let deadline = Instant::now() + SANITY;
    // The worker dies; submitters then get their items back instead of queueing forever.
    while handle.schedule(Instant::now() + Duration::from_secs(60), 2).is_ok() {
        assert!(Instant::now() < deadline, "scheduler still open after its thread panicked");
        thread::sleep(Duration::from_millis(5));
    }
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| scheduler.shutdown(ShutdownMode::Discard)));
    assert!(result.is_err(), "shutdown re-raises the callback's panic");
}

/// A real-time request is either granted, and the deliveries then run under SCHED_FIFO at that
/// priority, or refused with a reason, and they run under the normal policy: never silently
/// something else.
#[cfg(target_os = "linux")]
#[test]
fn a_realtime_worker_runs_under_sched_fifo_or_says_why_not() {
    let (tx, rx) = mpsc::channel();
    let config = SchedulerConfig { realtime_priority: Some(10), ..config("sched-rt") };
    let scheduler = DeliveryScheduler::new(config, move |(), _| {
        let policy = unsafe { libc::sched_getscheduler(0) };
        let mut param = libc::sched_param { sched_priority: -1 };
        let rc = unsafe { libc::sched_getparam(0, &mut param) };
        let _ = tx.send((policy, rc, param.sched_priority));
    })
    .expect("spawn scheduler thread");
    scheduler.schedule(Instant::now(), ()).unwrap();
    let (policy, rc, priority) = rx.recv_timeout(SANITY).expect("one delivery");
    assert_eq!(rc, 0);
    match scheduler.realtime() {
        Some(Ok(())) => assert_eq!((policy, priority), (libc::SCHED_FIFO, 10)),
        Some(Err(why)) => {
            assert!(!why.is_empty());
            assert_eq!((policy, priority), (libc::SCHED_OTHER, 0), "refused ({why}) but not normal");
        }
        None => panic!("a priority was asked for: the outcome must be reported"),
    }
    // Without a request the worker is left alone.
    let (plain, _) = recording::<()>("sched-plain");
    assert!(plain.realtime().is_none());
}
