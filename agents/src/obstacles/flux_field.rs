//! The flux-conserved obstacle field (eqs 46-47, as corrected in ERRATA).
//!
//! A point charge W at x pushes a UAV at q with `f = k_obs W (q - x) / (4 pi |q - x|^3)`, whose flux
//! through any closed surface around x is k_obs W (Gauss's law). An extended obstacle carries its flux
//! W_o as a charge spread uniformly over its surface, sampled as panels of about `charge_spacing_m`;
//! each panel is a Plummer-softened point charge, so the field stays finite at and inside the surface:
//!
//! `f(q) = k_obs / (4 pi) * sum_j w_j (q - x_j) / (|q - x_j|^2 + s^2)^(3/2)`,  `sum_j w_j = W_o`.
//!
//! A softened charge is a smooth, everywhere non-negative charge density
//! `3 s^2 w / (4 pi (r^2 + s^2)^(5/2))`, so the trace of the force's Jacobian (k_obs times that
//! density) is >= 0 everywhere: the potential has no local minimum anywhere, even inside the
//! softening layer. Far from the surface (r >> s) the density vanishes and the field is harmonic.
//! The price: Gauss's law holds up to the charge that leaks out of a closed surface closer than a few
//! s to the charges (about 1.5 (s/r)^2 of it, r the distance of the charges to the surface).
//!
//! Surface sampling: cuboid faces on a regular grid, the cylinder's side on an (angle, height) grid
//! and its caps in rings, balls on a Fibonacci lattice; every panel carries its own area. For a
//! compound, each panel is judged on a 4 x 4 grid of sub-points: a sub-point covered by another part
//! is dropped, and where two parts have coincident coplanar faces only the lower-numbered part keeps
//! them; a panel keeps the fraction of its area that survives, placed at its surviving sub-points'
//! centre. The kept area is then rescaled so the obstacle's charges add up to W_o exactly. Seams are
//! thus resolved to a quarter of the panel size, not exactly.

use crate::obstacles::ObstacleError;
use crate::obstacles::charge_sum::ChargeColumns;
use crate::obstacles::far_field::FarField;
pub use crate::obstacles::far_field::Terms;
use crate::obstacles::world::{ObstacleWorld, Part};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;
use std::ops::Range;
use teleswarm_config::ShapeSpec;

/// The most surface charges a world may need (about 64 MB of charges).
pub const MAX_CHARGES: usize = 2_000_000;

/// Offset along the normal used to tell a compound's outer surface from its inner seams.
const SEAM_PROBE_M: f64 = 1e-6;

/// The flux-conserved field of a set of obstacles, with its surface charges precomputed.
#[derive(Clone, Debug)]
pub struct FluxField {
    /// x, y, z (m) and charge w (units of flux) of every surface charge, obstacle after obstacle.
    charges: ChargeColumns,
    /// The charges of each obstacle.
    ranges: Vec<Range<usize>>,
    /// Sampled surface area of each obstacle after dropping a compound's inner seams (m^2).
    areas: Vec<f64>,
    k_obs: f64,
    /// k_obs / (4 pi).
    scale: f64,
    softening_m: f64,
    softening_sq: f64,
    /// The tree that [`FluxField::force`] sums with when `far_field_tolerance_n` is set.
    far: Option<FarField>,
}

/// One surface panel before it becomes a charge.
struct Panel {
    x: Vector3<f64>,
    normal: Vector3<f64>,
    area: f64,
    /// Half-size vectors spanning the panel in its tangent plane (for a curved panel, approximately).
    half: [Vector3<f64>; 2],
}

impl FluxField {
    /// Samples the surface of every obstacle of `world`. `softening_m` may be 0 (bare point charges).
    pub fn new(world: &ObstacleWorld, params: &teleswarm_config::FluxField) -> Result<Self, ObstacleError> {
        let check = |what: &'static str, v: f64, ok: bool| {
            if v.is_finite() && ok { Ok(()) } else { Err(ObstacleError::BadParameter { what, value: v }) }
        };
        check("flux_field.k_obs", params.k_obs, true)?;
        check("flux_field.charge_spacing_m", params.charge_spacing_m, params.charge_spacing_m > 0.0)?;
        check("flux_field.softening_m", params.softening_m, params.softening_m >= 0.0)?;
        if let Some(t) = params.far_field_tolerance_n {
            check("flux_field.far_field_tolerance_n", t, t > 0.0)?;
        }
        let h = params.charge_spacing_m;

