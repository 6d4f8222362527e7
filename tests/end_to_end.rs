//! The paper's scenario end to end in one process: the acceptance figures, determinism, the
//! corner trap, and the run directory's contents.

use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::path::Path;
use teleswarm::run::run_scenario;
use teleswarm::summary::Summary;
use teleswarm_config::{Scenario, default_scenario, load_file_with};

fn run(s: &Scenario, dir: &Path) -> Summary {
    run_scenario(s, dir, teleswarm::run::RunMode::INPROC, |_| {}).expect("the run succeeds").0
}

fn scenario_file(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios").join(name)
}

/// One peer's trace, column by name.
struct Trace(BTreeMap<String, Vec<f64>>);

impl Trace {
    fn read(dir: &Path, peer: &str) -> Self {
        let text = std::fs::read_to_string(dir.join(format!("trace/{peer}.csv"))).unwrap();
        let mut lines = text.lines();
        let names: Vec<&str> = lines.next().unwrap().split(',').collect();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
        for line in lines {
            for (c, v) in cols.iter_mut().zip(line.split(',')) {
                c.push(v.parse().unwrap());
            }
        }
        Trace(names.into_iter().map(String::from).zip(cols).collect())
    }
    fn col(&self, name: &str) -> &[f64] {
        &self.0[name]
    }
    fn vec3(&self, names: [&str; 3], k: usize) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.0[names[i]][k])
    }
    fn rows(&self) -> usize {
        self.0["t_s"].len()
    }
}

/// The leader's velocity v_1 against the velocity the operator commanded, k_n q_m (eq. 14), both
/// from the traces (uav1.csv, operator.csv), not from the code's own metric. Returns the lag (the
/// shift that best correlates the increments of the two, i.e. the accelerations: the response
/// delay) and the least-squares slope of v_1(t + lag) on k_n q_m(t) over the operator's script.
fn leader_tracking(dir: &Path, s: &Scenario) -> (f64, f64) {
    let (op, leader) = (Trace::read(dir, "operator"), Trace::read(dir, &format!("uav{}", s.formation.leader)));
    assert_eq!(op.col("t_s"), leader.col("t_s"));
    let dt = 1.0 / s.time.trace_rate_hz as f64;
    let script_end = s.operator.script.waypoints.last().unwrap().t_s;
    let n = op.rows();
    let r: Vec<Vector3<f64>> = (0..n).map(|k| s.gains.k_n * op.vec3(["qm_x", "qm_y", "qm_z"], k)).collect();
    let v: Vec<Vector3<f64>> = (0..n).map(|k| leader.vec3(["vx", "vy", "vz"], k)).collect();
    // Shifts of up to 2 s: three times the expected lag.
    let max_shift = (2.0 / dt) as usize;
    let xcorr = |l: usize| -> f64 { (1..n - l).map(|k| (r[k] - r[k - 1]).dot(&(v[k + l] - v[k + l - 1]))).sum() };
    let lag = (0..=max_shift).max_by(|&a, &b| xcorr(a).total_cmp(&xcorr(b))).unwrap();
    let rows: Vec<usize> = (0..n - lag).filter(|&k| op.col("t_s")[k] <= script_end).collect();
    let mean = |x: &dyn Fn(usize) -> Vector3<f64>| rows.iter().map(|&k| x(k)).sum::<Vector3<f64>>() / rows.len() as f64;
    let (rm, vm) = (mean(&|k| r[k]), mean(&|k| v[k + lag]));
    let cov: f64 = rows.iter().map(|&k| (r[k] - rm).dot(&(v[k + lag] - vm))).sum();
    let var: f64 = rows.iter().map(|&k| (r[k] - rm).norm_squared()).sum();
    (lag as f64 * dt, cov / var)
}

