//! The scripted stylus reference p_ref(t) and its velocity, from the scenario's waypoints
//! (world axes, relative to the workspace centre).

use crate::OperatorError;
use crate::error::finite;
use nalgebra::Vector3;
use teleswarm_config::{Interpolation, StylusScript};

#[derive(Clone, Debug, PartialEq)]
pub struct StylusReference {
    interpolation: Interpolation,
    times: Vec<f64>,
    points: Vec<Vector3<f64>>,
}

impl StylusReference {
    pub fn new(script: &StylusScript) -> Result<Self, OperatorError> {
        let w = &script.waypoints;
        if w.is_empty() {
            return Err(OperatorError::invalid("operator.script.waypoints", "needs at least one waypoint"));
        }
        for (i, p) in w.iter().enumerate() {
            finite(&format!("operator.script.waypoints[{i}].t_s"), &[p.t_s])?;
            finite(&format!("operator.script.waypoints[{i}].position_m"), &p.position_m)?;
            if i > 0 && p.t_s <= w[i - 1].t_s {
                return Err(OperatorError::invalid(
                    format!("operator.script.waypoints[{i}].t_s"),
                    "waypoint times must be strictly increasing",
                ));
            }
        }
        Ok(StylusReference {
            interpolation: script.interpolation,
            times: w.iter().map(|p| p.t_s).collect(),
            points: w.iter().map(|p| Vector3::from(p.position_m)).collect(),
        })
    }

    /// (p_ref, pdot_ref) at `t` seconds: m and m/s, world axes. Holds the first point before the
    /// script starts and the last one after it ends.
    pub fn sample(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let last = self.times.len() - 1;
        if t.is_nan() || t <= self.times[0] {
            return (self.points[0], Vector3::zeros());
        }
        if t >= self.times[last] {
            return (self.points[last], Vector3::zeros());
        }
        // The segment [t_i, t_i+1) that contains t.
        let i = self.times.partition_point(|&ti| ti <= t) - 1;
        let span = self.times[i + 1] - self.times[i];
        let s = (t - self.times[i]) / span;
        let delta = self.points[i + 1] - self.points[i];
        let (blend, rate) = match self.interpolation {
            Interpolation::Linear => (s, 1.0),
            // Minimum-jerk quintic 10 s^3 - 15 s^4 + 6 s^5: zero velocity and acceleration at both ends.
            Interpolation::MinJerk => {
                (s * s * s * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) * (1.0 - s))
            }
        };
        (self.points[i] + delta * blend, delta * (rate / span))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleswarm_config::Waypoint;

    fn script(interpolation: Interpolation) -> StylusReference {
        let wp = |t_s, x| Waypoint { t_s, position_m: [x, 0.0, -x] };
        StylusReference::new(&StylusScript {
            interpolation,
            waypoints: vec![wp(1.0, 0.0), wp(3.0, 0.04), wp(4.0, 0.01)],
        })
        .unwrap()
    }

    #[test]
    fn holds_before_and_after() {
        for interp in [Interpolation::Linear, Interpolation::MinJerk] {
            let s = script(interp);
            assert_eq!(s.sample(0.0), (Vector3::zeros(), Vector3::zeros()));
            assert_eq!(s.sample(9.0), (Vector3::new(0.01, 0.0, -0.01), Vector3::zeros()));
            assert_eq!(s.sample(3.0).0, Vector3::new(0.04, 0.0, -0.04));
        }
    }

    #[test]
    fn velocity_is_the_derivative_of_position() {
        for interp in [Interpolation::Linear, Interpolation::MinJerk] {
            let s = script(interp);
            for k in 1..70 {
                let t = 1.0 + 0.0437 * k as f64;
                let e = 1e-6;
                let fd = (s.sample(t + e).0 - s.sample(t - e).0) / (2.0 * e);
                assert!((fd - s.sample(t).1).norm() < 1e-7, "{interp:?} at {t}");
            }
        }
        // Min-jerk is at rest at the waypoints; linear is not.
        assert!(script(Interpolation::MinJerk).sample(2.999_999).1.norm() < 1e-9);
        assert!((script(Interpolation::Linear).sample(2.0).1[0] - 0.02).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_scripts() {
        let bad = StylusScript { interpolation: Interpolation::Linear, waypoints: vec![] };
        assert!(StylusReference::new(&bad).is_err());
        let wp = |t_s| Waypoint { t_s, position_m: [0.0; 3] };
        let bad = StylusScript { interpolation: Interpolation::Linear, waypoints: vec![wp(1.0), wp(1.0)] };
        assert!(StylusReference::new(&bad).is_err());
    }
}
