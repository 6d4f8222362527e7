//! The length of a UAV's path, from its trace (docs/summary.md, `leader_path_length_m`): the
//! polygonal length through the trace samples, L = sum over k of |q_{k+1} - q_k|. A path
//! sampled at the trace rate (50 Hz by default) is at most a few mm short of the flown curve per
//! turn, and exact for straight segments.

use nalgebra::Vector3;

/// A path's cumulative length at each of its samples.
#[derive(Clone, Debug, PartialEq)]
pub struct PathLength {
    t: Vec<f64>,
    /// cumulative_m[k]: the length from the first sample to sample k, m (0 at the first).
    cumulative_m: Vec<f64>,
}

impl PathLength {
    /// The path through `points`, sampled at the times `t` (ascending; as many as points).
    pub fn new(t: &[f64], points: &[Vector3<f64>]) -> Self {
        assert_eq!(t.len(), points.len(), "one time per sample");
        let mut cumulative_m = Vec::with_capacity(points.len());
        let mut sum = 0.0;
        for (k, p) in points.iter().enumerate() {
            if k > 0 {
                sum += (p - points[k - 1]).norm();
            }
            cumulative_m.push(sum);
        }
        PathLength { t: t.to_vec(), cumulative_m }
    }

    /// The whole path's length, m (0 for fewer than two samples).
    pub fn total_m(&self) -> f64 {
        self.cumulative_m.last().copied().unwrap_or(0.0)
    }

    /// The length from the first sample to the last one at or before `t_s`, m (0 if none is).
    pub fn until_m(&self, t_s: f64) -> f64 {
        let n = self.t.partition_point(|&t| t <= t_s);
        if n == 0 { 0.0 } else { self.cumulative_m[n - 1] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_path_at_constant_speed_has_length_speed_times_time() {
        // 0.5 m/s along (3, 4, 0)/5 for 10 s at 50 Hz: 5 m, and 2.5 m after 5 s.
        let dir = Vector3::new(0.6, 0.8, 0.0);
        let t: Vec<f64> = (0..=500).map(|k| k as f64 * 0.02).collect();
        let q: Vec<Vector3<f64>> = t.iter().map(|&t| Vector3::new(1.0, -2.0, 3.0) + dir * 0.5 * t).collect();
        let p = PathLength::new(&t, &q);
        assert!((p.total_m() - 5.0).abs() < 1e-12, "{}", p.total_m());
        assert!((p.until_m(5.0) - 2.5).abs() < 1e-12, "{}", p.until_m(5.0));
        // Between samples: the last sample at or before.
        assert!((p.until_m(5.019) - 2.5).abs() < 1e-12);
        assert_eq!(p.until_m(-1.0), 0.0);
        assert!((p.until_m(99.0) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn a_return_trip_counts_both_ways_and_a_circle_approaches_its_circumference() {
        // Out 2 m along x and back: 4 m of path for no displacement.
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let q = [0.0, 1.0, 2.0, 1.0, 0.0].map(|x| Vector3::new(x, 0.0, 0.0));
        assert_eq!(PathLength::new(&t, &q).total_m(), 4.0);
        // A circle of radius 1 m in n chords: 2 n sin(pi / n), within 1e-4 of 2 pi for n = 1000.
        let n = 1000;
        let t: Vec<f64> = (0..=n).map(|k| k as f64).collect();
        let q: Vec<Vector3<f64>> = (0..=n)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                Vector3::new(a.cos(), a.sin(), 0.5)
            })
            .collect();
        let l = PathLength::new(&t, &q).total_m();
        let chords = 2.0 * n as f64 * (std::f64::consts::PI / n as f64).sin();
        assert!((l - chords).abs() < 1e-9, "{l} against {chords}");
        assert!((l - 2.0 * std::f64::consts::PI).abs() < 1e-4);
    }

    #[test]
    fn a_single_sample_has_no_length() {
        let p = PathLength::new(&[3.0], &[Vector3::new(1.0, 1.0, 1.0)]);
        assert_eq!((p.total_m(), p.until_m(3.0), p.until_m(10.0)), (0.0, 0.0, 0.0));
    }
}