/// The feedback force f_m in operator.csv against eq. (18),
/// f_m = -k_m (k_n q_m - v_1(t - T_1m)) - alpha_m qdot_m, computed from the traces: q_m, qdot_m from operator.csv and v_1 from the
/// leader's trace at some send time within the delay bound (plus one feedback period) before t.
/// Checks, per row and axis, (1) the direction: when the leader is slower than commanded over
/// that whole window and the stylus is not moving back, the force pushes the hand back, and the
/// other way round; (2) the magnitude: the v_1 that f_m implies lies within the leader's
/// velocities over the window. Returns how many rows (1) covered.
fn check_feedback_force(dir: &Path, s: &Scenario) -> usize {
    let (op, leader) = (Trace::read(dir, "operator"), Trace::read(dir, &format!("uav{}", s.formation.leader)));
    let g = &s.gains;
    let oldest = s.network.leader_to_master.delay_bound_s + 1.0 / s.time.feedback_rate_hz as f64;
    let window = (oldest * s.time.trace_rate_hz as f64).ceil() as usize + 1;
    let axes =
        [("qm_x", "qmdot_x", "fm_x", "vx"), ("qm_y", "qmdot_y", "fm_y", "vy"), ("qm_z", "qmdot_z", "fm_z", "vz")];
    let mut directed = 0;
    for k in 0..op.rows() {
        let f = op.vec3(["fm_x", "fm_y", "fm_z"], k);
        // The check is of the linear law: no row may be at the clamp (this run stays 20x below it).
        assert!(f.norm() < 0.5 * g.max_feedback_force_n, "f_m = {f:?} at row {k}");
        for (q, qd, fm, v) in axes {
            let (r, qd, f) = (g.k_n * op.col(q)[k], op.col(qd)[k], op.col(fm)[k]);
            let heard = &leader.col(v)[k.saturating_sub(window)..=k];
            let lo = heard.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = heard.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let t = op.col("t_s")[k];
            // (1) Eq. (18)'s sign, whatever the gains: slower leader, force back; faster, forward.
            if r - hi > 0.01 && qd >= 0.0 {
                directed += 1;
                assert!(f < 0.0, "{fm} at {t} s: the leader lags (k_n q_m {r} > v_1 <= {hi}) yet f_m = {f} N");
            }
            if r - lo < -0.01 && qd <= 0.0 {
                directed += 1;
                assert!(f > 0.0, "{fm} at {t} s: the leader leads (k_n q_m {r} < v_1 >= {lo}) yet f_m = {f} N");
            }
            // (2) The leader velocity f_m implies; 1 mm/s covers the leader's change between the
            // 50 Hz trace rows (measured: 2e-7 m/s outside at worst).
            let implied = (f + g.k_m * r + g.alpha_m * qd) / g.k_m;
            assert!(
                implied > lo - 1e-3 && implied < hi + 1e-3,
                "{fm} at {t} s: f_m = {f} N implies v_1 = {implied} m/s, but the leader flew {lo}..{hi} m/s \
                 over the last {oldest} s"
            );
        }
    }
    directed
}

