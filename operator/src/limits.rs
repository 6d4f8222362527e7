//! Joint limits as hard stops. The Omni's model is only trustworthy inside them: beyond
//! |th2 - th3| of about 68 deg M(theta) stops being positive definite (ERRATA), and the
//! singularities of eq. (53) lie outside too (checked in `Omni::new`).

use crate::OperatorError;
use crate::error::finite;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use teleswarm_config::OmniParams;

/// A stop puts the angle this far inside |th2 - th3| <= D, so that rounding in th2 - th3 can
/// never report a value past the limit.
const DIFFERENCE_INSET_RAD: f64 = 1e-12;

#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
    /// |th2 - th3| <= max_difference.
    pub max_difference: f64,
}

impl JointLimits {
    pub fn from_params(p: &OmniParams) -> Result<Self, OperatorError> {
        finite("operator.device.joint_min_rad", &p.joint_min_rad)?;
        finite("operator.device.joint_max_rad", &p.joint_max_rad)?;
        finite("operator.device.max_joint_difference_rad", &[p.max_joint_difference_rad])?;
        let lim = JointLimits {
            min: Vector3::from(p.joint_min_rad),
            max: Vector3::from(p.joint_max_rad),
            max_difference: p.max_joint_difference_rad,
        };
        for i in 0..3 {
            if lim.min[i] >= lim.max[i] {
                return Err(OperatorError::invalid(
                    format!("operator.device.joint_max_rad[{i}]"),
                    "must exceed joint_min_rad",
                ));
            }
        }
        if !(lim.max_difference > DIFFERENCE_INSET_RAD && lim.max_difference < std::f64::consts::FRAC_PI_2) {
            return Err(OperatorError::invalid(
                "operator.device.max_joint_difference_rad",
                "must be in (0, pi/2): cos(th2 - th3) = 0 is singular",
            ));
        }
        // The projection in `enforce` relies on the box and the band |th2 - th3| <= D overlapping
        // at both of its edges; a home pose inside both guarantees that.
        let home = Vector3::from(p.home_joint_rad);
        if !lim.contains(&home) || (home[1] - home[2]).abs() >= lim.max_difference - DIFFERENCE_INSET_RAD {
            return Err(OperatorError::invalid(
                "operator.device.home_joint_rad",
                "must lie within the joint limits and |th2 - th3| < max_joint_difference_rad",
            ));
        }
        Ok(lim)
    }

    pub fn contains(&self, th: &Vector3<f64>) -> bool {
        (0..3).all(|i| th[i] >= self.min[i] && th[i] <= self.max[i]) && (th[1] - th[2]).abs() <= self.max_difference
    }

    /// The nearest pose inside the stops (as `enforce` places it).
    pub fn project(&self, th: &Vector3<f64>) -> Vector3<f64> {
        let mut th = *th;
        self.clamp_pose(&mut th);
        th
    }

    /// Applies the stops after a step: angles past a limit are put back on it, and every stop the
    /// arm moves into absorbs an impulse that cancels the velocity into it (a perfectly inelastic
    /// stop). The impulse acts through the inertia `m` = M(theta), as a real impact does: the
    /// velocity becomes the M-orthogonal projection onto the allowed directions, so the kinetic
    /// energy never grows. Returns whether any stop is engaged. Afterwards `contains(th)` holds
    /// and no velocity component points into an engaged stop.
    pub fn enforce(&self, th: &mut Vector3<f64>, thd: &mut Vector3<f64>, m: &Matrix3<f64>) -> bool {
        self.clamp_pose(th);
        let normals = self.touching(th);
        if normals.is_empty() {
            return false;
        }
        *thd = cancel_into(m, &normals, thd);
        true
    }

    /// While the arm rests or slides on a stop, the stop pushes back with whatever force keeps it
    /// from accelerating further in: `accel` (the free acceleration at pose `th`, velocity `thd`)
    /// minus the part the stops' reaction cancels, through `m` = M(theta). Without this the
    /// contact would be a train of impulses, which leaves a spurious velocity on a stylus at rest.
    pub fn constrain_acceleration(
        &self,
        th: &Vector3<f64>,
        thd: &Vector3<f64>,
        accel: &Vector3<f64>,
        m: &Matrix3<f64>,
    ) -> Vector3<f64> {
        let mut normals = self.touching(th);
        // A joint leaving its stop is free.
        normals.retain(|n| n.dot(thd) >= -TOUCH_TOLERANCE);
        if normals.is_empty() { *accel } else { cancel_into(m, &normals, accel) }
    }

    /// Outward normals (in joint space) of the stops the pose is on or past.
    fn touching(&self, th: &Vector3<f64>) -> Vec<Vector3<f64>> {
        let mut normals = Vec::new();
        for i in 0..3 {
            if th[i] <= self.min[i] + TOUCH_TOLERANCE {
                normals.push(-Vector3::ith(i, 1.0));
            } else if th[i] >= self.max[i] - TOUCH_TOLERANCE {
                normals.push(Vector3::ith(i, 1.0));
            }
        }
        let diff = th[1] - th[2];
        if diff.abs() >= self.max_difference - DIFFERENCE_INSET_RAD - TOUCH_TOLERANCE {
            let sign = diff.signum();
            normals.push(Vector3::new(0.0, sign, -sign));
        }
        normals
    }