        // Count first, so an absurd spacing fails before it allocates.
        let needed: usize = (0..world.len()).flat_map(|o| world.parts(o)).map(|p| panel_count(p.spec(), h)).sum();
        if needed > MAX_CHARGES {
            return Err(ObstacleError::TooManyCharges { needed });
        }

        let mut charges = ChargeColumns::with_capacity(needed);
        let mut ranges = Vec::with_capacity(world.len());
        let mut areas = Vec::with_capacity(world.len());
        for o in 0..world.len() {
            let parts = world.parts(o);
            let mut kept: Vec<Panel> = Vec::new();
            for (i, part) in parts.iter().enumerate() {
                let mut panels = Vec::with_capacity(panel_count(part.spec(), h));
                sample_part(part.spec(), h, &mut panels);
                if parts.len() == 1 {
                    kept.extend(panels);
                } else {
                    kept.extend(panels.into_iter().filter_map(|p| trim(parts, i, p)));
                }
            }
            let area: f64 = kept.iter().map(|p| p.area).sum();
            if kept.is_empty() || area <= 0.0 {
                return Err(ObstacleError::BadGeometry {
                    obstacle: world.name(o).to_string(),
                    part: 0,
                    what: "outer surface area",
                    value: area,
                });
            }
            let w_per_area = world.flux(o) / area;
            let start = charges.len();
            for p in &kept {
                charges.push([p.x.x, p.x.y, p.x.z], p.area * w_per_area);
            }
            ranges.push(start..charges.len());
            areas.push(area);
        }
        let s = params.softening_m;
        let scale = params.k_obs / (4.0 * PI);
        let far = params.far_field_tolerance_n.map(|t| FarField::new(&charges, scale, t));
        Ok(FluxField { far, charges, ranges, areas, k_obs: params.k_obs, scale, softening_m: s, softening_sq: s * s })
    }

    pub fn k_obs(&self) -> f64 {
        self.k_obs
    }

    pub fn softening_m(&self) -> f64 {
        self.softening_m
    }

    /// The number of surface charges of all obstacles.
    pub fn charge_count(&self) -> usize {
        self.charges.len()
    }

    /// The surface charges of one obstacle: position (m) and charge (units of flux; they add up to W_o).
    pub fn charges(&self, obstacle: usize) -> impl Iterator<Item = (Vector3<f64>, f64)> + '_ {
        self.ranges[obstacle].clone().map(|j| self.charges.get(j)).map(|(x, w)| (Vector3::from(x), w))
    }

    /// The centre of charge of one obstacle: about this point the field has no dipole term.
    pub fn charge_centroid(&self, obstacle: usize) -> Vector3<f64> {
        let (m, w) = self.charges(obstacle).fold((Vector3::zeros(), 0.0), |(m, w), (x, c)| (m + x * c, w + c));
        m / w
    }

    /// The outer surface area the charges of one obstacle cover (m^2); the charge density is W_o over it.
    pub fn sampled_area(&self, obstacle: usize) -> f64 {
        self.areas[obstacle]
    }

    /// The force on a UAV at `q` (N), the sum over all obstacles: exact, or within
    /// `far_field_tolerance_n` of it when that is set.
    pub fn force(&self, q: &Vector3<f64>) -> Vector3<f64> {
        match &self.far {
            Some(far) => Vector3::from(far.force_sum([q.x, q.y, q.z], self.softening_sq)) * self.scale,
            None => self.force_of(0..self.charges.len(), q),
        }
    }

    /// The force at `q` summed charge by charge, whatever `far_field_tolerance_n` says.
    pub fn exact_force(&self, q: &Vector3<f64>) -> Vector3<f64> {
        self.force_of(0..self.charges.len(), q)
    }

    /// What [`FluxField::force`] adds up at `q` with the far field (`None` when the sum is exact):
    /// to see that the tree is used and what it saves.
    pub fn far_field_terms(&self, q: &Vector3<f64>) -> Option<Terms> {
        self.far.as_ref().map(|far| far.force_sum_counted([q.x, q.y, q.z], self.softening_sq).1)
    }

    /// The force on a UAV at `q` due to one obstacle.
    pub fn force_from(&self, obstacle: usize, q: &Vector3<f64>) -> Vector3<f64> {
        self.force_of(self.ranges[obstacle].clone(), q)
    }

    fn force_of(&self, charges: Range<usize>, q: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from(self.charges.force_sum(charges, [q.x, q.y, q.z], self.softening_sq)) * self.scale
    }

    /// The potential phi (J), `k_obs / (4 pi) * sum_j w_j / sqrt(|q - x_j|^2 + s^2)`, with force = -grad phi.
    pub fn potential(&self, q: &Vector3<f64>) -> f64 {
        let mut phi = 0.0;
        for j in 0..self.charges.len() {
            let (c, w) = self.charges.get(j);
            let (dx, dy, dz) = (q.x - c[0], q.y - c[1], q.z - c[2]);
            phi += w / (dx * dx + dy * dy + dz * dz + self.softening_sq).sqrt();
        }
        phi * self.scale
    }

    /// d force / d q at `q` (N/m): symmetric (the field is curl-free) with trace k_obs times the softened
    /// charge density, >= 0 everywhere and ~0 far from the surfaces.
    pub fn jacobian(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let mut j = Matrix3::zeros();
        for k in 0..self.charges.len() {
            let (c, w) = self.charges.get(k);
            let d = Vector3::new(q.x - c[0], q.y - c[1], q.z - c[2]);
            let r2 = d.norm_squared() + self.softening_sq;
            let inv3 = w / (r2 * r2.sqrt());
            j += Matrix3::identity() * inv3 - d * d.transpose() * (3.0 * inv3 / r2);
        }
        j * self.scale
    }
}

