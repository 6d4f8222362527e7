//! Obstacles and the two avoidance fields (eqs 46-47 as corrected in ERRATA, and Khatib's).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FieldKind {
    /// Coulomb-like field of charge spread over every obstacle's surface.
    Flux,
    /// Khatib's artificial potential field, the baseline.
    Potential,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluxField {
    /// k_obs in eq. (47), N m^2 per unit of flux.
    pub k_obs: f64,
    /// Spacing of the surface charges sampled on every obstacle.
    pub charge_spacing_m: f64,
    /// Plummer softening of each surface charge, so the field stays finite at the surface.
    pub softening_m: f64,
    /// Sum distant cells of charges as one multipole each, with the force kept within this many
    /// newtons of the exact sum everywhere (agents/src/obstacles/far_field.rs); absent: the exact sum.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub far_field_tolerance_n: Option<f64>,
}

impl Default for FluxField {
    fn default() -> Self {
        FluxField { k_obs: 60.0, charge_spacing_m: 0.25, softening_m: 0.25, far_field_tolerance_n: None }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PotentialField {
    /// eta in U = eta/2 (1/rho - 1/rho_0)^2, N m^2.
    pub eta: f64,
    /// rho_0: the field vanishes farther than this from an obstacle.
    pub influence_m: f64,
    /// Below this clearance (and inside an obstacle) the force keeps its magnitude at this clearance,
    /// so that it stays finite where 1/rho^2 would diverge. Must lie in (0, influence_m).
    pub min_clearance_m: f64,
}

impl Default for PotentialField {
    fn default() -> Self {
        PotentialField { eta: 1.0, influence_m: 2.0, min_clearance_m: 0.1 }
    }
}

/// One primitive of an obstacle, placed in the world frame. Cylinders stand vertical (z axis).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ShapeSpec {
    Cuboid { center_m: [f64; 3], half_extents_m: [f64; 3] },
    Cylinder { center_m: [f64; 3], radius_m: f64, half_height_m: f64 },
    Ball { center_m: [f64; 3], radius_m: f64 },
}

impl ShapeSpec {
    /// The surface area of the shape, m^2.
    pub fn surface_area_m2(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            ShapeSpec::Cuboid { half_extents_m: [a, b, c], .. } => 8.0 * (a * b + b * c + c * a),
            ShapeSpec::Cylinder { radius_m: r, half_height_m: hh, .. } => 2.0 * PI * r * (2.0 * hh) + 2.0 * PI * r * r,
            ShapeSpec::Ball { radius_m: r, .. } => 4.0 * PI * r * r,
        }
    }

    /// Whether the point `p` lies in the closed shape (inside or on its surface).
    pub fn contains(&self, p: [f64; 3]) -> bool {
        let d = |c: &[f64; 3], k: usize| p[k] - c[k];
        match self {
            ShapeSpec::Cuboid { center_m, half_extents_m } => (0..3).all(|k| d(center_m, k).abs() <= half_extents_m[k]),
            ShapeSpec::Cylinder { center_m, radius_m, half_height_m } => {
                d(center_m, 0).hypot(d(center_m, 1)) <= *radius_m && d(center_m, 2).abs() <= *half_height_m
            }
            ShapeSpec::Ball { center_m, radius_m } => {
                (0..3).map(|k| d(center_m, k).powi(2)).sum::<f64>() <= radius_m * radius_m
            }
        }
    }
}

/// An obstacle: one primitive, or a compound of several.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    pub name: String,
    /// W_o in eq. (46): the flux through any closed surface around this obstacle.
    #[serde(default = "default_flux")]
    pub flux: f64,
    pub parts: Vec<ShapeSpec>,
}

fn default_flux() -> f64 {
    1.0
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacles {
    pub field: FieldKind,
    #[serde(default)]
    pub flux_field: FluxField,
    #[serde(default)]
    pub potential_field: PotentialField,
    #[serde(default)]
    pub list: Vec<ObstacleSpec>,
}

impl Default for Obstacles {
    fn default() -> Self {
        Obstacles {
            field: FieldKind::Flux,
            flux_field: FluxField::default(),
            potential_field: PotentialField::default(),
            list: Vec::new(),
        }
    }
}
