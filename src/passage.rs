//! Fig. 25's measures of the passage around each obstacle, defined exactly (docs/summary.md):
//! the runtime RT, from the first UAV entering the obstacle's neighbourhood (clearance at most
//! `metrics.neighbourhood_m`) to the last one leaving it, and the smoothness SN, the integrated
//! squared jerk of each UAV's path while it is there.
//!
//! Integrated squared jerk is the cost minimum-jerk motion minimises (Flash and Hogan 1985, the
//! script's own interpolation): it grows with every swerve and every surge the avoidance field
//! and the delayed consensus inject, lateral or along the path, and stays defined at hover, where
//! curvature is not.

use nalgebra::Vector3;
use serde::Serialize;
use std::collections::BTreeMap;

/// One UAV's samples: times (uniform), velocities, and clearances to one obstacle.
pub struct Path<'a> {
    pub name: String,
    pub t: &'a [f64],
    pub velocity: &'a [Vector3<f64>],
    /// Its clearance to the obstacle at each sample, m.
    pub clearance: Vec<f64>,
}

/// The passage of the swarm around one obstacle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Passage {
    /// The smallest clearance of any UAV to the obstacle over the run, m.
    pub min_clearance_m: f64,
    /// When the first UAV came within the neighbourhood, s.
    pub entered_at_s: f64,
    /// When the last UAV left it for good; `null` if one is still inside at its trace's end.
    pub left_at_s: Option<f64>,
    /// RT = left_at_s - entered_at_s, s; `null` with `left_at_s`.
    pub runtime_s: Option<f64>,
    /// SN: the mean over the UAVs that entered of their integrated squared jerk there, m^2/s^5.
    pub smoothness_m2_s5: f64,
    /// Each of those UAVs' own SN, m^2/s^5.
    pub smoothness_by_uav_m2_s5: BTreeMap<String, f64>,
}

/// The jerk at interior sample k, from the velocity's second difference: (v_{k+1} - 2 v_k +
/// v_{k-1}) / dt^2.
pub fn jerk(v: &[Vector3<f64>], k: usize, dt: f64) -> Vector3<f64> {
    (v[k + 1] - 2.0 * v[k] + v[k - 1]) / (dt * dt)
}

/// sum over the interior samples k in [first, last] of |jerk_k|^2 dt: the rectangle rule for
/// the integral of |d^3 q / dt^3|^2 over that window.
pub fn integrated_squared_jerk(v: &[Vector3<f64>], first: usize, last: usize, dt: f64) -> f64 {
    let (a, b) = (first.max(1), last.min(v.len().saturating_sub(2)));
    (a..=b).map(|k| jerk(v, k, dt).norm_squared() * dt).sum()
}

/// The passage of `paths` (every UAV's path, with its clearance to this obstacle) through the
/// neighbourhood of radius `radius_m`, each path sampled every `dt` s; the reason instead when no
/// UAV came within it.
pub fn passage(paths: &[Path<'_>], radius_m: f64, dt: f64) -> Result<Passage, String> {
    let mut entered = f64::INFINITY;
    let mut left: Option<f64> = Some(f64::NEG_INFINITY);
    let mut sn = BTreeMap::new();
    for p in paths {
        let inside: Vec<usize> = (0..p.clearance.len()).filter(|&k| p.clearance[k] <= radius_m).collect();
        let (Some(&first), Some(&last)) = (inside.first(), inside.last()) else { continue };
        entered = entered.min(p.t[first]);
        // Left at the first sample outside after the last one inside; none: still inside at the end.
        left = match (left, p.t.get(last + 1)) {
            (Some(l), Some(&out)) => Some(l.max(out)),
            _ => None,
        };
        sn.insert(p.name.clone(), integrated_squared_jerk(p.velocity, first, last, dt));
    }
    let closest = paths.iter().flat_map(|p| p.clearance.iter().copied()).fold(f64::INFINITY, f64::min);
    if sn.is_empty() {
        return Err(format!("no UAV came within {radius_m} m of it (the closest came to {closest:.3} m)"));
    }
    Ok(Passage {
        min_clearance_m: closest,
        entered_at_s: entered,
        left_at_s: left,
        runtime_s: left.map(|l| l - entered),
        smoothness_m2_s5: sn.values().sum::<f64>() / sn.len() as f64,
        smoothness_by_uav_m2_s5: sn,
    })
}
