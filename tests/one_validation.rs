//! One validation (issue 12): what `run` would refuse, `check` refuses first with the file and
//! the dotted key; the seed and `--set` errors say what was wrong and what is allowed; `check`
//! estimates the run's cost.

use std::process::Output;

mod common;

fn teleswarm(args: &[&str]) -> Output {
    common::teleswarm().args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit status 2 and one message that contains every part.
fn refused(args: &[&str], parts: &[&str]) -> String {
    let out = teleswarm(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}{}", String::from_utf8_lossy(&out.stdout));
    for p in parts {
        assert!(err.contains(p), "{args:?}: `{err}` lacks `{p}`");
    }
    err
}

#[test]
fn a_negative_seed_gets_one_clear_error_and_no_tip() {
    for cmd in [["run", "--seed", "-1"], ["check", "--set", "seed=-1"]] {
        let err = refused(&cmd, &["-1"]);
        assert!(!err.contains("tip"), "{err}");
        assert!(err.contains("0..=9223372036854775807") || err.contains("seed"), "{err}");
    }
    let err =
        refused(&["run", "--seed", "-1", "--transport", "inproc"], &["`-1` is not a seed", "0..=9223372036854775807"]);
    assert!(!err.contains("-- -1"), "no tip to follow: {err}");
    refused(&["compare", "--seed=-5"], &["`-5` is not a seed"]);
    refused(&["sweep", "--first-seed", "-1", "--set", "gains.k_c=0.08"], &["`-1` is not a seed"]);
}

#[test]
fn a_seed_beyond_a_toml_integer_names_the_seed_not_a_set() {
    let err = refused(
        &["run", "--seed", "9223372036854775808", "--transport", "inproc"],
        &["`9223372036854775808` is not a seed", "0..=9223372036854775807"],
    );
    assert!(!err.contains("--set"), "the user wrote no --set: {err}");
    refused(&["plan", "--hosts", "3", "--seed", "18446744073709551616"], &["is not a seed"]);
}

#[test]
fn an_override_with_an_empty_key_says_what_is_allowed() {
    let err = refused(&["check", "--set", "=3"], &["--set =3", "KEY must be a dotted scenario key"]);
    assert!(!err.contains("unknown field ``"), "{err}");
}

#[test]
fn check_refuses_the_charge_count_of_a_fine_spacing_like_run_does() {
    // 4 mm: about 1.5e7 charges, past the agents' exact limit (2e6) but not config's coarse bound.
    let set = "obstacles.flux_field.charge_spacing_m=0.004";
    let parts = ["<embedded default", "`obstacles.flux_field.charge_spacing_m`", "too fine", "limit 2000000"];
    refused(&["check", "--set", set], &parts);
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    refused(&["run", "--transport", "inproc", "--out", out.to_str().unwrap(), "--set", set], &parts);
    assert!(!out.exists(), "nothing ran");
}

#[test]
fn a_huge_obstacle_is_blamed_not_the_spacing() {
    let err = refused(
        &[
            "check",
            "--set",
            "obstacles.list[1].parts[0].center_m=[5000.0, 0.0, 1.0]",
            "--set",
            "obstacles.list[1].parts[0].radius_m=900.0",
        ],
        &["`obstacles.list[1].parts[0]`", "make it smaller"],
    );
    assert!(!err.contains("`obstacles.flux_field.charge_spacing_m`"), "{err}");
    // Under config's coarse bound at 0.25 m, past the exact limit: check's dry build blames it too.
    let err = refused(
        &[
            "check",
            "--set",
            "obstacles.list[1].parts[0].center_m=[5000.0, 0.0, 1.0]",
            "--set",
            "obstacles.list[1].parts[0].radius_m=200.0",
        ],
        &["`obstacles.list[1].parts[0]`", "make it smaller", "limit 2000000"],
    );
    assert!(!err.contains("`obstacles.flux_field.charge_spacing_m`"), "{err}");
}

#[test]
fn check_refuses_a_waypoint_beyond_the_omnis_reach() {
    // A workspace the Omni cannot cover, with a waypoint within it but out of reach.
    refused(
        &[
            "check",
            "--set",
            "operator.workspace_half_m=[0.5, 0.5, 0.5]",
            "--set",
            "operator.script.waypoints[2].position_m=[0.4, 0.0, 0.0]",
        ],
        &["`operator.script.waypoints[2].position_m`", "beyond the Omni's reach"],
    );
    // Every waypoint reachable, but not the whole workspace the operator peer surveys.
    refused(
        &["check", "--set", "operator.workspace_half_m=[0.5, 0.5, 0.5]"],
        &["`operator.workspace_half_m`", "cannot reach every point", "shrink it"],
    );
}

#[test]
fn a_uav_inside_a_wall_is_named_not_the_rank() {
    let err = refused(
        &["check", "--set", "uavs[1].initial_position_m=[24.0, 6.1, 1.0]"],
        &["`uavs[1].initial_position_m`", "inside obstacle `corner`"],
    );
    assert!(!err.contains("usable links"), "{err}");
}

#[test]
fn check_estimates_the_cost_and_warns_when_large() {
    let out = teleswarm(&["check"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    // The bootstrap of 5 UAVs is complete: 5 x 4 links x 200 Hz + 30 Hz commands + 200 Hz
    // feedback + 4 members' reports at 1 Hz; 170 s at 1 ms.
    assert!(text.contains("cost: 5 UAVs; with at most 20 directed UAV links at once"), "{text}");
    assert!(text.contains("4234 envelopes per simulated second") && text.contains("170000 physics steps"), "{text}");
    // 4234 x 170 envelopes x 1.8 us (src/check/cost.rs INPROC_US_PER_ENVELOPE) = 1.3 s.
    assert!(text.contains("estimated wall time in process: about 1 s (0.01 s per simulated second)"), "{text}");
    assert!(text.contains("an estimate, not a bound"), "{text}");
    assert!(!text.contains("warning"), "{text}");
    let out = teleswarm(&["check", "--set", "duration_s=10000", "--set", "metrics.final_hover_s=20"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "a warning, not a refusal: {text}");
    assert!(text.contains("warning: a large run: 4.234e7 envelopes"), "{text}");
}
