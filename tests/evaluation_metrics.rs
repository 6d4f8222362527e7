//! The Fig. 19 and Fig. 25 figures (src/tracking.rs, src/passage.rs, src/evaluation.rs) against
//! closed forms and brute force on synthetic traces.

use nalgebra::Vector3;
use std::f64::consts::PI;
use teleswarm::passage::{Path, integrated_squared_jerk, passage};
use teleswarm::tracking::{
    FORCE_FLOOR_OF_PEAK, MAX_LAG_S, WEBER_FRACTION_FORCE, force_tracking, normalised_xcorr, velocity_tracking,
};

/// A 3-axis sinusoid sampled every `dt`: (a sin wt, b cos wt, c sin 2wt).
fn wave(n: usize, dt: f64, w: f64) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|k| k as f64 * dt)
        .map(|t| Vector3::new(0.5 * (w * t).sin(), 0.2 * (w * t).cos(), 0.1 * (2.0 * w * t).sin()))
        .collect()
}

/// An independent Pearson coefficient of x_t and y_{t+k}, over the three axes flattened into
/// one list of scalars per side (the same quantity as pooling the axes).
fn pearson_brute(x: &[Vector3<f64>], y: &[Vector3<f64>], k: isize) -> Option<f64> {
    let n = x.len().min(y.len()) as isize;
    let ts: Vec<isize> = (0..n).filter(|&t| t + k >= 0 && t + k < n).collect();
    if ts.len() < 2 {
        return None;
    }
    let m = ts.len() as f64;
    let mut num = 0.0;
    let (mut sx, mut sy) = (0.0, 0.0);
    for axis in 0..3 {
        let a: Vec<f64> = ts.iter().map(|&t| x[t as usize][axis]).collect();
        let b: Vec<f64> = ts.iter().map(|&t| y[(t + k) as usize][axis]).collect();
        let (ma, mb) = (a.iter().sum::<f64>() / m, b.iter().sum::<f64>() / m);
        for (p, q) in a.iter().zip(&b) {
            num += (p - ma) * (q - mb);
            sx += (p - ma).powi(2);
            sy += (q - mb).powi(2);
        }
    }
    (sx > 0.0 && sy > 0.0).then(|| num / (sx * sy).sqrt())
}

/// v_1 is k_n q_m delayed by exactly L samples and scaled, plus a constant: at lag L the pairs
/// are an affine image of each other, so the peak is 1 exactly, at L dt.
#[test]
fn a_delayed_sinusoid_peaks_at_its_delay_with_correlation_one() {
    let (dt, n, w) = (0.02, 3000, 2.0 * PI / 7.0);
    let x = wave(n + 200, dt, w);
    for lag in [0usize, 1, 17, 60] {
        let y: Vec<Vector3<f64>> = (0..n).map(|k| 0.8 * x[k + 200 - lag] + Vector3::new(0.3, -0.1, 0.05)).collect();
        let x = &x[200..200 + n];
        let v = velocity_tracking(x, &y, dt).unwrap();
        assert!((v.xcorr_peak - 1.0).abs() < 1e-12, "lag {lag}: peak {}", v.xcorr_peak);
        assert!((v.xcorr_lag_s - lag as f64 * dt).abs() < 1e-12, "lag {lag}: found {}", v.xcorr_lag_s);
        // rms at zero lag, by brute force.
        let rms = (x.iter().zip(&y).map(|(a, b)| (a - b).norm_squared()).sum::<f64>() / n as f64).sqrt();
        assert!((v.rms_error_m_s - rms).abs() < 1e-12);
    }
}

/// v_1 ahead of the command (a negative lag) is found too, with its sign.
#[test]
fn a_leading_response_has_a_negative_lag() {
    let (dt, n) = (0.02, 2000);
    let x = wave(n + 200, dt, 1.3);
    let y: Vec<Vector3<f64>> = (0..n).map(|k| x[k + 100 + 25]).collect();
    let v = velocity_tracking(&x[100..100 + n], &y, dt).unwrap();
    assert!((v.xcorr_lag_s + 25.0 * dt).abs() < 1e-12 && (v.xcorr_peak - 1.0).abs() < 1e-12, "{v:?}");
}

