//! PHANTOM Omni joint-space dynamics (Appendix A.2, eq. 54):
//! M(theta) thetaddot + C(theta, thetadot) thetadot + g(theta) = tau,
//! with the constants k1..k10 of eq. (61) taken from `OmniParams`.

use nalgebra::{Matrix3, Vector3};
use teleswarm_config::OmniParams;

/// Inertia matrix M(theta), kg m^2 (eqs 56-57). Depends on th2 and th3 only.
pub fn inertia(p: &OmniParams, th: &Vector3<f64>) -> Matrix3<f64> {
    let [k1, k2, k3, k4, k5, k6, k7] = p.inertia_k;
    let (t2, t3) = (th[1], th[2]);
    let m11 = k1 + k2 * (2.0 * t2).cos() + k3 * (2.0 * t3).cos() + k4 * t2.cos() * t3.sin();
    let m12 = k5 * t2.sin();
    let m23 = -0.5 * k4 * (t2 - t3).sin();
    #[rustfmt::skip]
    let m = Matrix3::new(
        m11, m12, 0.0,
        m12, k6,  m23,
        0.0, m23, k7,
    );
    m
}

/// Coriolis and centrifugal matrix C(theta, thetadot), kg m^2/s (eqs 58-59), with ERRATA's fix:
/// c31's k4 term is `-0.5 k4 th1dot cos th2 cos th3`. Every entry is then the Christoffel sum of
/// eq. (57), so Mdot - 2C is skew-symmetric (Property 1).
pub fn coriolis(p: &OmniParams, th: &Vector3<f64>, thd: &Vector3<f64>) -> Matrix3<f64> {
    let mut c = coriolis_common(p, th, thd);
    let [_, _, k3, k4, ..] = p.inertia_k;
    let (d1, t2, t3) = (thd[0], th[1], th[2]);
    c[(2, 0)] = k3 * d1 * (2.0 * t3).sin() - 0.5 * k4 * d1 * t2.cos() * t3.cos();
    c
}

/// C exactly as eq. (59) prints it (c31 with `+0.5 k4 ...`). Wrong: Mdot - 2C is then not
/// skew-symmetric and free motion gains or loses energy. Kept only so tests can show they
/// would catch the misprint; never used by the simulation.
pub fn coriolis_as_printed(p: &OmniParams, th: &Vector3<f64>, thd: &Vector3<f64>) -> Matrix3<f64> {
    let mut c = coriolis_common(p, th, thd);
    let [_, _, k3, k4, ..] = p.inertia_k;
    let (d1, t2, t3) = (thd[0], th[1], th[2]);
    c[(2, 0)] = k3 * d1 * (2.0 * t3).sin() + 0.5 * k4 * d1 * t2.cos() * t3.cos();
    c
}

/// Eq. (59) without c31, which the two variants above fill in.
fn coriolis_common(p: &OmniParams, th: &Vector3<f64>, thd: &Vector3<f64>) -> Matrix3<f64> {
    let [_, k2, k3, k4, k5, ..] = p.inertia_k;
    let (d1, d2, d3) = (thd[0], thd[1], thd[2]);
    let (s2, c2) = th[1].sin_cos();
    let (s3, c3) = th[2].sin_cos();
    let (sin_2t2, sin_2t3) = ((2.0 * th[1]).sin(), (2.0 * th[2]).sin());
    let cos_diff = (th[1] - th[2]).cos();
    let c11 = -k2 * d2 * sin_2t2 - k3 * d3 * sin_2t3 - 0.5 * k4 * d2 * s2 * s3 + 0.5 * k4 * d3 * c2 * c3;
    let c12 = -k2 * d1 * sin_2t2 - 0.5 * k4 * d1 * s2 * s3 + k5 * d2 * c2;
    let c13 = -k3 * d1 * sin_2t3 + 0.5 * k4 * d1 * c2 * c3;
    let c21 = k2 * d1 * sin_2t2 + 0.5 * k4 * d1 * s2 * s3;
    let c23 = 0.5 * k4 * d3 * cos_diff;
    let c32 = -0.5 * k4 * d2 * cos_diff;
    #[rustfmt::skip]
    let c = Matrix3::new(
        c11, c12, c13,
        c21, 0.0, c23,
        0.0, c32, 0.0,
    );
    c
}

/// Gravity torques g(theta), N m (eq. 60); k10 cos(th2 - pi/2) is written as k10 sin th2.
pub fn gravity(p: &OmniParams, th: &Vector3<f64>) -> Vector3<f64> {
    let [k8, k9, k10] = p.gravity_k;
    Vector3::new(0.0, k8 * th[1].cos() + k10 * th[1].sin(), k9 * th[2].sin())
}

/// 0.5 thetadot^T M thetadot, J.
pub fn kinetic_energy(p: &OmniParams, th: &Vector3<f64>, thd: &Vector3<f64>) -> f64 {
    0.5 * thd.dot(&(inertia(p, th) * thd))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inertia_is_symmetric_positive_definite_at_home() {
        let p = OmniParams::default();
        let m = inertia(&p, &Vector3::from(p.home_joint_rad));
        assert_eq!(m, m.transpose());
        assert!(m.symmetric_eigenvalues().min() > 1e-4);
    }

    #[test]
    fn the_two_coriolis_forms_differ_only_in_c31() {
        let p = OmniParams::default();
        let th = Vector3::new(0.2, 0.7, 0.4);
        let thd = Vector3::new(0.9, -0.3, 0.5);
        let d = coriolis(&p, &th, &thd) - coriolis_as_printed(&p, &th, &thd);
        let expected = -p.inertia_k[3] * thd[0] * th[1].cos() * th[2].cos();
        for (i, v) in d.iter().enumerate() {
            if i == 2 { assert!((v - expected).abs() < 1e-15) } else { assert_eq!(*v, 0.0) }
        }
    }
}
