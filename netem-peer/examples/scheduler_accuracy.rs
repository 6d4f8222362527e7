//! Accuracy and CPU cost of the wall-clock [`DeliveryScheduler`].
//!
//! A producer thread schedules `--rate` messages per second (default 5,000) for `--secs` seconds
//! (default 10), each due after a uniform random delay in [0, `--max-delay-ms`] (default 800 ms,
//! seeded ChaCha8, `--seed`). When everything has been delivered it prints the scheduler's
//! lateness percentiles (delivery instant minus due instant on the monotonic clock) and the CPU
//! cost: process CPU time / wall time and the delivery thread's own CPU time / wall time, from
//! /proc (Linux; USER_HZ = 100 assumed).
//!
//! ```text
//! cargo run --release -p teleswarm-netem-peer --example scheduler_accuracy [-- --spin-us 300] [--realtime 10]
//! ```

use std::hint::black_box;
use std::thread;
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleswarm_netem_peer::scheduler::{DeliveryScheduler, SchedulerConfig, SchedulerStats, ShutdownMode};

const THREAD_NAME: &str = "netem-delivery";
/// Clock ticks per second of /proc/<pid>/stat's utime and stime (USER_HZ, 100 on Linux).
const USER_HZ: f64 = 100.0;

struct Args {
    rate: u64,
    secs: u64,
    max_delay_ms: u64,
    spin_us: u64,
    seed: u64,
    /// SCHED_FIFO priority of the delivery thread (0: the normal policy), as netem asks in wall time.
    realtime: u64,
}

fn parse_args() -> Args {
    let mut args = Args { rate: 5_000, secs: 10, max_delay_ms: 800, spin_us: 300, seed: 0x7e1e, realtime: 0 };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().and_then(|v| v.parse::<u64>().ok());
        let slot = match flag.as_str() {
            "--rate" => &mut args.rate,
            "--secs" => &mut args.secs,
            "--max-delay-ms" => &mut args.max_delay_ms,
            "--spin-us" => &mut args.spin_us,
            "--seed" => &mut args.seed,
            "--realtime" => &mut args.realtime,
            _ => usage(&flag),
        };
        *slot = value.unwrap_or_else(|| usage(&flag));
    }
    if args.rate == 0 {
        usage("--rate");
    }
    args
}

fn usage(flag: &str) -> ! {
    eprintln!(
        "bad argument {flag:?}\nusage: scheduler_accuracy [--rate N/s] [--secs N] [--max-delay-ms N] [--spin-us N] [--seed N] [--realtime PRIORITY]"
    );
    std::process::exit(2)
}

/// utime + stime, in seconds, of a /proc stat file (the fields after the parenthesised name).
fn cpu_seconds(stat_path: &str) -> Option<f64> {
    let stat = std::fs::read_to_string(stat_path).ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // Fields 14 and 15 of stat(5); `rest` starts at field 3.
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) as f64 / USER_HZ)
}

/// The /proc directory of this process's thread named `name` (the new thread names itself, so
/// this polls for a while).
fn thread_dir(name: &str) -> Option<String> {
    let find = || {
        std::fs::read_dir("/proc/self/task").ok()?.filter_map(Result::ok).find_map(|task| {
            let comm = std::fs::read_to_string(task.path().join("comm")).ok()?;
            (comm.trim_end() == name).then(|| task.path().to_string_lossy().into_owned())
        })
    };
    for _ in 0..500 {
        if let Some(dir) = find() {
            return Some(dir);
        }
        thread::sleep(Duration::from_millis(2));
    }
    None
}

