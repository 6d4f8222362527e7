//! Median time of the minimum-weight rigid graph and of its persistent orientation for random swarms.
//!
//! `cargo run --release -p teleswarm-agents --example topology_timing [n ...]` (default: 10 100 300).
//! UAVs are uniform in a cube whose side grows as n^(1/3), about 5 m per UAV, so the density stays
//! that of a real formation. This prints figures; nothing asserts them (DESIGN: speed is measured).

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};
use teleswarm_agents::topology::{min_weight_rigid_graph, orient};

const RUNS: u64 = 11;

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn main() {
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() { vec![10, 100, 300] } else { sizes };
    println!("{:>6} {:>8} {:>14} {:>14} {:>8}", "n", "edges", "rigid graph", "orientation", "acyclic");
    for n in sizes {
        let side = 5.0 * (n as f64).cbrt();
        let (mut rigid_t, mut orient_t, mut acyclic) = (Vec::new(), Vec::new(), 0);
        let mut edges = 0;
        for seed in 0..RUNS {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let q: Vec<(u16, Vector3<f64>)> = (1..=n as u16)
                .map(|id| {
                    let p = [(); 3].map(|_| rng.random_range(0.0..side));
                    (id, Vector3::from(p))
                })
                .collect();
            let t0 = Instant::now();
            let g = min_weight_rigid_graph(&q, |_, _| true).expect("random swarms are rigid");
            let t1 = Instant::now();
            let p = orient(&g, 1).expect("a rigid graph can be oriented");
            let t2 = Instant::now();
            rigid_t.push(t1 - t0);
            orient_t.push(t2 - t1);
            acyclic += usize::from(p.acyclic);
            edges = g.edges.len();
        }
        println!("{n:>6} {edges:>8} {:>14.3?} {:>14.3?} {:>5}/{RUNS}", median(rigid_t), median(orient_t), acyclic);
    }
}
