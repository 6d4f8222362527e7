//! The command line: exit statuses and messages a user sees.

mod common;
use common::teleswarm;

/// The default scenario is valid; Theorem 1 does not cover it (tests/check_verdicts.rs says why),
/// so `check` prints the conditions and no certificate, and exits 0.
#[test]
fn check_passes_on_the_default_scenario() {
    let out = teleswarm().arg("check").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("(22.1)") && text.contains("(22.2)") && text.contains("paper (45)"));
    assert!(text.contains("conservative") && text.contains("uav5") && text.contains("not covered by Theorem 1"));
    assert!(!text.contains("all conditions hold"), "{text}");
}

/// The graph `check` computes for the default scenario is the one the run flies first, which
/// config/tests/stability.rs writes down (`FLOWN_EPOCH_1`) to check Theorem 1 on it.
#[test]
fn check_uses_the_persistent_graph_the_default_scenario_flies_first() {
    let g = teleswarm::check::initial_graph(&teleswarm_config::default_scenario()).unwrap();
    let flown: Vec<(u16, Vec<u16>)> =
        vec![(1, vec![]), (2, vec![1, 4, 5]), (3, vec![1]), (4, vec![1, 3]), (5, vec![1, 3, 4])];
    assert_eq!(g, flown, "update FLOWN_EPOCH_1 in config/tests/stability.rs with it");
}

#[test]
fn check_fails_when_a_condition_fails_unless_expected() {
    // A run the theorem covers: the paper's law on the complete graph.
    let covered = ["--set", "formation.variant=\"paper\"", "--set", "formation.topology=\"full\""];
    let out = teleswarm().arg("check").args(covered).args(["--set", "gains.beta=0.5"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stdout));
    assert!(String::from_utf8_lossy(&out.stdout).contains("FAIL"));
    let out = teleswarm()
        .arg("check")
        .args(covered)
        .args(["--set", "gains.beta=0.5", "--set", "stability.expect_unstable=true"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
}

#[test]
fn a_bad_scenario_gets_one_message_and_nothing_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, teleswarm_config::DEFAULT_SCENARIO_TOML.replacen("k_s = 1.0", "k_s = -1.0", 1)).unwrap();
    let out_dir = tmp.path().join("out");
    let out = teleswarm().arg("run").arg(&bad).arg("--out").arg(&out_dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "one message: {err}");
    assert!(err.contains("bad.toml") && err.contains("gains.k_s") && err.contains("> 0"), "{err}");
    assert!(!out_dir.exists(), "nothing is written for a bad scenario");
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1, "no staging directory left behind");
}

#[test]
fn an_unknown_override_key_is_named() {
    let out = teleswarm().args(["check", "--set", "gains.k_x=1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--set gains.k_x=1") && err.contains("gains.k_x") && err.contains("unknown field"), "{err}");
}

// ----- teleswarm topology -----

/// The paper's initial positions (section 5, ERRATA): UAV1 leads.
const PAPER_CSV: &str = "id,x,y,z\n1,3,3,2.5\n2,0,0,0\n3,6,4,0\n4,0,5,0\n5,5,0,-1\n";