/// On noisy series with no exact answer, the peak and its lag are the brute-force maximum over
/// every lag within MAX_LAG_S, and every rho agrees with the independent Pearson.
#[test]
fn the_peak_is_the_brute_force_maximum_on_noisy_series() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let dt = 0.05;
    let n = 800;
    let x = wave(n + 40, dt, 0.9);
    let y: Vec<Vector3<f64>> =
        (0..n).map(|k| 0.7 * x[k + 40 - 13] + Vector3::from_fn(|_, _| rng.random_range(-0.2..0.2))).collect();
    let x = &x[40..40 + n];
    let v = velocity_tracking(x, &y, dt).unwrap();
    let max_k = (MAX_LAG_S / dt).round() as isize;
    let mut best = (f64::NEG_INFINITY, 0isize);
    for k in -max_k..=max_k {
        let r = pearson_brute(x, &y, k).unwrap();
        assert!((normalised_xcorr(x, &y, k).unwrap() - r).abs() < 1e-12, "lag {k}");
        if r > best.0 || (r == best.0 && k.abs() < best.1.abs()) {
            best = (r, k);
        }
    }
    assert!((v.xcorr_peak - best.0).abs() < 1e-12, "{} vs {}", v.xcorr_peak, best.0);
    assert!((v.xcorr_lag_s - best.1 as f64 * dt).abs() < 1e-12, "{} vs {}", v.xcorr_lag_s, best.1);
    assert!(best.1 == 13 && v.xcorr_peak < 1.0 && v.xcorr_peak > 0.8, "{best:?}");
}

#[test]
fn constant_velocities_have_no_correlation_and_say_why() {
    let x = vec![Vector3::new(0.5, 0.0, 0.0); 100];
    let y = wave(100, 0.02, 1.0);
    assert!(velocity_tracking(&x, &y, 0.02).unwrap_err().contains("never varied"));
    assert!(velocity_tracking(&x[..1], &y[..1], 0.02).is_err());
}

/// f_m = (1 + e) F_e on every sample: the error is e |F_e|, i.e. e / k JNDs everywhere; the
/// samples under a tenth of the peak are left out of the JND figures, not of the rms.
#[test]
fn force_tracking_in_jnds_is_the_relative_error_over_the_weber_fraction() {
    let n = 500;
    let f_e: Vec<Vector3<f64>> =
        (0..n).map(|k| Vector3::new(1.0, -0.5, 0.25) * (k as f64 / (n - 1) as f64 * PI).sin().powi(2)).collect();
    let peak = f_e.iter().map(|f| f.norm()).fold(0.0, f64::max);
    let active = f_e.iter().filter(|f| f.norm() >= FORCE_FLOOR_OF_PEAK * peak).count();
    assert!(active < n && active > n / 2, "{active}");
    for e in [0.05, 0.1] {
        let f_m: Vec<Vector3<f64>> = f_e.iter().map(|f| (1.0 + e) * f).collect();
        let t = force_tracking(&f_m, &f_e).unwrap();
        assert_eq!(t.weber_fraction, WEBER_FRACTION_FORCE);
        assert_eq!(t.weber_fraction, 0.07);
        assert_eq!(t.jnd_samples, active);
        assert!((t.jnd_mean - e / 0.07).abs() < 1e-12, "{e}: {}", t.jnd_mean);
        assert_eq!(t.jnd_noticeable_fraction, if e / 0.07 > 1.0 { 1.0 } else { 0.0 });
        let rms = (f_e.iter().map(|f| (e * f).norm_squared()).sum::<f64>() / n as f64).sqrt();
        assert!((t.rms_error_n - rms).abs() < 1e-12 && (t.peak_environment_force_n - peak).abs() < 1e-15);
    }
    // Half the active samples felt exactly, half not at all (f_m = 0: 1/k JNDs each).
    let f_m: Vec<Vector3<f64>> =
        f_e.iter().enumerate().map(|(k, f)| if k % 2 == 0 { *f } else { Vector3::zeros() }).collect();
    let t = force_tracking(&f_m, &f_e).unwrap();
    let odd = f_e.iter().enumerate().filter(|(k, f)| k % 2 == 1 && f.norm() >= 0.1 * peak).count();
    assert!((t.jnd_mean - odd as f64 / 0.07 / active as f64).abs() < 1e-9, "{}", t.jnd_mean);
    assert!((t.jnd_noticeable_fraction - odd as f64 / active as f64).abs() < 1e-15);
    assert!(force_tracking(&f_m, &vec![Vector3::zeros(); n]).unwrap_err().contains("never pushed"));
}

/// Velocity quadratic in time, v = c t^2: the second difference is exactly 2c, so the jerk is
/// 2c at every interior sample and the integrated squared jerk is |2c|^2 dt per sample.
#[test]
fn integrated_squared_jerk_of_a_quadratic_velocity_is_exact() {
    let (dt, c) = (0.02, Vector3::new(0.3, -0.4, 1.2));
    let v: Vec<Vector3<f64>> = (0..200).map(|k| c * (k as f64 * dt).powi(2)).collect();
    let isj = integrated_squared_jerk(&v, 10, 59, dt);
    assert!((isj - (2.0 * c).norm_squared() * 50.0 * dt).abs() < 1e-9, "{isj}");
    // The end samples have no second difference: the window is clipped to the interior.
    assert!((integrated_squared_jerk(&v, 0, 199, dt) - (2.0 * c).norm_squared() * 198.0 * dt).abs() < 1e-8);
}

