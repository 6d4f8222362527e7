//! PHANTOM Omni kinematics (Appendix A.1): the HIP position (eq. 51), its Jacobian (eq. 53),
//! the singularity guard and a closed-form inverse used to survey the workspace.
//!
//! Device axes are those of eq. (51): x to the operator's right, y up, z toward the operator
//! (the first joint sits at z = k_z behind the device origin and the arm reaches toward +z).

use crate::OperatorError;
use nalgebra::{Matrix3, Vector3};
use teleswarm_config::OmniParams;

/// Below this `singularity_margin` the Jacobian is treated as singular and never inverted.
pub const SINGULAR_MARGIN: f64 = 1e-6;

/// HIP position in device axes, m (eq. 51).
pub fn hip_position(p: &OmniParams, th: &Vector3<f64>) -> Vector3<f64> {
    let [l1, l2] = p.link_lengths_m;
    let [ky, kz] = p.offsets_m;
    let (s1, c1) = th[0].sin_cos();
    let (s2, c2) = th[1].sin_cos();
    let (s3, c3) = th[2].sin_cos();
    // Horizontal distance of the HIP from the base axis.
    let reach = l2 * s3 + l1 * c2;
    Vector3::new(-s1 * reach, -l2 * c3 + l1 * s2 + ky, c1 * reach + kz)
}

/// dq/dtheta, the Jacobian of eq. (51) as printed in eq. (53).
pub fn jacobian(p: &OmniParams, th: &Vector3<f64>) -> Matrix3<f64> {
    let [l1, l2] = p.link_lengths_m;
    let (s1, c1) = th[0].sin_cos();
    let (s2, c2) = th[1].sin_cos();
    let (s3, c3) = th[2].sin_cos();
    let reach = l2 * s3 + l1 * c2;
    #[rustfmt::skip]
    let j = Matrix3::new(
        -c1 * reach,          l1 * s1 * s2,  -s1 * l2 * c3,
        0.0,                  l1 * c2,       l2 * s3,
        -l2 * s1 * s3 - l1 * s1 * c2, -l1 * c1 * s2, l2 * c1 * c3,
    );
    j
}

/// det J = -(L1 cos th2 + L2 sin th3) L1 L2 cos(th2 - th3): the two factors of ERRATA's
/// singularities, each normalised to [-1, 1]. Returns their smaller magnitude: 0 is singular.
pub fn singularity_margin(p: &OmniParams, th: &Vector3<f64>) -> f64 {
    let [l1, l2] = p.link_lengths_m;
    let reach = (l1 * th[1].cos() + l2 * th[2].sin()) / (l1 + l2);
    reach.abs().min((th[1] - th[2]).cos().abs())
}

/// J^-1, refused (never NaN) at the singularities (eq. 55 needs it).
pub fn jacobian_inverse(p: &OmniParams, th: &Vector3<f64>) -> Result<Matrix3<f64>, OperatorError> {
    let [l1, l2] = p.link_lengths_m;
    let theta = [th[0], th[1], th[2]];
    if ((l1 * th[1].cos() + l2 * th[2].sin()) / (l1 + l2)).abs() < SINGULAR_MARGIN {
        return Err(OperatorError::Singular { theta, which: "L1 cos(th2) + L2 sin(th3) = 0 (HIP on the base axis)" });
    }
    if (th[1] - th[2]).cos().abs() < SINGULAR_MARGIN {
        return Err(OperatorError::Singular { theta, which: "cos(th2 - th3) = 0 (arm stretched or folded)" });
    }
    jacobian(p, th).try_inverse().ok_or(OperatorError::Singular { theta, which: "J not invertible" })
}

