//! Khatib's artificial potential field (Khatib 1986, "Real-time obstacle avoidance for manipulators and
//! mobile robots"), the baseline the flux field is compared with.
//!
//! Per obstacle, with rho the clearance and rho_0 = `influence_m`:
//! `U = eta/2 (1/rho - 1/rho_0)^2` for rho < rho_0, 0 beyond, and
//! `F = -grad U = eta (1/rho - 1/rho_0) / rho^2 * grad rho`, grad rho the unit vector from the closest
//! surface point to q. The total is the sum over obstacles.
//!
//! Cap: 1/rho^2 diverges at the surface, so below rho_min = `min_clearance_m` (and inside an obstacle,
//! where rho < 0) the force keeps its magnitude at rho_min, still pointing out of the obstacle; the
//! potential continues linearly there, `U(rho_min) + F(rho_min) (rho_min - rho)`, so F = -grad U still.

use crate::obstacles::ObstacleError;
use crate::obstacles::world::ObstacleWorld;
use nalgebra::Vector3;

#[derive(Clone, Debug)]
pub struct PotentialField {
    world: ObstacleWorld,
    eta: f64,
    influence_m: f64,
    min_clearance_m: f64,
}

impl PotentialField {
    pub fn new(world: &ObstacleWorld, params: &teleswarm_config::PotentialField) -> Result<Self, ObstacleError> {
        let bad = |what: &'static str, value: f64| Err(ObstacleError::BadParameter { what, value });
        if !(params.eta.is_finite() && params.eta >= 0.0) {
            return bad("potential_field.eta", params.eta);
        }
        if !(params.influence_m.is_finite() && params.influence_m > 0.0) {
            return bad("potential_field.influence_m", params.influence_m);
        }
        if !(params.min_clearance_m > 0.0 && params.min_clearance_m < params.influence_m) {
            return bad("potential_field.min_clearance_m", params.min_clearance_m);
        }
        Ok(PotentialField {
            world: world.clone(),
            eta: params.eta,
            influence_m: params.influence_m,
            min_clearance_m: params.min_clearance_m,
        })
    }

    pub fn world(&self) -> &ObstacleWorld {
        &self.world
    }

    /// |F| at clearance `rho` (N), with the cap below `min_clearance_m`.
    pub fn magnitude_at(&self, rho: f64) -> f64 {
        if rho >= self.influence_m {
            return 0.0;
        }
        let r = rho.max(self.min_clearance_m);
        self.eta * (1.0 / r - 1.0 / self.influence_m) / (r * r)
    }

    /// U at clearance `rho` (J), continued linearly below `min_clearance_m`.
    pub fn potential_at(&self, rho: f64) -> f64 {
        if rho >= self.influence_m {
            return 0.0;
        }
        let r = rho.max(self.min_clearance_m);
        let u = 0.5 * self.eta * (1.0 / r - 1.0 / self.influence_m).powi(2);
        u + self.magnitude_at(r) * (r - rho)
    }

    /// The largest force the field can exert per obstacle (N): its value at `min_clearance_m`.
    pub fn max_magnitude(&self) -> f64 {
        self.magnitude_at(self.min_clearance_m)
    }

    /// The force on a UAV at `q` due to one obstacle (N).
    pub fn force_from(&self, obstacle: usize, q: &Vector3<f64>) -> Vector3<f64> {
        let n = self.world.nearest(obstacle, q);
        if n.clearance >= self.influence_m {
            return Vector3::zeros();
        }
        n.outward * self.magnitude_at(n.clearance)
    }

    /// The force on a UAV at `q` (N), the sum over obstacles.
    pub fn force(&self, q: &Vector3<f64>) -> Vector3<f64> {
        (0..self.world.len()).map(|o| self.force_from(o, q)).sum()
    }

    /// U at `q` (J), the sum over obstacles.
    pub fn potential(&self, q: &Vector3<f64>) -> f64 {
        (0..self.world.len()).map(|o| self.potential_at(self.world.clearance_of(o, q))).sum()
    }
}
