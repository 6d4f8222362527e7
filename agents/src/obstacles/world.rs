//! The obstacle geometry: one parry shape per obstacle (a compound when it has several parts) and the
//! queries the controllers and metrics need.
//!
//! Distances are signed: a clearance is the distance from a point to the nearest obstacle surface,
//! positive outside, zero on the surface and negative inside (minus the penetration depth).

use crate::obstacles::{ObstacleError, from_parry, to_parry};
use nalgebra::Vector3;
use parry3d_f64::math::{Pose, Rotation};
use parry3d_f64::query::Ray;
use parry3d_f64::shape::SharedShape;
use std::f64::consts::FRAC_PI_2;
use teleswarm_config::{ObstacleSpec, Obstacles, ShapeSpec};

/// One convex primitive of an obstacle, placed in the world frame (cuboids axis-aligned, cylinders
/// standing along world z).
#[derive(Clone, Debug)]
pub struct Part {
    spec: ShapeSpec,
    pose: Pose,
    shape: SharedShape,
}

/// The nearest surface point of an obstacle seen from a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    /// Signed distance to the surface (negative inside).
    pub clearance: f64,
    /// The nearest point on the surface.
    pub point: Vector3<f64>,
    /// Unit gradient of the signed distance: the direction that leads away from the obstacle.
    pub outward: Vector3<f64>,
}

impl Part {
    fn new(spec: &ShapeSpec, obstacle: &str, index: usize) -> Result<Part, ObstacleError> {
        let bad = |what: &'static str, value: f64| ObstacleError::BadGeometry {
            obstacle: obstacle.to_string(),
            part: index,
            what,
            value,
        };
        let finite = |what: &'static str, v: [f64; 3]| match v.iter().find(|x| !x.is_finite()) {
            Some(&x) => Err(bad(what, x)),
            None => Ok(()),
        };
        let size = |what: &'static str, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(bad(what, v)) };
        let (pose, shape) = match *spec {
            ShapeSpec::Cuboid { center_m, half_extents_m } => {
                finite("center_m", center_m)?;
                for h in half_extents_m {
                    size("half_extents_m", h)?;
                }
                let [hx, hy, hz] = half_extents_m;
                (Pose::from_translation(arr(center_m)), SharedShape::cuboid(hx, hy, hz))
            }
            ShapeSpec::Cylinder { center_m, radius_m, half_height_m } => {
                finite("center_m", center_m)?;
                size("radius_m", radius_m)?;
                size("half_height_m", half_height_m)?;
                // parry's cylinder axis is its local y; a rotation of +90 degrees about x takes y to z.
                let pose = Pose::from_parts(arr(center_m), Rotation::from_rotation_x(FRAC_PI_2));
                (pose, SharedShape::cylinder(half_height_m, radius_m))
            }
            ShapeSpec::Ball { center_m, radius_m } => {
                finite("center_m", center_m)?;
                size("radius_m", radius_m)?;
                (Pose::from_translation(arr(center_m)), SharedShape::ball(radius_m))
            }
        };
        Ok(Part { spec: spec.clone(), pose, shape })
    }

    pub fn spec(&self) -> &ShapeSpec {
        &self.spec
    }

    pub fn center(&self) -> Vector3<f64> {
        match &self.spec {
            ShapeSpec::Cuboid { center_m, .. }
            | ShapeSpec::Cylinder { center_m, .. }
            | ShapeSpec::Ball { center_m, .. } => Vector3::from(*center_m),
        }
    }

    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match self.spec {
            ShapeSpec::Cuboid { half_extents_m: [a, b, c], .. } => 8.0 * a * b * c,
            ShapeSpec::Cylinder { radius_m, half_height_m, .. } => PI * radius_m * radius_m * 2.0 * half_height_m,
            ShapeSpec::Ball { radius_m, .. } => 4.0 / 3.0 * PI * radius_m.powi(3),
        }
    }

    /// Signed distance from `p` to this part's surface, and the nearest surface point.
    pub fn project(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let proj = self.shape.project_point(&self.pose, to_parry(p), false);
        let point = from_parry(proj.point);
        let d = (p - point).norm();
        (if proj.is_inside { -d } else { d }, point)
    }

    /// Signed distance from `p` to this part's surface.
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        self.project(p).0
    }

    /// max of dot(x, axis) over the part (exact for the three primitives).
    pub fn extent_along(&self, axis: &Vector3<f64>) -> f64 {
        match self.spec {
            ShapeSpec::Cuboid { center_m, half_extents_m } => {
                Vector3::from(center_m).dot(axis) + Vector3::from(half_extents_m).dot(&axis.abs())
            }
            ShapeSpec::Cylinder { center_m, radius_m, half_height_m } => {
                Vector3::from(center_m).dot(axis) + radius_m * axis.xy().norm() + half_height_m * axis.z.abs()
            }
            ShapeSpec::Ball { center_m, radius_m } => Vector3::from(center_m).dot(axis) + radius_m * axis.norm(),
        }
    }
}

