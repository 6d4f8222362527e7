//! Figures that cannot be computed are `null` with a reason, never a success (issue 12).

use std::path::Path;
use teleswarm::metrics::MetricsRecorder;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, Scenario, load_str, load_str_with};
use teleswarm_proto::{EnergyLedger, Observation, PeerId, SimTime};

fn scenario(overrides: &[&str], extra: &str) -> Scenario {
    let text = format!("{DEFAULT_SCENARIO_TOML}\n{extra}");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    load_str_with(&text, "figures.toml", Path::new("."), &o).unwrap()
}

fn uav(id: u16, p: [f64; 3]) -> Observation {
    Observation::Uav {
        id,
        position_m: p,
        velocity_m_s: [0.0; 3],
        commanded_velocity_m_s: (id == 1).then_some([0.0; 3]),
        energy: EnergyLedger::default(),
    }
}

/// Every UAV at `x` along the path (y spread so that no one is inside the column or the corner).
fn all_at(x: f64) -> Vec<Observation> {
    (1..=5).map(|id| uav(id, [x, -3.0 - id as f64, 1.0])).collect()
}

#[test]
fn a_uav_through_a_wall_never_counts_as_a_pass() {
    let s = load_str(DEFAULT_SCENARIO_TOML, "paper.toml", Path::new(".")).unwrap();
    let mut m = MetricsRecorder::new(&s).unwrap();
    m.record(SimTime::ZERO, all_at(0.0).into_iter());
    // uav2 inside the corner's wall (centre (24, 6, 1), half extents (4, 0.2, 3)), then all beyond.
    let mut inside = all_at(24.0);
    inside[1] = uav(2, [24.0, 6.0, 1.0]);
    m.record(SimTime::from_secs_f64(1.0), inside.into_iter());
    m.record(SimTime::from_secs_f64(2.0), all_at(60.0).into_iter());
    assert!(m.min_obstacle_clearance_m().unwrap() < 0.0);
    let (passed, why) = m.passed_obstacles();
    assert_eq!(passed, Ok(false), "a negative clearance is never a pass");
    assert!(why.unwrap().contains("inside an obstacle"));
}

#[test]
fn a_uav_killed_before_passing_leaves_no_verdict_and_all_killed_no_figures() {
    let s = load_str(DEFAULT_SCENARIO_TOML, "paper.toml", Path::new(".")).unwrap();
    let mut m = MetricsRecorder::new(&s).unwrap();
    m.record(SimTime::ZERO, all_at(0.0).into_iter());
    m.lose(PeerId::Uav(3), SimTime::from_secs_f64(1.0));
    m.record(SimTime::from_secs_f64(2.0), all_at(60.0).into_iter());
    let (passed, _) = m.passed_obstacles();
    let why = passed.unwrap_err();
    assert!(why.contains("uav3 killed before passing") && why.contains("the 4 survivors passed"), "{why}");
    assert!(m.time_all_passed().is_some(), "the survivors' time");
    for id in [1, 2, 4, 5] {
        m.lose(PeerId::Uav(id), SimTime::from_secs_f64(3.0));
    }
    let why = m.passed_obstacles().0.unwrap_err();
    assert!(why.contains("every UAV was killed"), "{why}");
    assert_eq!(m.time_all_passed(), None);
}

#[test]
fn killing_every_uav_before_the_corner_reports_nulls_with_reasons_not_success() {
    let mut kills = String::new();
    for id in 1..=5 {
        kills.push_str(&format!("[[faults]]\nkind = \"kill\"\npeer = \"uav{id}\"\nat_s = 1.0\n"));
    }
    let s = scenario(&["duration_s=4.0", "metrics.final_hover_s=2.0"], &kills);
    let tmp = tempfile::tempdir().unwrap();
    let (summary, dir) = run_scenario(&s, &tmp.path().join("out"), RunMode::INPROC, |_| {}).unwrap();
    assert_eq!(summary.passed_obstacles, None);
    assert_eq!(summary.all_passed_at_s, None);
    assert_eq!(summary.formation_rms_error_m, None, "no pair alive in the final hover");
    assert!(summary.reasons["passed_obstacles"].contains("every UAV was killed"), "{:?}", summary.reasons);
    assert!(summary.reasons["formation_rms_error_m"].contains("final hover"), "{:?}", summary.reasons);
    // summary.json: null, and the reason next to it.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(json["passed_obstacles"].is_null() && json["formation_rms_error_m"].is_null(), "{json}");
    assert!(json["reasons"]["passed_obstacles"].is_string(), "{json}");
    // The printed table: n/a (reason).
    let rows = summary.figure_rows();
    let row = |k: &str| rows.iter().find(|(l, _)| *l == k).unwrap().1.clone();
    assert!(row("passed obstacles").starts_with("n/a (every UAV was killed"), "{rows:?}");
    assert!(row("formation rms error (final hover)").starts_with("n/a (no pair of live UAVs"), "{rows:?}");
}

#[test]
fn a_run_shorter_than_the_metrics_need_gives_null_not_corr_zero() {
    // Two control periods: the stylus has not moved, so the commanded velocity never varied.
    let s = scenario(&["duration_s=0.01", "metrics.final_hover_s=0.01"], "");
    let tmp = tempfile::tempdir().unwrap();
    let (summary, _) = run_scenario(&s, &tmp.path().join("out"), RunMode::INPROC, |_| {}).unwrap();
    assert_eq!(summary.leader_velocity_tracking_corr, None);
    assert!(summary.reasons["leader_velocity_tracking_corr"].contains("never varied"), "{:?}", summary.reasons);
    // Nothing passed in 10 ms: false, not true.
    assert_eq!(summary.passed_obstacles, Some(false));
    assert_eq!(summary.all_passed_at_s, None);
}

#[test]
fn no_obstacles_means_no_pass_verdict() {
    let s = scenario(&["obstacles.list=[]", "duration_s=1.0", "metrics.final_hover_s=1.0"], "");
    let tmp = tempfile::tempdir().unwrap();
    let (summary, _) = run_scenario(&s, &tmp.path().join("out"), RunMode::INPROC, |_| {}).unwrap();
    assert_eq!(
        (summary.passed_obstacles, summary.min_obstacle_clearance_m, summary.all_passed_at_s),
        (None, None, None)
    );
    assert_eq!(summary.reasons["passed_obstacles"], "the scenario has no obstacles");
    let rows = summary.figure_rows();
    assert!(rows.iter().any(|(l, v)| *l == "min obstacle clearance" && v == "n/a (the scenario has no obstacles)"));
}