#[test]
fn default_scenario_meets_the_acceptance_figures_and_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let s = default_scenario();
    let a = run(&s, &tmp.path().join("a"));
    assert!(a.formation_rms_error_m.unwrap() < 0.10, "formation error {:?}", a.formation_rms_error_m);
    assert!(a.min_inter_uav_distance_m.unwrap() > 0.6, "min inter-UAV distance {:?}", a.min_inter_uav_distance_m);
    let clearance = a.min_obstacle_clearance_m.expect("the scenario has obstacles");
    assert!(clearance > 0.2, "min clearance {clearance}");
    assert!(a.leader_velocity_tracking_corr.unwrap() > 0.9, "tracking {:?}", a.leader_velocity_tracking_corr);
    assert_flight_formation(&a, "persistent", 45.0, 0.7, 1.9);
    assert_tracking_and_feedback(&tmp.path().join("a"), &s, "persistent");
    assert_eq!(a.passed_obstacles, Some(true));
    assert_eq!(a.sim_time_s, 170.0);
    // Every UAV really travelled past the column (x = 42 m), not just the metric's reading.
    assert!(a.final_positions_m.values().all(|p| p[0] > 43.0), "{:?}", a.final_positions_m);

    let again = run(&s, &tmp.path().join("b"));
    assert_eq!(a.trace_sha256, again.trace_sha256, "same seed, same trace");
    let mut other = s.clone();
    other.seed = 2;
    let c = run(&other, &tmp.path().join("c"));
    assert_ne!(a.trace_sha256, c.trace_sha256, "another seed, another trace");
    // The figures do not hinge on one seed.
    assert!(
        c.formation_rms_error_m.unwrap() < 0.10
            && c.passed_obstacles == Some(true)
            && c.min_obstacle_clearance_m.unwrap() > 0.2
    );
    assert_flight_formation(&c, "persistent, seed 2", 45.0, 0.7, 1.9);
}

/// The formation in flight (summary.json, from the end of gathering to the end of the script):
/// gathered by `gathered_s`, RMS and peak error under the bounds. The bounds are the measured
/// figures with 25-30 % headroom (see the callers); the peak is the obstacles' doing.
fn assert_flight_formation(a: &Summary, label: &str, gathered_s: f64, rms_m: f64, peak_m: f64) {
    let why = |key: &str| a.reasons.get(key).cloned().unwrap_or_default();
    let gathered = a.formation_gathered_at_s.unwrap_or_else(|| panic!("{label}: {}", why("formation_gathered_at_s")));
    assert!(gathered < gathered_s, "{label}: the formation gathered only at {gathered} s (bound {gathered_s} s)");
    let rms =
        a.flight_formation_rms_error_m.unwrap_or_else(|| panic!("{label}: {}", why("flight_formation_rms_error_m")));
    let peak = a.flight_formation_peak_error_m.unwrap();
    println!("{label}: gathered at {gathered} s, in flight rms {rms} m, peak {peak} m");
    assert!(rms < rms_m, "{label}: formation rms error in flight {rms} m (bound {rms_m} m)");
    assert!(peak < peak_m, "{label}: formation peak error in flight {peak} m (bound {peak_m} m)");
    assert!(peak >= rms, "{label}: an RMS over the window cannot exceed its peak");
}

/// The leader flies what the operator commands, at scale 1 and with a bounded lag, and the hand
/// feels eq. (18), all checked on the traces (see `leader_tracking`, `check_feedback_force`).
fn assert_tracking_and_feedback(dir: &Path, s: &Scenario, label: &str) {
    let (lag, slope) = leader_tracking(dir, s);
    println!("{label}: v_1 against k_n q_m: slope {slope}, lag {lag} s");
    assert!((0.9..=1.1).contains(&slope), "{label}: v_1 = {slope} x k_n q_m (the leader flies at the wrong scale)");
    // Expected: the mean command delay T_m1 (0.15 s) + half a 30 Hz command period (0.017 s) + the
    // leader's time constant (m + alpha_s) / (k_s + beta) = 1.036 / 2.3 = 0.45 s, i.e. 0.62 s;
    // measured 0.54 s (persistent) and 0.66 s (full, min-weighted).
    assert!((0.3..=1.0).contains(&lag), "{label}: the leader follows the command {lag} s late");
    let directed = check_feedback_force(dir, s);
    println!("{label}: {directed} trace rows x axes where eq. (18) fixes the force's direction");
    // Measured 6672: the acceleration, the deceleration and the column's push-back.
    assert!(directed > 1000, "{label}: only {directed} rows where the force's direction is determined");
}

