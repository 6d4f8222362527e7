//! Obstacles and the two avoidance fields.
//!
//! - [`world`]: the obstacle geometry (parry shapes) and its queries: clearance, closest point,
//!   line of sight, extents.
//! - [`flux_field`]: the flux-conserved field of eqs (46-47) as corrected in ERRATA: the flux W_o of
//!   every obstacle is a charge spread uniformly over its surface; `far_field` (opt-in) sums its
//!   distant charges as multipoles within a stated force tolerance.
//! - [`potential_field`]: Khatib's artificial potential field (1986), the baseline.
//! - [`AvoidanceField`]: the one selected by `obstacles.field`.
//!
//! Our math is nalgebra; parry 0.31 speaks glam. The two conversions below are the only boundary.

mod charge_sum;
mod far_field;
pub mod flux_field;
pub mod potential_field;
pub mod world;

pub use flux_field::FluxField;
pub use potential_field::PotentialField;
pub use world::ObstacleWorld;

use nalgebra::Vector3;
use parry3d_f64::math::Vector as PVector;
use teleswarm_config::{FieldKind, Obstacles};

/// Why an obstacle set or a field could not be built. Scenario files are validated before we see
/// them; these guard the library against data that skipped validation.
#[derive(Clone, Debug, PartialEq)]
pub enum ObstacleError {
    /// An obstacle with no parts.
    NoParts { obstacle: String },
    /// A dimension, position or flux that is not finite, or a size that is not > 0.
    BadGeometry { obstacle: String, part: usize, what: &'static str, value: f64 },
    /// A field parameter out of range.
    BadParameter { what: &'static str, value: f64 },
    /// `charge_spacing_m` so small that the surface sampling would exceed [`flux_field::MAX_CHARGES`].
    TooManyCharges { needed: usize },
}

impl std::fmt::Display for ObstacleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ObstacleError::NoParts { obstacle } => write!(f, "obstacle `{obstacle}` has no parts"),
            ObstacleError::BadGeometry { obstacle, part, what, value } => {
                write!(f, "obstacle `{obstacle}`, part {part}: {what} is invalid (got {value})")
            }
            ObstacleError::BadParameter { what, value } => write!(f, "{what} is out of range (got {value})"),
            ObstacleError::TooManyCharges { needed } => write!(
                f,
                "the surface sampling needs {needed} charges (limit {}): raise charge_spacing_m",
                flux_field::MAX_CHARGES
            ),
        }
    }
}

impl std::error::Error for ObstacleError {}

/// nalgebra -> parry (glam).
#[inline]
pub(crate) fn to_parry(v: &Vector3<f64>) -> PVector {
    PVector::new(v.x, v.y, v.z)
}

/// parry (glam) -> nalgebra.
#[inline]
pub(crate) fn from_parry(v: PVector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// The avoidance field a UAV feels, as selected by `obstacles.field`.
// Built once per UAV and then only borrowed: boxing the larger variant would put an indirection
// in every force evaluation and save nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum AvoidanceField {
    Flux(FluxField),
    Potential(PotentialField),
}

impl AvoidanceField {
    /// Builds the field selected by `cfg.field` for the obstacles of `world`.
    pub fn new(world: &ObstacleWorld, cfg: &Obstacles) -> Result<Self, ObstacleError> {
        Ok(match cfg.field {
            FieldKind::Flux => AvoidanceField::Flux(FluxField::new(world, &cfg.flux_field)?),
            FieldKind::Potential => AvoidanceField::Potential(PotentialField::new(world, &cfg.potential_field)?),
        })
    }

    /// Builds the world from `cfg.list`, then the selected field.
    pub fn from_config(cfg: &Obstacles) -> Result<Self, ObstacleError> {
        AvoidanceField::new(&ObstacleWorld::new(cfg)?, cfg)
    }

    pub fn kind(&self) -> FieldKind {
        match self {
            AvoidanceField::Flux(_) => FieldKind::Flux,
            AvoidanceField::Potential(_) => FieldKind::Potential,
        }
    }

    /// The repulsive force on a UAV at `q` (N), the sum over all obstacles.
    pub fn force(&self, q: &Vector3<f64>) -> Vector3<f64> {
        match self {
            AvoidanceField::Flux(f) => f.force(q),
            AvoidanceField::Potential(f) => f.force(q),
        }
    }

    /// The potential (J) whose negative gradient is [`Self::force`].
    pub fn potential(&self, q: &Vector3<f64>) -> f64 {
        match self {
            AvoidanceField::Flux(f) => f.potential(q),
            AvoidanceField::Potential(f) => f.potential(q),
        }
    }
}