/// A point x of part `i`'s surface (outward normal n) belongs to the compound's outer surface if just
/// outside it no other part is found, and no lower-numbered part has a coplanar face there (which owns it).
fn on_outer_surface(parts: &[Part], i: usize, x: &Vector3<f64>, normal: &Vector3<f64>) -> bool {
    let above = x + normal * SEAM_PROBE_M;
    let below = x - normal * SEAM_PROBE_M;
    parts.iter().enumerate().all(|(j, other)| {
        j == i || (other.signed_distance(&above) >= 0.0 && (j > i || other.signed_distance(&below) >= 0.0))
    })
}

/// Keeps the part of a panel of part `i` that lies on the compound's outer surface, judged on a 4 x 4 grid
/// of sub-points: a panel cut by a seam keeps its outer fraction of area, centred on its outer sub-points.
fn trim(parts: &[Part], i: usize, p: Panel) -> Option<Panel> {
    const OFFSETS: [f64; 4] = [-0.75, -0.25, 0.25, 0.75];
    let mut kept = 0usize;
    let mut sum = Vector3::zeros();
    for a in OFFSETS {
        for b in OFFSETS {
            // Back onto the part's surface, for curved panels.
            let x = parts[i].project(&(p.x + p.half[0] * a + p.half[1] * b)).1;
            if on_outer_surface(parts, i, &x, &p.normal) {
                kept += 1;
                sum += x;
            }
        }
    }
    match kept {
        0 => None,
        16 => Some(p),
        k => {
            let x = parts[i].project(&(sum / k as f64)).1;
            Some(Panel { x, area: p.area * k as f64 / 16.0, ..p })
        }
    }
}

/// Two half-size vectors spanning a square of `area` in the plane normal to `normal`.
fn square_in_plane(normal: &Vector3<f64>, area: f64) -> [Vector3<f64>; 2] {
    let helper = if normal.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = normal.cross(&helper).normalize();
    let v = normal.cross(&u);
    let h = 0.5 * area.sqrt();
    [u * h, v * h]
}

fn cells(length: f64, h: f64) -> usize {
    // Guard the float -> integer cast: absurd sizes saturate and are caught by MAX_CHARGES.
    (length / h).ceil().clamp(1.0, 1e12) as usize
}

fn cap_rings(radius: f64, h: f64) -> impl Iterator<Item = (f64, f64, usize)> {
    let n = cells(radius, h);
    let dr = radius / n as f64;
    (0..n).map(move |k| {
        let (r0, r1) = (k as f64 * dr, (k + 1) as f64 * dr);
        // Each panel sits at the area centroid radius of its ring.
        let rc = 2.0 / 3.0 * (r1.powi(3) - r0.powi(3)) / (r1 * r1 - r0 * r0);
        (r0, r1, cells(2.0 * PI * rc, h))
    })
}

fn panel_count(spec: &ShapeSpec, h: f64) -> usize {
    match *spec {
        ShapeSpec::Cuboid { half_extents_m: [a, b, c], .. } => {
            let (na, nb, nc) = (cells(2.0 * a, h), cells(2.0 * b, h), cells(2.0 * c, h));
            let faces =
                na.saturating_mul(nb).saturating_add(nb.saturating_mul(nc)).saturating_add(na.saturating_mul(nc));
            faces.saturating_mul(2)
        }
        ShapeSpec::Cylinder { radius_m, half_height_m, .. } => {
            let side = cells(2.0 * PI * radius_m, h).max(3).saturating_mul(cells(2.0 * half_height_m, h));
            let caps: usize = cap_rings(radius_m, h).map(|(_, _, n)| n).sum();
            side.saturating_add(2 * caps)
        }
        ShapeSpec::Ball { radius_m, .. } => cells(4.0 * PI * radius_m * radius_m, h * h).max(20),
    }
}

