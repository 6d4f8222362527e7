//! Physical oracles for the Omni model (DESIGN.md, "Tests and benchmarks").

mod common;

use common::{Rng, max_abs, potential_energy, potential_gradient};
use nalgebra::{Matrix3, Vector3};
use teleswarm_config::OmniParams;
use teleswarm_operator::dynamics::{coriolis, coriolis_as_printed, gravity, inertia, kinetic_energy};
use teleswarm_operator::kinematics::{hip_position, jacobian};
use teleswarm_operator::{Omni, StylusFrame, stylus_to_world, survey_workspace, world_to_stylus};

/// Mdot along thetadot by central differences: d/dt M(theta(t)) = dM/dtheta . thetadot.
fn m_dot(p: &OmniParams, th: &Vector3<f64>, thd: &Vector3<f64>) -> Matrix3<f64> {
    let e = 1e-6;
    (inertia(p, &(th + e * thd)) - inertia(p, &(th - e * thd))) / (2.0 * e)
}

/// The symmetric part of Mdot - 2C relative to |Mdot|: zero iff Mdot - 2C is skew-symmetric.
fn skew_defect(p: &OmniParams, th: &Vector3<f64>, thd: &Vector3<f64>, c: Matrix3<f64>) -> f64 {
    let md = m_dot(p, th, thd);
    let n = md - 2.0 * c;
    max_abs(&(n + n.transpose())) / max_abs(&md).max(max_abs(&c))
}

#[test]
fn mdot_minus_2c_is_skew_symmetric_and_the_printed_c31_is_not() {
    let p = OmniParams::default();
    let mut rng = Rng::new(1);
    let (mut worst, mut printed_caught, mut printed_checked) = (0.0f64, 0, 0);
    for _ in 0..2000 {
        let th = rng.pose(&p);
        let thd = rng.vector(3.0);
        let d = skew_defect(&p, &th, &thd, coriolis(&p, &th, &thd));
        worst = worst.max(d);
        // The misprint's symmetric defect is 2 k4 |th1dot cos th2 cos th3|: look where it is visible.
        if (thd[0] * th[1].cos() * th[2].cos()).abs() > 0.05 {
            printed_checked += 1;
            if skew_defect(&p, &th, &thd, coriolis_as_printed(&p, &th, &thd)) > 1e-3 {
                printed_caught += 1;
            }
        }
    }
    // Central differences with e = 1e-6 are good to ~1e-10 relative here.
    assert!(worst < 1e-8, "Mdot - 2C has a symmetric part: relative {worst:e}");
    assert!(printed_checked > 500);
    assert_eq!(printed_caught, printed_checked, "the same check must reject eq. (59) as printed");
}

#[test]
fn coriolis_force_matches_the_euler_lagrange_equations() {
    // C thetadot = Mdot thetadot - d/dtheta (0.5 thetadot^T M thetadot): a stronger oracle than
    // skew-symmetry, which does not fix C uniquely.
    let p = OmniParams::default();
    let mut rng = Rng::new(2);
    let (mut worst, mut printed_worst) = (0.0f64, 0.0f64);
    for _ in 0..500 {
        let th = rng.pose(&p);
        let thd = rng.vector(3.0);
        let e = 1e-6;
        let grad = Vector3::from_fn(|i, _| {
            let mut a = th;
            let mut b = th;
            a[i] += e;
            b[i] -= e;
            (kinetic_energy(&p, &a, &thd) - kinetic_energy(&p, &b, &thd)) / (2.0 * e)
        });
        let expected = m_dot(&p, &th, &thd) * thd - grad;
        let scale = expected.norm().max(1e-6);
        worst = worst.max((coriolis(&p, &th, &thd) * thd - expected).norm() / scale);
        printed_worst = printed_worst.max((coriolis_as_printed(&p, &th, &thd) * thd - expected).norm() / scale);
    }
    assert!(worst < 1e-7, "C thetadot differs from the Lagrangian's: relative {worst:e}");
    assert!(printed_worst > 0.1, "the printed c31 should fail this check too ({printed_worst:e})");
}