fn arr(v: [f64; 3]) -> parry3d_f64::math::Vector {
    to_parry(&Vector3::from(v))
}

/// One obstacle: its name, its flux W_o (eq. 46) and its geometry.
#[derive(Clone, Debug)]
pub struct Obstacle {
    name: String,
    flux: f64,
    parts: Vec<Part>,
    /// The parry shape of the whole obstacle (the part itself, or a compound of the parts) and its pose.
    pose: Pose,
    shape: SharedShape,
}

/// Every obstacle of a scenario.
#[derive(Clone, Debug, Default)]
pub struct ObstacleWorld {
    obstacles: Vec<Obstacle>,
}

impl ObstacleWorld {
    /// Builds the obstacles of `cfg.list`.
    pub fn new(cfg: &Obstacles) -> Result<Self, ObstacleError> {
        Self::from_specs(&cfg.list)
    }

    pub fn from_specs(specs: &[ObstacleSpec]) -> Result<Self, ObstacleError> {
        let mut obstacles = Vec::with_capacity(specs.len());
        for spec in specs {
            if spec.parts.is_empty() {
                return Err(ObstacleError::NoParts { obstacle: spec.name.clone() });
            }
            if !spec.flux.is_finite() {
                return Err(ObstacleError::BadGeometry {
                    obstacle: spec.name.clone(),
                    part: 0,
                    what: "flux",
                    value: spec.flux,
                });
            }
            let parts = spec
                .parts
                .iter()
                .enumerate()
                .map(|(i, p)| Part::new(p, &spec.name, i))
                .collect::<Result<Vec<_>, _>>()?;
            let (pose, shape) = if let [only] = parts.as_slice() {
                (only.pose, only.shape.clone())
            } else {
                let subshapes = parts.iter().map(|p| (p.pose, p.shape.clone())).collect();
                (Pose::IDENTITY, SharedShape::compound(subshapes))
            };
            obstacles.push(Obstacle { name: spec.name.clone(), flux: spec.flux, parts, pose, shape });
        }
        Ok(ObstacleWorld { obstacles })
    }

    pub fn len(&self) -> usize {
        self.obstacles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.obstacles.iter().map(|o| o.name.as_str())
    }

    pub fn name(&self, obstacle: usize) -> &str {
        &self.obstacles[obstacle].name
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.obstacles.iter().position(|o| o.name == name)
    }

    /// W_o of eq. (46).
    pub fn flux(&self, obstacle: usize) -> f64 {
        self.obstacles[obstacle].flux
    }

    pub fn parts(&self, obstacle: usize) -> &[Part] {
        &self.obstacles[obstacle].parts
    }

    /// The parry shape of an obstacle and its pose, for queries this module does not wrap.
    pub fn shape(&self, obstacle: usize) -> (&Pose, &SharedShape) {
        let o = &self.obstacles[obstacle];
        (&o.pose, &o.shape)
    }

