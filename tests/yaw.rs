//! The yaw consensus end to end (eqs 20-21 as corrected in ERRATA; Fig. 17): the paper's
//! scenario in one process with the UAVs started at different yaws, read back from the traces'
//! `yaw` (the airframe's) and `yaw_ref` (psi_r, the law's) columns.

use std::f64::consts::PI;
use std::path::Path;
use teleswarm::run::run_scenario;
use teleswarm_config::{Scenario, default_scenario};

/// `a` in (-pi, pi].
fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI { w + 2.0 * PI } else { w }
}

/// (t_s, yaw, yaw_ref) of every row of `trace/uav<id>.csv`.
fn yaws(dir: &Path, id: u16) -> Vec<(f64, f64, f64)> {
    let text = std::fs::read_to_string(dir.join(format!("trace/uav{id}.csv"))).unwrap();
    let mut lines = text.lines();
    let names: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| names.iter().position(|c| *c == n).unwrap_or_else(|| panic!("a `{n}` column"));
    let (t, y, r) = (col("t_s"), col("yaw"), col("yaw_ref"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[t], v[y], v[r])
        })
        .collect()
}

/// The paper's scenario with the leader holding psi_L and the UAVs started at `initial`.
fn yawed(psi_l: f64, initial: [f64; 5]) -> Scenario {
    let mut s = default_scenario();
    s.attitude.yaw_reference_rad = psi_l;
    for (u, y) in s.uavs.iter_mut().zip(initial) {
        u.initial_yaw_rad = y;
    }
    s
}

#[test]
fn yaws_started_apart_converge_to_the_leader_s_and_stay_bounded() {
    // On both sides of pi around psi_L = 2.5: uav3 and uav5 start at -2.9 and -2.6, i.e. 0.88 and
    // 1.18 rad past psi_L the short way round (6.2 rad the long way, through 0).
    let psi_l = 2.5;
    let initial = [2.0, 3.0, -2.9, 1.2, -2.6];
    let s = yawed(psi_l, initial);
    let dir = tempfile::tempdir().unwrap();
    run_scenario(&s, dir.path(), teleswarm::run::RunMode::INPROC, |_| {}).expect("the run succeeds");
    let start_spread = initial.iter().map(|&y| wrap(y - psi_l).abs()).fold(0.0, f64::max);
    let final_from = s.duration_s - s.metrics.final_hover_s;
    for id in s.uav_ids() {
        let rows = yaws(dir.path(), id);
        let first = rows[0];
        assert!((first.2 - initial[id as usize - 1]).abs() < 1e-3, "uav{id} starts at its initial yaw: {first:?}");
        // Bounded (Fig. 17): never further from psi_L than the widest start, plus the tracking
        // lag and the field's torque (measured: docs/scenario.md, "Yaw").
        let worst = rows.iter().map(|r| wrap(r.1 - psi_l).abs()).fold(0.0, f64::max);
        assert!(worst <= start_spread + 0.1, "uav{id} strayed {worst:.3} rad from psi_L (start {start_spread:.3})");
        // Converged over the final hover: the airframe's yaw on psi_L, and on its own reference.
        let tail: Vec<_> = rows.iter().filter(|r| r.0 >= final_from).collect();
        let off = tail.iter().map(|r| wrap(r.1 - psi_l).abs()).fold(0.0, f64::max);
        let lag = tail.iter().map(|r| wrap(r.1 - r.2).abs()).fold(0.0, f64::max);
        println!(
            "uav{id}: start {:+.3}, worst {worst:.3}, final hover |psi - psi_L| <= {off:.2e}, |psi - psi_r| <= {lag:.2e}",
            first.1
        );
        // What is left is the field's torque: its force is still ~0.02 N at the end (measured
        // 0.012 rad at most).
        assert!(off < 0.03, "uav{id}: yaw {off:.4} rad from psi_L over the final hover");
        assert!(lag < 0.01, "uav{id}: yaw {lag:.4} rad from its reference over the final hover");
    }
}

#[test]
fn in_the_paper_s_scenario_the_field_turns_the_yaws_a_little_and_they_come_back() {
    // Everyone starts at psi_L = 0: only the field's torque (yaw.lever_arm_m) moves the yaws.
    let s = default_scenario();
    let dir = tempfile::tempdir().unwrap();
    run_scenario(&s, dir.path(), teleswarm::run::RunMode::INPROC, |_| {}).expect("the run succeeds");
    let mut widest = 0.0f64;
    for id in s.uav_ids() {
        let rows = yaws(dir.path(), id);
        let worst = rows.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
        let end = rows.last().unwrap().1.abs();
        println!("uav{id}: |psi| <= {worst:.3} rad over the run, {end:.4} at the end");
        assert!(worst < 0.5, "uav{id}: the field turned the yaw by {worst:.3} rad");
        assert!(end < 0.03, "uav{id}: {end:.4} rad at the end");
        widest = widest.max(worst);
    }
    assert!(widest > 0.05, "the field's torque acts: the widest swing is {widest:.4} rad");
}
