//! Workspace mapping (eqs 13-17): the stylus position q_m and the one place where device axes
//! meet world axes.
//!
//! Axis convention. The operator sits in front of the Omni, facing it and the screen, looking
//! along world +x. Device axes (eq. 51): x_d to the operator's right, y_d up, z_d toward the
//! operator. World axes: x forward, y left, z up. Hence
//!
//!   world x = -z_d  (push the stylus away from you: the formation flies forward)
//!   world y = -x_d  (move it left: the formation goes left)
//!   world z =  y_d  (lift it: the formation climbs)
//!
//! a proper rotation (det = +1). Since the leader flies at r_s = k_n q_m (ERRATA, eq. 14),
//! a positive stylus coordinate on any world axis commands a positive velocity on that axis.

use crate::OperatorError;
use crate::device::Omni;
use crate::kinematics::{hip_position, inverse_kinematics, singularity_margin};
use nalgebra::{Matrix3, Vector3};
use teleswarm_config::OmniParams;

/// The rotation from device axes to world axes (see the module documentation).
#[rustfmt::skip]
const DEVICE_TO_WORLD: Matrix3<f64> = Matrix3::new(
     0.0, 0.0, -1.0,
    -1.0, 0.0,  0.0,
     0.0, 1.0,  0.0,
);

/// A device-axes vector (position offset, velocity or force) in world axes.
pub fn stylus_to_world(v: &Vector3<f64>) -> Vector3<f64> {
    DEVICE_TO_WORLD * v
}

/// The inverse of [`stylus_to_world`] (its transpose: the map is a rotation).
pub fn world_to_stylus(v: &Vector3<f64>) -> Vector3<f64> {
    DEVICE_TO_WORLD.transpose() * v
}

/// q_m = HIP - HIP(home), in world axes: zero at the workspace centre (the input of eqs 13-14).
#[derive(Clone, Debug, PartialEq)]
pub struct StylusFrame {
    home_hip: Vector3<f64>,
}

impl StylusFrame {
    pub fn new(p: &OmniParams) -> Self {
        StylusFrame { home_hip: hip_position(p, &Vector3::from(p.home_joint_rad)) }
    }
    /// The HIP at home, device axes, m.
    pub fn home_hip(&self) -> Vector3<f64> {
        self.home_hip
    }
    /// q_m (world axes, m) from a HIP position (device axes, m).
    pub fn q_m(&self, hip: &Vector3<f64>) -> Vector3<f64> {
        stylus_to_world(&(hip - self.home_hip))
    }
    /// The HIP position (device axes, m) of a stylus position q_m (world axes, m).
    pub fn hip(&self, q_m: &Vector3<f64>) -> Vector3<f64> {
        self.home_hip + world_to_stylus(q_m)
    }
    /// Current q_m and qdot_m of a device, world axes.
    pub fn stylus_state(&self, omni: &Omni) -> (Vector3<f64>, Vector3<f64>) {
        (self.q_m(&omni.hip_position()), stylus_to_world(&omni.hip_velocity()))
    }
}

/// What a survey of the box |q_m| <= half (world axes) found.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkspaceSurvey {
    pub points: usize,
    /// Smallest distance of any surveyed pose to a joint stop (including the th2 - th3 band), rad.
    pub min_joint_margin_rad: f64,
    /// Smallest `kinematics::singularity_margin` met.
    pub min_singularity_margin: f64,
    /// Range of joint angles used, rad.
    pub theta_min: Vector3<f64>,
    pub theta_max: Vector3<f64>,
    /// Range of th2 - th3 used, rad.
    pub difference_range_rad: [f64; 2],
}

/// Solves the inverse kinematics on an `n`^3 grid over the box |q_m| <= half (world axes) and
/// fails on the first point that is out of reach or outside the joint limits.
pub fn survey_workspace(omni: &Omni, half: &Vector3<f64>, n: usize) -> Result<WorkspaceSurvey, OperatorError> {
    let p = omni.params();
    let lim = omni.limits();
    let frame = StylusFrame::new(p);
    let n = n.max(2);
    let mut s = WorkspaceSurvey {
        points: 0,
        min_joint_margin_rad: f64::INFINITY,
        min_singularity_margin: f64::INFINITY,
        theta_min: Vector3::repeat(f64::INFINITY),
        theta_max: Vector3::repeat(f64::NEG_INFINITY),
        difference_range_rad: [f64::INFINITY, f64::NEG_INFINITY],
    };
    let coord = |k: usize, i: usize| half[k] * (2.0 * i as f64 / (n - 1) as f64 - 1.0);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let q = Vector3::new(coord(0, i), coord(1, j), coord(2, k));
                let hip = frame.hip(&q);
                let th = inverse_kinematics(p, &hip)?;
                if !lim.contains(&th) {
                    return Err(OperatorError::Unreachable {
                        point: hip.into(),
                        reason: format!(
                            "q_m = {:?} m (world axes) needs theta = {:?} rad, outside the joint limits",
                            [q[0], q[1], q[2]],
                            [th[0], th[1], th[2]]
                        ),
                    });
                }
                let diff = th[1] - th[2];
                let margin = (0..3)
                    .map(|a| (th[a] - lim.min[a]).min(lim.max[a] - th[a]))
                    .fold(lim.max_difference - diff.abs(), f64::min);
                s.points += 1;
                s.min_joint_margin_rad = s.min_joint_margin_rad.min(margin);
                s.min_singularity_margin = s.min_singularity_margin.min(singularity_margin(p, &th));
                s.theta_min = s.theta_min.inf(&th);
                s.theta_max = s.theta_max.sup(&th);
                s.difference_range_rad = [s.difference_range_rad[0].min(diff), s.difference_range_rad[1].max(diff)];
            }
        }
    }
    Ok(s)
}