fn topology_of(name: &str, content: &str, extra: &[&str]) -> (Option<i32>, String, String) {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join(name);
    std::fs::write(&path, content).unwrap();
    let out = teleswarm().arg("topology").arg(&path).args(extra).output().unwrap();
    let (o, e) = (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned());
    (out.status.code(), o, e)
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

#[test]
fn topology_of_the_papers_positions_is_k5_minus_uav2_uav3() {
    let (code, text, err) = topology_of("paper.csv", PAPER_CSV, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(text.contains("9 edges, rank 9 of 9, total length 45.934 m, leader uav1"), "{text}");
    assert!(text.contains("out-degree: uav1=0"), "{text}");

    let (code, text, err) = topology_of("paper.csv", PAPER_CSV, &["--json"]);
    assert_eq!(code, Some(0), "{err}");
    let j = json(&text);
    let edges: Vec<(u64, u64)> =
        j["edges"].as_array().unwrap().iter().map(|e| (e["a"].as_u64().unwrap(), e["b"].as_u64().unwrap())).collect();
    let mut expected: Vec<(u64, u64)> =
        (1..=5).flat_map(|a| (a + 1..=5).map(move |b| (a, b))).filter(|&e| e != (2, 3)).collect();
    let mut got = edges.clone();
    got.sort();
    expected.sort();
    assert_eq!(got, expected, "K5 minus uav2-uav3");
    let total: f64 = j["edges"].as_array().unwrap().iter().map(|e| e["weight"].as_f64().unwrap()).sum();
    assert!((j["total_weight"].as_f64().unwrap() - 45.934).abs() < 5e-4 && (total - 45.934).abs() < 5e-4);
    assert_eq!((j["rank"].as_u64(), j["leader"].as_u64()), (Some(9), Some(1)));
    // Out-degrees 0, 1, 2, 3, 3 and every arc is a chosen edge.
    let mut degrees: Vec<u64> = j["out_degree"].as_object().unwrap().values().map(|d| d.as_u64().unwrap()).collect();
    degrees.sort();
    assert_eq!(degrees, [0, 1, 2, 3, 3]);
    assert_eq!(j["out_degree"]["1"], 0, "the leader hears nobody");
    let arcs = j["directed"].as_array().unwrap();
    assert_eq!(arcs.len(), 9);
    for a in arcs {
        let (f, t) = (a["from"].as_u64().unwrap(), a["to"].as_u64().unwrap());
        assert!(edges.contains(&(f.min(t), f.max(t))), "{a}");
    }

    // The same as JSON input, told by its content (no extension).
    let as_json = r#"[{"id":1,"x":3,"y":3,"z":2.5},{"id":2,"x":0,"y":0,"z":0},{"id":3,"x":6,"y":4,"z":0},
        {"id":4,"x":0,"y":5,"z":0},{"id":5,"x":5,"y":0,"z":-1}]"#;
    let (code, text2, err) = topology_of("positions", as_json, &["--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(json(&text2), j);
}

/// Rows the rank tolerance refused: none for the paper's positions; some for 16 UAVs within 1.5e-7 m
/// of a plane 100 m across (agents/tests/topology.rs checks the count against exact arithmetic).
#[test]
fn topology_says_how_many_edges_the_rank_tolerance_refused() {
    use rand::{RngExt, SeedableRng};
    let (code, text, err) = topology_of("paper.csv", PAPER_CSV, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        text.contains("refused by the rank tolerance (sine at most 1e-9, above rounding): 0 candidate edges\n"),
        "{text}"
    );
    let (_, text, _) = topology_of("paper.csv", PAPER_CSV, &["--json"]);
    assert_eq!(json(&text)["refused_by_tolerance"], serde_json::json!({"count": 0, "smallest_sine": null}));

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let mut at = || rng.random_range(-50.0..50.0);
    let mut csv = String::from("id,x,y,z\n");
    for id in 1..=16 {
        let (x, y, z) = (at(), at(), 3e-9 * at());
        csv += &format!("{id},{x},{y},{z}\n");
    }
    let (code, text, err) = topology_of("flat.csv", &csv, &["--json"]);
    assert_eq!(code, Some(0), "{err}");
    let r = &json(&text)["refused_by_tolerance"];
    let (count, sine) = (r["count"].as_u64().unwrap(), r["smallest_sine"].as_f64().unwrap());
    assert!(count > 0 && sine > 0.0 && sine <= 1e-9, "{r}");
    let (_, text, _) = topology_of("flat.csv", &csv, &[]);
    let line = format!("above rounding): {count} candidate edges, smallest sine {sine:.3e}\n");
    assert!(text.contains(&line), "{line} not in {text}");
}

#[test]
fn topology_refuses_more_uavs_than_its_limit_naming_it() {
    let csv: String = std::iter::once("id,x,y,z\n".to_string())
        .chain((1..=20_001).map(|id| format!("{id},{},{},{}\n", id % 30, (id / 30) % 30, id / 900)))
        .collect();
    let (code, text, err) = topology_of("big.csv", &csv, &[]);
    assert_eq!((code, text.as_str()), (Some(2), ""), "{err}");
    assert!(err.contains("20001 UAVs") && err.contains("takes at most 20000") && err.contains("n^1.6"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

/// Above 100 UAVs the large-swarm computation runs: it says so, and its graph is the dense greedy's.
#[test]
fn topology_of_a_large_swarm_names_its_candidates_and_is_todays_graph() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let side = 5.0 * 160f64.cbrt();
    let q: Vec<(u16, nalgebra::Vector3<f64>)> =
        (1..=160).map(|id| (id, nalgebra::Vector3::from([(); 3].map(|_| rng.random_range(0.0..side))))).collect();
    let csv: String = std::iter::once("id,x,y,z\n".to_string())
        .chain(q.iter().map(|(id, p)| format!("{id},{:?},{:?},{:?}\n", p.x, p.y, p.z)))
        .collect();
    let (code, text, err) = topology_of("swarm.csv", &csv, &["--json"]);
    assert_eq!(code, Some(0), "{err}");
    let j = json(&text);
    assert_eq!(j["candidates"]["certified"], true, "{}", j["candidates"]);
    assert_eq!(j["candidates"]["nearest"], 12);
    assert_eq!(j["refused_by_tolerance"], serde_json::Value::Null);
    let dense = teleswarm_agents::topology::min_weight_rigid_graph(&q, |_, _| true).unwrap();
    let got: Vec<(u64, u64)> =
        j["edges"].as_array().unwrap().iter().map(|e| (e["a"].as_u64().unwrap(), e["b"].as_u64().unwrap())).collect();
    let want: Vec<(u64, u64)> = dense.edges.iter().map(|e| (e.0 as u64, e.1 as u64)).collect();
    assert_eq!(got, want);
    let (_, text, _) = topology_of("swarm.csv", &csv, &[]);
    assert!(
        text.contains("160 UAVs: exact sparse rank (modulo 2^61 - 1) over ") && text.contains("12 nearest"),
        "{text}"
    );
    assert!(text.contains("the same graph as the greedy over every usable pair"), "{text}");
}

#[test]
fn a_byte_order_mark_before_the_header_is_accepted() {
    let (code, text, err) = topology_of("paper.csv", PAPER_CSV, &[]);
    let (bom_code, bom_text, bom_err) = topology_of("bom.csv", &format!("\u{feff}{PAPER_CSV}"), &[]);
    assert_eq!((code, bom_code), (Some(0), Some(0)), "{err}\n{bom_err}");
    assert_eq!(bom_text, text);
}

#[test]
fn topology_of_a_coplanar_swarm_is_an_error_naming_the_cause() {
    let flat = "id,x,y,z\n1,0,0,1\n2,4,0,1\n3,0,4,1\n4,4,4,1\n5,2,7,1\n";
    let (code, text, err) = topology_of("flat.csv", flat, &[]);
    assert_eq!(code, Some(1), "{text}");
    assert!(err.contains("flat.csv") && err.contains("coplanar"), "{err}");
    assert!(text.is_empty(), "nothing on stdout: {text}");
}

#[test]
fn topology_rejects_bad_positions_naming_the_file_the_line_and_the_field() {
    for (name, content, wants) in [
        ("bad.csv", "id,x,y,z\n1,0,0,0\n2,1,x,0\n", &["bad.csv", "line 3", "field `y`", "not a number"][..]),
        ("bad.csv", "id,x,y\n1,0,0\n", &["line 1", "expected `id,x,y,z`"][..]),
        ("bad.csv", "id,x,y,z\n1,0,0,0\n2,1,1\n", &["line 3", "3 fields, expected 4"][..]),
        ("bad.csv", "id,x,y,z\n1,0,0,0\n0,1,1,1\n", &["line 3", "field `id`", "1..=65535"][..]),
        ("bad.csv", "id,x,y,z\n1,0,0,0\n2,1,1,inf\n", &["line 3", "field `z`", "finite"][..]),
        (
            "dup.csv",
            "id,x,y,z\n1,0,0,0\n2,1,1,1\n1,5,5,5\n",
            &["dup.csv", "line 4", "id 1 appears twice", "line 2"][..],
        ),
        ("one.csv", "id,x,y,z\n1,0,0,0\n", &["one.csv", "at least 2 UAVs"][..]),
        (
            "bad.json",
            r#"[{"id":1,"x":0,"y":0,"z":0},{"id":2,"x":1,"y":1}]"#,
            &["bad.json", "line 1", "missing field `z`"][..],
        ),
        ("bad.json", r#"[{"id":1,"x":0,"y":0,"z":0},{"id":2,"x":1,"y":1,"z":1e999}]"#, &["bad.json", "column"][..]),
        (
            "dup.json",
            r#"[{"id":3,"x":0,"y":0,"z":0},{"id":3,"x":1,"y":1,"z":1}]"#,
            &["entry [1]", "id 3 appears twice"][..],
        ),
    ] {
        let (code, text, err) = topology_of(name, content, &[]);
        assert_eq!(code, Some(2), "{content}: {text}");
        assert_eq!(err.trim().lines().count(), 1, "one message: {err}");
        for w in wants {
            assert!(err.contains(w), "`{err}` lacks `{w}`");
        }
    }
}

#[test]
fn topology_with_a_scenario_screens_edges_through_obstacles_and_beyond_the_range() {
    // Nine UAVs on both sides of the paper scenario's corner wall (x 20..28 at y = 6, z -2..4).
    let csv = "id,x,y,z\n1,22,3,0\n2,25,3,1\n3,28,2,-1\n4,31,4,0.5\n5,22,9,0.3\n6,25,9,1.5\n7,28,10,-0.5\n8,31,8,0\n\
               9,34,6,1\n";
    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("ranged.toml");
    let text =
        teleswarm_config::DEFAULT_SCENARIO_TOML.replacen("mode = \"unicast\"", "mode = \"unicast\"\nrange_m = 10.0", 1);
    std::fs::write(&scenario, text).unwrap();
    let s = teleswarm_config::load_file(&scenario).unwrap();
    let world = teleswarm_agents::obstacles::ObstacleWorld::new(&s.obstacles).unwrap();
    let pos: Vec<[f64; 3]> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
            [f[0], f[1], f[2]]
        })
        .collect();
    let at = |id: u64| nalgebra::Vector3::from(pos[id as usize - 1]);

    let (code, out, err) = topology_of("wall.csv", csv, &["--json"]);
    assert_eq!(code, Some(0), "{err}");
    let free = json(&out);
    let blocked = |j: &serde_json::Value| {
        j["edges"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| world.segment_blocked(&at(e["a"].as_u64().unwrap()), &at(e["b"].as_u64().unwrap())))
            .count()
    };
    assert!(blocked(&free) > 0, "without the scenario the lightest graph goes through the wall: {out}");

    let (code, out, err) = topology_of("wall.csv", csv, &["--json", "--scenario", scenario.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let screened = json(&out);
    assert_eq!(blocked(&screened), 0, "{out}");
    assert_eq!(screened["rank"], 3 * 9 - 6);
    assert!(screened["screened"]["through_obstacle"].as_u64().unwrap() > 0);
    assert!(screened["screened"]["beyond_range"].as_u64().unwrap() > 0);
    for e in screened["edges"].as_array().unwrap() {
        assert!(e["weight"].as_f64().unwrap() <= 10.0, "longer than the range: {e}");
    }
    assert!(screened["total_weight"].as_f64() > free["total_weight"].as_f64());

    // A range so short that the graph cannot be rigid: the screening is named, exit 1.
    let tight =
        teleswarm_config::DEFAULT_SCENARIO_TOML.replacen("mode = \"unicast\"", "mode = \"unicast\"\nrange_m = 3.5", 1);
    std::fs::write(&scenario, tight).unwrap();
    let (code, _, err) = topology_of("wall.csv", csv, &["--scenario", scenario.to_str().unwrap()]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("flexible") && err.contains("beyond the range"), "{err}");
}

/// `bench scale --set` flies every generated lattice with the override and says so; a bad
/// override is named before anything runs.
#[test]
fn bench_scale_applies_its_overrides_and_names_a_bad_one() {
    let tmp = tempfile::tempdir().unwrap();
    let out_json = tmp.path().join("scale.json");
    let far = "obstacles.flux_field.far_field_tolerance_n=1e-4";
    let out = teleswarm()
        .args(["bench", "scale", "--agents", "3", "--sim-s", "0.2", "--set", far, "--out"])
        .arg(&out_json)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains(&format!("every scenario with --set {far}")), "{text}");
    let report = json(&std::fs::read_to_string(&out_json).unwrap());
    assert_eq!(report["sets"][0], far);
    assert_eq!(report["rows"][0]["agents"], 3);
    assert!(report["rows"][0]["envelopes_per_sim_s"].as_f64().unwrap() > 0.0);

    let bad = "obstacles.flux_field.far_field_tolerance_n=0";
    let out = teleswarm().args(["bench", "scale", "--agents", "3", "--set", bad]).output().unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(said.contains("far_field_tolerance_n") && said.contains("> 0 N"), "{said}");
    assert!(!said.contains("3 agents"), "it ran before refusing: {said}");
}
