//! `[yaw]`: the gains of the yaw consensus, eqs (20)-(21) as corrected in ERRATA
//! (agents/src/yaw.rs has the law; docs/scenario.md, "Yaw").

use serde::{Deserialize, Serialize};

/// The yaw reference of every UAV obeys J_psi psi_ddot = tau_s + tau_e (eq. 20; eq. 21 as
/// corrected in ERRATA), J_psi the airframe's `inertia_kg_m2[2]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct YawConsensus {
    /// k_psi: the torque per radian of yaw difference to each neighbour heard, N m/rad.
    pub consensus_gain_n_m_rad: f64,
    /// k_psi^L: the leader's torque per radian away from its yaw reference
    /// (`attitude.yaw_reference_rad`), N m/rad.
    pub leader_gain_n_m_rad: f64,
    /// b_psi: the damping of the yaw rate, N m s/rad.
    pub damping_n_m_s_rad: f64,
    /// l: the avoidance field's force is taken to act this far ahead of the centre, on the body
    /// x axis (tau_e = l e3 . (b1 x f_e)), m. 0 gives no environment torque.
    pub lever_arm_m: f64,
}

impl Default for YawConsensus {
    fn default() -> Self {
        // With J_psi = 4.8e-3 kg m^2: k_psi / b_psi = 0.1 1/s per neighbour (four neighbours: a
        // time constant of 2.5 s, a phase lag of 0.48 rad at the 1.2 s delay bound, well below
        // pi/2), overdamped (b^2 = 4.0e-4 > 4 J (4 k_psi + k_psi^L) = 3.5e-4). The lever arm,
        // 2 mm: in the paper's scenario the field's force reaches 0.9 N, and the yaws swing up
        // to 0.35 rad (with 20 mm, up to 3 rad). docs/scenario.md has the figures.
        YawConsensus {
            consensus_gain_n_m_rad: 2.0e-3,
            leader_gain_n_m_rad: 1.0e-2,
            damping_n_m_s_rad: 2.0e-2,
            lever_arm_m: 0.002,
        }
    }
}

impl YawConsensus {
    /// The first invalid key, as (key, what is allowed). `inertia_z` is J_psi, `control_rate_hz`
    /// the rate the law is integrated at, `neighbours` the most neighbours a UAV can hear (n - 1),
    /// `arm_length_m` the airframe's size.
    pub(crate) fn validate(
        &self,
        inertia_z: f64,
        control_rate_hz: u32,
        neighbours: usize,
        arm_length_m: f64,
    ) -> Result<(), (String, String)> {
        let fail = |key: &str, problem: String| Err((format!("yaw.{key}"), problem));
        for (key, v) in [
            ("consensus_gain_n_m_rad", self.consensus_gain_n_m_rad),
            ("leader_gain_n_m_rad", self.leader_gain_n_m_rad),
            ("damping_n_m_s_rad", self.damping_n_m_s_rad),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return fail(key, format!("must be > 0 (got {v})"));
            }
        }
        let l = self.lever_arm_m;
        if !(l.is_finite() && (0.0..=arm_length_m).contains(&l)) {
            return fail(
                "lever_arm_m",
                format!("must be in [0, {arm_length_m}] m, on the airframe (airframe.arm_length_m) (got {l})"),
            );
        }
        // The law is integrated by semi-implicit Euler at the control rate: the damping's decay
        // per step, h b / J, and the stiffest mode's h^2 k / J must stay well inside its stability
        // region (h b / J < 2, h^2 k / J < 4).
        let h = 1.0 / control_rate_hz as f64;
        let b_max = 0.5 * inertia_z / h;
        if self.damping_n_m_s_rad > b_max {
            return fail(
                "damping_n_m_s_rad",
                format!(
                    "must be at most {b_max:.4} N m s/rad, 0.5 J_psi x time.control_rate_hz, for the integration \
                     to be stable (got {})",
                    self.damping_n_m_s_rad
                ),
            );
        }
        let stiffness = self.leader_gain_n_m_rad + 2.0 * neighbours as f64 * self.consensus_gain_n_m_rad;
        let k_max = 0.5 * inertia_z / (h * h);
        if stiffness > k_max {
            return fail(
                "consensus_gain_n_m_rad",
                format!(
                    "with {neighbours} neighbours, leader_gain + 2 x {neighbours} x consensus_gain = {stiffness:.4} N m/rad \
                     must be at most {k_max:.3}, 0.5 J_psi x time.control_rate_hz^2, for the integration to be stable"
                ),
            );
        }
        Ok(())
    }
}

/// Every yaw key of `s`: the initial yaws, the leader's yaw reference and `[yaw]`.
pub(crate) fn validate(s: &crate::Scenario) -> Result<(), (String, String)> {
    use std::f64::consts::PI;
    let angle = |key: String, v: f64| {
        if (-PI..=PI).contains(&v) {
            Ok(())
        } else {
            Err((key, format!("must be an angle in [-pi, pi] rad (got {v})")))
        }
    };
    for (i, u) in s.uavs.iter().enumerate() {
        angle(format!("uavs[{i}].initial_yaw_rad"), u.initial_yaw_rad)?;
    }
    angle("attitude.yaw_reference_rad".into(), s.attitude.yaw_reference_rad)?;
    let neighbours = s.uavs.len().saturating_sub(1);
    s.yaw.validate(s.airframe.inertia_kg_m2[2], s.time.control_rate_hz, neighbours, s.airframe.arm_length_m)
}
