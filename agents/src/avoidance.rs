//! A short-range repulsion between UAVs (beyond the paper: eq. 19 has none), and what a UAV
//! knows of the UAVs near it.
//!
//! The pair term, for UAV i at q_i and another UAV j believed at q_j, r = q_i - q_j, d = |r|:
//!
//! ```text
//! f_ij^a = F_max (1 - d/R) r / d   for 0 < d < R,        0 otherwise,
//! ```
//!
//! the negative gradient (in q_i) of the pair potential U(d) = F_max R / 2 (1 - d/R)^2, the
//! harmonic soft-sphere potential of D. J. Durian, "Foam mechanics at the bubble scale", Phys.
//! Rev. Lett. 75, 4780 (1995), U = eps/2 (1 - d/sigma)^2 for d < sigma, with sigma = R and
//! eps = F_max R. It is bounded (by F_max, at contact), exactly zero at and beyond R and
//! continuous there, so UAVs farther apart than R exert nothing on each other and a pair
//! entering the range feels a force that starts from zero. Using a bounded, finite-range pair
//! potential for the separation of agents is the repulsive half of Olfati-Saber's flocking
//! potentials (R. Olfati-Saber, "Flocking for multi-agent dynamic systems: algorithms and
//! theory", IEEE TAC 51(3), 2006); the choice of Durian's form, rather than a smoother one with a
//! continuous derivative at R, is ours: it pushes twice as hard at mid-range for the same bound,
//! which a pair held together by the formation law needs (docs/scenario.md).
//!
//! Sensing (config `avoidance.sensing`): a UAV uses only the states it receives, never another
//! process's truth. With `neighbours` these are the samples of the UAVs it hears in the current
//! graph; with `beacon` also proximity beacons, the same state message sent at `beacon_rate_hz`
//! to the UAVs that do not hear it, through netem like any other message, and the UAV remembers
//! the newest state of every UAV across topology switches. A sample is the sender's state at its
//! send time; the UAV moves it on to now with the velocity it carries, for at most the failsafe
//! timeout T = `failsafe.neighbour_timeout_s`: q_j + v_j min(t - t_sent, T). Past T the sender,
//! if it is cut off, has lost its own neighbours (the same timeout) and hovers where it stopped
//! (DESIGN.md, "When things fail"), so that is where it is avoided until it is heard again or
//! reported lost.

use crate::formation::NeighbourSample;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use teleswarm_config::{Avoidance, Scenario};
use teleswarm_proto::{Body, Outgoing, PeerId, RateSchedule, SimTime, UavState};

/// The repulsion on a UAV at offset `r` = q_i - q_j from another (see the module doc): zero at
/// and beyond `radius_m` and for coincident positions (no direction to push in).
pub fn pair_force(r: &Vector3<f64>, radius_m: f64, max_force_n: f64) -> Vector3<f64> {
    let d = r.norm();
    if d >= radius_m || d == 0.0 {
        return Vector3::zeros();
    }
    r * (max_force_n * (1.0 - d / radius_m) / d)
}

/// U(d) = F_max R / 2 (1 - d/R)^2 for d < R, 0 beyond: `pair_force` is minus its gradient.
pub fn pair_potential(d: f64, radius_m: f64, max_force_n: f64) -> f64 {
    if d >= radius_m { 0.0 } else { max_force_n * radius_m / 2.0 * (1.0 - d / radius_m).powi(2) }
}

/// What one UAV knows of the others for the repulsion, and its beacon.
#[derive(Clone, Debug)]
pub struct Proximity {
    cfg: Avoidance,
    /// The beacon's schedule, with `sensing = "beacon"` only.
    beacon: Option<RateSchedule>,
    /// With beacons: the newest state heard from each UAV (by send time), as a beacon or as a
    /// neighbour's state, kept across topology switches until the UAV is reported lost.
    beacons: BTreeMap<u16, NeighbourSample>,
}

impl Proximity {
    pub fn new(scenario: &Scenario) -> Self {
        let cfg = scenario.avoidance.clone();
        let h = SimTime::from_millis(scenario.time.physics_step_ms as u64);
        let beacon = cfg.beacons().then(|| RateSchedule::new(cfg.beacon_rate_hz, h));
        Proximity { cfg, beacon, beacons: BTreeMap::new() }
    }

