//! `teleswarm check`'s three outcomes (holds, fails, not covered by Theorem 1), each on a
//! scenario built for it, with the margins recomputed here from the numbers alone.

mod common;
use common::teleswarm;
use std::path::Path;
use teleswarm::check::{Verdict, check};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, Scenario, load_str_with};

/// The default scenario with `sets` applied, as `--set` would.
fn scenario(sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    load_str_with(DEFAULT_SCENARIO_TOML, "test", Path::new("."), &sets).unwrap()
}

/// The default numbers: m, alpha_s, k_n, k_s, beta, Tbar_m1, Tbar_1m, k_m, alpha_m, p, q,
/// delta, epsilon, k_v, k_c, Tbar_ij.
const M: f64 = 0.436;
const ALPHA_S: f64 = 0.6;
const K_N: f64 = 10.0;
const K_S: f64 = 1.0;
const BETA: f64 = 1.3;
const T_M1: f64 = 0.7;
const T_1M: f64 = 1.2;
const K_M: f64 = 0.5;
const ALPHA_M: f64 = 4.0;
const P: f64 = 0.05;
const Q: f64 = 2.0;
const DELTA: f64 = 4.24;
const EPSILON: f64 = 0.1;
const K_V: f64 = 0.25;
const K_C: f64 = 0.08;
const T_IJ: f64 = 1.2;

