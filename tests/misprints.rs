//! Tests that fail on the paper's misprints (../shared/paper/ERRATA.md), each flown or computed
//! from the default scenario, so that a regression to the printed form cannot pass:
//! - the distance law (the gradient on squared-distance errors) flown end to end holds every
//!   template distance;
//! - the delay of a sample agent i uses from j is the j -> i link's, told apart by asymmetric
//!   link delays through the information age;
//! - the square pyramid's diagonal is 2 sqrt(2) (printed sqrt(2)), its followers are coplanar, and
//!   so every K5 minus {leader, j} is flexible there while K5 is rigid.

use nalgebra::{DMatrix, Vector3};
use std::path::Path;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm_config::{DEFAULT_SCENARIO_LABEL, DEFAULT_SCENARIO_TOML, Scenario, load_str_with};

fn scenario(extra_toml: &str, overrides: &[&str]) -> Scenario {
    let text = format!("{DEFAULT_SCENARIO_TOML}\n{extra_toml}");
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    load_str_with(&text, DEFAULT_SCENARIO_LABEL, Path::new("."), &overrides).unwrap()
}

fn run(s: &Scenario, dir: &Path) -> serde_json::Value {
    let (_, out) = run_scenario(s, dir, RunMode { views: false, ..RunMode::INPROC }, |_| {}).unwrap();
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// The position (x, y, z) in the last row of `trace/<peer>.csv`.
fn last_position(dir: &Path, peer: &str) -> Vector3<f64> {
    let text = std::fs::read_to_string(dir.join(format!("trace/{peer}.csv"))).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let last: Vec<f64> = text.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    let at = |c: &str| last[header.iter().position(|h| *h == c).unwrap()];
    Vector3::new(at("x"), at("y"), at("z"))
}

fn template(s: &Scenario) -> Vec<Vector3<f64>> {
    s.formation.template_m.iter().map(|p| Vector3::from(*p)).collect()
}

#[test]
fn the_distance_law_flown_end_to_end_holds_every_template_distance() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("", &["formation.law=\"distance\""]);
    run(&s, &tmp.path().join("run"));
    let t = template(&s);
    let q: Vec<Vector3<f64>> =
        s.uav_ids().iter().map(|id| last_position(&tmp.path().join("run"), &format!("uav{id}"))).collect();
    let mut worst = 0.0f64;
    for i in 0..q.len() {
        for j in i + 1..q.len() {
            let err = ((q[i] - q[j]).norm() - (t[i] - t[j]).norm()).abs();
            worst = worst.max(err);
        }
    }
    println!("distance law: worst pairwise distance error at the end {worst:.4} m");
    assert!(worst < 0.1, "the distance law does not hold the template's distances: worst error {worst} m");
}

#[test]
fn a_sample_from_j_is_as_old_as_the_j_to_i_link_makes_it() {
    // uav2 -> uav3 slow, uav3 -> uav2 fast: uav3 steers by old news of uav2, uav2 by fresh news of uav3.
    let links = "[[network.links]]\nfrom = \"uav2\"\nto = \"uav3\"\ndelay = { process = \"constant\", value_s = 0.6 }\n\
                 delay_bound_s = 0.6\n\n[[network.links]]\nfrom = \"uav3\"\nto = \"uav2\"\n\
                 delay = { process = \"constant\", value_s = 0.05 }\ndelay_bound_s = 0.05\n";
    let s = scenario(links, &["duration_s=20", "metrics.final_hover_s=5", "formation.topology=\"full\""]);
    let tmp = tempfile::tempdir().unwrap();
    let summary = run(&s, &tmp.path().join("run"));
    let age = |link: &str| {
        let a = &summary["information_age"][link];
        assert!(a["used"].as_u64().unwrap() > 0, "{link} was steered by: {a}");
        (a["mean_s"].as_f64().unwrap(), a["max_s"].as_f64().unwrap())
    };
    let (slow_mean, _) = age("uav2->uav3");
    let (fast_mean, fast_max) = age("uav3->uav2");
    println!("age of uav2's samples at uav3 {slow_mean:.4} s, of uav3's at uav2 {fast_mean:.4} s (max {fast_max:.4})");
    assert!(slow_mean >= 0.6, "uav3 used uav2's samples younger than the uav2 -> uav3 delay: {slow_mean}");
    assert!(fast_max < 0.6, "uav2 used uav3's samples as old as the other direction's delay: {fast_max}");
}

/// The rank of the rigidity matrix of `edges` over `p` (one row per edge, SVD with a tolerance far
/// above rounding and far below the framework's smallest non-zero singular value).
fn rigidity_rank(p: &[Vector3<f64>], edges: &[(usize, usize)]) -> usize {
    let mut m = DMatrix::<f64>::zeros(edges.len(), 3 * p.len());
    for (row, &(i, j)) in edges.iter().enumerate() {
        let d = p[i] - p[j];
        for k in 0..3 {
            m[(row, 3 * i + k)] = d[k];
            m[(row, 3 * j + k)] = -d[k];
        }
    }
    m.singular_values().iter().filter(|&&s| s > 1e-9).count()
}

#[test]
fn the_pyramid_has_the_corrected_diagonal_and_every_k5_minus_a_leader_edge_is_flexible() {
    let s = scenario("", &[]);
    let p = template(&s);
    let leader = usize::from(s.formation.leader) - 1;
    let followers: Vec<usize> = (0..p.len()).filter(|&i| i != leader).collect();
    // The distances of ERRATA: leader to follower sqrt(6), side 2, diagonal 2 sqrt(2).
    let mut distances: Vec<f64> = Vec::new();
    for (a, &i) in followers.iter().enumerate() {
        assert!(((p[i] - p[leader]).norm() - 6f64.sqrt()).abs() < 1e-9, "leader to uav{}", i + 1);
        for &j in &followers[a + 1..] {
            distances.push((p[i] - p[j]).norm());
        }
    }
    distances.sort_by(f64::total_cmp);
    let want = [2.0, 2.0, 2.0, 2.0, 8f64.sqrt(), 8f64.sqrt()];
    assert!(distances.iter().zip(want).all(|(d, w)| (d - w).abs() < 1e-9), "{distances:?}");
    // The followers are coplanar.
    let (a, b, c, d) = (p[followers[0]], p[followers[1]], p[followers[2]], p[followers[3]]);
    assert!((b - a).cross(&(c - a)).dot(&(d - a)).abs() < 1e-9);
    let k5: Vec<(usize, usize)> = (0..5).flat_map(|i| (i + 1..5).map(move |j| (i, j))).collect();
    assert_eq!(rigidity_rank(&p, &k5), 3 * 5 - 6, "K5 is rigid");
    for &j in &followers {
        let without: Vec<(usize, usize)> =
            k5.iter().copied().filter(|&(a, b)| (a, b) != (leader.min(j), leader.max(j))).collect();
        assert_eq!(rigidity_rank(&p, &without), 3 * 5 - 7, "K5 minus {{leader, uav{}}} is flexible", j + 1);
    }
}
