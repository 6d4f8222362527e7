//! The consensus formation controller: eq. (19) with the ERRATA corrections, at the control rate.
//!
//! Two variants (config `formation.variant`):
//! - `paper`: eq. (19) as corrected in ERRATA (leader sign of alpha_s fixed, d_ij a vector),
//!   keeping the paper's absolute damping `-beta_i v_i`, which fights a moving formation.
//! - `default`: the same terms, but damping relative to the formation's reference velocity,
//!   `-beta_i (v_i - r_hat_i)`, where r_hat is the leader's commanded velocity r_s relayed down
//!   the graph (each follower averages what its neighbours report).
//!
//! Two position laws (config `formation.law`): displacement (needs a connected graph) and the
//! gradient law on squared distances (needs a rigid graph); see ERRATA.

use nalgebra::Vector3;
use std::collections::BTreeMap;
use teleswarm_config::{ControllerVariant, FormationLaw, Gains, Scenario};
use teleswarm_proto::SimTime;

/// The newest state heard from one neighbour (by send time).
#[derive(Clone, Debug, PartialEq)]
pub struct NeighbourSample {
    pub sent_at: SimTime,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub reference_velocity: Vector3<f64>,
    /// psi_j, the neighbour's yaw (the yaw consensus, yaw.rs; not used by eq. 19).
    pub yaw: f64,
}

/// What the controller needs at one control instant.
pub struct ControlInput<'a> {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    /// Samples of the neighbours this UAV hears (its out-neighbours), by id.
    pub neighbours: &'a BTreeMap<u16, NeighbourSample>,
    /// Leader only: the commanded velocity r_s = k_n q_m(t - T_m1) (eq. 14), if one has arrived.
    pub commanded_velocity: Option<Vector3<f64>>,
    /// f_i^e: the avoidance field's force at the UAV's position.
    pub obstacle_force: Vector3<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ControlOutput {
    /// The force the attitude loop must realise (inertial, gravity compensated): f_i^s + f_i^e.
    pub force: Vector3<f64>,
    /// r_hat_i, broadcast to the UAVs that hear this one.
    pub reference_velocity: Vector3<f64>,
}

#[derive(Clone, Debug)]
pub struct FormationController {
    id: u16,
    is_leader: bool,
    law: FormationLaw,
    variant: ControllerVariant,
    gains: Gains,
    mass_kg: f64,
    /// p_i - p_j of the template for every other UAV j: d_ij of eq. (19).
    desired_offsets: BTreeMap<u16, Vector3<f64>>,
}

impl FormationController {
    pub fn new(scenario: &Scenario, id: u16) -> Self {
        let desired_offsets = scenario
            .uav_ids()
            .into_iter()
            .filter(|&j| j != id)
            .map(|j| (j, Vector3::from(scenario.desired_offset(id, j))))
            .collect();
        FormationController {
            id,
            is_leader: id == scenario.formation.leader,
            law: scenario.formation.law,
            variant: scenario.formation.variant,
            gains: scenario.gains.clone(),
            mass_kg: scenario.airframe.mass_kg,
            desired_offsets,
        }
    }

    pub fn id(&self) -> u16 {
        self.id
    }

    pub fn is_leader(&self) -> bool {
        self.is_leader
    }

    /// After a hand-over the new leader tracks the operator's commands (the leader law of eq. 19).
    pub fn set_leader(&mut self, leader: bool) {
        self.is_leader = leader;
    }

