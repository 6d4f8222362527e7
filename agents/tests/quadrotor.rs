//! Physical oracles for the quadrotor, its motors, the X mixer and the SO(3) attitude loop.

use attitude::AttitudeController;
use mixer::{Mixer, PITCH_SIGNS, ROLL_SIGNS, Wrench, YAW_SIGNS};
use nalgebra::{UnitQuaternion, Vector3};
use quadrotor::{QuadState, Quadrotor, hover_rotor_speed};
use teleswarm_agents::{attitude, mixer, quadrotor};
use teleswarm_config::{Airframe, AttitudeLoop};

/// The physics step used by every peer.
const H: f64 = 1e-3;

fn weight(a: &Airframe) -> f64 {
    a.mass_kg * a.gravity_m_s2
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// An airframe whose rotors can stop and that feels no air: the free-fall and rotation oracles.
fn vacuum_airframe() -> Airframe {
    Airframe { rotor_speed_min_rad_s: 0.0, linear_drag_n_s_m: [0.0; 3], ..Airframe::default() }
}

fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    q.euler_angles().2
}

/// Closed loop at every physics step: `f_des(t)` and `yaw(t)`, with `observe` called after each
/// step with the time at its end.
fn fly(
    quad: &mut Quadrotor,
    ctrl: &AttitudeController,
    seconds: f64,
    f_des: impl Fn(f64) -> Vector3<f64>,
    yaw: impl Fn(f64) -> f64,
    mut observe: impl FnMut(f64, &Quadrotor, &attitude::AttitudeCommand),
) {
    let steps = (seconds / H).round() as usize;
    for k in 0..steps {
        let t = k as f64 * H;
        let cmd = ctrl.control(quad.state(), &f_des(t), yaw(t));
        quad.step(H, cmd.rotor_speed_cmd);
        observe(t + H, quad, &cmd);
    }
}

#[test]
fn default_airframe_has_authority_and_a_sensible_hover() {
    let a = Airframe::default();
    let w_h = hover_rotor_speed(&a);
    let max_thrust = 4.0 * a.thrust_coeff_n_s2 * a.rotor_speed_max_rad_s.powi(2);
    let up_accel_g = (max_thrust - weight(&a)) / weight(&a);
    eprintln!("hover {w_h:.1} rad/s = {:.2} of max; climb authority {up_accel_g:.2} g", w_h / a.rotor_speed_max_rad_s);
    assert!(up_accel_g >= 1.5, "only {up_accel_g:.2} g of climb authority");
    let fraction = w_h / a.rotor_speed_max_rad_s;
    assert!((0.4..0.75).contains(&fraction), "hover at {fraction:.2} of the max rotor speed");
    assert!(w_h > 2.0 * a.rotor_speed_min_rad_s, "hover too close to the min rotor speed");
}

#[test]
fn hover_speed_carries_the_weight_and_the_vehicle_stays_put() {
    let airframes = [
        Airframe::default(),
        Airframe { mass_kg: 0.8, thrust_coeff_n_s2: 2.3e-5, ..Airframe::default() },
        Airframe { gravity_m_s2: 9.80665, linear_drag_n_s_m: [0.3, 0.1, 0.5], ..Airframe::default() },
    ];
    for a in &airframes {
        let p0 = Vector3::new(1.0, -2.0, 3.0);
        let mut quad = Quadrotor::new(a, p0);
        let w_h = quad.hover_rotor_speed();
        assert_eq!(quad.rotor_speeds(), [w_h; 4], "starts with the rotors at hover");
        let thrust = quad.rotor_wrench().thrust_n;
        assert!(rel(thrust, weight(a)) < 1e-9, "hover thrust {thrust} vs weight {}", weight(a));
        assert!(quad.rotor_wrench().torque_n_m.norm() == 0.0, "balanced rotors give no torque");
        for _ in 0..1000 {
            quad.step(H, [w_h; 4]);
        }
        let drift = (quad.position() - p0).norm();
        assert!(drift < 1e-9, "drifted {drift} m in 1 s at hover");
        assert!(quad.velocity().norm() < 1e-9);
        assert!(quad.attitude().angle() < 1e-12 && quad.body_rates().norm() < 1e-12);
    }
}