/// A swerve v_y = a sin(wt): the jerk is -a w^2 sin(wt), and the integral of its square over
/// [t0, t1] is a^2 w^4 ((t1 - t0)/2 - (sin 2wt1 - sin 2wt0)/(4w)).
#[test]
fn integrated_squared_jerk_of_a_swerve_matches_the_closed_form() {
    let (dt, a, w) = (0.001, 0.4, 2.0);
    let v: Vec<Vector3<f64>> = (0..6001).map(|k| Vector3::new(0.5, a * (w * k as f64 * dt).sin(), 0.0)).collect();
    let (k0, k1) = (1000, 4000);
    let (t0, t1) = (k0 as f64 * dt, (k1 + 1) as f64 * dt);
    let exact = a * a * w.powi(4) * ((t1 - t0) / 2.0 - ((2.0 * w * t1).sin() - (2.0 * w * t0).sin()) / (4.0 * w));
    let isj = integrated_squared_jerk(&v, k0, k1, dt);
    assert!(((isj - exact) / exact).abs() < 1e-3, "{isj} vs {exact}");
}

/// Two UAVs in the neighbourhood at different times: RT runs from the first entry to the first
/// sample outside after the last one inside, and SN is the mean of their own windows' ISJ.
#[test]
fn the_passage_runs_from_the_first_entry_to_the_last_exit() {
    let dt = 0.02;
    let t: Vec<f64> = (0..500).map(|k| k as f64 * dt).collect();
    let c1 = Vector3::new(0.0, 0.5, 0.0);
    let v1: Vec<Vector3<f64>> = t.iter().map(|&s| c1 * s * s).collect();
    let v2: Vec<Vector3<f64>> = t.iter().map(|&s| Vector3::new(0.0, 0.0, (3.0 * s).sin())).collect();
    // uav1 inside on samples 100..=200 and again 250..=260; uav2 on 150..=320; uav3 never.
    let c = |ranges: &[(usize, usize)]| -> Vec<f64> {
        (0..500).map(|k| if ranges.iter().any(|&(a, b)| k >= a && k <= b) { 1.5 } else { 3.0 }).collect()
    };
    let paths = vec![
        Path { name: "uav1".into(), t: &t, velocity: &v1, clearance: c(&[(100, 200), (250, 260)]) },
        Path { name: "uav2".into(), t: &t, velocity: &v2, clearance: c(&[(150, 320)]) },
        Path { name: "uav3".into(), t: &t, velocity: &v2, clearance: c(&[]) },
    ];
    let p = passage(&paths, 2.0, dt).unwrap();
    assert_eq!((p.entered_at_s, p.min_clearance_m), (t[100], 1.5));
    assert_eq!(p.left_at_s, Some(t[321]));
    assert!((p.runtime_s.unwrap() - 221.0 * dt).abs() < 1e-12);
    let sn1 = integrated_squared_jerk(&v1, 100, 260, dt);
    let sn2 = integrated_squared_jerk(&v2, 150, 320, dt);
    assert!((sn1 - (2.0 * c1).norm_squared() * 161.0 * dt).abs() < 1e-9);
    assert_eq!(p.smoothness_by_uav_m2_s5.len(), 2, "uav3 never entered");
    assert!((p.smoothness_m2_s5 - (sn1 + sn2) / 2.0).abs() < 1e-12);
    // Still inside at the end of the trace: no exit, no runtime.
    let inside = vec![Path { name: "uav1".into(), t: &t, velocity: &v1, clearance: c(&[(450, 499)]) }];
    let p = passage(&inside, 2.0, dt).unwrap();
    assert_eq!((p.left_at_s, p.runtime_s), (None, None));
    // Nobody within 1 m.
    assert!(
        passage(&paths, 1.0, dt).unwrap_err().contains("no UAV came within 1 m of it (the closest came to 1.500 m)")
    );
}