    /// Puts the pose back inside the stops.
    fn clamp_pose(&self, th: &mut Vector3<f64>) {
        for i in 0..3 {
            th[i] = th[i].clamp(self.min[i], self.max[i]);
        }
        let stop = self.max_difference - DIFFERENCE_INSET_RAD;
        let diff = th[1] - th[2];
        if diff.abs() > stop {
            let sign = diff.signum();
            // Split the excess evenly (the nearest point of the band), then slide along the band
            // if that pushed one joint past its own stop. Only one of th2 and th3 can be pushed
            // past its stop, and sliding then keeps the other inside its own, because the home
            // pose lies inside the band and the box (checked in `from_params`).
            let excess = diff - sign * stop;
            let (mut t2, mut t3) = (th[1] - 0.5 * excess, th[2] + 0.5 * excess);
            if t2 < self.min[1] || t2 > self.max[1] {
                t2 = t2.clamp(self.min[1], self.max[1]);
                t3 = t2 - sign * stop;
            } else if t3 < self.min[2] || t3 > self.max[2] {
                t3 = t3.clamp(self.min[2], self.max[2]);
                t2 = t3 + sign * stop;
            }
            th[1] = t2;
            th[2] = t3;
        }
    }
}

/// A pose within this of a stop counts as touching it, rad.
const TOUCH_TOLERANCE: f64 = 1e-9;

/// Removes from `v` (a velocity or an acceleration) what points into the stops with outward
/// `normals`, by a reaction along the normals acting through the inertia `m`:
/// v' = v - M^-1 N lambda, lambda >= 0, n^T v' <= 0 for every normal, n^T v' = 0 where lambda > 0.
/// The result is the M-orthogonal projection onto the allowed cone, so 0.5 v'^T M v' <= 0.5 v^T M v.
fn cancel_into(m: &Matrix3<f64>, normals: &[Vector3<f64>], v: &Vector3<f64>) -> Vector3<f64> {
    let Some(m_inv) = m.try_inverse() else { return Vector3::zeros() };
    let tol = 1e-12 * (1.0 + v.norm());
    // Active set: start with the stops pushed into, add any the reaction pushes into, drop any
    // that would have to pull (negative reaction). At most four stops touch at once.
    let mut set: Vec<Vector3<f64>> = normals.iter().copied().filter(|n| n.dot(v) > tol).collect();
    for _ in 0..8 {
        if set.is_empty() {
            return *v;
        }
        let Some((projected, reactions)) = react(&m_inv, &set, v) else { break };
        if let Some(k) = reactions.iter().position(|&l| l < 0.0) {
            set.remove(k);
            continue;
        }
        match normals.iter().find(|n| n.dot(&projected) > tol && !set.contains(n)) {
            Some(n) => set.push(*n),
            None => return projected,
        }
    }
    // No consistent active set (dependent stops in a corner): stop dead, which every stop accepts.
    Vector3::zeros()
}

/// v - M^-1 N lambda with N^T (v - M^-1 N lambda) = 0; None if the normals are dependent.
fn react(m_inv: &Matrix3<f64>, normals: &[Vector3<f64>], v: &Vector3<f64>) -> Option<(Vector3<f64>, Vec<f64>)> {
    let n = DMatrix::from_fn(3, normals.len(), |r, c| normals[c][r]);
    let m_inv = DMatrix::from_fn(3, 3, |r, c| m_inv[(r, c)]);
    let a = n.transpose() * &m_inv * &n;
    let b = n.transpose() * DVector::from_column_slice(v.as_slice());
    let lambda = a.cholesky()?.solve(&b);
    let dv = &m_inv * &n * &lambda;
    Some((v - Vector3::new(dv[0], dv[1], dv[2]), lambda.iter().copied().collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::inertia;

    fn ke(m: &Matrix3<f64>, v: &Vector3<f64>) -> f64 {
        0.5 * v.dot(&(m * v))
    }

    #[test]
    fn stops_put_angles_back_and_kill_inward_velocity() {
        let p = OmniParams::default();
        let lim = JointLimits::from_params(&p).unwrap();
        for (th0, thd0) in [
            (Vector3::new(1.3, 0.9, 0.6), Vector3::new(2.0, -1.0, 0.5)),
            // Past the band: th2 - th3 = 1.4 > 1.05.
            (Vector3::new(0.0, 1.6, 0.2), Vector3::new(0.3, 1.0, -1.0)),
            // A corner of the band and th2's upper stop, and th1's lower one.
            (Vector3::new(-1.2, 2.5, 0.1), Vector3::new(-1.0, 3.0, -3.0)),
        ] {
            let (mut th, mut thd) = (th0, thd0);
            let m = inertia(&p, &lim.project(&th0));
            assert!(lim.enforce(&mut th, &mut thd, &m));
            assert!(lim.contains(&th), "{th}");
            assert!(ke(&m, &thd) <= ke(&m, &thd0) + 1e-18, "an impact must not add energy");
            // No velocity into an engaged stop.
            for i in 0..3 {
                let into_min = th[i] <= lim.min[i] && thd[i] < -1e-12;
                let into_max = th[i] >= lim.max[i] && thd[i] > 1e-12;
                assert!(!into_min && !into_max, "{th} {thd}");
            }
            let diff = th[1] - th[2];
            if diff.abs() >= lim.max_difference - 1e-9 {
                assert!((thd[1] - thd[2]) * diff.signum() <= 1e-12, "{thd}");
            }
        }
        // Free poses are left alone.
        let (mut th, mut thd) = (Vector3::new(0.1, 0.8, 0.6), Vector3::new(1.0, 2.0, 3.0));
        assert!(!lim.enforce(&mut th, &mut thd, &Matrix3::identity()));
        assert_eq!((th, thd), (Vector3::new(0.1, 0.8, 0.6), Vector3::new(1.0, 2.0, 3.0)));
    }
}
