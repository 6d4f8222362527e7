//! The paper's scenario end to end in one process: the acceptance figures, determinism, the
//! corner trap, and the run directory's contents.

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
    assert!(a.max_feedback_force_n <= 3.3 && a.max_feedback_force_n > 0.0, "force {}", a.max_feedback_force_n);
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
    for (mode, links) in [("full", 20), ("min-weighted", 18), ("persistent", 9)] {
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