/// A synthetic run directory for the default scenario: every column of every trace, the
/// operator commanding 0.5 sin(wt) m/s along x, the leader flying it 10 samples late, every
/// UAV pushed by a constant f_i^e = (0.1 i, 0, 0) N and the hand feeling 1.05 times their sum;
/// uav3 spends samples 100..=200 at 1.7 m from the column with velocity c t^2, the others stay
/// far from every obstacle.
fn synthetic_traces(dir: &std::path::Path, n: usize, dt: f64, w: f64) -> Vector3<f64> {
    use teleswarm_proto::Peer;
    let s = teleswarm_config::default_scenario();
    let c = Vector3::new(0.0, 0.2, -0.1);
    let write = |name: &str, cols: Vec<String>, value: &dyn Fn(usize, &str) -> f64| {
        let mut text = format!("t_s,{}\n", cols.join(","));
        for k in 0..n {
            let row: Vec<String> = std::iter::once(k as f64 * dt)
                .chain(cols.iter().map(|col| value(k, col)))
                .map(|x| x.to_string())
                .collect();
            text += &(row.join(",") + "\n");
        }
        std::fs::write(dir.join(format!("{name}.csv")), text).unwrap();
    };
    let op_cols = teleswarm_operator::peer::TRACE_COLUMNS.iter().map(|c| c.to_string()).collect();
    write("operator", op_cols, &|k, col| match col {
        "qm_x" => 0.05 * (w * k as f64 * dt).sin(),
        "fm_x" => 1.05 * 1.5,
        _ => 0.0,
    });
    for id in s.uav_ids() {
        let cols = teleswarm_agents::AgentPeer::new(&s, id).unwrap().trace_columns();
        write(&format!("uav{id}"), cols, &|k, col| {
            let t = k as f64 * dt;
            let near = id == 3 && (100..=200).contains(&k);
            match col {
                "x" if near => 42.0,
                "y" if near => 2.0 + 0.8 + 1.7,
                "z" if near => 1.0,
                "y" => -60.0,
                "vx" if id == 1 => 0.5 * (w * (t - 10.0 * dt)).sin(),
                "vy" if id == 3 => c.y * t * t,
                "vz" if id == 3 => c.z * t * t,
                "fobs_x" => 0.1 * id as f64,
                _ => 0.0,
            }
        });
    }
    c
}

/// src/evaluation.rs reads the right columns, scales q_m by k_n, sums f_i^e over the swarm and
/// measures each obstacle's passage: every figure of the synthetic run, in closed form.
#[test]
fn the_evaluation_of_synthetic_traces_has_the_closed_form_figures() {
    let dir = tempfile::tempdir().unwrap();
    let (n, dt) = (1000, 0.02);
    let c = synthetic_traces(dir.path(), n, dt, 2.0 * PI / 4.0);
    let e = teleswarm::evaluation::evaluate(&teleswarm_config::default_scenario(), dir.path()).unwrap();
    let v = e.velocity_tracking.unwrap();
    assert!((v.xcorr_lag_s - 0.2).abs() < 1e-12 && (v.xcorr_peak - 1.0).abs() < 1e-9, "{v:?}");
    // 0.5 [sin wt - sin w(t - tau)] = sin(w tau / 2) cos(w (t - tau / 2)), over five whole periods:
    // rms sin(w tau / 2) / sqrt 2, which needs k_n q_m (not q_m) on the operator's side.
    let rms = (PI / 2.0 * 0.1).sin() / 2f64.sqrt();
    assert!((v.rms_error_m_s - rms).abs() < 1e-12, "{} vs {rms}", v.rms_error_m_s);
    let f = e.force_tracking.unwrap();
    assert!((f.peak_environment_force_n - 1.5).abs() < 1e-12, "{f:?}");
    assert!((f.jnd_mean - 0.05 / 0.07).abs() < 1e-9 && f.jnd_samples == n && f.jnd_noticeable_fraction == 0.0);
    assert!((f.rms_error_n - 0.075).abs() < 1e-12);
    let column = e.passages["column"].as_ref().unwrap();
    assert!((column.min_clearance_m - 1.7).abs() < 1e-9, "{column:?}");
    assert_eq!((column.entered_at_s, column.left_at_s), (100.0 * dt, Some(201.0 * dt)));
    let sn = (2.0 * c).norm_squared() * 101.0 * dt;
    assert_eq!(column.smoothness_by_uav_m2_s5.keys().collect::<Vec<_>>(), ["uav3"]);
    assert!((column.smoothness_m2_s5 - sn).abs() < 1e-9, "{} vs {sn}", column.smoothness_m2_s5);
    assert!(e.passages["corner"].as_ref().unwrap_err().contains("no UAV came within 3 m"));
}

#[test]
fn a_neighbourhood_that_is_not_positive_is_refused_naming_the_key() {
    for bad in ["0", "-1.5"] {
        let set = vec![format!("metrics.neighbourhood_m={bad}")];
        let e = teleswarm_config::load_str_with(
            teleswarm_config::DEFAULT_SCENARIO_TOML,
            "t",
            std::path::Path::new("."),
            &set,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("metrics.neighbourhood_m") && e.contains("must be > 0 m"), "{e}");
    }
}
