//! Wall-time pacing of a peer's steps on a dedicated OS thread.
//!
//! Tokio's timer has a resolution of 1 ms, the physics step h is 1 ms too: a peer that slept on it
//! woke up to a step or two late and caught up by stepping without deliveries (in a 170 s run,
//! 21-51 % of each peer's steps). This thread sleeps with the OS's own timer (`nanosleep`, tens of
//! microseconds of slack) until each step's due instant and then hands the step number to the
//! async runner over a channel, which wakes it at once.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tokio::sync::mpsc::{UnboundedReceiver, unbounded_channel};

pub struct Metronome {
    ticks: UnboundedReceiver<u64>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// The latest step announced.
    reached: Option<u64>,
}

impl Metronome {
    /// Announces steps 0..=`last`, step k at `start + k * step`.
    pub fn start(start: Instant, step: Duration, last: u64) -> std::io::Result<Self> {
        let (send, ticks) = unbounded_channel();
        let stop = Arc::new(AtomicBool::new(false));
        let halt = Arc::clone(&stop);
        let step_ns = step.as_nanos() as u64;
        let thread = std::thread::Builder::new().name("metronome".into()).spawn(move || {
            for k in 0..=last {
                let due = start + Duration::from_nanos(step_ns * k);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
                if halt.load(Ordering::Relaxed) || send.send(k).is_err() {
                    return;
                }
            }
        })?;
        Ok(Metronome { ticks, stop, thread: Some(thread), reached: None })
    }

    /// Waits until step `k` is due; `false` once the metronome has announced its last step.
    pub async fn until(&mut self, k: u64) -> bool {
        while self.reached.is_none_or(|r| r < k) {
            match self.ticks.recv().await {
                Some(r) => self.reached = Some(r),
                None => return false,
            }
        }
        true
    }
}

impl Drop for Metronome {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // The thread sleeps at most one step before it sees the flag.
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