#[test]
fn free_fall_follows_the_parabola() {
    let a = vacuum_airframe();
    let z0 = 50.0;
    let mut quad = Quadrotor::with_state(
        &a,
        QuadState { velocity: Vector3::new(0.3, -0.2, 0.0), ..QuadState::at_rest(Vector3::new(0.0, 0.0, z0), 0.0) },
    );
    let g = a.gravity_m_s2;
    let mut worst: f64 = 0.0;
    for k in 1..=2000 {
        quad.step(H, [0.0; 4]);
        let t = k as f64 * H;
        let expected = Vector3::new(0.3 * t, -0.2 * t, z0 - 0.5 * g * t * t);
        worst = worst.max((quad.position() - expected).norm());
        assert!((quad.acceleration() - Vector3::new(0.0, 0.0, -g)).norm() < 1e-9);
    }
    eprintln!("free fall: worst position error {worst:e} m over 2 s");
    assert!(worst < 1e-9, "free fall off the parabola by {worst} m");
    assert!((quad.position().z - (z0 - 2.0 * g)).abs() < 1e-9, "fell {} m in 2 s", z0 - quad.position().z);
}

#[test]
fn falling_against_linear_drag_matches_the_exponential() {
    // Rotors stopped, drag on: v_z(t) = -(m g / c)(1 - e^{-c t / m}), z = z0 - (m g / c)(t - (m/c)(1 - e^{-c t/m})).
    let a = Airframe { linear_drag_n_s_m: [0.08, 0.08, 0.4], ..vacuum_airframe() };
    let (m, c, g) = (a.mass_kg, a.linear_drag_n_s_m[2], a.gravity_m_s2);
    let mut quad = Quadrotor::with_state(&a, QuadState::at_rest(Vector3::new(0.0, 0.0, 100.0), 0.0));
    let mut worst: f64 = 0.0;
    for k in 1..=3000 {
        quad.step(H, [0.0; 4]);
        let t = k as f64 * H;
        let decay = 1.0 - (-c * t / m).exp();
        let vz = -(m * g / c) * decay;
        let z = 100.0 - (m * g / c) * (t - (m / c) * decay);
        worst = worst.max((quad.position().z - z).abs()).max((quad.velocity().z - vz).abs());
    }
    assert!(worst < 1e-9, "drag fall off the analytic solution by {worst}");
    // After 3 s (about 2.8 time constants) the fall is well past half the terminal speed.
    assert!(quad.velocity().z < -0.9 * m * g / c);
}

#[test]
fn torque_free_rotation_conserves_energy_and_angular_momentum() {
    let a = vacuum_airframe();
    let j = Vector3::from(a.inertia_kg_m2);
    let omega0 = Vector3::new(1.5, -0.8, 2.5);
    let w = hover_rotor_speed(&a);
    let state = QuadState {
        body_rates: omega0,
        attitude: UnitQuaternion::from_euler_angles(0.2, -0.1, 0.7),
        ..QuadState::at_rest(Vector3::new(0.0, 0.0, 10.0), w)
    };
    let mut quad = Quadrotor::with_state(&a, state);
    let energy = |q: &Quadrotor| 0.5 * q.body_rates().dot(&j.component_mul(&q.body_rates()));
    let momentum = |q: &Quadrotor| q.attitude() * j.component_mul(&q.body_rates());
    let (e0, l0) = (energy(&quad), momentum(&quad));
    let (mut worst_e, mut worst_l, mut rate_change): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for _ in 0..10_000 {
        quad.step(H, [w; 4]);
        worst_e = worst_e.max(rel(energy(&quad), e0));
        worst_l = worst_l.max((momentum(&quad) - l0).norm() / l0.norm());
        rate_change = rate_change.max((quad.body_rates() - omega0).norm() / omega0.norm());
    }
    eprintln!("torque-free 10 s: energy {worst_e:e}, momentum {worst_l:e}, rates moved {rate_change:.2}");
    // Not trivial: the body rates wander (the body tumbles), only the invariants stay.
    assert!(rate_change > 0.3, "body rates changed only {rate_change}");
    assert!(worst_e < 1e-10, "rotational energy drifted {worst_e}");
    assert!(worst_l < 1e-10, "inertial angular momentum drifted {worst_l}");
}