    pub fn control(&self, input: &ControlInput<'_>) -> ControlOutput {
        let g = &self.gains;
        let (q, v) = (input.position, input.velocity);
        let reference_velocity = if self.is_leader {
            input.commanded_velocity.unwrap_or_else(Vector3::zeros)
        } else {
            self.reference_from_neighbours(input.neighbours)
        };

        // f_i^s* of eq. (24): velocity consensus and position consensus over the neighbours heard.
        // Each sample is the neighbour's state at its send time, i.e. q_j(t - T_ji) (ERRATA).
        let mut consensus = Vector3::zeros();
        for (j, s) in input.neighbours {
            let Some(d_ij) = self.desired_offsets.get(j) else { continue };
            consensus -= g.k_v * (v - s.velocity);
            let r = q - s.position;
            consensus -= match self.law {
                FormationLaw::Displacement => g.k_c * (r - d_ij),
                FormationLaw::Distance => g.k_d * (r.norm_squared() - d_ij.norm_squared()) * r,
            };
        }
        let damping = match self.variant {
            ControllerVariant::Paper => -g.beta * v,
            ControllerVariant::Default => -g.beta * (v - reference_velocity),
        };
        let mut force = consensus + damping + input.obstacle_force;

        if self.is_leader {
            // f_1^# (ERRATA): -[k_s (v_1 - r_s) + alpha_s dv_1/dt]. Solving m dv/dt = f for dv/dt
            // gives (m + alpha_s) dv/dt = -k_s (v_1 - r_s) + (other forces): the leader behaves as a
            // body of effective mass m + alpha_s, which is what the proof of eqs (25)-(31) uses.
            let tracking = -g.k_s * (v - reference_velocity);
            force = (tracking + force) * (self.mass_kg / (self.mass_kg + g.alpha_s));
        }
        ControlOutput { force, reference_velocity }
    }

    /// The mean of the reference velocities the neighbours report (zero when none is heard yet).
    fn reference_from_neighbours(&self, neighbours: &BTreeMap<u16, NeighbourSample>) -> Vector3<f64> {
        if neighbours.is_empty() {
            return Vector3::zeros();
        }
        neighbours.values().map(|s| s.reference_velocity).sum::<Vector3<f64>>() / neighbours.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleswarm_config::default_scenario;

    fn sample(p: Vector3<f64>, v: Vector3<f64>, r: Vector3<f64>) -> NeighbourSample {
        NeighbourSample { sent_at: SimTime::ZERO, position: p, velocity: v, reference_velocity: r, yaw: 0.0 }
    }

    /// Every UAV at its template position, all moving at `v`, everyone reporting reference `v`.
    fn in_formation(s: &Scenario, v: Vector3<f64>, except: u16) -> BTreeMap<u16, NeighbourSample> {
        s.uav_ids()
            .into_iter()
            .filter(|&j| j != except)
            .map(|j| (j, sample(Vector3::from(s.formation.template_m[(j - 1) as usize]), v, v)))
            .collect()
    }

    #[test]
    fn no_force_in_formation_at_the_reference_velocity() {
        let s = default_scenario();
        let v = Vector3::new(0.5, -0.2, 0.1);
        for law in [FormationLaw::Displacement, FormationLaw::Distance] {
            let mut s = s.clone();
            s.formation.law = law;
            for id in s.uav_ids() {
                let c = FormationController::new(&s, id);
                let neighbours = in_formation(&s, v, id);
                let out = c.control(&ControlInput {
                    position: Vector3::from(s.formation.template_m[(id - 1) as usize]),
                    velocity: v,
                    neighbours: &neighbours,
                    commanded_velocity: Some(v),
                    obstacle_force: Vector3::zeros(),
                });
                assert!(out.force.norm() < 1e-12, "{law:?} uav{id}: {}", out.force);
                assert!((out.reference_velocity - v).norm() < 1e-12);
            }
        }
    }

    /// The position law's potential for UAV `id` at `q`, written from the template and the gains
    /// alone: displacement (k_c / 2) sum_j |q - q_j - d_ij|^2, distance (k_d / 4) sum_j
    /// (|q - q_j|^2 - |d_ij|^2)^2 (ERRATA, eq. 19), d_ij = p_i - p_j of the template.
    fn potential(s: &Scenario, id: u16, q: &Vector3<f64>, others: &BTreeMap<u16, NeighbourSample>) -> f64 {
        let p = |j: u16| Vector3::from(s.formation.template_m[(j - 1) as usize]);
        others
            .iter()
            .map(|(&j, n)| {
                let (r, d) = (q - n.position, p(id) - p(j));
                match s.formation.law {
                    FormationLaw::Displacement => 0.5 * s.gains.k_c * (r - d).norm_squared(),
                    FormationLaw::Distance => 0.25 * s.gains.k_d * (r.norm_squared() - d.norm_squared()).powi(2),
                }
            })
            .sum()
    }

    #[test]
    fn a_displaced_uav_feels_minus_the_gradient_of_the_law_s_potential() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        let mut worst = 0.0f64;
        for law in [FormationLaw::Displacement, FormationLaw::Distance] {
            let mut s = default_scenario();
            s.formation.law = law;
            for id in s.uav_ids() {
                let c = FormationController::new(&s, id);
                // Neighbours near their template places, everyone at rest (no velocity or damping
                // terms): what is left of eq. (19) is the position law alone.
                let mut neighbours = in_formation(&s, Vector3::zeros(), id);
                for n in neighbours.values_mut() {
                    n.position += Vector3::from_fn(|_, _| rng.random_range(-0.3..0.3));
                }
                for _ in 0..20 {
                    let home = Vector3::from(s.formation.template_m[(id - 1) as usize]);
                    let q = home + Vector3::from_fn(|_, _| rng.random_range(-1.5..1.5));
                    let out = c.control(&ControlInput {
                        position: q,
                        velocity: Vector3::zeros(),
                        neighbours: &neighbours,
                        commanded_velocity: None,
                        obstacle_force: Vector3::zeros(),
                    });
                    let e = 1e-6;
                    let grad = Vector3::from_fn(|i, _| {
                        let mut dq = Vector3::zeros();
                        dq[i] = e;
                        (potential(&s, id, &(q + dq), &neighbours) - potential(&s, id, &(q - dq), &neighbours))
                            / (2.0 * e)
                    });
                    // The leader's force is scaled by m / (m + alpha_s) (its effective mass, ERRATA).
                    let (m, a) = (s.airframe.mass_kg, s.gains.alpha_s);
                    let scale = if id == s.formation.leader { m / (m + a) } else { 1.0 };
                    let expected = -scale * grad;
                    let err = (out.force - expected).norm() / expected.norm().max(1e-3);
                    worst = worst.max(err);
                    let (q, f, x) = (q.as_slice(), out.force.as_slice(), expected.as_slice());
                    assert!(err < 1e-6, "{law:?} uav{id} at {q:.3?}: force {f:.4?} vs -grad V {x:.4?}");
                }
            }
        }
        // Central differences with e = 1e-6 on a quartic at most: measured ~8e-10 relative.
        println!("worst relative error against -grad V: {worst:e}");
    }

