//! What one flux-field force costs, summed exactly and with the far field at several tolerances,
//! at the 50 UAV positions of `teleswarm bench scale --agents 50` without their 0.1 m jitter (a
//! lattice 2 m apart from the origin, 6 m or more from the default scenario's obstacles), with the
//! largest error found there.
//!
//! `cargo run --release -p teleswarm-agents --example far_field_cost`. This prints figures;
//! nothing asserts them (DESIGN: speed is measured).

use nalgebra::Vector3;
use std::time::Instant;
use teleswarm_agents::obstacles::{FluxField, ObstacleWorld};

const REPEATS: usize = 7;
const SWEEPS: usize = 100;

fn main() {
    let s = teleswarm_config::default_scenario();
    let world = ObstacleWorld::new(&s.obstacles).expect("the default obstacles");
    let field = |t: Option<f64>| {
        let params = teleswarm_config::FluxField { far_field_tolerance_n: t, ..s.obstacles.flux_field.clone() };
        FluxField::new(&world, &params).expect("the default field")
    };
    let points: Vec<Vector3<f64>> = (0..50)
        .map(|k| Vector3::new(2.0 * (k % 8) as f64, 2.0 * ((k / 8) % 8) as f64, 2.0 * (k / 64) as f64))
        .collect();
    let exact = field(None);
    println!("{} charges; median of {REPEATS} sweeps of {SWEEPS} x 50 forces", exact.charge_count());
    println!(
        "{:>12} {:>12} {:>14} {:>14} {:>14}",
        "tolerance N", "us/force", "cells whole", "charges apart", "max error N"
    );
    for t in [None, Some(1e-5), Some(1e-4), Some(1e-3)] {
        let f = field(t);
        let mut times: Vec<f64> = (0..REPEATS)
            .map(|_| {
                let started = Instant::now();
                let mut sink = Vector3::zeros();
                for _ in 0..SWEEPS {
                    points.iter().for_each(|q| sink += f.force(q));
                }
                std::hint::black_box(sink);
                started.elapsed().as_secs_f64() * 1e6 / (SWEEPS * points.len()) as f64
            })
            .collect();
        times.sort_by(f64::total_cmp);
        let terms: Vec<_> = points.iter().filter_map(|q| f.far_field_terms(q)).collect();
        let mean = |g: fn(&teleswarm_agents::obstacles::flux_field::Terms) -> usize| {
            if terms.is_empty() {
                "-".to_string()
            } else {
                format!("{:.0}", terms.iter().map(g).sum::<usize>() as f64 / 50.0)
            }
        };
        let error = points.iter().map(|q| (f.force(q) - exact.force(q)).norm()).fold(0.0, f64::max);
        let label = t.map_or("exact".to_string(), |t| format!("{t:e}"));
        println!(
            "{label:>12} {:>12.2} {:>14} {:>14} {error:>14.2e}",
            times[REPEATS / 2],
            mean(|t| t.cells_whole),
            mean(|t| t.charges_apart)
        );
    }
}
