//! Median wall time of `teleswarm topology FILE` on random swarms, as a user runs it (a process that
//! reads the CSV, computes the graph and its orientation, prints the table), and of the same work in
//! process (`topology_cmd::read_positions` + `topology_cmd::topology`), which leaves out process start.
//!
//! `cargo build --release && cargo run --release --example topology_cli_timing [n ...]` (default:
//! 300 1000 2000 10000). UAVs are uniform in a cube of side 5 n^(1/3) m, as in the agents crate's
//! `topology_timing` example. The binary is `target/release/teleswarm` (or `$TELESWARM_BIN`); each
//! process runs under `/usr/bin/time -f "%e %M"`, which gives its peak memory (maximum resident set).
//! This prints figures; nothing asserts them (DESIGN: speed is measured, not tested).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use teleswarm::topology_cmd::{read_positions, topology};

const RUNS: u64 = 5;

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn main() {
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() { vec![300, 1000, 2000, 10000] } else { sizes };
    let bin = std::env::var_os("TELESWARM_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/target/release/teleswarm")));
    assert!(bin.exists(), "{} does not exist: cargo build --release first", bin.display());
    let dir = std::env::temp_dir().join(format!("teleswarm-topology-timing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    println!("`{} topology FILE`, median of {RUNS} random swarms (seeds 0..{RUNS})", bin.display());
    println!("{:>6} {:>8} {:>16} {:>16} {:>16}", "n", "edges", "process", "in process", "peak memory");
    for n in sizes {
        let side = 5.0 * (n as f64).cbrt();
        let (mut process, mut inproc, mut peak_kib) = (Vec::new(), Vec::new(), Vec::new());
        let mut edges = 0;
        for seed in 0..RUNS {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut csv = String::from("id,x,y,z\n");
            for id in 1..=n {
                let [x, y, z] = [(); 3].map(|_| rng.random_range(0.0..side));
                writeln!(csv, "{id},{x},{y},{z}").unwrap();
            }
            let file = dir.join(format!("n{n}-seed{seed}.csv"));
            std::fs::write(&file, csv).unwrap();

            let t0 = Instant::now();
            let out = Command::new("/usr/bin/time")
                .args(["-f", "%e %M"])
                .arg(&bin)
                .arg("topology")
                .arg(&file)
                .stdout(Stdio::null())
                .output()
                .unwrap();
            process.push(t0.elapsed());
            assert!(out.status.success(), "teleswarm topology {} failed", file.display());
            let time_line = String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("").to_string();
            peak_kib.push(time_line.split_whitespace().nth(1).and_then(|k| k.parse::<u64>().ok()).unwrap_or(0));

            let t0 = Instant::now();
            let uavs = read_positions(&file).unwrap();
            let out = topology(&uavs, None, false).unwrap();
            inproc.push(t0.elapsed());
            assert_eq!(out.exit_code, 0);
            edges = out.text.lines().filter(|l| l.contains(" hears ")).count();
        }
        peak_kib.sort_unstable();
        let peak = format!("{:.1} MiB", peak_kib[peak_kib.len() / 2] as f64 / 1024.0);
        println!("{n:>6} {edges:>8} {:>16.3?} {:>16.3?} {peak:>16}", median(process), median(inproc));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
