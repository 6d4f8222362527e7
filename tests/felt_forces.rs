//! Forces the operator can feel (config/scenarios/felt-forces.toml, `operator.feedback =
//! "swarm-force"`): end to end in one process, the largest feedback force is a substantial part
//! of the Omni's 3.3 N, never more, and comes where the environment pushes the swarm hardest; the
//! environment reports cross netem on every UAV -> operator link; with the paper's feedback the
//! same flight is hardly felt.

use std::path::Path;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm::summary::Summary;
use teleswarm_config::{Feedback, Scenario, load_file_with};

fn scenario(set: &[&str]) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/felt-forces.toml");
    load_file_with(&path, &set.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap()
}

fn run(s: &Scenario, dir: &Path) -> Summary {
    run_scenario(s, dir, RunMode::INPROC, |_| {}).expect("the run succeeds").0
}

/// Rows of a trace CSV as (t_s, the named columns).
fn columns(dir: &Path, peer: &str, names: &[&str]) -> Vec<(f64, Vec<f64>)> {
    let text = std::fs::read_to_string(dir.join(format!("trace/{peer}.csv"))).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at: Vec<usize> = names.iter().map(|n| header.iter().position(|h| h == n).unwrap()).collect();
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[0], at.iter().map(|&i| v[i]).collect())
        })
        .collect()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[test]
fn the_swarm_force_is_felt_near_the_obstacles_and_stays_under_the_limit() {
    let s = scenario(&[]);
    assert_eq!(s.operator.feedback, Feedback::SwarmForce);
    let limit = s.gains.max_feedback_force_n;
    assert_eq!(limit, 3.3, "the Omni's largest force");
    let tmp = tempfile::tempdir().unwrap();
    let sum = run(&s, tmp.path());
    let max = sum.max_feedback_force_n;
    assert!(max > 0.3 * limit && max <= limit, "max |f_m| = {max} N, wanted in (0.99, 3.3]");

    // From the traces, not the code's metric: |f_m| at every trace instant, and F_e = sum_i f_i^e.
    let fm = columns(tmp.path(), "operator", &["fm_x", "fm_y", "fm_z"]);
    let uavs: Vec<_> =
        s.uav_ids().iter().map(|i| columns(tmp.path(), &format!("uav{i}"), &["fobs_x", "fobs_y", "fobs_z"])).collect();
    let env: Vec<f64> = (0..fm.len())
        .map(|k| norm(&(0..3).map(|a| uavs.iter().map(|u| u[k].1[a]).sum()).collect::<Vec<f64>>()))
        .collect();
    let (k_max, f_max) =
        fm.iter().map(|(_, f)| norm(f)).enumerate().fold((0, 0.0), |b, (k, f)| if f > b.1 { (k, f) } else { b });
    assert!(f_max <= limit + 1e-12 && f_max > 0.3 * limit, "{f_max}");
    let t_max = fm[k_max].0;
    // Near an obstacle: inside one obstacle's neighbourhood (summary.json's passages) ...
    let near = sum
        .obstacle_passages
        .iter()
        .filter_map(|(name, p)| p.as_ref().map(|p| (name, p)))
        .find(|(_, p)| t_max >= p.entered_at_s && p.left_at_s.is_none_or(|left| t_max <= left));
    assert!(near.is_some(), "the largest |f_m| ({f_max} N at {t_max} s) is in no obstacle's neighbourhood");
    // ... where the environment pushes the swarm with at least half its peak.
    let peak_env = env.iter().cloned().fold(0.0, f64::max);
    assert!(env[k_max] >= 0.5 * peak_env, "F_e = {} N at the largest |f_m|, peak {peak_env} N", env[k_max]);
    // The felt force is the swarm's within a just-noticeable difference on average (Fig. 19's JND).
    let ft = sum.force_tracking.as_ref().unwrap();
    assert!(ft.jnd_mean < 1.0, "the hand feels the swarm's force to {} JND", ft.jnd_mean);
    // Every UAV's reports crossed netem to the operator: delayed, counted, delivered.
    for id in s.uav_ids() {
        let l = &sum.links[&format!("uav{id}->operator")];
        assert!(l.delivered as f64 > 0.99 * 50.0 * s.duration_s, "uav{id}->operator delivered {}", l.delivered);
        assert!(l.delay_mean_s.unwrap() > 0.1, "the reports are delayed like any message");
    }

    // The same flight with the paper's feedback: the followers' encounters never reach the hand.
    let off = scenario(&["operator.feedback=\"leader-velocity\""]);
    let tmp_off = tempfile::tempdir().unwrap();
    let sum_off = run(&off, tmp_off.path());
    assert!(sum_off.max_feedback_force_n < 0.1 * limit, "without the reports: {} N", sum_off.max_feedback_force_n);
    assert!(sum_off.force_tracking.as_ref().unwrap().jnd_mean > 5.0);
    let sent = sum_off.links.get("uav2->operator").map_or(0, |l| l.sent);
    assert_eq!(sent, 0, "a follower sends the operator nothing");
}