#[test]
fn motor_lag_is_first_order_and_limited() {
    let a = Airframe::default();
    let tau = a.motor_time_constant_s;
    let mut quad = Quadrotor::with_state(&a, QuadState::at_rest(Vector3::new(0.0, 0.0, 10.0), 200.0));
    let cmd = 400.0;
    for k in 1..=100 {
        quad.step(H, [cmd; 4]);
        let t = k as f64 * H;
        let expected = cmd + (200.0 - cmd) * (-t / tau).exp();
        for w in quad.rotor_speeds() {
            assert!((w - expected).abs() < 1e-6 * (cmd - 200.0), "rotor speed {w} vs {expected} at {t} s");
        }
    }
    // Commands beyond the limits are clamped: the rotors approach the limit, never pass it.
    for _ in 0..1000 {
        quad.step(H, [1e4, 1e4, -50.0, -50.0]);
        let w = quad.rotor_speeds();
        assert!(w[0] <= a.rotor_speed_max_rad_s && w[2] >= a.rotor_speed_min_rad_s);
    }
    let w = quad.rotor_speeds();
    assert!(rel(w[0], a.rotor_speed_max_rad_s) < 1e-9 && rel(w[2], a.rotor_speed_min_rad_s) < 1e-9);
}

#[test]
fn mixer_matches_the_x_geometry_and_its_inverse_is_exact() {
    let a = Airframe::default();
    let mixer = Mixer::new(&a);
    // Rotor j at r_j = (l/sqrt2)(x_j, y_j, 0) pushes b w^2 along body z and spins CW (+1) or CCW (-1).
    let s = a.arm_length_m / 2f64.sqrt();
    let positions = [(s, -s), (-s, -s), (-s, s), (s, s)];
    let spins = [1.0, -1.0, 1.0, -1.0];
    let speed_sq = [9.1e4, 1.07e5, 8.3e4, 1.2e5];
    let mut torque = Vector3::zeros();
    for j in 0..4 {
        let force = Vector3::new(0.0, 0.0, a.thrust_coeff_n_s2 * speed_sq[j]);
        torque += Vector3::new(positions[j].0, positions[j].1, 0.0).cross(&force);
        torque.z += spins[j] * a.drag_torque_coeff_n_m_s2 * speed_sq[j];
    }
    let w = mixer.wrench(&speed_sq);
    assert!((w.torque_n_m - torque).norm() < 1e-15, "{:?} vs {:?}", w.torque_n_m, torque);
    assert!(rel(w.thrust_n, a.thrust_coeff_n_s2 * speed_sq.iter().sum::<f64>()) < 1e-15);

    // Round trips both ways.
    let back = mixer.inverse(&w);
    for j in 0..4 {
        assert!(rel(back[j], speed_sq[j]) < 1e-12, "rotor {j}: {} vs {}", back[j], speed_sq[j]);
    }
    for wrench in [
        Wrench::new(4.3, Vector3::new(0.01, -0.02, 0.003)),
        Wrench::new(0.0, Vector3::new(-0.3, 0.1, -0.05)),
        Wrench::new(11.0, Vector3::zeros()),
    ] {
        let again = mixer.wrench(&mixer.inverse(&wrench));
        assert!((again.thrust_n - wrench.thrust_n).abs() < 1e-12 * (1.0 + wrench.thrust_n));
        assert!((again.torque_n_m - wrench.torque_n_m).norm() < 1e-14, "{again:?} vs {wrench:?}");
    }
    // The sign rows are orthogonal to each other and to the collective.
    let dot = |x: &[f64; 4], y: &[f64; 4]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
    let ones = [1.0; 4];
    for (x, y) in [(&ROLL_SIGNS, &PITCH_SIGNS), (&ROLL_SIGNS, &YAW_SIGNS), (&PITCH_SIGNS, &YAW_SIGNS)] {
        assert_eq!(dot(x, y), 0.0);
    }
    for x in [&ROLL_SIGNS, &PITCH_SIGNS, &YAW_SIGNS] {
        assert_eq!(dot(x, &ones), 0.0);
    }
}

