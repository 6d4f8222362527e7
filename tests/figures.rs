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

/// Every UAV at its template place shifted to `at`, uav2 `sag` m below its place.
fn formation(s: &Scenario, at: [f64; 3], sag: f64) -> Vec<Observation> {
    (1..=5)
        .map(|id| {
            let p = s.formation.template_m[(id - 1) as usize];
            let down = if id == 2 { sag } else { 0.0 };
            uav(id, [p[0] + at[0], p[1] + at[1], p[2] + at[2] - down])
        })
        .collect()
}

#[test]
fn a_formation_that_sags_in_flight_and_reforms_in_the_hover_fails_the_flight_figure_only() {
    let s = load_str(DEFAULT_SCENARIO_TOML, "paper.toml", Path::new(".")).unwrap();
    // The script ends at 150 s, the final hover is the last 20 s of 170.
    assert_eq!(s.operator.script.waypoints.last().unwrap().t_s, 150.0);
    let mut m = MetricsRecorder::new(&s).unwrap();
    let at = |t: f64| SimTime::from_secs_f64(t);
    // Gathering: spread out at first, in formation from 30 s.
    m.record(at(0.0), all_at(0.0).into_iter());
    m.record(at(30.0), formation(&s, [10.0, -10.0, 1.0], 0.0).into_iter());
    // In flight uav2 sags 1 m for two samples; at the end of the script (150 s) and in the hover
    // it is back in place.
    m.record(at(80.0), formation(&s, [30.0, -10.0, 1.0], 1.0).into_iter());
    m.record(at(140.0), formation(&s, [55.0, -10.0, 1.0], 1.0).into_iter());
    m.record(at(150.0), formation(&s, [60.0, -10.0, 1.0], 0.0).into_iter());
    m.record(at(160.0), formation(&s, [60.0, -10.0, 1.0], 0.0).into_iter());
    m.record(at(170.0), formation(&s, [60.0, -10.0, 1.0], 0.0).into_iter());
    assert!(m.formation_rms_error_m().unwrap() < 1e-12, "the hover is perfect: {:?}", m.formation_rms_error_m());
    assert_eq!(m.formation_gathered_at(), Ok(at(30.0)));
    // uav2 1 m low: its four pairs are off by |q_2 - q_j| - |d_2j|, the other six by nothing.
    let sagged = formation(&s, [0.0; 3], 1.0);
    let p = |o: &Observation| match o {
        Observation::Uav { position_m, .. } => nalgebra::Vector3::from(*position_m),
        _ => unreachable!(),
    };
    let sq: f64 = (0..5)
        .filter(|&j| j != 1)
        .map(|j| {
            let d = nalgebra::Vector3::from(s.desired_offset(2, j as u16 + 1)).norm();
            ((p(&sagged[1]) - p(&sagged[j])).norm() - d).powi(2)
        })
        .sum();
    let sag_error = (sq / 10.0).sqrt();
    let flight = m.flight_formation().unwrap();
    // Four samples from 30 s to 150 s, both ends included, two of them sagging.
    assert!((flight.peak_error_m - sag_error).abs() < 1e-12, "{flight:?} vs {sag_error}");
    assert!((flight.rms_error_m - sag_error * 0.5f64.sqrt()).abs() < 1e-12, "{flight:?}");

    // A formation that never gathers has no flight figure, and says why.
    let mut apart = MetricsRecorder::new(&s).unwrap();
    apart.record(at(0.0), all_at(0.0).into_iter());
    apart.record(at(100.0), all_at(30.0).into_iter());
    assert!(apart.flight_formation().unwrap_err().contains("never gathered"));
    // Nor one that gathers only after the script has ended.
    apart.record(at(160.0), formation(&s, [60.0, -10.0, 1.0], 0.0).into_iter());
    assert_eq!(apart.formation_gathered_at(), Ok(at(160.0)));
    assert!(apart.flight_formation().unwrap_err().contains("after the operator's script ended"));
}