#[test]
fn the_run_directory_holds_everything_the_docs_promise() {
    let tmp = tempfile::tempdir().unwrap();
    let mut s = default_scenario();
    s.duration_s = 30.0;
    s.metrics.final_hover_s = 5.0;
    let dir = tmp.path().join("short");
    let summary = run(&s, &dir);

    let resolved = teleswarm_config::load_file(&dir.join("scenario.toml")).expect("scenario.toml is a valid scenario");
    assert_eq!(resolved, s);
    for peer in ["operator", "uav1", "uav2", "uav3", "uav4", "uav5"] {
        let text = std::fs::read_to_string(dir.join("trace").join(format!("{peer}.csv"))).unwrap();
        let rows = text.lines().count();
        // Header + 50 Hz over [0, 30] s inclusive.
        assert_eq!(rows, 1 + 30 * 50 + 1, "{peer}.csv rows");
        assert!(text.starts_with("t_s,"));
    }
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    assert!(events.starts_with("t_s,source,kind,detail\n"));
    assert!(events.contains(",run_start,") && events.contains(",run_end,"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "sim_time_s",
        "wall_time_s",
        "formation_rms_error_m",
        "min_inter_uav_distance_m",
        "min_obstacle_clearance_m",
        "leader_velocity_tracking_corr",
        "max_feedback_force_n",
        "passed_obstacles",
        "velocity_tracking",
        "force_tracking",
        "obstacle_passages",
        "trace_sha256",
        "links",
    ] {
        assert!(json.get(key).is_some(), "summary.json lacks `{key}`");
    }
    assert_eq!(json["trace_sha256"], summary.trace_sha256);
    // Every step of every peer was granted once: 6 peers x 30,001 instants; windows, not a lockstep.
    let w = &json["windows"];
    assert_eq!(w["steps"], 6 * 30_001, "{w}");
    assert!(w["rounds"].as_u64().unwrap() < 30_001 / 10, "{w}");
    assert_eq!(teleswarm::run_dir::trace_sha256(&dir.join("trace")).unwrap(), summary.trace_sha256);
    // 30 s is too short to reach the corner: the metric must say so.
    assert_eq!(summary.passed_obstacles, Some(false));
    // uav2 hears uav1 in the persistent graph: that link carries the whole 200 Hz state stream (6001
    // instants over [0, 30] s) plus the leader's prepare and commit.
    let link = &json["links"]["uav1->uav2"];
    assert!(link["sent"].as_u64().unwrap() >= 6001, "{link}");
    assert_eq!(link["lost"], 0);
    assert!(link["delay_max_s"].as_f64().unwrap() <= 0.8);
    // uav2-uav3 is the one edge the graph leaves out: states flow on it only in the bootstrap graph,
    // over [0, 3.8) s until the switch: 760 instants.
    assert_eq!(json["links"]["uav2->uav3"]["sent"], 760);
    // A second run into the same directory is refused; with --force it replaces it whole.
    let refused = run_scenario(&s, &dir, teleswarm::run::RunMode::INPROC, |_| {}).unwrap_err();
    assert!(refused.to_string().contains("--force"), "{refused}");
    let force = teleswarm::run::RunMode { force: true, ..teleswarm::run::RunMode::INPROC };
    let again = run_scenario(&s, &dir, force, |_| {}).expect("the run succeeds").0;
    assert_eq!(again.trace_sha256, summary.trace_sha256);
    assert!(
        !std::fs::read_dir(tmp.path()).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().contains("partial"))
    );
}

#[test]
fn corner_trap_holds_the_potential_field_and_the_flux_field_escapes() {
    let tmp = tempfile::tempdir().unwrap();
    let path = scenario_file("corner-trap.toml");
    let potential = load_file_with(&path, &["obstacles.field=potential".into()]).unwrap();
    let flux = load_file_with(&path, &["obstacles.field=flux".into()]).unwrap();
    let p = run(&potential, &tmp.path().join("potential"));
    let f = run(&flux, &tmp.path().join("flux"));
    assert!(p.passed_obstacles == Some(false), "the potential field should be trapped: {:?}", p.final_positions_m);
    assert!(f.passed_obstacles == Some(true), "the flux field should escape: {:?}", f.final_positions_m);
    assert!(f.min_obstacle_clearance_m.unwrap() > 0.2, "escaping without touching the walls");
    // Trapped means stopped in front of the wall (x = 20), not wandering elsewhere.
    assert!(p.final_positions_m.values().all(|q| q[0] < 20.0 && q[0] > 15.0), "{:?}", p.final_positions_m);
}