#[test]
fn allocation_saturates_with_attitude_then_thrust_then_yaw() {
    let a = Airframe::default();
    let mixer = Mixer::new(&a);
    let (lo, hi) = (a.rotor_speed_min_rad_s.powi(2), a.rotor_speed_max_rad_s.powi(2));
    let within = |x: &[f64; 4]| x.iter().all(|w2| (lo..=hi).contains(w2));
    let (t_min, t_max) = mixer.thrust_range_n();

    // Feasible: realised exactly.
    let ok = Wrench::new(weight(&a), Vector3::new(0.02, -0.01, 0.005));
    let al = mixer.allocate(&ok);
    assert!(!al.saturated && (al.achieved.torque_n_m - ok.torque_n_m).norm() < 1e-15);

    // Absurd yaw at hover thrust: thrust and roll/pitch kept exactly, yaw reduced but same sign.
    let yaw = Wrench::new(weight(&a), Vector3::new(0.01, 0.0, 1.0));
    let al = mixer.allocate(&yaw);
    assert!(al.saturated && within(&al.speed_sq));
    assert!(rel(al.achieved.thrust_n, weight(&a)) < 1e-12, "yaw stole thrust: {}", al.achieved.thrust_n);
    assert!((al.achieved.torque_n_m.xy() - yaw.torque_n_m.xy()).norm() < 1e-15);
    assert!(al.achieved.torque_n_m.z > 0.03 && al.achieved.torque_n_m.z < 1.0);
    assert!(al.speed_sq.iter().any(|w2| *w2 == lo || *w2 == hi), "yaw authority not used to the limit");

    // Absurd thrust: clamped to the maximum; below zero: the minimum.
    let al = mixer.allocate(&Wrench::new(100.0, Vector3::zeros()));
    assert!(rel(al.achieved.thrust_n, t_max) < 1e-12 && within(&al.speed_sq));
    let al = mixer.allocate(&Wrench::new(-5.0, Vector3::zeros()));
    assert!(rel(al.achieved.thrust_n, t_min) < 1e-12);

    // Full thrust and a roll torque: the roll torque is kept, the thrust gives way the least needed.
    let roll = Wrench::new(t_max, Vector3::new(0.1, 0.0, 0.0));
    let al = mixer.allocate(&roll);
    assert!(within(&al.speed_sq) && (al.achieved.torque_n_m - roll.torque_n_m).norm() < 1e-14);
    // The two rotors that must drop go down by tau_x / (4 b a) each from full speed... and the other
    // two cannot rise: the collective drops by that much on all four, a thrust loss of tau_x / a.
    let expected_loss = 0.1 / (a.arm_length_m / 2f64.sqrt());
    assert!(rel(t_max - al.achieved.thrust_n, expected_loss) < 1e-9);

    // A roll torque beyond what the full speed range can give is scaled, never reversed.
    let al = mixer.allocate(&Wrench::new(weight(&a), Vector3::new(5.0, 0.0, 0.0)));
    assert!(within(&al.speed_sq) && al.achieved.torque_n_m.x > 0.5 && al.achieved.torque_n_m.x < 5.0);
}

/// Tilt response to a step in the asked horizontal force, no drag (so the wanted tilt stays
/// constant while the vehicle accelerates): (overshoot over the wanted tilt, 2% settling time).
fn tilt_step(gains: &AttitudeLoop, force_n: f64) -> (f64, f64) {
    let a = Airframe { linear_drag_n_s_m: [0.0; 3], ..Airframe::default() };
    let ctrl = AttitudeController::new(&a, gains);
    let mut quad = Quadrotor::new(&a, Vector3::new(0.0, 0.0, 10.0));
    let wanted = (force_n / weight(&a)).atan().min(gains.max_tilt_rad);
    let (mut overshoot, mut settle): (f64, f64) = (0.0, 0.0);
    fly(
        &mut quad,
        &ctrl,
        2.0,
        |_| Vector3::new(force_n, 0.0, 0.0),
        |_| 0.0,
        |t, q, _| {
            overshoot = overshoot.max(q.tilt_rad() / wanted - 1.0);
            if (q.tilt_rad() - wanted).abs() > 0.02 * wanted {
                settle = t;
            }
        },
    );
    (overshoot, settle)
}