#[test]
fn jacobian_is_the_derivative_of_the_kinematics() {
    let p = OmniParams::default();
    let mut rng = Rng::new(3);
    for _ in 0..1000 {
        let th = Vector3::new(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
        let e = 1e-6;
        let fd = Matrix3::from_fn(|i, j| {
            let mut a = th;
            let mut b = th;
            a[j] += e;
            b[j] -= e;
            (hip_position(&p, &a)[i] - hip_position(&p, &b)[i]) / (2.0 * e)
        });
        // Entries are ~0.1 m/rad; central differences err by ~e^2 |f'''| ~ 1e-13.
        let err = max_abs(&(jacobian(&p, &th) - fd));
        assert!(err < 1e-9, "J differs from finite differences of eq. (51) by {err:e} at {th}");
    }
}

#[test]
fn kinetic_energy_is_conserved_without_damping_or_inputs() {
    let p = OmniParams { joint_damping_n_m_s: [0.0; 3], ..OmniParams::default() };
    let mut omni = Omni::new(&p).unwrap();
    let th0 = Vector3::from(p.home_joint_rad);
    // Chosen to stay clear of every stop for the 3 s (a stop is an inelastic impact).
    let thd0 = Vector3::new(0.25, 0.1, -0.1);
    omni.set_state(th0, thd0).unwrap();
    let e0 = omni.kinetic_energy();
    let h = 1e-3;
    let mut drift = 0.0f64;
    for _ in 0..3000 {
        let engaged = omni.step(h, |_, _, _| Vector3::zeros()).unwrap();
        assert!(!engaged, "the free motion must not reach a stop, or energy is lost there");
        drift = drift.max((omni.kinetic_energy() - e0).abs() / e0);
    }
    // The motion is real: the Coriolis coupling redistributed velocity between joints.
    assert!((omni.theta_dot() - thd0).norm() > 0.01, "thetadot barely changed: {}", omni.theta_dot());
    // RK4 at h = 1 ms on motion with time scales of seconds: measured ~7e-15, i.e. rounding.
    assert!(drift < 1e-10, "kinetic energy drifted by {drift:e} (relative)");

    // Teeth: the same RK4 with eq. (59) as printed gains or loses energy visibly (it runs until
    // it leaves the joint limits, where the comparison would stop meaning anything).
    let lim = omni.limits().clone();
    let accel = |th: &Vector3<f64>, thd: &Vector3<f64>| {
        let rhs = gravity(&p, th) - coriolis_as_printed(&p, th, thd) * thd - gravity(&p, th);
        inertia(&p, th).cholesky().map(|c| c.solve(&rhs)).unwrap_or_else(Vector3::zeros)
    };
    let (mut th, mut thd) = (th0, thd0);
    let mut printed_drift = 0.0f64;
    for _ in 0..3000 {
        let (a1, v1) = (thd, accel(&th, &thd));
        let (a2, v2) = (thd + 0.5 * h * v1, accel(&(th + 0.5 * h * a1), &(thd + 0.5 * h * v1)));
        let (a3, v3) = (thd + 0.5 * h * v2, accel(&(th + 0.5 * h * a2), &(thd + 0.5 * h * v2)));
        let (a4, v4) = (thd + h * v3, accel(&(th + h * a3), &(thd + h * v3)));
        th += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        thd += h / 6.0 * (v1 + 2.0 * v2 + 2.0 * v3 + v4);
        if !lim.contains(&th) {
            break;
        }
        printed_drift = printed_drift.max((kinetic_energy(&p, &th, &thd) - e0).abs() / e0);
    }
    println!("kinetic energy drift: model {drift:e}, printed c31 {printed_drift:e}");
    assert!(printed_drift > 1e-3, "the printed c31 should break energy conservation ({printed_drift:e})");
}

#[test]
fn joint_limits_hold_under_large_forces() {
    let p = OmniParams::default();
    // 30 N: nine times what the hand may push and the motors together.
    let mut directions: Vec<Vector3<f64>> = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut d = Vector3::zeros();
            d[axis] = sign;
            directions.push(d);
        }
    }
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                directions.push(Vector3::new(sx, sy, sz).normalize());
            }
        }
    }
    for d in directions {
        let mut omni = Omni::new(&p).unwrap();
        let lim = omni.limits().clone();
        let force = 30.0 * d;
        let mut engaged_steps = 0;
        for _ in 0..3000 {
            if omni.step(1e-3, |_, _, _| force).unwrap() {
                engaged_steps += 1;
            }
            let th = omni.theta();
            assert!(th.iter().chain(omni.theta_dot().iter()).all(|v| v.is_finite()));
            for i in 0..3 {
                assert!(th[i] >= lim.min[i] && th[i] <= lim.max[i], "joint {} at {} for force {force}", i + 1, th[i]);
            }
            assert!((th[1] - th[2]).abs() <= lim.max_difference, "|th2 - th3| = {} for {force}", (th[1] - th[2]).abs());
        }
        // The force really drove the arm into a stop and kept it there.
        assert!(engaged_steps > 2000, "only {engaged_steps} steps on a stop for force {force}");
    }
}