    /// Volume-weighted centre of the parts (overlaps are counted once per part).
    pub fn centroid(&self, obstacle: usize) -> Vector3<f64> {
        let parts = self.parts(obstacle);
        let v: f64 = parts.iter().map(Part::volume).sum();
        parts.iter().map(|p| p.center() * p.volume()).sum::<Vector3<f64>>() / v
    }

    /// The nearest surface point of one obstacle. For a compound this is the min over its parts of the
    /// signed distance: exact outside; inside, it reports the deepest part's depth, a lower bound on
    /// the depth in the union.
    pub fn nearest(&self, obstacle: usize, p: &Vector3<f64>) -> Nearest {
        let parts = self.parts(obstacle);
        let (mut best, mut best_part) = (parts[0].project(p), 0);
        for (i, part) in parts.iter().enumerate().skip(1) {
            let r = part.project(p);
            if r.0 < best.0 {
                (best, best_part) = (r, i);
            }
        }
        let (clearance, point) = best;
        let d = p - point;
        let outward = if d.norm() > 1e-12 {
            d.normalize() * clearance.signum()
        } else {
            // On the surface itself: leave along the ray from the part's centre (any unit vector if p is
            // the centre, which cannot be on the surface of a part with positive size).
            (p - parts[best_part].center()).try_normalize(1e-15).unwrap_or_else(Vector3::z)
        };
        Nearest { clearance, point, outward }
    }

    /// Signed distance from `p` to one obstacle (negative inside).
    pub fn clearance_of(&self, obstacle: usize, p: &Vector3<f64>) -> f64 {
        self.parts(obstacle).iter().map(|part| part.signed_distance(p)).fold(f64::INFINITY, f64::min)
    }

    /// Signed distance from `p` to the nearest obstacle surface: positive outside, 0 on a surface,
    /// negative inside (minus the penetration depth). `f64::INFINITY` when there is no obstacle.
    pub fn clearance(&self, p: &Vector3<f64>) -> f64 {
        (0..self.len()).map(|o| self.clearance_of(o, p)).fold(f64::INFINITY, f64::min)
    }

    /// [`Self::clearance_of`] for every obstacle, in order.
    pub fn clearance_per_obstacle(&self, p: &Vector3<f64>) -> Vec<f64> {
        (0..self.len()).map(|o| self.clearance_of(o, p)).collect()
    }

    /// The point of the obstacle's surface nearest to `p` (see [`Self::nearest`] for points inside).
    pub fn closest_point(&self, obstacle: usize, p: &Vector3<f64>) -> Vector3<f64> {
        self.nearest(obstacle, p).point
    }

    /// Does the closed segment a-b touch an obstacle? (Line-of-sight screening between two UAVs.)
    pub fn segment_blocked(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        self.segment_blocked_by(a, b).is_some()
    }

    /// The first obstacle (by index) that the closed segment a-b touches, if any.
    pub fn segment_blocked_by(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Option<usize> {
        let dir = b - a;
        if dir.norm() < 1e-12 {
            return (0..self.len()).find(|&o| self.clearance_of(o, a) <= 0.0);
        }
        // Solid ray cast: a ray starting inside hits at time 0. Time 1 is the point b.
        let ray = Ray::new(to_parry(a), to_parry(&dir));
        (0..self.len()).find(|&o| {
            let (pose, shape) = self.shape(o);
            shape.cast_ray(pose, &ray, 1.0, true).is_some()
        })
    }

    /// max of dot(x, axis) over the points x of the obstacle (`axis` need not be a unit vector; the
    /// result scales with it). A UAV q has passed the obstacle along `axis` once dot(q, axis) exceeds it.
    pub fn farthest_extent_along(&self, obstacle: usize, axis: &Vector3<f64>) -> f64 {
        self.parts(obstacle).iter().map(|p| p.extent_along(axis)).fold(f64::NEG_INFINITY, f64::max)
    }
}