/// Appends the surface panels of one primitive: centres, outward normals and areas.
fn sample_part(spec: &ShapeSpec, h: f64, out: &mut Vec<Panel>) {
    match *spec {
        ShapeSpec::Cuboid { center_m, half_extents_m } => {
            let c = Vector3::from(center_m);
            let half = Vector3::from(half_extents_m);
            for axis in 0..3 {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let (nu, nv) = (cells(2.0 * half[u], h), cells(2.0 * half[v], h));
                let (du, dv) = (2.0 * half[u] / nu as f64, 2.0 * half[v] / nv as f64);
                for sign in [1.0, -1.0] {
                    let mut normal = Vector3::zeros();
                    normal[axis] = sign;
                    let (mut eu, mut ev) = (Vector3::zeros(), Vector3::zeros());
                    eu[u] = 0.5 * du;
                    ev[v] = 0.5 * dv;
                    for iu in 0..nu {
                        for iv in 0..nv {
                            let mut x = c;
                            x[axis] += sign * half[axis];
                            x[u] += -half[u] + (iu as f64 + 0.5) * du;
                            x[v] += -half[v] + (iv as f64 + 0.5) * dv;
                            out.push(Panel { x, normal, area: du * dv, half: [eu, ev] });
                        }
                    }
                }
            }
        }
        ShapeSpec::Cylinder { center_m, radius_m: r, half_height_m: hh } => {
            let c = Vector3::from(center_m);
            let (nt, nz) = (cells(2.0 * PI * r, h).max(3), cells(2.0 * hh, h));
            let (dt, dz) = (2.0 * PI / nt as f64, 2.0 * hh / nz as f64);
            for it in 0..nt {
                let t = (it as f64 + 0.5) * dt;
                let normal = Vector3::new(t.cos(), t.sin(), 0.0);
                let half = [Vector3::new(-t.sin(), t.cos(), 0.0) * (0.5 * r * dt), Vector3::z() * (0.5 * dz)];
                for iz in 0..nz {
                    let z = -hh + (iz as f64 + 0.5) * dz;
                    out.push(Panel { x: c + normal * r + Vector3::z() * z, normal, area: r * dt * dz, half });
                }
            }
            for (k, (r0, r1, n)) in cap_rings(r, h).enumerate() {
                let ring_area = PI * (r1 * r1 - r0 * r0);
                let rc = if n == 1 { 0.0 } else { 2.0 / 3.0 * (r1.powi(3) - r0.powi(3)) / (r1 * r1 - r0 * r0) };
                // Stagger alternate rings so the panels do not line up radially.
                let offset = if k % 2 == 0 { 0.5 } else { 0.0 };
                let area = ring_area / n as f64;
                for i in 0..n {
                    let t = (i as f64 + offset) * 2.0 * PI / n as f64;
                    let (radial, tangential) =
                        (Vector3::new(t.cos(), t.sin(), 0.0), Vector3::new(-t.sin(), t.cos(), 0.0));
                    let half = if n == 1 {
                        square_in_plane(&Vector3::z(), area)
                    } else {
                        [radial * (0.5 * (r1 - r0)), tangential * (0.5 * area / (r1 - r0))]
                    };
                    for sign in [1.0, -1.0] {
                        let x = c + radial * rc + Vector3::z() * (sign * hh);
                        out.push(Panel { x, normal: Vector3::z() * sign, area, half });
                    }
                }
            }
        }
        ShapeSpec::Ball { center_m, radius_m: r } => {
            let c = Vector3::from(center_m);
            let n = cells(4.0 * PI * r * r, h * h).max(20);
            let golden = PI * (3.0 - 5f64.sqrt());
            for k in 0..n {
                let z = 1.0 - (2 * k + 1) as f64 / n as f64;
                let rho = (1.0 - z * z).max(0.0).sqrt();
                let t = golden * k as f64;
                let normal = Vector3::new(rho * t.cos(), rho * t.sin(), z);
                let area = 4.0 * PI * r * r / n as f64;
                out.push(Panel { x: c + normal * r, normal, area, half: square_in_plane(&normal, area) });
            }
        }
    }
}