#[test]
fn attitude_loop_is_well_damped() {
    let gains = AttitudeLoop::default();
    for force in [0.2, 2.0] {
        let (overshoot, settle) = tilt_step(&gains, force);
        eprintln!("tilt step for {force} N: overshoot {:.2}%, 2% settling {settle:.3} s", 100.0 * overshoot);
        assert!(overshoot < 0.05, "overshoot {:.1}%", 100.0 * overshoot);
        assert!(settle < 0.6, "settled only after {settle} s");
    }
}

/// Closed loop for 3 s asking for `f_des`: (mean m a over [0.5 s, 3 s], max tilt, time after which
/// the per-step m a stays within 5% of f_des, final velocity).
fn hold_force(a: &Airframe, gains: &AttitudeLoop, f_des: Vector3<f64>) -> (Vector3<f64>, f64, f64, Vector3<f64>) {
    let ctrl = AttitudeController::new(a, gains);
    let mut quad = Quadrotor::new(a, Vector3::new(0.0, 0.0, 10.0));
    let transient = 0.5;
    let (mut max_tilt, mut v_start, mut settle): (f64, Vector3<f64>, f64) = (0.0, Vector3::zeros(), 0.0);
    fly(
        &mut quad,
        &ctrl,
        3.0,
        |_| f_des,
        |_| 0.0,
        |t, q, _| {
            max_tilt = max_tilt.max(q.tilt_rad());
            if (q.acceleration() * a.mass_kg - f_des).norm() > 0.05 * f_des.norm() {
                settle = t;
            }
            if (t - transient).abs() < H / 2.0 {
                v_start = q.velocity();
            }
        },
    );
    let mean_force = (quad.velocity() - v_start) * a.mass_kg / (3.0 - transient);
    (mean_force, max_tilt, settle, quad.velocity())
}

#[test]
fn closed_loop_realises_the_requested_force() {
    let gains = AttitudeLoop::default();
    let f_des = Vector3::new(0.5, 0.0, 0.0);

    // Without drag the wanted thrust vector is constant: after the transient it is met exactly.
    let still_air = Airframe { linear_drag_n_s_m: [0.0; 3], ..Airframe::default() };
    let (mean, max_tilt, settle, _) = hold_force(&still_air, &gains, f_des);
    let err = (mean - f_des).norm() / f_des.norm();
    eprintln!(
        "f_des 0.5 N, no drag: mean m a off by {:.3}%, within 5% from {settle:.3} s, max tilt {max_tilt:.4}",
        100.0 * err
    );
    assert!(err < 1e-3, "mean force off by {:.3}%", 100.0 * err);
    assert!(settle < 0.5 && max_tilt <= gains.max_tilt_rad);

    // With drag the controller adds C v, which grows as the vehicle speeds up: the wanted tilt ramps
    // and the loop (Omega_d = 0) trails it by 2 zeta / w, so m a falls short by about
    // C (f_des / m) 2 zeta / w.
    let a = Airframe::default();
    let (mean, max_tilt, settle, v) = hold_force(&a, &gains, f_des);
    let err = (mean - f_des).norm() / f_des.norm();
    let lag = 2.0 * gains.damping_ratio / gains.roll_pitch_bandwidth_rad_s;
    let predicted = a.linear_drag_n_s_m[0] * f_des.x / a.mass_kg * lag;
    eprintln!(
        "f_des 0.5 N, drag: mean m a {:?} ({:.2}% off, ramp-lag estimate {:.2}%), within 5% from {settle:.3} s, max tilt {max_tilt:.4} rad",
        mean.as_slice(),
        100.0 * err,
        100.0 * predicted / f_des.x
    );
    assert!(err < 0.05, "mean force off by {:.2}%", 100.0 * err);
    assert!((f_des.x - mean.x - predicted).abs() < 0.3 * predicted, "shortfall not explained by the ramp lag");
    assert!(mean.y.abs() < 1e-9 && mean.z.abs() < 0.01 * f_des.norm());
    assert!(settle < 0.5, "force within 5% only from {settle} s");
    assert!(max_tilt <= gains.max_tilt_rad, "tilt {max_tilt} beyond the limit");
    // It really flew, compensating a drag that grew to about half the requested force.
    assert!(v.x > 3.0 && a.linear_drag_n_s_m[0] * v.x > 0.4 * f_des.x, "ended at {v:?}");
}

