//! The master-leader channel end to end, in process: the wave variables (`operator.channel =
//! "wave"`) fly the default scenario, and the local-damping default is the trace it was before the
//! channel became a choice.

use std::path::Path;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::summary::Summary;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, Scenario, load_str_with};

/// 40 s of the default scenario: the gathering (to 12 s), the push of the stylus to 50 mm, i.e.
/// 0.5 m/s (12 to 20 s), and 20 s of cruise toward the corner.
const SHORT: &str = "duration_s=40";

/// The trace hash of the default scenario cut to 40 s, seed 1, in process
/// (`teleswarm run --transport inproc --no-views --set duration_s=40`). It was the tree's before
/// `operator.channel` existed (5cde5a6) and moved only with the yaw consensus and its `yaw_ref`
/// column. The 170 s run is pinned in
/// tests/zenoh_transport.rs; this one is cheap enough to run with this file.
const LOCAL_DAMPING_40S_SHA256: &str = "71c63a722c96981466c9fdd95ca17233a32bd6f89871e90b4b41a32f65fbb2fd";

fn scenario(set: &[&str]) -> Scenario {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    load_str_with(DEFAULT_SCENARIO_TOML, "default", Path::new("."), &set).expect("the scenario loads")
}

fn run(s: &Scenario, dir: &Path) -> Summary {
    run_scenario(s, dir, RunMode::INPROC, |_| {}).expect("the run succeeds").0
}

/// One column of a trace file, by name.
fn column(dir: &Path, peer: &str, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join(format!("trace/{peer}.csv"))).unwrap();
    let mut lines = text.lines();
    let k = lines.next().unwrap().split(',').position(|c| c == name).unwrap_or_else(|| panic!("{peer}: no {name}"));
    lines.map(|l| l.split(',').nth(k).unwrap().parse().unwrap()).collect()
}

#[test]
fn local_damping_is_the_trace_it_was() {
    let tmp = tempfile::tempdir().unwrap();
    let implicit = run(&scenario(&[SHORT]), &tmp.path().join("implicit"));
    assert_eq!(implicit.trace_sha256, LOCAL_DAMPING_40S_SHA256, "the local-damping default moved");
    let explicit = run(&scenario(&[SHORT, "operator.channel=\"local-damping\""]), &tmp.path().join("explicit"));
    assert_eq!(explicit.trace_sha256, implicit.trace_sha256);
}

/// The wave channel flies: the leader follows the operator's command, the hand feels forces the
/// Omni can render, and the channel is really in the loop (another trace than local damping's).
#[test]
fn the_wave_channel_flies_the_default_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(&[SHORT, "operator.channel=\"wave\""]);
    let dir = tmp.path().join("wave");
    let w = run(&s, &dir);
    assert_ne!(w.trace_sha256, LOCAL_DAMPING_40S_SHA256, "the wave channel changed nothing");

    let v = w.velocity_tracking.as_ref().expect("the stylus moved");
    // The command is one smooth step to 0.5 m/s over 8 s; a leader that follows it as a
    // first-order lag of about 0.5 s (its time constant, scenario.md) plus the link's delays
    // correlates above 0.97 with it at the best lag, which is at most a second or so (local
    // damping over the same 40 s: 0.9957 at 0.54 s; the wave channel measured 0.9938 at 0.36 s).
    assert!(v.xcorr_peak > 0.97, "velocity tracking peak {}", v.xcorr_peak);
    assert!((0.0..=1.5).contains(&v.xcorr_lag_s), "lag {} s", v.xcorr_lag_s);

    // The Omni renders at most 3.3 N; the force stays below it without the saturation acting.
    assert!(w.max_feedback_force_n < s.gains.max_feedback_force_n, "max |f_m| {} N", w.max_feedback_force_n);
    assert!(w.max_feedback_force_n > 0.0);

    // After the push the leader cruises at the commanded 0.5 m/s along x: the mean of its last
    // 10 s within 10 % of it, and it never flies backwards in cruise.
    let (t, vx) = (column(&dir, "uav1", "t_s"), column(&dir, "uav1", "vx"));
    let cruise: Vec<f64> = t.iter().zip(&vx).filter(|(t, _)| **t >= 30.0).map(|(_, v)| *v).collect();
    let mean = cruise.iter().sum::<f64>() / cruise.len() as f64;
    assert!((mean - 0.5).abs() < 0.05, "leader cruise speed {mean} m/s");
    assert!(cruise.iter().all(|&v| v > 0.0), "the leader stopped or reversed in cruise");

    // The hand feels the leader's tracking force, which accelerates its effective mass: over the
    // push (12-20 s) that is about (m + alpha_s) x its mean acceleration, 1.036 kg x 0.45 m/s /
    // 8 s = 0.058 N, against the push (measured: -0.176 N; local damping -0.050 N).
    let (to, fx) = (column(&dir, "operator", "t_s"), column(&dir, "operator", "fm_x"));
    let push: Vec<f64> = to.iter().zip(&fx).filter(|(t, _)| (12.0..20.0).contains(*t)).map(|(_, f)| *f).collect();
    let mean_push = push.iter().sum::<f64>() / push.len() as f64;
    assert!(mean_push < -0.05, "the hand was not held back during the push: mean f_m,x {mean_push} N");
}