/// Time the thread spent runnable but waiting for a CPU, in seconds (schedstat field 2), and its
/// involuntary context switches: how often the OS took the CPU away from it.
fn preemption(dir: &str) -> Option<(f64, u64)> {
    let schedstat = std::fs::read_to_string(format!("{dir}/schedstat")).ok()?;
    let waited_ns: u64 = schedstat.split_whitespace().nth(1)?.parse().ok()?;
    let status = std::fs::read_to_string(format!("{dir}/status")).ok()?;
    let switches = status.lines().find_map(|l| l.strip_prefix("nonvoluntary_ctxt_switches:"))?.trim().parse().ok()?;
    Some((waited_ns as f64 / 1e9, switches))
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let args = parse_args();
    let total = args.rate * args.secs;
    println!(
        "scheduler_accuracy: {} msg/s for {} s ({total} messages), delays uniform in [0, {}] ms, spin window {} us, seed {:#x}",
        args.rate, args.secs, args.max_delay_ms, args.spin_us, args.seed
    );
    println!("load average before: {}, cores: {}", loadavg(), thread::available_parallelism().map_or(0, |n| n.get()));

    let config = SchedulerConfig {
        thread_name: THREAD_NAME.to_owned(),
        spin_window: Duration::from_micros(args.spin_us),
        realtime_priority: (args.realtime > 0).then_some(args.realtime as i32),
    };
    // The callback stands in for a publish: it only touches the payload.
    let scheduler = DeliveryScheduler::new(config, |msg: u64, lateness: Duration| {
        black_box((msg, lateness));
    })
    .expect("spawn the delivery thread");
    match scheduler.realtime() {
        None => println!("delivery thread: normal scheduling policy"),
        Some(Ok(())) => println!("delivery thread: SCHED_FIFO priority {}", args.realtime),
        Some(Err(why)) => println!("delivery thread: SCHED_FIFO {} refused ({why}), normal policy", args.realtime),
    }
    let worker_dir = thread_dir(THREAD_NAME);
    let worker_stat = worker_dir.as_ref().map(|d| format!("{d}/stat"));

    let wall_start = Instant::now();
    let cpu_start = cpu_seconds("/proc/self/stat");
    let worker_cpu_start = worker_stat.as_deref().and_then(cpu_seconds);
    let preempted_start = worker_dir.as_deref().and_then(preemption);

    let handle = scheduler.handle();
    let (rate, seed, max_delay_ns) = (args.rate, args.seed, args.max_delay_ms * 1_000_000);
    let producer = thread::Builder::new()
        .name("producer".to_owned())
        .spawn(move || {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let start = Instant::now();
            let period_ns = 1_000_000_000 / rate;
            for i in 0..total {
                let send_at = start + Duration::from_nanos(i * period_ns);
                let now = Instant::now();
                if send_at > now {
                    thread::sleep(send_at - now);
                }
                let delay = Duration::from_nanos(rng.random_range(0..=max_delay_ns));
                handle.schedule(Instant::now() + delay, i).expect("scheduler open");
            }
            start.elapsed()
        })
        .expect("spawn the producer");
    let produced_in = producer.join().expect("producer");

    // Wait for the last deliveries (at most max delay after the last submission).
    let deadline = Instant::now() + Duration::from_millis(args.max_delay_ms) + Duration::from_secs(5);
    while scheduler.stats().delivered < total && Instant::now() < deadline {
        thread::sleep(Duration::from_millis(5));
    }
    let wall = wall_start.elapsed().as_secs_f64();
    let cpu = cpu_seconds("/proc/self/stat").zip(cpu_start).map(|(end, start)| end - start);
    let worker_cpu = worker_stat.as_deref().and_then(cpu_seconds).zip(worker_cpu_start).map(|(end, start)| end - start);
    let preempted =
        worker_dir.as_deref().and_then(preemption).zip(preempted_start).map(|(e, s)| (e.0 - s.0, e.1 - s.1));
    let stopped = scheduler.shutdown(ShutdownMode::Discard);
    let SchedulerStats { delivered, mean, p50, p99, p999, max, overflow } = stopped.stats;

    println!(
        "produced {total} messages in {:.3} s; delivered {delivered}, undelivered {}",
        produced_in.as_secs_f64(),
        stopped.undelivered.len()
    );
    println!(
        "lateness ms: p50 {:.3}  p99 {:.3}  p99.9 {:.3}  max {:.3}  mean {:.3}  (>= 10 ms: {overflow})",
        ms(p50),
        ms(p99),
        ms(p999),
        ms(max),
        ms(mean)
    );
    let ratio =
        |c: Option<f64>| c.map_or_else(|| "n/a".to_owned(), |c| format!("{:.1}% of one core", 100.0 * c / wall));
    println!("cpu over {wall:.2} s wall: process {}, delivery thread {}", ratio(cpu), ratio(worker_cpu));
    if let Some((waited, switches)) = preempted {
        println!(
            "delivery thread: runnable but off-CPU for {:.1} ms in total, {switches} involuntary context switches",
            waited * 1e3
        );
    }
    println!("load average after: {}", loadavg());
    println!("p99 < 0.5 ms: {}", if p99 < Duration::from_micros(500) { "yes" } else { "NO" });
}
