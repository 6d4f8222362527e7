//! The repulsion between UAVs (`[avoidance]`, agents/src/avoidance.rs) end to end, in process:
//! a partition that isolates one follower and heals, with and without it, and the fault-free
//! default scenario with it on against the acceptance figures.

use std::path::Path;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::summary::Summary;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str_with};

fn run(sets: &[&str], dir: &Path) -> Summary {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let s = load_str_with(DEFAULT_SCENARIO_TOML, "avoidance.toml", Path::new("."), &sets).unwrap();
    run_scenario(&s, dir, RunMode::INPROC, |_| {}).expect("the run succeeds").0
}

/// uav3 cut off from every other peer from 40 s to 45 s. Cut off, it flies on its last samples
/// for the failsafe's 1.5 s and hovers; uav4, flying on with the formation, runs into it just as
/// the partition heals (0.26 m at 45.4 s without the repulsion, seed 1). The run stops at 50 s.
const PARTITION: &str = "faults=[{kind=\"partition\",side_a=[\"uav3\"],side_b=[\"operator\",\"uav1\",\"uav2\",\"uav4\",\"uav5\"],at_s=40.0,until_s=45.0}]";

#[test]
fn the_repulsion_keeps_uavs_half_a_metre_apart_through_a_partition_that_heals() {
    let tmp = tempfile::tempdir().unwrap();
    let without = run(&["duration_s=50.0", PARTITION], &tmp.path().join("off"));
    let with = run(&["duration_s=50.0", PARTITION, "avoidance.enabled=true"], &tmp.path().join("on"));
    let (off, on) = (without.min_inter_uav_distance_m.unwrap(), with.min_inter_uav_distance_m.unwrap());
    println!("min inter-UAV distance: {off:.3} m without the repulsion, {on:.3} m with it");
    assert!(off < 0.5, "without the repulsion the pair must come closer than 0.5 m (the test's teeth): {off}");
    assert!(on >= 0.5, "with the repulsion the UAVs stay 0.5 m apart: {on} (without: {off})");
    // The partition really cut uav3 off: its fault dropped messages in both runs.
    for s in [&without, &with] {
        assert!(s.faults[0].messages.dropped_by_fault > 0, "{:?}", s.faults[0]);
    }
    // The beacons are real messages: more were sent with the repulsion on.
    assert!(with.faults[0].messages.sent > without.faults[0].messages.sent);
}

#[test]
fn with_the_repulsion_on_the_fault_free_default_run_meets_the_acceptance_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let a = run(&["avoidance.enabled=true"], &tmp.path().join("on"));
    assert!(a.formation_rms_error_m.unwrap() < 0.10, "formation error {:?}", a.formation_rms_error_m);
    assert!(a.min_inter_uav_distance_m.unwrap() > 0.6, "min inter-UAV distance {:?}", a.min_inter_uav_distance_m);
    assert!(a.min_obstacle_clearance_m.unwrap() > 0.2, "min clearance {:?}", a.min_obstacle_clearance_m);
    assert!(a.leader_velocity_tracking_corr.unwrap() > 0.9, "tracking {:?}", a.leader_velocity_tracking_corr);
    assert_eq!(a.passed_obstacles, Some(true));
    // It acts in this run (uav3 and uav4 pass 0.69 m apart without it, inside the 1.3 m cut-off),
    // which is why it is off by default: the pinned trace would move.
    assert_ne!(a.trace_sha256, "b4527b4dcc2ab294473e8e1618ab77ab8322538f3cb7b45990b5d4046b9520aa");
    assert!(a.min_inter_uav_distance_m.unwrap() > 0.692, "{:?}", a.min_inter_uav_distance_m);
}