#[test]
fn yaw_step_converges_without_losing_thrust() {
    let a = Airframe::default();
    let gains = AttitudeLoop::default();
    let ctrl = AttitudeController::new(&a, &gains);
    let mut quad = Quadrotor::new(&a, Vector3::new(0.0, 0.0, 10.0));
    let yaw_ref = 1.2;
    let (mut min_thrust, mut saturated, mut settle, mut overshoot) = (f64::INFINITY, false, 0.0, 0.0f64);
    fly(
        &mut quad,
        &ctrl,
        4.0,
        |_| Vector3::zeros(),
        |_| yaw_ref,
        |t, q, c| {
            min_thrust = min_thrust.min(q.rotor_wrench().thrust_n);
            saturated |= c.allocation.saturated;
            let err = yaw_of(&q.attitude()) - yaw_ref;
            overshoot = overshoot.max(err / yaw_ref);
            if err.abs() > 0.02 * yaw_ref {
                settle = t;
            }
        },
    );
    let err = (yaw_of(&quad.attitude()) - yaw_ref).abs();
    eprintln!(
        "yaw step {yaw_ref} rad: saturated {saturated}, 2% settling {settle:.2} s, overshoot {:.1}%, final error {err:e}, min thrust/weight {:.6}, dz {:e}",
        100.0 * overshoot,
        min_thrust / weight(&a),
        quad.position().z - 10.0
    );
    assert!(saturated, "the step should use the yaw authority to its limit");
    assert!(err < 1e-3, "yaw error {err} after 4 s");
    assert!(min_thrust >= weight(&a) * (1.0 - 1e-9), "thrust fell to {:.4} of the weight", min_thrust / weight(&a));
    assert!(quad.tilt_rad() < 1e-9, "a pure yaw manoeuvre tilted the vehicle");
    assert!((quad.position().z - 10.0).abs() < 0.02, "a yaw manoeuvre moved the altitude");
}

#[test]
fn absurd_force_keeps_the_tilt_at_the_limit_and_the_altitude() {
    let a = Airframe::default();
    let gains = AttitudeLoop::default();
    let ctrl = AttitudeController::new(&a, &gains);
    let z0 = 10.0;
    let mut quad = Quadrotor::new(&a, Vector3::new(0.0, 0.0, z0));
    let f_des = Vector3::new(100.0, 0.0, 0.0);
    let (mut max_tilt, mut max_dz, mut worst_late): (f64, f64, f64) = (0.0, 0.0, 0.0);
    fly(
        &mut quad,
        &ctrl,
        5.0,
        |_| f_des,
        |_| 0.0,
        |t, q, c| {
            assert!(c.tilt_limited);
            max_tilt = max_tilt.max(q.tilt_rad());
            max_dz = max_dz.max((q.position().z - z0).abs());
            if t > 1.0 {
                worst_late = worst_late.max((q.tilt_rad() - gains.max_tilt_rad).abs());
            }
        },
    );
    eprintln!(
        "100 N sideways: max tilt {max_tilt:.4} (limit {}), late tilt error {worst_late:.2e}, max |dz| {max_dz:.3} m, vz {:.3e}, vx {:.2}",
        gains.max_tilt_rad,
        quad.velocity().z,
        quad.velocity().x
    );
    assert!(max_tilt < gains.max_tilt_rad * 1.02, "tilt reached {max_tilt}");
    assert!(worst_late < 1e-3, "tilt strays {worst_late} rad from the limit");
    // Nothing in the inner loop pulls the altitude back (that is the formation controller's job):
    // the thrust lag behind the tilting leaves a small vertical speed, which must stay small.
    assert!(max_dz < 0.5, "altitude moved {max_dz} m");
    assert!(quad.velocity().z.abs() < 0.1, "vertical speed {}", quad.velocity().z);
    // It pushes as hard as the tilt allows, in the asked direction.
    assert!(quad.velocity().x > 10.0 && quad.velocity().y.abs() < 1e-9);
}
