//! Sanity limits (config/src/limits.rs) and the validation gaps of issue 12: each refusal names
//! the file, the dotted key and what is allowed.

use std::path::Path;
use teleswarm_config::limits::{MAX_COORDINATE_M, MAX_DURATION_S};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str_with};

/// The default scenario with `--set`-style overrides: the error message, or a panic if accepted.
fn refused(overrides: &[&str]) -> String {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    match load_str_with(DEFAULT_SCENARIO_TOML, "bad.toml", Path::new("."), &o) {
        Ok(_) => panic!("accepted {overrides:?}"),
        Err(e) => e.to_string(),
    }
}

fn accepted(overrides: &[&str]) {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    if let Err(e) = load_str_with(DEFAULT_SCENARIO_TOML, "ok.toml", Path::new("."), &o) {
        panic!("refused {overrides:?}: {e}");
    }
}

fn assert_mentions(msg: &str, parts: &[&str]) {
    assert!(msg.starts_with("bad.toml"), "message does not name the file: {msg}");
    assert_eq!(msg.lines().count(), 1, "one message, one line: {msg}");
    for p in parts {
        assert!(msg.contains(p), "message `{msg}` lacks `{p}`");
    }
}

#[test]
fn a_duration_beyond_the_limit_is_refused_with_the_limit() {
    assert_eq!(MAX_DURATION_S, 1e6);
    for d in ["1e300", "1.0000001e6", "2e6"] {
        let m = refused(&[&format!("duration_s={d}")]);
        assert_mentions(&m, &["`duration_s`", "at most 1e6 s"]);
    }
    accepted(&["duration_s=1e6", "metrics.final_hover_s=20.0"]);
}

#[test]
fn a_duration_under_one_control_period_is_refused() {
    // The default control rate is 200 Hz: one period is 5 ms.
    let m = refused(&["duration_s=0.004", "metrics.final_hover_s=0.004"]);
    assert_mentions(&m, &["`duration_s`", "one control period", "time.control_rate_hz", "0.005"]);
    accepted(&["duration_s=0.005", "metrics.final_hover_s=0.005"]);
}

#[test]
fn a_uav_starting_inside_an_obstacle_is_refused_with_its_key() {
    // The corner's first wall: centre (24, 6, 1), half extents (4, 0.2, 3).
    let m = refused(&["uavs[1].initial_position_m=[24.0, 6.1, 1.0]"]);
    assert_mentions(&m, &["`uavs[1].initial_position_m`", "inside obstacle `corner`", "obstacles.list[0].parts[0]"]);
    // The column: radius 0.8 around (42, 2).
    let m = refused(&["uavs[4].initial_position_m=[42.5, 2.0, 0.0]"]);
    assert_mentions(&m, &["`uavs[4].initial_position_m`", "inside obstacle `column`"]);
    accepted(&["uavs[4].initial_position_m=[42.9, 2.0, 0.0]"]);
}

#[test]
fn two_uavs_at_the_same_point_are_refused() {
    let m = refused(&["uavs[1].initial_position_m=[3.0, 3.0, 2.5]"]);
    assert_mentions(&m, &["`uavs[1].initial_position_m`", "0.000 m from uav1", "2 x airframe.arm_length_m = 0.36 m"]);
    let m = refused(&["uavs[1].initial_position_m=[3.0, 3.0, 2.2]"]);
    assert_mentions(&m, &["`uavs[1].initial_position_m`", "0.300 m from uav1"]);
}

#[test]
fn coordinates_beyond_the_limit_are_refused_not_coincident() {
    assert_eq!(MAX_COORDINATE_M, 1e6);
    let m = refused(&["uavs[0].initial_position_m=[1e300, 0.0, 0.0]", "uavs[1].initial_position_m=[1e300, 1.0, 0.0]"]);
    assert_mentions(&m, &["`uavs[0].initial_position_m[0]`", "within +-1e6 m"]);
    let m = refused(&["obstacles.list[1].parts[0].center_m=[0.0, -2e6, 1.0]"]);
    assert_mentions(&m, &["`obstacles.list[1].parts[0].center_m[1]`", "within +-1e6 m"]);
    let m = refused(&["radio.ground_station_m=[0.0, 0.0, 1e7]"]);
    assert_mentions(&m, &["`radio.ground_station_m[2]`"]);
    let m = refused(&["formation.template_m[2]=[5e6, 0.0, 0.0]"]);
    assert_mentions(&m, &["`formation.template_m[2][0]`"]);
    let m = refused(&["obstacles.list[1].parts[0].radius_m=1e8"]);
    assert_mentions(&m, &["`obstacles.list[1].parts[0]`", "at most 1e6 m"]);
}

#[test]
fn any_huge_number_is_refused_with_its_key() {
    let m = refused(&["gains.k_c=1e300"]);
    assert_mentions(&m, &["`gains.k_c`", "at most 1e9 in magnitude"]);
    let m = refused(&["radio.e_elec_j_per_bit=1e200"]);
    assert_mentions(&m, &["`radio.e_elec_j_per_bit`", "at most 1e9"]);
    let m = refused(&["metrics.pass_axis=[1e-300, 0.0, 0.0]"]);
    assert_mentions(&m, &["`metrics.pass_axis`", "direction"]);
}

#[test]
fn loss_none_refuses_a_probability() {
    let m = refused(&["network.uav_to_uav.loss={ model = \"none\", p = 0.1 }"]);
    assert_mentions(&m, &["network.uav_to_uav.loss", "unknown field `p`"]);
    accepted(&["network.uav_to_uav.loss={ model = \"none\" }"]);
    // A per-link override is parsed the same way.
    let link = "network.links=[{from = \"uav1\", to = \"uav2\", delay = { process = \"constant\", value_s = 0.1 }, delay_bound_s = 0.2, loss = { model = \"none\", p = 0.5 }}]";
    let m = refused(&[link]);
    assert_mentions(&m, &["network.links[0].loss", "unknown field `p`"]);
}

#[test]
fn an_override_with_an_empty_key_says_so() {
    for o in ["=3", " =3", "gains..k_c=0.1", "gains.=0.1"] {
        let m = refused(&[o]);
        assert_mentions(&m, &[&format!("(--set {o})"), "KEY must be a dotted scenario key with no empty part"]);
        assert!(!m.contains("unknown field ``"), "{m}");
    }
}

#[test]
fn every_shipped_scenario_is_within_the_limits() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            teleswarm_config::load_file(&path).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

#[test]
fn an_absurd_charge_spacing_is_refused_before_anything_counts_charges() {
    // 1e-300 m used to hang run (and a dry build) counting a cylinder's cap rings one by one.
    let m = refused(&["obstacles.flux_field.charge_spacing_m=1e-300"]);
    assert_mentions(&m, &["`obstacles.flux_field.charge_spacing_m`", "too fine", "raise it"]);
    // With the potential field the flux field is never built.
    accepted(&["obstacles.field=\"potential\"", "obstacles.flux_field.charge_spacing_m=1e-300"]);
    // A huge obstacle is blamed, not the spacing.
    let m = refused(&[
        "obstacles.list[1].parts[0].center_m=[5000.0, 0.0, 1.0]",
        "obstacles.list[1].parts[0].radius_m=2000.0",
    ]);
    assert_mentions(&m, &["`obstacles.list[1].parts[0]`", "make it smaller"]);
}