/// Joint angles that put the HIP at `hip` (device axes), on the elbow branch |th2 - th3| < pi/2
/// that contains the home pose. Refuses points out of reach or at a singularity.
pub fn inverse_kinematics(p: &OmniParams, hip: &Vector3<f64>) -> Result<Vector3<f64>, OperatorError> {
    let [l1, l2] = p.link_lengths_m;
    let [ky, kz] = p.offsets_m;
    let point = [hip[0], hip[1], hip[2]];
    if !point.iter().all(|v| v.is_finite()) {
        return Err(OperatorError::Unreachable { point, reason: "not finite".into() });
    }
    // Base rotation from the horizontal position; the planar arm then works in (reach, height).
    let reach = hip[0].hypot(hip[2] - kz);
    if reach < SINGULAR_MARGIN * (l1 + l2) {
        return Err(OperatorError::Unreachable { point, reason: "on the base axis (singular)".into() });
    }
    let th1 = (-hip[0]).atan2(hip[2] - kz);
    let height = hip[1] - ky;
    // |L1 e(th2) + L2 e(th3 - pi/2)|^2 = L1^2 + L2^2 - 2 L1 L2 sin(th2 - th3).
    let d2 = reach * reach + height * height;
    let sin_diff = (l1 * l1 + l2 * l2 - d2) / (2.0 * l1 * l2);
    if sin_diff.abs() > 1.0 - SINGULAR_MARGIN {
        return Err(OperatorError::Unreachable { point, reason: "beyond the arm's reach".into() });
    }
    let diff = sin_diff.asin();
    // Rotating the arm by th2 turns (L1 - L2 sin diff, -L2 cos diff) into (reach, height).
    let th2 = height.atan2(reach) - (-l2 * diff.cos()).atan2(l1 - l2 * diff.sin());
    Ok(Vector3::new(th1, th2, th2 - diff))
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::limits::JointLimits;
    use crate::mapping::StylusFrame;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn inverse_round_trips_at_home() {
        let p = OmniParams::default();
        let home = Vector3::from(p.home_joint_rad);
        let back = inverse_kinematics(&p, &hip_position(&p, &home)).unwrap();
        assert!((back - home).norm() < 1e-12, "{back} vs {home}");
    }

    /// Random poses everywhere the stops allow (th1 to either side, th2 and th3 over their whole
    /// range, |th2 - th3| up to the band's edge): the inverse gives back the pose that made the
    /// point. Home alone would pass a wrong sign of th1 (0 there) or a wrong elbow branch.
    #[test]
    fn inverse_round_trips_random_poses_within_the_stops() {
        let p = OmniParams::default();
        let lim = JointLimits::from_params(&p).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(51);
        let (mut tried, mut checked) = (0, 0);
        while checked < 20_000 {
            tried += 1;
            let th = Vector3::from([0, 1, 2].map(|i| rng.random_range(lim.min[i]..=lim.max[i])));
            // Inside the band, and away from the singularities (where the inverse refuses).
            if !lim.contains(&th) || singularity_margin(&p, &th) < 1e-3 {
                continue;
            }
            let hip = hip_position(&p, &th);
            let back = inverse_kinematics(&p, &hip).unwrap_or_else(|e| panic!("theta {th}: {e}"));
            assert!((back - th).norm() < 1e-9, "theta {th} -> HIP {hip} -> {back}");
            checked += 1;
        }
        assert!(checked * 2 > tried, "most draws are inside the stops: {checked} of {tried}");
    }

    /// Random points of the default workspace box (world axes): the forward kinematics of the
    /// inverse is the point, and the pose is inside the stops.
    #[test]
    fn inverse_round_trips_random_points_of_the_workspace() {
        let p = OmniParams::default();
        let lim = JointLimits::from_params(&p).unwrap();
        let frame = StylusFrame::new(&p);
        let half = teleswarm_config::default_scenario().operator.workspace_half_m;
        let mut rng = ChaCha8Rng::seed_from_u64(53);
        for _ in 0..20_000 {
            let q = Vector3::from([0, 1, 2].map(|i| rng.random_range(-half[i]..=half[i])));
            let hip = frame.hip(&q);
            let th = inverse_kinematics(&p, &hip).unwrap_or_else(|e| panic!("q_m {q}: {e}"));
            assert!(lim.contains(&th), "q_m {q} needs theta {th}, outside the stops");
            let back = hip_position(&p, &th);
            assert!((back - hip).norm() < 1e-12, "q_m {q}: HIP {hip} -> theta {th} -> {back}");
        }
    }

    #[test]
    fn singular_poses_are_refused_not_nan() {
        let p = OmniParams::default();
        // cos(th2 - th3) = 0: stretched arm.
        let stretched = Vector3::new(0.1, 0.2, 0.2 + std::f64::consts::FRAC_PI_2);
        assert!(matches!(jacobian_inverse(&p, &stretched), Err(OperatorError::Singular { .. })));
        // L1 cos th2 + L2 sin th3 = 0 with L1 = L2 and cos(th2 - th3) far from 0: th3 = -pi/2 - th2.
        let th2: f64 = 0.3;
        let on_axis = Vector3::new(0.0, th2, -std::f64::consts::FRAC_PI_2 - th2);
        assert!((th2 - on_axis[2]).cos().abs() > 0.5);
        assert!(singularity_margin(&p, &on_axis) < 1e-12);
        assert!(jacobian_inverse(&p, &on_axis).is_err());
        let unreachable = Vector3::new(0.0, 1.0, 0.0);
        assert!(inverse_kinematics(&p, &unreachable).is_err());
        assert!(inverse_kinematics(&p, &Vector3::new(f64::NAN, 0.0, 0.0)).is_err());
        assert!(inverse_kinematics(&p, &Vector3::new(0.0, 0.0, p.offsets_m[1])).is_err());
    }
}