/// The links in use at the last trace row: each UAV's `links_out` (how many UAVs it sends its
/// state to), summed.
fn links_in_use_at_end(dir: &Path, n: u16) -> usize {
    (1..=n)
        .map(|id| {
            let text = std::fs::read_to_string(dir.join(format!("trace/uav{id}.csv"))).unwrap();
            let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
            let col = header.iter().position(|c| *c == "links_out").expect("a links_out column");
            let last = text.lines().last().unwrap();
            last.split(',').nth(col).unwrap().parse::<f64>().unwrap() as usize
        })
        .sum()
}

#[test]
fn every_topology_mode_meets_the_acceptance_figures_with_its_link_count() {
    let tmp = tempfile::tempdir().unwrap();
    let mut energy = Vec::new();
    // (mode, links, flight bounds: gathered by s, rms m, peak m). Measured at seed 1: full 22.0 s,
    // 0.107 m, 0.289 m; min-weighted 24.8 s, 0.119 m, 0.334 m; persistent 34.5 s, 0.548 m, 1.54 m
    // (its followers hear fewer neighbours, so the column deforms it more).
    for (mode, links, flight) in
        [("full", 20, (30.0, 0.15, 0.4)), ("min-weighted", 18, (32.0, 0.16, 0.45)), ("persistent", 9, (45.0, 0.7, 1.9))]
    {
        let s = teleswarm_config::load_str_with(
            teleswarm_config::DEFAULT_SCENARIO_TOML,
            "paper.toml",
            Path::new("config/scenarios"),
            &[format!("formation.topology={mode}")],
        )
        .unwrap();
        let dir = tmp.path().join(mode);
        let a = run(&s, &dir);
        assert!(a.formation_rms_error_m.unwrap() < 0.10, "{mode}: formation error {:?}", a.formation_rms_error_m);
        assert!(
            a.min_inter_uav_distance_m.unwrap() > 0.6,
            "{mode}: min inter-UAV distance {:?}",
            a.min_inter_uav_distance_m
        );
        assert!(a.min_obstacle_clearance_m.unwrap() > 0.2, "{mode}: clearance {:?}", a.min_obstacle_clearance_m);
        assert!(
            a.leader_velocity_tracking_corr.unwrap() > 0.9,
            "{mode}: tracking {:?}",
            a.leader_velocity_tracking_corr
        );
        assert!(a.passed_obstacles == Some(true), "{mode}: {:?}", a.final_positions_m);
        assert_flight_formation(&a, mode, flight.0, flight.1, flight.2);
        assert_tracking_and_feedback(&dir, &s, mode);
        assert_eq!(links_in_use_at_end(&dir, 5), links, "{mode}: directed UAV links in use at the end");
        assert_eq!(a.uav_links_in_use.at_end, links);
        energy.push(a.energy.total_j);
        let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
        let epochs = events.lines().filter(|l| l.contains(",topology_epoch,")).count();
        if mode == "full" {
            assert_eq!(epochs, 0, "nothing is negotiated in full mode");
        } else {
            let first = events.lines().find(|l| l.contains(",topology_epoch,")).expect("an initial epoch");
            assert!(first.contains("epoch=1 reason=initial"), "{first}");
        }
    }
    // Fewer links, less radio energy: persistent below both others (issue 4).
    assert!(energy[2] < energy[1] && energy[2] < energy[0], "radio energy full/min-weighted/persistent: {energy:?}");
}
