//! Theorem 1 against the hand computations of ERRATA ("Controller", Theorem 1 paragraph).

use std::path::Path;
use teleswarm_config::stability::{full_graph, theorem1};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, Scenario, default_scenario, load_str_with};

/// The default scenario with the paper's own law (absolute damping), gains and P = Q = I.
fn with_paper_gains() -> Scenario {
    let sets: Vec<String> = [
        "formation.variant=\"paper\"",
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

/// The default variant's leader damps v_1 - r_s: its beta adds to the tracking gain, so (22.2)
/// as flown reads -(m + alpha_s)/(k_n (k_s + beta)) + Tbar_1m p + Tbar_m1 k_m^2 / (4 q), about
/// +0.037 with the default numbers: it fails (issue 11). With k_s alone it would be -0.0217.
#[test]
fn the_default_scenario_fails_22_2_as_flown() {
    let s = default_scenario();
    let r = theorem1(&s, &full_graph(&s));
    let (m, a_s, k_n, k_s, beta): (f64, f64, f64, f64, f64) = (0.436, 0.6, 10.0, 1.0, 1.3);
    let (t_m1, t_1m, k_m, p, q) = (0.7, 1.2, 0.5, 0.05, 2.0);
    let expected = -(m + a_s) / (k_n * (k_s + beta)) + t_1m * p + t_m1 * k_m * k_m / (4.0 * q);
    assert!((expected - 0.036832).abs() < 1e-6, "{expected}");
    assert!((r.master[1].value - expected).abs() < 1e-12, "{} vs {expected}", r.master[1].value);
    assert!(!r.master[1].holds());
    assert_eq!(r.tracking_gain, k_s + beta);
    // (22.1) does not involve the leader's gain: -alpha_m + Tbar_m1 q + Tbar_1m k_m^2 / (4 p).
    assert!((r.master[0].value - (-4.0 + 0.7 * 2.0 + 1.2 * 0.25 / 0.2)).abs() < 1e-12);
    // The leader has no absolute damping left; the followers keep beta.
    for v in &r.vertices {
        assert_eq!(v.beta, if v.id == 1 { 0.0 } else { beta }, "uav{}", v.id);
    }
    assert!(!r.all_hold());
}

/// No P = p I, Q = q I rescues (22.1) and (22.2) together for the default gains as flown:
/// alpha_m (m + alpha_s) = 4 x 1.036 = 4.144 against k_n (k_s + beta) (Tbar_m1 + Tbar_1m)^2
/// k_m^2 / 4 = 10 x 2.3 x 1.9^2 x 0.0625 = 5.189; with the paper variant's k_s = 1 it is 2.256.
#[test]
fn master_feasibility_is_the_closed_form_and_agrees_with_a_grid_search() {
    use teleswarm_config::stability::master_feasibility;
    let mut s = default_scenario();
    let f = master_feasibility(&s);
    assert!((f.have - 4.0 * 1.036).abs() < 1e-12 && (f.need - 10.0 * 2.3 * 1.9 * 1.9 * 0.0625).abs() < 1e-12);
    assert!(!f.feasible());
    s.formation.variant = teleswarm_config::ControllerVariant::Paper;
    let g = master_feasibility(&s);
    assert!((g.need - 10.0 * 1.0 * 1.9 * 1.9 * 0.0625).abs() < 1e-12 && g.feasible());
    // Brute force over a log grid of (p, q): some point meets both exactly when the closed form
    // says so, for both variants and alpha_m either side of the threshold.
    for (variant, alpha_m) in [("default", 4.0), ("default", 5.2), ("paper", 4.0), ("paper", 2.0), ("paper", 2.1)] {
        let mut s = default_scenario();
        s.formation.variant = if variant == "paper" {
            teleswarm_config::ControllerVariant::Paper
        } else {
            teleswarm_config::ControllerVariant::Default
        };
        s.gains.alpha_m = alpha_m;
        let mut found = false;
        for i in 0..400 {
            for j in 0..400 {
                s.stability.p = 10f64.powf(-4.0 + 5.0 * i as f64 / 399.0);
                s.stability.q = 10f64.powf(-4.0 + 5.0 * j as f64 / 399.0);
                found |= theorem1(&s, &[]).master.iter().all(|c| c.holds());
            }
        }
        let f = master_feasibility(&s);
        assert_eq!(found, f.feasible(), "{variant} alpha_m = {alpha_m}: have {} need {}", f.have, f.need);
    }
}

#[test]
fn the_leader_condition_depends_on_its_effective_mass() {
    // Condition (22.2) holds only for a heavy enough effective mass m + alpha_s: with the paper
    // variant's tracking gain k_s it holds at the default alpha_s = 0.6 kg, not at 1 g.
    let mut s = default_scenario();
    s.formation.variant = teleswarm_config::ControllerVariant::Paper;
    assert!(theorem1(&s, &full_graph(&s)).master[1].holds());
    s.gains.alpha_s = 1e-3;
    let r = theorem1(&s, &full_graph(&s));
    assert!(!r.master[1].holds());
}

/// The persistent graphs the default scenario flies (for each UAV, the UAVs it hears), from its
/// run's `topology_epoch` events: epoch 1 (the initial graph, committed at 1.008 s, flown from
/// 3.8 s; `teleswarm check` reports it) and epoch 2 (the re-optimisation committed at 109.034 s).
/// tests/cli.rs checks that `check` computes epoch 1 from the scenario.
const FLOWN_EPOCH_1: [(u16, &[u16]); 5] = [(1, &[]), (2, &[1, 4, 5]), (3, &[1]), (4, &[1, 3]), (5, &[1, 3, 4])];
const FLOWN_EPOCH_2: [(u16, &[u16]); 5] = [(1, &[]), (2, &[1, 5]), (3, &[1, 2, 5]), (4, &[2, 3, 5]), (5, &[1])];

#[test]
fn the_vertex_conditions_on_the_persistent_graphs_the_default_scenario_flies() {
    let s = default_scenario();
    let g = &s.gains;
    let st = &s.stability;
    // Every UAV link has the same delay bound; (45) per vertex of degree d, by hand:
    // paper (delta + epsilon) k_c / 2 d + d T^2 / (2 delta) - k_v, conservative (k_c / 2) d 2T.
    let t = s.link_spec(teleswarm_proto::PeerId::Uav(2), teleswarm_proto::PeerId::Uav(1)).delay_bound_s;
    assert_eq!(t, 1.2);
    let paper = |d: f64| (st.delta + st.epsilon) * g.k_c / 2.0 * d + d * t * t / (2.0 * st.delta) - g.k_v;
    let conservative = |d: f64| g.k_c / 2.0 * d * 2.0 * t;
    for (name, flown) in [("epoch 1", FLOWN_EPOCH_1), ("epoch 2", FLOWN_EPOCH_2)] {
        let graph: Vec<(u16, Vec<u16>)> = flown.iter().map(|(i, ns)| (*i, ns.to_vec())).collect();
        assert_eq!(graph.iter().map(|(_, ns)| ns.len()).sum::<usize>(), 3 * 5 - 6, "{name}: minimally persistent");
        let r = theorem1(&s, &graph);
        assert_eq!(r.position_gain, g.k_c, "{name}: the displacement law's gain");
        assert_eq!(r.vertices.len(), 5, "{name}");
        for (v, (id, ns)) in r.vertices.iter().zip(flown) {
            let d = ns.len() as f64;
            assert_eq!((v.id, v.degree), (id, ns.len()), "{name}");
            assert!(
                (v.paper_required - paper(d)).abs() < 1e-12,
                "{name} uav{id}: {} vs {}",
                v.paper_required,
                paper(d)
            );
            let c = conservative(d);
            assert!((v.conservative_required - c).abs() < 1e-12, "{name} uav{id}: {} vs {c}", v.conservative_required);
        }
        // The leader hears nobody: only -k_v is left of (45), the loosest vertex of all. Its beta
        // tracks r_s in the default variant, so its own damping is 0: paper (45) holds, the
        // conservative form (0 > 0) does not.
        assert_eq!(r.vertices[0].paper_required, -g.k_v, "{name}");
        assert_eq!((r.vertices[0].beta, r.vertices[0].conservative_margin()), (0.0, 0.0), "{name}");
        assert!(r.vertices[1..].iter().all(|v| v.holds()), "{name}: every follower's conditions hold");
    }
    // Degree 3 is the most any vertex of the flown graphs hears: the tightest follower margin, 0.520.
    let worst = theorem1(&s, &FLOWN_EPOCH_1.iter().map(|(i, ns)| (*i, ns.to_vec())).collect::<Vec<_>>())
        .vertices
        .iter()
        .skip(1)
        .map(|v| v.paper_margin())
        .fold(f64::INFINITY, f64::min);
    assert!((worst - (g.beta - paper(3.0))).abs() < 1e-12 && (worst - 0.520).abs() < 5e-4, "{worst}");
}
