//! The operator's checks: the hand, the device's links and joints, the scripted waypoints within
//! the workspace, and the live input's timeout and feedback rate.

use super::{Check, fail, non_negative, positive, positive3};
use crate::Scenario;

pub(super) fn operator(s: &Scenario) -> Check {
    let op = &s.operator;
    positive("operator.hand.stiffness_n_m", op.hand.stiffness_n_m)?;
    non_negative("operator.hand.damping_n_s_m", op.hand.damping_n_s_m)?;
    positive("operator.hand.max_force_n", op.hand.max_force_n)?;
    positive3("operator.workspace_half_m", op.workspace_half_m)?;
    let d = &op.device;
    positive("operator.device.link_lengths_m[0]", d.link_lengths_m[0])?;
    positive("operator.device.link_lengths_m[1]", d.link_lengths_m[1])?;
    for (i, k) in d.inertia_k.iter().enumerate() {
        positive(&format!("operator.device.inertia_k[{i}]"), *k)?;
    }
    for i in 0..3 {
        if d.joint_min_rad[i] >= d.joint_max_rad[i] {
            return fail(format!("operator.device.joint_max_rad[{i}]"), "must exceed joint_min_rad");
        }
        if !(d.joint_min_rad[i]..=d.joint_max_rad[i]).contains(&d.home_joint_rad[i]) {
            return fail(format!("operator.device.home_joint_rad[{i}]"), "must lie within the joint limits");
        }
        non_negative(&format!("operator.device.joint_damping_n_m_s[{i}]"), d.joint_damping_n_m_s[i])?;
    }
    positive("operator.device.max_joint_difference_rad", d.max_joint_difference_rad)?;
    if (d.home_joint_rad[1] - d.home_joint_rad[2]).abs() >= d.max_joint_difference_rad {
        return fail("operator.device.home_joint_rad", "|theta_2 - theta_3| must stay below max_joint_difference_rad");
    }
    let w = &op.script.waypoints;
    if w.is_empty() {
        return fail("operator.script.waypoints", "needs at least one waypoint");
    }
    for (i, p) in w.iter().enumerate() {
        let key = format!("operator.script.waypoints[{i}]");
        non_negative(&format!("{key}.t_s"), p.t_s)?;
        if i > 0 && p.t_s <= w[i - 1].t_s {
            return fail(format!("{key}.t_s"), "waypoint times must be strictly increasing");
        }
        for k in 0..3 {
            let lim = op.workspace_half_m[k];
            if p.position_m[k].abs() > lim {
                return fail(
                    format!("{key}.position_m[{k}]"),
                    format!("must lie within the stylus workspace, |x| <= {lim} m (operator.workspace_half_m)"),
                );
            }
        }
    }
    Ok(())
}

/// The live input's timeout below the leader's command timeout, and its feedback rate within the
/// haptic rate (used or not, so that switching `operator.input` never uncovers an error).
pub(super) fn live_input(s: &Scenario) -> Check {
    let l = &s.operator.live;
    let limit = s.failsafe.command_timeout_s;
    if !(l.timeout_s > 0.0 && l.timeout_s < limit) {
        return fail(
            "operator.live.timeout_s",
            format!(
                "must be > 0 and below failsafe.command_timeout_s = {limit} s, so that the target goes home before the leader's own failsafe trips (got {})",
                l.timeout_s
            ),
        );
    }
    let haptic = s.time.haptic_rate_hz;
    if l.feedback_rate_hz == 0 || l.feedback_rate_hz > haptic {
        return fail(
            "operator.live.feedback_rate_hz",
            format!("must be 1 ..= time.haptic_rate_hz = {haptic} Hz (got {})", l.feedback_rate_hz),
        );
    }
    Ok(())
}
