//! The flux field's opt-in far field (`obstacles.flux_field.far_field_tolerance_n`,
//! agents/src/obstacles/far_field.rs) flying the default scenario: the acceptance figures hold,
//! and every figure is within a small fraction of the exact sum's run.

use std::path::Path;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::summary::Summary;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str_with};
use teleswarm_runner::ClockMode;

fn run(sets: &[&str], dir: &Path) -> Summary {
    run_with(sets, dir, RunMode::INPROC)
}

fn run_with(sets: &[&str], dir: &Path, mode: RunMode) -> Summary {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let s = load_str_with(DEFAULT_SCENARIO_TOML, "far_field.toml", Path::new("."), &sets).unwrap();
    run_scenario(&s, dir, mode, |_| {}).expect("the run succeeds").0
}

/// Every UAV process builds its own tree from the scenario: over Zenoh, one process per peer, the
/// trace is the in-process one bit for bit.
#[test]
fn over_zenoh_the_far_field_gives_the_in_process_trace() {
    let tmp = tempfile::tempdir().unwrap();
    let sets = ["obstacles.flux_field.far_field_tolerance_n=1e-4", "duration_s=30.0"];
    let inproc = run(&sets, &tmp.path().join("inproc"));
    // The peers are the CLI's subcommands (this test binary has none).
    let mode = RunMode { peer_exe: Some(env!("CARGO_BIN_EXE_teleswarm").into()), ..RunMode::zenoh(ClockMode::Virtual) };
    let zenoh = run_with(&sets, &tmp.path().join("zenoh"), mode);
    assert_eq!(zenoh.transport, "zenoh");
    assert_eq!(inproc.trace_sha256, zenoh.trace_sha256, "the drivers disagree with the far field on");
    assert_eq!(inproc.min_obstacle_clearance_m, zenoh.min_obstacle_clearance_m);
}

#[test]
fn the_default_scenario_with_a_far_field_of_a_tenth_of_a_millinewton_flies_as_the_exact_one() {
    let tmp = tempfile::tempdir().unwrap();
    let exact = run(&[], &tmp.path().join("exact"));
    let far = run(&["obstacles.flux_field.far_field_tolerance_n=1e-4"], &tmp.path().join("far"));
    // The tree was used: the trace moved.
    assert_ne!(far.trace_sha256, exact.trace_sha256);
    assert_eq!(far.passed_obstacles, Some(true));
    let figures = |s: &Summary| {
        [
            ("formation_rms_error_m", s.formation_rms_error_m.unwrap()),
            ("min_inter_uav_distance_m", s.min_inter_uav_distance_m.unwrap()),
            ("min_obstacle_clearance_m", s.min_obstacle_clearance_m.unwrap()),
            ("leader_velocity_tracking_corr", s.leader_velocity_tracking_corr.unwrap()),
        ]
    };
    for ((name, e), (_, f)) in figures(&exact).into_iter().zip(figures(&far)) {
        println!("{name}: exact {e:.6}, far field {f:.6}");
        // 1e-4 N against a field of 0.03-1 N near the swarm: the figures agree to about 1e-5.
        assert!((e - f).abs() <= 1e-4, "{name}: exact {e}, far field {f}");
    }
    assert!(far.formation_rms_error_m.unwrap() < 0.10);
    assert!(far.min_obstacle_clearance_m.unwrap() > 0.2);
}
