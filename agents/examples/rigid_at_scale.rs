//! The large-swarm rigid graph (`min_weight_rigid_graph_large`) against today's dense greedy, on random
//! swarms: time of each, whether the graphs are the same, candidates, fill and certification.
//!
//! `cargo run --release -p teleswarm-agents --example rigid_at_scale -- [--dense] [--seeds S] [n ...]`
//! (default 300 1000, 3 seeds). UAVs are uniform in a cube of side 5 n^(1/3) m, as in `topology_timing`.
//! `--dense` also runs the dense greedy (n^3: about 40 s at n = 1000). This prints figures; nothing
//! asserts them (DESIGN: speed is measured, not tested).

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;
use teleswarm_agents::topology::{min_weight_rigid_graph, min_weight_rigid_graph_large, orient};

fn swarm(n: usize, seed: u64) -> Vec<(u16, Vector3<f64>)> {
    let side = 5.0 * (n as f64).cbrt();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (1..=n as u16).map(|id| (id, Vector3::from([(); 3].map(|_| rng.random_range(0.0..side))))).collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dense = args.iter().any(|a| a == "--dense");
    let seeds = args.iter().position(|a| a == "--seeds").map_or(3, |k| args[k + 1].parse().expect("--seeds S"));
    let sizes: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|(k, _)| *k == 0 || args[k - 1] != "--seeds")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() { vec![300, 1000] } else { sizes };
    println!(
        "{:>6} {:>5} {:>10} {:>10} {:>9} {:>9} {:>10} {:>9} {:>10} {:>6}",
        "n", "seed", "large", "orient", "dense", "same", "candidates", "radius", "nonzeros", "cert"
    );
    for n in sizes {
        for seed in 0..seeds {
            let q = swarm(n, seed);
            let t0 = Instant::now();
            let g = min_weight_rigid_graph_large(&q, None, |_, _| true, |_, _| {}).expect("random swarms are rigid");
            let large = t0.elapsed();
            let t0 = Instant::now();
            let _ = orient(&g.graph, 1);
            let orient_t = t0.elapsed();
            let (dense_t, same) = if dense {
                let t0 = Instant::now();
                let d = min_weight_rigid_graph(&q, |_, _| true).expect("random swarms are rigid");
                let edges = |e: &[(u16, u16, f64)]| e.iter().map(|&(a, b, _)| (a, b)).collect::<Vec<_>>();
                (format!("{:.3?}", t0.elapsed()), (edges(&d.edges) == edges(&g.graph.edges)).to_string())
            } else {
                ("-".into(), "-".into())
            };
            println!(
                "{n:>6} {seed:>5} {:>10.3?} {:>10.3?} {dense_t:>9} {same:>9} {:>10} {:>9.3} {:>10} {:>6}",
                large, orient_t, g.candidates, g.rule.radius_m, g.nonzeros, g.certified
            );
        }
    }
}