#[test]
fn gravity_is_the_gradient_of_the_arm_s_potential_energy() {
    // Eq. (54) puts +g(theta) on the left: g must be +dV/dtheta of the arm's own potential.
    let p = OmniParams::default();
    let mut rng = Rng::new(5);
    let mut worst = 0.0f64;
    for i in 0..2000 {
        // Inside the stops, and anywhere (g is a trigonometric identity, not a fit to the box).
        let th = if i % 2 == 0 { rng.pose(&p) } else { rng.vector(std::f64::consts::PI) };
        // The potential's geometry is the model's: its HIP height is eq. (51)'s.
        let [l1, l2] = p.link_lengths_m;
        let hip_y = l1 * th[1].sin() - l2 * th[2].cos() + p.offsets_m[0];
        assert!((hip_position(&p, &th)[1] - hip_y).abs() < 1e-15);
        let err = (gravity(&p, &th) - potential_gradient(&p, &th)).norm();
        worst = worst.max(err);
        assert!(
            err < 1e-8,
            "g(theta) = {:?} vs dV/dtheta = {:?} at {:?}",
            gravity(&p, &th).as_slice(),
            potential_gradient(&p, &th).as_slice(),
            th.as_slice()
        );
    }
    // Torques ~0.1 N m; central differences with e = 1e-6 err by ~1e-11.
    println!("worst |g - dV/dtheta|: {worst:e} N m");
}

#[test]
fn gravity_compensation_keeps_a_resting_stylus_at_rest() {
    let p = OmniParams::default();
    let mut rng = Rng::new(4);
    let mut smallest_drop = f64::INFINITY;
    for _ in 0..20 {
        let th = rng.pose(&p);
        let mut omni = Omni::new(&p).unwrap();
        omni.set_state(th, Vector3::zeros()).unwrap();
        for _ in 0..2000 {
            omni.step(1e-3, |_, _, _| Vector3::zeros()).unwrap();
        }
        assert_eq!(omni.theta(), th);
        assert_eq!(omni.theta_dot(), Vector3::zeros());

        // Teeth: without the compensation the same stylus falls: its potential energy (written
        // independently of g) goes down, and the HIP goes down with it.
        let mut falling = Omni::new(&p).unwrap();
        falling.set_state(th, Vector3::zeros()).unwrap();
        falling.set_gravity_compensation(false);
        let (start, v0) = (falling.hip_position(), potential_energy(&p, &th));
        for _ in 0..100 {
            falling.step(1e-3, |_, _, _| Vector3::zeros()).unwrap();
        }
        let moved = (falling.hip_position() - start).norm();
        assert!(moved > 5e-3, "an uncompensated stylus should fall, moved {moved} m from {th}");
        let dropped = v0 - potential_energy(&p, &falling.theta());
        assert!(
            dropped > 0.0,
            "the arm's centre of mass should go down: V rose by {} J from {:?}",
            -dropped,
            th.as_slice()
        );
        // Joint friction dissipates, so the kinetic energy gained is at most the potential lost.
        assert!(
            falling.kinetic_energy() <= dropped * (1.0 + 1e-6),
            "{} J gained for {dropped} J lost",
            falling.kinetic_energy()
        );
        let down = start[1] - falling.hip_position()[1];
        assert!(down > 0.0, "the HIP should go down (device y is up), went up {} m from {:?}", -down, th.as_slice());
        smallest_drop = smallest_drop.min(dropped);
    }
    println!("smallest potential-energy drop in 100 ms uncompensated: {smallest_drop:e} J");
}

#[test]
fn default_workspace_is_reachable_inside_the_limits() {
    let p = OmniParams::default();
    let omni = Omni::new(&p).unwrap();
    let half = Vector3::new(0.08, 0.06, 0.035);
    let s = survey_workspace(&omni, &half, 11).unwrap();
    println!("{s:#?}");
    assert_eq!(s.points, 11 * 11 * 11);
    // Measured: 0.11 rad from the nearest stop, singularity margin 0.38 (1 = far from both).
    assert!(s.min_joint_margin_rad > 0.1, "{s:?}");
    assert!(s.min_singularity_margin > 0.3, "{s:?}");
    // q_m = 0 at home.
    assert_eq!(StylusFrame::new(&p).q_m(&omni.hip_position()), Vector3::zeros());

    // The former defaults could not reach the box at all.
    let mut old = p.clone();
    old.home_joint_rad = [0.0, 0.35, 0.55];
    old.joint_max_rad = [1.0, 1.4, 1.4];
    assert!(survey_workspace(&Omni::new(&old).unwrap(), &half, 11).is_err());
}

#[test]
fn axis_convention_is_a_rotation_with_forward_away_from_the_operator() {
    let away = Vector3::new(0.0, 0.0, -1.0); // device -z: away from the operator
    let right = Vector3::new(1.0, 0.0, 0.0);
    let up = Vector3::new(0.0, 1.0, 0.0);
    assert_eq!(stylus_to_world(&away), Vector3::new(1.0, 0.0, 0.0));
    assert_eq!(stylus_to_world(&right), Vector3::new(0.0, -1.0, 0.0));
    assert_eq!(stylus_to_world(&up), Vector3::new(0.0, 0.0, 1.0));
    let r = Matrix3::from_columns(&[stylus_to_world(&right), stylus_to_world(&up), stylus_to_world(&(-away))]);
    assert!((r.determinant() - 1.0).abs() < 1e-15);
    let v = Vector3::new(0.3, -0.2, 0.7);
    assert_eq!(world_to_stylus(&stylus_to_world(&v)), v);
}