    #[test]
    fn a_displaced_follower_is_pulled_back_with_k_c_per_neighbour() {
        let s = default_scenario();
        let c = FormationController::new(&s, 2);
        let neighbours = in_formation(&s, Vector3::zeros(), 2);
        let dx = Vector3::new(0.3, 0.0, 0.0);
        let out = c.control(&ControlInput {
            position: Vector3::from(s.formation.template_m[1]) + dx,
            velocity: Vector3::zeros(),
            neighbours: &neighbours,
            commanded_velocity: None,
            obstacle_force: Vector3::zeros(),
        });
        let expected = -s.gains.k_c * 4.0 * dx;
        assert!((out.force - expected).norm() < 1e-12, "{} vs {expected}", out.force);
    }

    #[test]
    fn the_leader_has_effective_mass_m_plus_alpha_s() {
        // Alone (no neighbours), at rest, commanded 1 m/s: m dv/dt = m k_s r / (m + alpha_s) + ...,
        // i.e. (m + alpha_s) dv/dt = (k_s + beta) r with the default variant's relative damping.
        let s = default_scenario();
        let c = FormationController::new(&s, s.formation.leader);
        let r = Vector3::new(1.0, 0.0, 0.0);
        let out = c.control(&ControlInput {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            neighbours: &BTreeMap::new(),
            commanded_velocity: Some(r),
            obstacle_force: Vector3::zeros(),
        });
        let (m, g) = (s.airframe.mass_kg, &s.gains);
        let accel = out.force / m;
        let expected = (g.k_s + g.beta) * r / (m + g.alpha_s);
        assert!((accel - expected).norm() < 1e-12);
    }

    #[test]
    fn the_paper_variant_damps_absolute_velocity() {
        // A follower in formation moving with everyone at v still feels -beta v: the damping that
        // fights a moving formation (ERRATA).
        let mut s = default_scenario();
        s.formation.variant = ControllerVariant::Paper;
        let v = Vector3::new(1.0, 0.0, 0.0);
        let c = FormationController::new(&s, 3);
        let neighbours = in_formation(&s, v, 3);
        let out = c.control(&ControlInput {
            position: Vector3::from(s.formation.template_m[2]),
            velocity: v,
            neighbours: &neighbours,
            commanded_velocity: None,
            obstacle_force: Vector3::zeros(),
        });
        assert!((out.force + s.gains.beta * v).norm() < 1e-12);
    }
}
