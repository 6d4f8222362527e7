//! Theorem 1 against the hand computations of ERRATA ("Controller", Theorem 1 paragraph).

use std::path::Path;
use teleswarm_config::stability::{full_graph, theorem1};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, Scenario, default_scenario, load_str_with};

/// The default scenario with the paper's own gains and P = Q = I.
fn with_paper_gains() -> Scenario {
    let sets: Vec<String> = [
        "gains.k_m=1.0",
        "gains.k_c=0.006",
        "gains.k_v=0.5",
        "stability.delta=1.0",
        "stability.epsilon=1.0",
        "gains.alpha_m=2.0",
        "gains.alpha_s=15.0",
        "gains.beta=5.0",
        "stability.p=1.0",
        "stability.q=1.0",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    load_str_with(DEFAULT_SCENARIO_TOML, "paper-gains", Path::new("."), &sets).unwrap()
}

#[test]
fn master_conditions_match_errata() {
    let s = with_paper_gains();
    let r = theorem1(&s, &full_graph(&s));
    // ERRATA: condition 1 gives -2 + 0.7 + 0.3 = -1.0, condition 2 gives -(0.436+15)/10 + 1.2 + 0.175 = -0.169.
    assert!((r.master[0].value - (-1.0)).abs() < 1e-12, "{}", r.master[0].value);
    assert!((r.master[1].value - (-(0.436 + 15.0) / 10.0 + 1.2 + 0.175)).abs() < 1e-12);
    assert!((r.master[1].value - (-0.169)).abs() < 1e-3);
    assert!(r.master.iter().all(|c| c.holds()));
}

#[test]
fn damping_condition_45_matches_errata_for_degree_4_and_3() {
    let s = with_paper_gains();
    let full = theorem1(&s, &full_graph(&s));
    for v in &full.vertices {
        assert_eq!(v.degree, 4);
        // ERRATA: beta > 2.404 for a degree-4 vertex with T = 1.2 s.
        assert!((v.paper_required - 2.404).abs() < 1e-9, "{}", v.paper_required);
        assert!(v.holds(), "beta = 5 holds on the full graph");
        // Conservative form: (k_c / 2) * 4 * (1.2 + 1.2).
        assert!((v.conservative_required - 0.003 * 4.0 * 2.4).abs() < 1e-12);
    }
    // A degree-3 vertex (K5 minus one edge at that vertex): beta > 1.678.
    let graph = vec![(2u16, vec![1u16, 4, 5])];
    let r = theorem1(&s, &graph);
    assert!((r.vertices[0].paper_required - 1.678).abs() < 1e-9, "{}", r.vertices[0].paper_required);
}

#[test]
fn the_papers_beta_2_fails_for_degree_4() {
    let mut s = with_paper_gains();
    s.gains.beta = 2.0;
    let r = theorem1(&s, &full_graph(&s));
    assert!(!r.all_hold());
    assert!(r.vertices.iter().all(|v| v.paper_margin() < 0.0));
}

#[test]
fn the_default_scenario_satisfies_theorem_1() {
    let s = default_scenario();
    let r = theorem1(&s, &full_graph(&s));
    assert!(r.all_hold(), "{r:?}");
}

#[test]
fn the_leader_condition_depends_on_its_effective_mass() {
    // Condition (22.2) holds only for a heavy enough effective mass m + alpha_s.
    let mut s = default_scenario();
    s.gains.alpha_s = 1e-3;
    let r = theorem1(&s, &full_graph(&s));
    assert!(!r.master[1].holds());
}
