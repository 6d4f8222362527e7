//! `[avoidance]`: a short-range repulsion between UAVs, beyond the paper (agents/src/avoidance.rs
//! has the equation and its source; docs/scenario.md, "Collision avoidance between UAVs").

use serde::{Deserialize, Serialize};

/// How a UAV learns that another one is near.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AvoidanceSensing {
    /// Only the state messages it already hears (its sources in the current graph, and the
    /// pending sources of a negotiated switch): no message is added.
    Neighbours,
    /// Those, and a proximity beacon: every UAV also sends its state to every UAV that does not
    /// hear it, `beacon_rate_hz` times a second, through netem like any other message (delayed,
    /// lost, cut by link faults, and charged to the energy ledger).
    Beacon,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Avoidance {
    /// Whether the repulsion acts at all.
    pub enabled: bool,
    /// R, the cut-off: the repulsion of a pair is exactly zero at and beyond this distance, m.
    pub radius_m: f64,
    /// F_max, the repulsion's magnitude as the distance goes to zero (its bound), N.
    pub max_force_n: f64,
    pub sensing: AvoidanceSensing,
    /// With `sensing = "beacon"`: how often each UAV sends its beacon, Hz.
    pub beacon_rate_hz: u32,
}

impl Default for Avoidance {
    fn default() -> Self {
        // Off: with these values it acts in the fault-free default run (two UAVs pass 0.69 m
        // apart) and would move its trace; docs/scenario.md has the figures with it on.
        Avoidance {
            enabled: false,
            radius_m: 1.3,
            max_force_n: 2.9,
            sensing: AvoidanceSensing::Beacon,
            beacon_rate_hz: 20,
        }
    }
}

impl Avoidance {
    /// Whether the repulsion can act in a run (`check` then says Theorem 1 does not cover it).
    pub fn active(&self) -> bool {
        self.enabled
    }

    /// Whether UAVs send proximity beacons.
    pub fn beacons(&self) -> bool {
        self.enabled && self.sensing == AvoidanceSensing::Beacon
    }

    /// The first invalid key, as (key, what is allowed). `max_horizontal_n` is the horizontal
    /// force the attitude loop can realise at hover (m g tan(max_tilt)); `control_rate_hz` bounds
    /// the beacon's rate (a beacon goes out at a control instant).
    pub(crate) fn validate(&self, max_horizontal_n: f64, control_rate_hz: u32) -> Result<(), (String, String)> {
        let r = self.radius_m;
        if !(r.is_finite() && r > 0.0 && r <= 100.0) {
            return Err(("avoidance.radius_m".into(), format!("must be a distance in (0, 100] m (got {r})")));
        }
        let f = self.max_force_n;
        if !(f.is_finite() && f > 0.0 && f <= max_horizontal_n) {
            return Err((
                "avoidance.max_force_n".into(),
                format!(
                    "must be in (0, {max_horizontal_n:.3}] N, the horizontal force the airframe can give at hover \
                     (airframe.mass_kg x airframe.gravity_m_s2 x tan(attitude.max_tilt_rad)) (got {f})"
                ),
            ));
        }
        let b = self.beacon_rate_hz;
        if b == 0 || b > control_rate_hz {
            return Err((
                "avoidance.beacon_rate_hz".into(),
                format!("must be in 1..={control_rate_hz} Hz (time.control_rate_hz) (got {b})"),
            ));
        }
        Ok(())
    }
}