    /// Whether this UAV keeps the state messages of UAVs it does not hear (as beacons).
    pub fn listens(&self) -> bool {
        self.beacon.is_some()
    }

    /// A state from `s.id` (a beacon or a neighbour's), sent at `sent_at`: kept if it is the
    /// newest from that UAV.
    pub fn take(&mut self, sent_at: SimTime, s: &UavState) {
        if self.beacons.get(&s.id).is_some_and(|old| old.sent_at >= sent_at) {
            return;
        }
        let sample = NeighbourSample {
            sent_at,
            position: Vector3::from(s.position_m),
            velocity: Vector3::from(s.velocity_m_s),
            reference_velocity: Vector3::from(s.reference_velocity_m_s),
            yaw: s.yaw_rad,
        };
        self.beacons.insert(s.id, sample);
    }

    /// A lost UAV is no longer avoided (netem says its process is gone).
    pub fn forget(&mut self, id: u16) {
        self.beacons.remove(&id);
    }

    /// Where `j` was when it last told this UAV (its state or its beacon), for the energy ledger.
    pub fn position_of(&self, j: u16) -> Option<Vector3<f64>> {
        self.beacons.get(&j).map(|s| s.position)
    }

    /// The repulsion on this UAV at `position` and `now`, from the newest fresh sample of each
    /// other UAV among `heard` (its neighbours' states) and the beacons; `None` when it is zero
    /// (no UAV within the cut-off), so that a run in which no pair comes near is unchanged.
    pub fn force(
        &self,
        now: SimTime,
        position: Vector3<f64>,
        heard: &BTreeMap<u16, NeighbourSample>,
        timeout: SimTime,
    ) -> Option<Vector3<f64>> {
        if !self.cfg.enabled {
            return None;
        }
        let mut newest: BTreeMap<u16, &NeighbourSample> = BTreeMap::new();
        for (&j, s) in heard.iter().chain(self.beacons.iter()) {
            if newest.get(&j).is_none_or(|o| o.sent_at < s.sent_at) {
                newest.insert(j, s);
            }
        }
        let mut total = Vector3::zeros();
        let mut acting = false;
        let horizon = timeout.as_secs_f64();
        for s in newest.values() {
            // Dead reckoning, capped: a UAV not heard for longer than the failsafe timeout has
            // itself lost its neighbours by then (the same timeout), and hovers where it stopped.
            let age = now.saturating_sub(s.sent_at).as_secs_f64().min(horizon);
            let r = position - (s.position + s.velocity * age);
            if r.norm() < self.cfg.radius_m {
                total += pair_force(&r, self.cfg.radius_m, self.cfg.max_force_n);
                acting = true;
            }
        }
        acting.then_some(total)
    }

