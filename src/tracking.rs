//! Fig. 19's two measures of the master-leader channel, defined exactly (docs/summary.md):
//! velocity tracking, the normalised cross-correlation of the commanded velocity k_n q_m with
//! the leader's velocity v_1 (its peak and lag) and their rms difference; force tracking, the
//! error of the force on the hand f_m against the environment's force on the swarm, in
//! just-noticeable differences and as an rms.

use nalgebra::Vector3;
use serde::Serialize;

/// The cross-correlation is searched over lags up to this, s: above the sum of the default delay
/// bounds (0.7 + 1.2 s) plus a few leader time constants.
pub const MAX_LAG_S: f64 = 5.0;

/// The Weber fraction for force: a change of 7 % of a force is just noticeable (Jones 1989,
/// "Matching forces: constant errors and differential thresholds", Perception 18(6) 793-805;
/// Pang, Tan and Durlach 1991 found 5-10 % for finger forces).
pub const WEBER_FRACTION_FORCE: f64 = 0.07;

/// The JND measure counts the samples where the environment's force is at least this share of
/// its peak: Weber's law describes discrimination of forces well above threshold, and this keeps
/// the measure to the passages, where there is a force to feel.
pub const FORCE_FLOOR_OF_PEAK: f64 = 0.1;

/// Velocity tracking between x = k_n q_m (what the operator commands) and y = v_1 (what the
/// leader flies), sampled together at a uniform period.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VelocityTracking {
    /// max over |lag| <= MAX_LAG_S of the normalised cross-correlation rho(lag).
    pub xcorr_peak: f64,
    /// The lag of that peak, s: positive when v_1 follows k_n q_m later.
    pub xcorr_lag_s: f64,
    /// sqrt(mean_t |k_n q_m(t) - v_1(t)|^2), at zero lag, m/s.
    pub rms_error_m_s: f64,
}

/// rho(k) = sum_t (x_t - mx) . (y_{t+k} - my) / sqrt(sum_t |x_t - mx|^2 sum_t |y_{t+k} - my|^2)
/// over the pairs (t, t + k) inside both series (a Pearson coefficient per lag, pooled over the
/// three axes, the means taken over those pairs); `None` when either side is constant there.
pub fn normalised_xcorr(x: &[Vector3<f64>], y: &[Vector3<f64>], k: isize) -> Option<f64> {
    let n = x.len().min(y.len()) as isize;
    let (lo, hi) = (0.max(-k), n.min(n - k));
    if hi - lo < 2 {
        return None;
    }
    let pairs = || (lo..hi).map(|t| (x[t as usize], y[(t + k) as usize]));
    let m = (hi - lo) as f64;
    let mx = pairs().map(|p| p.0).sum::<Vector3<f64>>() / m;
    let my = pairs().map(|p| p.1).sum::<Vector3<f64>>() / m;
    let (mut num, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (a, b) in pairs() {
        let (da, db) = (a - mx, b - my);
        num += da.dot(&db);
        sx += da.norm_squared();
        sy += db.norm_squared();
    }
    (sx > 0.0 && sy > 0.0).then(|| num / (sx * sy).sqrt())
}

/// [`VelocityTracking`] of `x` (k_n q_m) against `y` (v_1) sampled every `dt` s; the reason
/// instead when no lag has a defined correlation.
pub fn velocity_tracking(x: &[Vector3<f64>], y: &[Vector3<f64>], dt: f64) -> Result<VelocityTracking, String> {
    let n = x.len().min(y.len());
    if n < 2 {
        return Err(format!("{n} samples of the operator and the leader together; tracking needs 2"));
    }
    let max_k = (MAX_LAG_S / dt).round() as isize;
    // The peak, the smallest |lag| first on a tie: a periodic command correlates as well one
    // period later, and rounding must not pick that. Within 1e-12 counts as a tie.
    let mut best: Option<(f64, isize)> = None;
    for k in (0..=max_k).flat_map(|k| if k == 0 { vec![0] } else { vec![k, -k] }) {
        if let Some(r) = normalised_xcorr(x, y, k)
            && best.is_none_or(|(b, _)| r > b + 1e-12)
        {
            best = Some((r, k));
        }
    }
    let Some((peak, k)) = best else {
        return Err("the commanded velocity k_n q_m or the leader's velocity never varied".into());
    };
    let rms = (x.iter().zip(y).map(|(a, b)| (a - b).norm_squared()).sum::<f64>() / n as f64).sqrt();
    Ok(VelocityTracking { xcorr_peak: peak, xcorr_lag_s: k as f64 * dt, rms_error_m_s: rms })
}

/// Force tracking between f_m (the force on the hand) and F_e (the environment's force on the
/// swarm, the sum of every UAV's f_i^e), sampled together.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ForceTracking {
    /// WEBER_FRACTION_FORCE, the k of the JND below.
    pub weber_fraction: f64,
    /// max_t |F_e(t)|, N.
    pub peak_environment_force_n: f64,
    /// The samples in the JND measure: |F_e(t)| >= FORCE_FLOOR_OF_PEAK x the peak.
    pub jnd_samples: usize,
    /// mean over those samples of |f_m - F_e| / (k |F_e|): the error in JNDs (below 1, the
    /// operator cannot tell the felt force from the swarm's).
    pub jnd_mean: f64,
    /// The share of those samples where it is above 1 (a noticeable mismatch).
    pub jnd_noticeable_fraction: f64,
    /// sqrt(mean_t |f_m(t) - F_e(t)|^2) over every sample, N.
    pub rms_error_n: f64,
}

/// [`ForceTracking`] of `f_m` against `f_e`; the reason instead when there are no samples or the
/// environment never pushed (F_e = 0 throughout).
pub fn force_tracking(f_m: &[Vector3<f64>], f_e: &[Vector3<f64>]) -> Result<ForceTracking, String> {
    let n = f_m.len().min(f_e.len());
    if n == 0 {
        return Err("no sample of the operator and the swarm together".into());
    }
    let (f_m, f_e) = (&f_m[..n], &f_e[..n]);
    let peak = f_e.iter().map(|f| f.norm()).fold(0.0, f64::max);
    if peak == 0.0 {
        return Err("the environment never pushed the swarm (F_e = 0 throughout)".into());
    }
    let ratios: Vec<f64> = f_m
        .iter()
        .zip(f_e)
        .filter(|(_, e)| e.norm() >= FORCE_FLOOR_OF_PEAK * peak)
        .map(|(m, e)| (m - e).norm() / (WEBER_FRACTION_FORCE * e.norm()))
        .collect();
    let rms = (f_m.iter().zip(f_e).map(|(m, e)| (m - e).norm_squared()).sum::<f64>() / n as f64).sqrt();
    Ok(ForceTracking {
        weber_fraction: WEBER_FRACTION_FORCE,
        peak_environment_force_n: peak,
        jnd_samples: ratios.len(),
        jnd_mean: ratios.iter().sum::<f64>() / ratios.len() as f64,
        jnd_noticeable_fraction: ratios.iter().filter(|&&r| r > 1.0).count() as f64 / ratios.len() as f64,
        rms_error_n: rms,
    })
}