fn c22_1() -> f64 {
    -ALPHA_M + T_M1 * Q + T_1M * K_M * K_M / (4.0 * P)
}
fn c22_2(k: f64) -> f64 {
    -(M + ALPHA_S) / (K_N * k) + T_1M * P + T_M1 * K_M * K_M / (4.0 * Q)
}
/// (45) as printed and the conservative form, for a vertex hearing `d` UAVs over 1.2 s links.
fn required(d: f64) -> (f64, f64) {
    let paper = (DELTA + EPSILON) * K_C / 2.0 * d + d * T_IJ * T_IJ / (2.0 * DELTA) - K_V;
    (paper, K_C / 2.0 * d * 2.0 * T_IJ)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// The paper's law (absolute damping) on the complete graph, with the default gains: every
/// condition holds, and the proof covers the run.
#[test]
fn the_paper_law_on_the_complete_graph_holds_with_these_margins() {
    let s = scenario(&["formation.variant=\"paper\"", "formation.topology=\"full\""]);
    let out = check(&s, "test");
    assert_eq!(out.verdict, Verdict::Holds, "{}", out.text);
    assert_eq!(out.exit_code, 0);
    assert_eq!(out.graphs.len(), 1, "{}", out.text);
    let r = &out.graphs[0].report;
    assert!(close(r.master[0].value, c22_1()) && close(c22_1(), -1.1), "{}", r.master[0].value);
    assert!(close(r.master[1].value, c22_2(K_S)) && (c22_2(K_S) + 0.021725).abs() < 1e-9);
    let (paper, conservative) = required(4.0);
    assert!((paper - 1.123645).abs() < 1e-6, "{paper}");
    for v in &r.vertices {
        assert_eq!((v.degree, v.beta), (4, BETA), "uav{}", v.id);
        assert!(close(v.paper_margin(), BETA - paper) && close(v.conservative_margin(), BETA - conservative));
    }
    assert!(out.text.contains("all conditions hold"), "{}", out.text);
    assert!(out.text.contains("the yaw consensus, eqs 20-21 as corrected, is outside the proof"), "{}", out.text);
    assert!(!out.text.contains("not covered"), "{}", out.text);
}

/// The same with beta = 1.0: (45) needs 1.1236 at degree 4, so every vertex fails by 0.1236,
/// and `check` exits 1 (0 when the scenario says it expects it).
#[test]
fn a_covered_run_whose_damping_is_too_small_fails() {
    let sets = ["formation.variant=\"paper\"", "formation.topology=\"full\"", "gains.beta=1.0"];
    let out = check(&scenario(&sets), "test");
    assert_eq!(out.verdict, Verdict::Fails, "{}", out.text);
    assert_eq!(out.exit_code, 1);
    let (paper, conservative) = required(4.0);
    for v in &out.graphs[0].report.vertices {
        assert!(close(v.paper_margin(), 1.0 - paper) && v.paper_margin() < 0.0, "uav{}", v.id);
        assert!(close(v.conservative_margin(), 1.0 - conservative) && v.conservative_margin() > 0.0);
    }
    assert!(out.text.contains("FAIL") && !out.text.contains("all conditions hold"), "{}", out.text);
    let mut s = scenario(&sets);
    s.stability.expect_unstable = true;
    assert_eq!(check(&s, "test").exit_code, 0);
}

/// The default scenario: relative damping, a directed graph that switches in flight. It is not
/// covered, and its conditions, evaluated for the law as flown on both graphs it can fly at
/// t = 0 (the complete bootstrap graph and the first persistent graph), are these.
#[test]
fn the_default_scenario_is_not_covered_and_says_why() {
    let out = check(&scenario(&[]), "test");
    let Verdict::NotCovered(why) = &out.verdict else { panic!("{}", out.text) };
    assert_eq!(out.exit_code, 0, "{}", out.text);
    let has = |w: &str| why.iter().any(|x| x.contains(w));
    assert!(has("variant = \"default\"") && has("directed") && has("switches in flight"), "{why:?}");
    assert_eq!(why.len(), 3, "{why:?}");
    assert!(out.text.contains("not covered by Theorem 1") && !out.text.contains("all conditions hold"));
    // (22.2) with the leader's tracking gain as flown, k_s + beta = 2.3: +0.0368, it fails.
    let r = &out.graphs[0].report;
    assert!(close(r.master[1].value, c22_2(K_S + BETA)) && (c22_2(K_S + BETA) - 0.036832).abs() < 1e-6);
    // Two graphs: the complete bootstrap graph, then the first persistent one (tests/cli.rs).
    assert_eq!(out.graphs.len(), 2, "{}", out.text);
    assert!(out.graphs[0].label.starts_with("bootstrap"));
    let first: Vec<(u16, Vec<u16>)> =
        vec![(1, vec![]), (2, vec![1, 4, 5]), (3, vec![1]), (4, vec![1, 3]), (5, vec![1, 3, 4])];
    assert_eq!(out.graphs[1].hears, first);
    for g in &out.graphs {
        for v in &g.report.vertices {
            let beta = if v.id == 1 { 0.0 } else { BETA };
            let (paper, conservative) = required(v.degree as f64);
            assert_eq!(v.beta, beta, "{} uav{}", g.label, v.id);
            assert!(close(v.paper_margin(), beta - paper), "{} uav{}", g.label, v.id);
            assert!(close(v.conservative_margin(), beta - conservative), "{} uav{}", g.label, v.id);
        }
    }
    // The bootstrap leader, degree 4 with no absolute damping, misses (45) by its whole requirement.
    assert!(close(out.graphs[0].report.vertices[0].paper_margin(), -required(4.0).0));
}

/// Each reason on its own, on runs built to have only it: the one the paper's law on the
/// complete graph would otherwise pass (every condition evaluated holds, yet no certificate).
#[test]
fn each_reason_alone_withholds_the_certificate() {
    let base = ["formation.variant=\"paper\"", "formation.topology=\"full\""];
    let cases: [(&str, &str); 7] = [
        ("formation.topology=\"min-weighted\"", "switches in flight"),
        ("formation.law=\"distance\"", "displacement law"),
        ("network.uav_to_uav.loss={ model = \"bernoulli\", p = 0.01 }", "network.uav_to_uav loses messages"),
        ("formation.variant=\"default\"", "relative to a reference"),
        ("faults=[{ kind = \"link-down\", from = \"uav2\", to = \"uav3\", at_s = 5.0, until_s = 6.0 }]", "[[faults]]"),
        ("avoidance.enabled=true", "avoidance.radius_m = 1.3 m"),
        ("operator.feedback=\"swarm-force\"", "the proof (eqs 25-45) is for eq. (18) alone"),
    ];
    for (set, reason) in cases {
        let mut sets = base.to_vec();
        sets.push(set);
        let out = check(&scenario(&sets), "test");
        let Verdict::NotCovered(why) = &out.verdict else { panic!("{set}: {}", out.text) };
        assert_eq!(why.len(), 1, "{set}: {why:?}");
        assert!(why[0].contains(reason), "{set}: {why:?}");
        assert!(!out.text.contains("all conditions hold"), "{set}: {}", out.text);
    }
    // min-weighted is undirected: no "directed" reason, though its graph differs from the bootstrap.
    let out = check(&scenario(&["formation.variant=\"paper\"", "formation.topology=\"min-weighted\""]), "t");
    assert_eq!(out.graphs.len(), 2);
    assert_eq!(out.graphs[1].hears.iter().map(|(_, h)| h.len()).sum::<usize>(), 2 * (3 * 5 - 6));
    // persistent with the paper's law: directed, and switching.
    let out = check(&scenario(&["formation.variant=\"paper\"", "formation.topology=\"persistent\""]), "t");
    let Verdict::NotCovered(why) = &out.verdict else { panic!("{}", out.text) };
    assert_eq!(why.len(), 2, "{why:?}");
    assert!(why[0].contains("the initial persistent (from the first switch) graph is directed"), "{why:?}");
}

/// What the command prints for the default scenario: both graphs, the feasibility of (22.1) and
/// (22.2) for any scalar P, Q, and no certificate.
#[test]
fn the_cli_prints_no_certificate_for_the_default_scenario() {
    let out = teleswarm().arg("check").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("graph bootstrap (complete, until the first switch)"), "{text}");
    assert!(text.contains("graph initial persistent (from the first switch)"), "{text}");
    assert!(text.contains("k_s = 2.3000 = k_s + beta"), "{text}");
    assert!(text.contains("4.1440 <= 5.1894 (none does: the gains must change)"), "{text}");
    assert!(text.contains("not covered by Theorem 1:") && !text.contains("all conditions hold"), "{text}");
}