    /// The beacons due at `now` (a control instant): `state` to every UAV of `ids` but this one,
    /// those already sent to (`skip`) and the lost.
    pub fn beacons_due(
        &mut self,
        now: SimTime,
        state: &UavState,
        ids: &[u16],
        skip: impl Fn(u16) -> bool,
    ) -> Vec<Outgoing> {
        let Some(schedule) = self.beacon.as_mut() else { return Vec::new() };
        if !schedule.fire(now) {
            return Vec::new();
        }
        ids.iter()
            .filter(|&&j| j != state.id && !skip(j))
            .map(|&j| Outgoing { dst: PeerId::Uav(j), body: Body::UavState(state.clone()) })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 1.0;
    const F: f64 = 1.5;

    #[test]
    fn zero_at_and_beyond_the_cut_off() {
        assert_eq!(pair_force(&(Vector3::x() * R), R, F), Vector3::zeros(), "d = R exactly");
        for d in [R * (1.0 + 1e-9), 1.5 * R, 10.0, 1e6] {
            for dir in [Vector3::x(), Vector3::new(0.3, -0.4, 0.5).normalize()] {
                assert_eq!(pair_force(&(dir * d), R, F), Vector3::zeros(), "d = {d}");
                assert_eq!(pair_potential(d, R, F), 0.0);
            }
        }
    }

    #[test]
    fn continuous_at_the_cut_off() {
        // Just inside R the magnitude is F e / R, which goes to zero with e: no jump at R.
        for e in [1e-3, 1e-6, 1e-9] {
            let f = pair_force(&(Vector3::y() * (R - e)), R, F).norm();
            assert!((f - F * e / R).abs() < 1e-12, "{f} at R - {e}");
        }
        assert!(pair_force(&(Vector3::y() * (R - 1e-9)), R, F).norm() < 2e-9);
        assert!(pair_potential(R - 1e-9, R, F) < 1e-17);
    }

    #[test]
    fn pushes_straight_away_from_the_other_uav() {
        let r = Vector3::new(0.2, -0.3, 0.1);
        let f = pair_force(&r, R, F);
        assert!(f.norm() > 0.0);
        assert!((f.normalize() - r.normalize()).norm() < 1e-12, "{f} along {r}");
        // And it grows as the pair closes in.
        let closer = pair_force(&(r * 0.5), R, F);
        assert!(closer.norm() > f.norm());
    }

    #[test]
    fn bounded_by_max_force_and_reaching_it_at_contact() {
        let mut largest = 0.0f64;
        for k in 1..=100_000 {
            let d = R * k as f64 / 100_000.0;
            largest = largest.max(pair_force(&(Vector3::z() * d), R, F).norm());
        }
        assert!(largest <= F && largest > 0.99 * F, "largest {largest}");
        assert_eq!(pair_force(&Vector3::zeros(), R, F), Vector3::zeros(), "coincident: no direction");
    }

    #[test]
    fn minus_the_gradient_of_the_pair_potential() {
        let r = Vector3::new(0.31, 0.22, -0.17);
        let e = 1e-6;
        let grad = Vector3::from_fn(|i, _| {
            let mut dq = Vector3::zeros();
            dq[i] = e;
            (pair_potential((r + dq).norm(), R, F) - pair_potential((r - dq).norm(), R, F)) / (2.0 * e)
        });
        assert!((pair_force(&r, R, F) + grad).norm() < 1e-8, "{} vs {}", pair_force(&r, R, F), -grad);
    }

    fn sample(t_s: f64, p: Vector3<f64>, v: Vector3<f64>) -> NeighbourSample {
        NeighbourSample {
            sent_at: SimTime::from_secs_f64(t_s),
            position: p,
            velocity: v,
            reference_velocity: v,
            yaw: 0.0,
        }
    }

    fn proximity(sensing: &str) -> Proximity {
        let sets = [
            "avoidance.enabled=true".to_string(),
            format!("avoidance.sensing=\"{sensing}\""),
            "avoidance.radius_m=1.0".into(),
            "avoidance.max_force_n=1.5".into(),
        ];
        let s = teleswarm_config::load_str_with(
            teleswarm_config::DEFAULT_SCENARIO_TOML,
            "t",
            std::path::Path::new("."),
            &sets,
        )
        .unwrap();
        Proximity::new(&s)
    }

    #[test]
    fn a_uav_avoids_where_a_sample_puts_the_other_now_and_a_silent_one_where_it_stopped() {
        let p = proximity("neighbours");
        let (now, timeout) = (SimTime::from_secs_f64(10.0), SimTime::from_secs_f64(1.5));
        // uav2 reported 0.5 s ago from 1.5 m away, closing at 2 m/s: it is 1 m closer now, 0.5 m off.
        let heard = BTreeMap::from([(2, sample(9.5, Vector3::new(1.5, 0.0, 0.0), Vector3::new(-2.0, 0.0, 0.0)))]);
        let f = p.force(now, Vector3::new(0.0, 0.0, 0.0), &heard, timeout).expect("within the cut-off");
        assert!((f - pair_force(&Vector3::new(-0.5, 0.0, 0.0), R, F)).norm() < 1e-12, "{f}");
        // Beyond the cut-off: no force at all (None, not a zero vector added to the law's).
        assert_eq!(p.force(now, Vector3::new(-1.0, 0.0, 0.0), &heard, timeout), None);
        // Silent for 2 s, longer than the failsafe timeout: moved on for 1.5 s only (0.3 m), then held.
        let stale = BTreeMap::from([(2, sample(8.0, Vector3::new(0.3, 0.0, 0.0), Vector3::new(0.2, 0.0, 0.0)))]);
        let f = p.force(now, Vector3::zeros(), &stale, timeout).expect("held 0.6 m away");
        assert!((f - pair_force(&Vector3::new(-0.6, 0.0, 0.0), R, F)).norm() < 1e-12, "{f}");
        // Disabled: nothing, however close.
        let mut off = p.clone();
        off.cfg.enabled = false;
        let close = BTreeMap::from([(2, sample(10.0, Vector3::new(0.3, 0.0, 0.0), Vector3::zeros()))]);
        assert_eq!(off.force(now, Vector3::zeros(), &close, timeout), None);
        assert!(p.force(now, Vector3::zeros(), &close, timeout).is_some());
    }

    #[test]
    fn beacons_add_the_uavs_not_heard_and_the_newest_sample_of_each_wins() {
        let mut p = proximity("beacon");
        assert!(p.listens());
        let (now, timeout) = (SimTime::from_secs_f64(10.0), SimTime::from_secs_f64(1.5));
        let state = |id, x: f64| UavState {
            id,
            position_m: [x, 0.0, 0.0],
            velocity_m_s: [0.0; 3],
            reference_velocity_m_s: [0.0; 3],
            yaw_rad: 0.0,
        };
        p.take(SimTime::from_secs_f64(9.9), &state(3, 0.5));
        // An older beacon arriving late changes nothing.
        p.take(SimTime::from_secs_f64(9.8), &state(3, 0.1));
        let f = p.force(now, Vector3::zeros(), &BTreeMap::new(), timeout).unwrap();
        assert!((f - pair_force(&Vector3::new(-0.5, 0.0, 0.0), R, F)).norm() < 1e-12, "{f}");
        // A neighbour sample of uav3 newer than its beacon replaces it; uav2's adds.
        let heard = BTreeMap::from([
            (3, sample(9.95, Vector3::new(0.8, 0.0, 0.0), Vector3::zeros())),
            (2, sample(9.95, Vector3::new(0.0, 0.6, 0.0), Vector3::zeros())),
        ]);
        let f = p.force(now, Vector3::zeros(), &heard, timeout).unwrap();
        let expected =
            pair_force(&Vector3::new(-0.8, 0.0, 0.0), R, F) + pair_force(&Vector3::new(0.0, -0.6, 0.0), R, F);
        assert!((f - expected).norm() < 1e-12, "{f} vs {expected}");
        p.forget(3);
        assert_eq!(p.position_of(3), None);
        // Beacons at 20 Hz: due at the first control instant, then 50 ms later, to the UAVs not skipped.
        let ids = [1, 2, 3, 4, 5];
        let sent = p.beacons_due(SimTime::ZERO, &state(1, 0.0), &ids, |j| j == 2);
        let dst: Vec<PeerId> = sent.iter().map(|o| o.dst).collect();
        assert_eq!(dst, [3, 4, 5].map(PeerId::Uav));
        assert!(p.beacons_due(SimTime::from_millis(45), &state(1, 0.0), &ids, |_| false).is_empty());
        assert_eq!(p.beacons_due(SimTime::from_millis(50), &state(1, 0.0), &ids, |_| false).len(), 4);
        assert!(proximity("neighbours").beacons_due(SimTime::ZERO, &state(1, 0.0), &ids, |_| false).is_empty());
    }

    #[test]
    fn a_symmetric_pair_feels_equal_and_opposite_forces() {
        let (qi, qj) = (Vector3::new(1.0, 2.0, 3.0), Vector3::new(1.4, 1.7, 3.2));
        let (fi, fj) = (pair_force(&(qi - qj), R, F), pair_force(&(qj - qi), R, F));
        assert!(fi.norm() > 0.0);
        assert_eq!(fi, -fj, "Newton's third law");
    }
}
