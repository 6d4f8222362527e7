//! Physics of the obstacle module: geometry queries against closed forms, Gauss's law, the far field,
//! harmonicity and the absence of minima of the flux field, and Khatib's field against its formula.
//!
//! `cargo test -p teleswarm-agents --test obstacles -- --nocapture magnitudes` prints the field
//! magnitudes used to tune k_obs.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::f64::consts::PI;
use teleswarm_agents::obstacles::{AvoidanceField, FluxField, ObstacleWorld, PotentialField};
use teleswarm_config::{self as cfg, FieldKind, ObstacleSpec, Obstacles, ShapeSpec};

type V = Vector3<f64>;

fn cuboid(c: [f64; 3], h: [f64; 3]) -> ShapeSpec {
    ShapeSpec::Cuboid { center_m: c, half_extents_m: h }
}

fn cylinder(c: [f64; 3], r: f64, hh: f64) -> ShapeSpec {
    ShapeSpec::Cylinder { center_m: c, radius_m: r, half_height_m: hh }
}

fn ball(c: [f64; 3], r: f64) -> ShapeSpec {
    ShapeSpec::Ball { center_m: c, radius_m: r }
}

fn obstacle(name: &str, flux: f64, parts: Vec<ShapeSpec>) -> ObstacleSpec {
    ObstacleSpec { name: name.into(), flux, parts }
}

/// A wall 0.4 m thick (x), 8 m long (y), 6 m tall (z), centred at the origin; its face centre is (0.2, 0, 0).
fn wall(flux: f64) -> ObstacleSpec {
    obstacle("wall", flux, vec![cuboid([0.0, 0.0, 0.0], [0.2, 4.0, 3.0])])
}

/// A column of radius 0.8 m standing from z = 0 to z = 8 m at (x, y).
fn column(x: f64, y: f64, flux: f64) -> ObstacleSpec {
    obstacle("column", flux, vec![cylinder([x, y, 4.0], 0.8, 4.0)])
}

/// An L-shaped corner of two 0.4 m walls, 6 m tall, overlapping in the column |x - x0|, |y - y0| <= 0.2;
/// its arms run 4 m along +x and +y.
fn corner_at(x0: f64, y0: f64, flux: f64) -> ObstacleSpec {
    obstacle(
        "corner",
        flux,
        vec![cuboid([x0, y0 + 1.9, 3.0], [0.2, 2.1, 3.0]), cuboid([x0 + 1.9, y0, 3.0], [2.1, 0.2, 3.0])],
    )
}

fn corner(flux: f64) -> ObstacleSpec {
    corner_at(0.0, 0.0, flux)
}

fn world(specs: Vec<ObstacleSpec>) -> ObstacleWorld {
    ObstacleWorld::from_specs(&specs).expect("valid obstacles")
}

fn flux(w: &ObstacleWorld, spacing: f64, softening: f64) -> FluxField {
    let p =
        cfg::FluxField { k_obs: 60.0, charge_spacing_m: spacing, softening_m: softening, far_field_tolerance_n: None };
    FluxField::new(w, &p).expect("valid field")
}

fn default_flux(w: &ObstacleWorld) -> FluxField {
    FluxField::new(w, &cfg::FluxField::default()).expect("valid field")
}

fn default_potential(w: &ObstacleWorld) -> PotentialField {
    PotentialField::new(w, &cfg::PotentialField::default()).expect("valid field")
}

/// A small deterministic generator (xorshift64*), so the tests need no rand dependency.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    fn point(&mut self, lo: [f64; 3], hi: [f64; 3]) -> V {
        V::new(self.range(lo[0], hi[0]), self.range(lo[1], hi[1]), self.range(lo[2], hi[2]))
    }
}

/// Integral of g(f . n) over the sphere (centre, radius): midpoint rule in cos(theta) and phi.
fn sphere_integral(f: impl Fn(&V) -> V, g: impl Fn(f64) -> f64, centre: V, radius: f64, n: usize) -> f64 {
    let (nu, nphi) = (n, 2 * n);
    let (du, dphi) = (2.0 / nu as f64, 2.0 * PI / nphi as f64);
    let mut total = 0.0;
    for i in 0..nu {
        let u = -1.0 + (i as f64 + 0.5) * du;
        let s = (1.0 - u * u).sqrt();
        for j in 0..nphi {
            let phi = (j as f64 + 0.5) * dphi;
            let normal = V::new(s * phi.cos(), s * phi.sin(), u);
            total += g(f(&(centre + normal * radius)).dot(&normal));
        }
    }
    total * radius * radius * du * dphi
}

/// Outward flux of `f` through the sphere (centre, radius).
fn sphere_flux(f: impl Fn(&V) -> V, centre: V, radius: f64, n: usize) -> f64 {
    sphere_integral(f, |x| x, centre, radius, n)
}

/// Jacobian d f_i / d q_j by central differences.
fn fd_jacobian(f: impl Fn(&V) -> V, q: &V, h: f64) -> Matrix3<f64> {
    let mut j = Matrix3::zeros();
    for k in 0..3 {
        let mut e = V::zeros();
        e[k] = h;
        j.set_column(k, &((f(&(q + e)) - f(&(q - e))) / (2.0 * h)));
    }
    j
}

fn fd_gradient(u: impl Fn(&V) -> f64, q: &V, h: f64) -> V {
    let mut g = V::zeros();
    for k in 0..3 {
        let mut e = V::zeros();
        e[k] = h;
        g[k] = (u(&(q + e)) - u(&(q - e))) / (2.0 * h);
    }
    g
}

// ---------------------------------------------------------------------------------------------------
// Geometry

fn cuboid_sdf(p: &V, c: &V, h: &V) -> f64 {
    let d = (p - c).abs() - h;
    let outside = d.map(|x| x.max(0.0)).norm();
    outside + d.max().min(0.0)
}

fn vertical_cylinder_sdf(p: &V, c: &V, r: f64, hh: f64) -> f64 {
    let dr = (p - c).xy().norm() - r;
    let dz = (p.z - c.z).abs() - hh;
    nalgebra::Vector2::new(dr.max(0.0), dz.max(0.0)).norm() + dr.max(dz).min(0.0)
}

#[test]
fn clearance_matches_closed_forms_for_ball_cuboid_and_cylinder() {
    let bc = V::new(1.0, -2.0, 3.0);
    let cc = V::new(-1.0, 0.5, 2.0);
    let ch = V::new(0.5, 1.5, 2.0);
    let yc = V::new(4.0, 4.0, 3.0);
    let w = world(vec![
        obstacle("ball", 1.0, vec![ball([1.0, -2.0, 3.0], 0.7)]),
        obstacle("box", 1.0, vec![cuboid([-1.0, 0.5, 2.0], [0.5, 1.5, 2.0])]),
        obstacle("cyl", 1.0, vec![cylinder([4.0, 4.0, 3.0], 0.8, 3.0)]),
    ]);
    assert_eq!(w.names().collect::<Vec<_>>(), ["ball", "box", "cyl"]);
    let mut rng = Rng(7);
    let (mut inside, mut outside) = ([0; 3], [0; 3]);
    for i in 0..3000 {
        // A third of the points around each shape, so that the inside is probed too.
        let (around, reach) = [(bc, [1.2; 3]), (cc, [1.5, 2.5, 3.0]), (yc, [1.5, 1.5, 4.0])][i % 3];
        let p = around + rng.point(reach.map(|r| -r), reach);
        let exact = [(p - bc).norm() - 0.7, cuboid_sdf(&p, &cc, &ch), vertical_cylinder_sdf(&p, &yc, 0.8, 3.0)];
        let got = w.clearance_per_obstacle(&p);
        for o in 0..3 {
            assert!(
                (got[o] - exact[o]).abs() < 1e-9,
                "{}: at {p:?} clearance {} vs exact {}",
                w.name(o),
                got[o],
                exact[o]
            );
            if exact[o] < 0.0 {
                inside[o] += 1
            } else {
                outside[o] += 1
            }
            // The closest point lies on the surface, at the clearance's distance.
            let c = w.closest_point(o, &p);
            assert!(w.clearance_of(o, &c).abs() < 1e-9);
            assert!(((p - c).norm() - got[o].abs()).abs() < 1e-9);
        }
        let min = exact.iter().copied().fold(f64::INFINITY, f64::min);
        assert!((w.clearance(&p) - min).abs() < 1e-9);
    }
    // The sampling really did probe the inside (negative clearance) and the outside of every shape.
    assert!(inside.iter().all(|&n| n > 50) && outside.iter().all(|&n| n > 50), "{inside:?} {outside:?}");
    // A vertical cylinder is vertical: 3 m above its centre is its top cap, 3 m to the side is 2.2 m away.
    assert!((w.clearance_of(2, &(yc + V::new(0.0, 0.0, 3.5))) - 0.5).abs() < 1e-12);
    assert!((w.clearance_of(2, &(yc + V::new(0.0, 3.0, 0.0))) - 2.2).abs() < 1e-12);
}

#[test]
fn compound_clearance_is_the_min_over_its_parts() {
    let l = world(vec![corner(1.0)]);
    let spec = corner(1.0);
    let separate =
        world(spec.parts.iter().enumerate().map(|(i, p)| obstacle(&format!("p{i}"), 1.0, vec![p.clone()])).collect());
    let mut rng = Rng(11);
    for _ in 0..2000 {
        let p = rng.point([-2.0, -2.0, -1.0], [5.0, 5.0, 7.0]);
        let parts = separate.clearance_per_obstacle(&p);
        assert_eq!(l.clearance_of(0, &p), parts[0].min(parts[1]));
    }
    // In the re-entrant corner, 1 m from both inner faces, the distance is 1 m to either.
    assert!((l.clearance(&V::new(1.2, 1.2, 3.0)) - 1.0).abs() < 1e-12);
}

#[test]
fn segment_blocked_through_a_wall_and_not_beside_it() {
    let w = world(vec![wall(1.0), column(6.0, 0.0, 1.0)]);
    let b = |a: [f64; 3], c: [f64; 3]| w.segment_blocked(&V::from(a), &V::from(c));
    assert!(b([-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]), "straight through the wall");
    assert!(b([-3.0, 3.9, 2.9], [3.0, 3.9, 2.9]), "through the wall near its corner");
    assert!(!b([-3.0, 4.1, 0.0], [3.0, 4.1, 0.0]), "beside the wall's end");
    assert!(!b([-3.0, 0.0, 3.1], [3.0, 0.0, 3.1]), "over the wall's top");
    assert!(!b([-3.0, 0.0, 0.0], [-0.25, 0.0, 0.0]), "stops 5 cm short of the face");
    assert!(!b([-1.0, -6.0, 1.0], [-1.0, 6.0, 1.0]), "parallel to the face, 0.8 m off it");
    assert_eq!(w.segment_blocked_by(&V::new(3.0, 0.75, 4.0), &V::new(9.0, 0.75, 4.0)), Some(1), "column, 0.05 m in");
    assert!(!b([3.0, 0.85, 4.0], [9.0, 0.85, 4.0]), "past the column, 0.05 m out");
    assert!(b([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]), "a point inside the wall");
}

#[test]
fn farthest_extent_along_axes() {
    let w = world(vec![wall(1.0), column(6.0, 0.0, 1.0), corner(1.0)]);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    assert_eq!(w.farthest_extent_along(0, &V::x()), 0.2);
    assert!((w.farthest_extent_along(0, &V::new(s, s, 0.0)) - 4.2 * s).abs() < 1e-12);
    assert_eq!(w.farthest_extent_along(1, &V::x()), 6.8);
    assert_eq!(w.farthest_extent_along(1, &V::z()), 8.0);
    assert!((w.farthest_extent_along(1, &V::new(s, 0.0, s)) - (6.0 * s + 0.8 * s + 8.0 * s)).abs() < 1e-12);
    assert_eq!(w.farthest_extent_along(2, &V::x()), 4.0);
    assert!((w.farthest_extent_along(2, &-V::y()) - 0.2).abs() < 1e-12);
}

#[test]
fn invalid_geometry_and_parameters_are_errors_not_panics() {
    assert!(ObstacleWorld::from_specs(&[obstacle("none", 1.0, vec![])]).is_err());
    assert!(ObstacleWorld::from_specs(&[obstacle("flat", 1.0, vec![cuboid([0.0; 3], [1.0, 0.0, 1.0])])]).is_err());
    assert!(ObstacleWorld::from_specs(&[obstacle("nan", 1.0, vec![ball([f64::NAN, 0.0, 0.0], 1.0)])]).is_err());
    let w = world(vec![wall(1.0)]);
    let p = cfg::FluxField { k_obs: 60.0, charge_spacing_m: 1e-4, softening_m: 0.25, far_field_tolerance_n: None };
    assert!(matches!(FluxField::new(&w, &p), Err(teleswarm_agents::obstacles::ObstacleError::TooManyCharges { .. })));
    let p = cfg::PotentialField { eta: 1.0, influence_m: 2.0, min_clearance_m: 3.0 };
    assert!(PotentialField::new(&w, &p).is_err());
}

// ---------------------------------------------------------------------------------------------------
// Flux field

/// A ball of radius 1 m pierced by a post of radius 0.5 m standing from its centre to z = 4 m.
fn post_on_ball(x: f64, flux: f64) -> ObstacleSpec {
    obstacle("post on ball", flux, vec![ball([x, 0.0, 0.0], 1.0), cylinder([x, 0.0, 2.0], 0.5, 2.0)])
}

#[test]
fn charges_add_up_to_the_flux_and_cover_the_outer_surface() {
    let w = world(vec![wall(1.0), column(8.0, 0.0, 2.0), corner_at(-10.0, 0.0, 1.5), post_on_ball(20.0, 0.5)]);
    let f = default_flux(&w);
    // The post leaves the ball at z = sqrt(1 - 0.5^2): the ball loses that cap, the post keeps its side
    // above it and its top.
    let z0 = 0.75f64.sqrt();
    let post = 4.0 * PI - 2.0 * PI * (1.0 - z0) + 2.0 * PI * 0.5 * (4.0 - z0) + PI * 0.25;
    let expected = [
        // Exact panel areas for primitives.
        (1.0, 107.2, 1e-9),
        (2.0, 2.0 * PI * 0.8 * 8.0 + 2.0 * PI * 0.64, 1e-9),
        // A compound's seams are resolved to a quarter panel. The corner's union has the wall's area:
        // 2 x 3.2 m^2 of L plus 16.8 m of perimeter x 6 m.
        (1.5, 107.2, 0.01),
        (0.5, post, 0.02),
    ];
    for (o, &(flux, area, tol)) in expected.iter().enumerate() {
        let total: f64 = f.charges(o).map(|(_, c)| c).sum();
        assert!((total - flux).abs() < 1e-12, "{}: charges add up to {total}", w.name(o));
        assert!(f.charges(o).all(|(x, _)| w.clearance_of(o, &x).abs() < 1e-9), "charges lie on the outer surface");
        let got = f.sampled_area(o);
        println!("{}: {} charges, area {got:.3} m^2 (exact {area:.3})", w.name(o), f.charges(o).count());
        assert!((got / area - 1.0).abs() < tol, "{}: area {got} vs {area}", w.name(o));
    }
    // No charge of a compound is buried inside another of its parts.
    for o in [2, 3] {
        let parts = w.parts(o);
        assert!(f.charges(o).all(|(x, _)| parts.iter().all(|p| p.signed_distance(&x) > -1e-9)));
    }
}

#[test]
fn gauss_law_flux_through_enclosing_spheres() {
    let specs = vec![
        wall(1.0),
        column(20.0, 0.0, 2.0),
        corner_at(0.0, -20.0, 1.5),
        obstacle("ball", 0.7, vec![ball([0.0, 20.0, 0.0], 1.0)]),
    ];
    let w = world(specs);
    let k = 60.0;
    for (label, field) in [("default", default_flux(&w)), ("fine", flux(&w, 0.15, 0.02))] {
        for o in 0..w.len() {
            let c = w.centroid(o);
            // The charge farthest from the centroid decides how far out the sphere must be.
            let reach = field.charges(o).map(|(x, _)| (x - c).norm()).fold(0.0, f64::max);
            let radius = reach + 5.0;
            let phi = sphere_flux(|q| field.force_from(o, q), c, radius, 90);
            let expected = k * w.flux(o);
            let err = (phi / expected - 1.0).abs();
            println!(
                "{label} {}: flux {phi:.5} vs k W = {expected:.5} (rel. err {err:.2e}) on r = {radius:.2} m",
                w.name(o)
            );
            // Softened charges leak about 1.5 (s/5 m)^2 = 0.4 % of their charge across the sphere by default.
            assert!(err < if label == "default" { 0.01 } else { 1e-3 }, "{label} {}: {phi} vs {expected}", w.name(o));
        }
        // A sphere around one obstacle sees its flux only, the other obstacles' fields pass through it.
        let c = w.centroid(1);
        let phi = sphere_flux(|q| field.force(q), c, 9.0, 90);
        assert!((phi / (k * 2.0) - 1.0).abs() < 0.01, "{label}: column alone {phi}");
    }
}

#[test]
fn gauss_law_no_flux_through_a_sphere_without_charge() {
    let w = world(vec![wall(1.0), corner_at(10.0, 0.0, 1.0)]);
    let k = 60.0;
    let spheres = [(V::new(3.0, 0.0, 0.0), 1.5), (V::new(-1.5, 1.0, 2.0), 1.0), (V::new(12.0, 2.0, 3.0), 1.2)];
    for (s, label) in [(0.25, "default"), (0.02, "nearly bare charges")] {
        let f = flux(&w, 0.25, s);
        for (c, r) in spheres {
            let net = sphere_flux(|q| f.force(q), c, r, 120);
            let gross = sphere_integral(|q| f.force(q), f64::abs, c, r, 120);
            // A softened charge w at distance D from the centre puts at most w s^2 R^3 / ((D-R)^2 + s^2)^(5/2)
            // of itself inside the sphere: that is all the net flux may be.
            let leak: f64 = (0..w.len())
                .flat_map(|o| f.charges(o))
                .map(|(x, q)| q * s * s * r.powi(3) / (((x - c).norm() - r).powi(2) + s * s).powf(2.5))
                .sum();
            println!(
                "{label}: sphere at {c:?} r {r}: net flux {net:.2e}, gross {gross:.3}, leak bound {:.2e}",
                k * leak
            );
            assert!(gross > 0.5, "the field does cross the sphere ({gross})");
            assert!(net.abs() < k * leak + 1e-6 * gross, "{label}: net flux {net} > {}", k * leak);
            if s < 0.1 {
                assert!(net.abs() < 1e-3 * gross, "{label}: net {net} vs gross {gross}");
            }
        }
    }
}

#[test]
fn far_field_is_a_point_charge_at_the_centre_of_charge() {
    let w = world(vec![wall(1.0), corner_at(0.0, -10.0, 1.5)]);
    let f = default_flux(&w);
    let dirs = [V::x(), V::y(), V::z(), V::new(1.0, -2.0, 0.5).normalize(), V::new(-0.3, 0.4, -1.0).normalize()];
    for o in 0..2 {
        let c = f.charge_centroid(o);
        let point = |q: &V| (q - c) * (60.0 * w.flux(o) / (4.0 * PI * (q - c).norm().powi(3)));
        for d in dirs {
            let errs: Vec<f64> = [40.0, 80.0]
                .iter()
                .map(|r| {
                    let q = c + d * *r;
                    (f.force_from(o, &q) - point(&q)).norm() / point(&q).norm()
                })
                .collect();
            assert!(errs[0] < 0.01, "{} at 40 m along {d:?}: rel. error {}", w.name(o), errs[0]);
            // The error is the quadrupole: it falls as 1/r^2 relative to the monopole.
            assert!(errs[1] < errs[0] / 3.0, "{} along {d:?}: {errs:?}", w.name(o));
        }
    }
}

#[test]
fn flux_field_is_curl_free_and_divergence_free_away_from_the_surface() {
    let w = world(vec![wall(1.0), column(6.0, 0.0, 2.0), corner_at(0.0, -7.0, 1.0)]);
    let mut rng = Rng(3);
    for (s, rule) in [(0.25, "default"), (0.02, "nearly bare charges")] {
        let f = flux(&w, 0.25, s);
        let mut tested = 0;
        let mut worst = 0.0f64;
        while tested < 60 {
            let q = rng.point([-6.0, -12.0, -4.0], [12.0, 8.0, 10.0]);
            let rho = w.clearance(&q);
            if rho < 1.5 {
                continue;
            }
            tested += 1;
            let j = fd_jacobian(|p| f.force(p), &q, 1e-3);
            let norm = j.norm();
            let curl = (j - j.transpose()).norm() / norm;
            let div = j.trace().abs() / norm;
            assert!(curl < 1e-6, "{rule}: curl/|J| = {curl} at {q:?}");
            // A softened charge's density falls as 3 s^2 / r^5: relative to |J| ~ 1/r^3 that is ~ 1.5 (s/r)^2.
            let bound = (3.0 * s * s / (rho * rho)).max(1e-5);
            assert!(div < bound, "{rule}: div/|J| = {div} > {bound} at clearance {rho}");
            worst = worst.max(div * rho * rho / (s * s));
            // The analytic Jacobian agrees with the finite differences.
            assert!((f.jacobian(&q) - j).norm() < 1e-6 * norm);
        }
        println!("{rule}: max div/|J| * (rho/s)^2 = {worst:.3}");
    }
}

#[test]
fn flux_field_has_no_local_minimum_anywhere() {
    // A harmonic (here: superharmonic, as the softened charge density is >= 0) potential has no local
    // minimum: its Hessian -J can never be positive definite, i.e. J never negative definite. Probe
    // everywhere, including inside the softening layer and inside the obstacles.
    let w = world(vec![corner(1.0), column(3.0, 3.0, 1.0)]);
    let f = default_flux(&w);
    let mut rng = Rng(5);
    let (mut near, mut min_trace) = (0, f64::INFINITY);
    for i in 0..1500 {
        let q = rng.point([-2.0, -2.0, -1.0], [6.0, 6.0, 9.0]);
        let j = f.jacobian(&q);
        if i % 100 == 0 {
            // Spot-check the analytic Jacobian against the Hessian of the potential, J = -Hess(phi).
            let hess = fd_jacobian(|p| fd_gradient(|x| f.potential(x), p, 1e-4), &q, 1e-3);
            assert!((j + hess).norm() < 1e-4 * j.norm().max(1e-3), "J vs -Hess(phi) at {q:?}");
        }
        let eig = SymmetricEigen::new(0.5 * (j + j.transpose())).eigenvalues;
        assert!(eig.max() > 0.0, "J negative definite at {q:?}: {eig:?}");
        let t = j.trace() / j.norm();
        min_trace = min_trace.min(t);
        assert!(t > -1e-9, "trace of J = {t} |J| < 0 at {q:?}");
        near += usize::from(w.clearance(&q) < 0.5);
    }
    assert!(near > 100, "the probe reached the surfaces ({near} points within 0.5 m)");
    // Mean-value property: phi at a point is at least its mean over a sphere around it (equal where the
    // ball holds no charge), so the centre can never be strictly below its whole neighbourhood.
    for _ in 0..40 {
        let c = rng.point([-1.0, -1.0, 0.0], [5.0, 5.0, 7.0]);
        let r = 0.3;
        let (n, mut mean, mut lowest) = (24usize, 0.0, f64::INFINITY);
        for i in 0..n {
            for k in 0..2 * n {
                let u = -1.0 + (i as f64 + 0.5) * 2.0 / n as f64;
                let t = (k as f64 + 0.5) * PI / n as f64;
                let s = (1.0 - u * u).sqrt();
                let phi = f.potential(&(c + V::new(s * t.cos(), s * t.sin(), u) * r));
                mean += phi / (2 * n * n) as f64;
                lowest = lowest.min(phi);
            }
        }
        let centre = f.potential(&c);
        assert!(centre >= mean - 1e-6 * centre, "phi {centre} below its spherical mean {mean} at {c:?}");
        assert!(lowest < centre, "every point around {c:?} is higher: a local minimum");
        if w.clearance(&c) > 1.5 {
            assert!((centre - mean).abs() < 2e-3 * centre, "harmonic far from charges: {centre} vs {mean}");
        }
    }
    println!("min trace(J)/|J| = {min_trace:.3e}");
}

#[test]
fn flux_force_is_minus_the_gradient_of_its_potential() {
    let w = world(vec![wall(1.0), column(6.0, 0.0, 2.0)]);
    let f = default_flux(&w);
    let mut rng = Rng(9);
    for _ in 0..50 {
        let q = rng.point([-3.0, -6.0, -4.0], [9.0, 6.0, 10.0]);
        let g = fd_gradient(|p| f.potential(p), &q, 1e-4);
        assert!((f.force(&q) + g).norm() < 1e-6 * f.force(&q).norm().max(1e-3), "at {q:?}");
    }
}

// ---------------------------------------------------------------------------------------------------
// Khatib's potential field

#[test]
fn potential_field_matches_khatib_on_a_ball() {
    let w = world(vec![obstacle("ball", 1.0, vec![ball([1.0, 2.0, 3.0], 1.0)])]);
    let p = default_potential(&w); // eta 1, rho_0 2 m, rho_min 0.1 m
    let c = V::new(1.0, 2.0, 3.0);
    let d = V::new(2.0, -1.0, 2.0) / 3.0;
    for rho in [0.15, 0.3, 0.7, 1.0, 1.5, 1.99] {
        let q = c + d * (1.0 + rho);
        let expected = (1.0 / rho - 0.5) / (rho * rho);
        let force = p.force(&q);
        assert!((force.norm() - expected).abs() < 1e-9 * expected, "rho {rho}: {} vs {expected}", force.norm());
        assert!((force.normalize() - d).norm() < 1e-9, "points away from the ball");
        let u = 0.5 * (1.0 / rho - 0.5f64).powi(2);
        assert!((p.potential(&q) - u).abs() < 1e-12 * u.max(1.0));
        // F = -grad U.
        assert!((fd_gradient(|x| p.potential(x), &q, 1e-6) + force).norm() < 1e-5 * expected);
    }
    // Exactly zero at and beyond rho_0.
    for rho in [2.0, 2.0001, 3.0, 50.0] {
        assert_eq!(p.force(&(c + d * (1.0 + rho))), V::zeros());
        assert_eq!(p.potential(&(c + d * (1.0 + rho))), 0.0);
    }
    // The cap: below rho_min, and inside, the force keeps its value at rho_min and still points out.
    let cap = (1.0 / 0.1 - 0.5) / 0.01;
    assert!((p.max_magnitude() - cap).abs() < 1e-9);
    for rho in [0.1, 0.05, 0.0 + 1e-9, -0.3, -0.9] {
        let f = p.force(&(c + d * (1.0 + rho)));
        assert!((f.norm() - cap).abs() < 1e-9 * cap && (f.normalize() - d).norm() < 1e-9, "rho {rho}: {f:?}");
    }
}

#[test]
fn potential_field_points_away_from_extended_obstacles() {
    let w = world(vec![corner(1.0), column(5.0, 5.0, 1.0)]);
    let p = default_potential(&w);
    let mut rng = Rng(13);
    let (mut inside_range, mut outside_range) = (0, 0);
    for _ in 0..3000 {
        let q = rng.point([-3.0, -3.0, -2.0], [8.0, 8.0, 10.0]);
        let rho = w.clearance_per_obstacle(&q);
        let f = p.force(&q);
        if rho.iter().all(|&r| r >= 2.0) {
            assert_eq!(f, V::zeros(), "beyond rho_0 at {q:?}");
            outside_range += 1;
        } else if rho.iter().filter(|&&r| r < 2.0).count() == 1 && rho.iter().all(|&r| r > 0.0) {
            let o = rho.iter().position(|&r| r < 2.0).unwrap_or_default();
            let away = (q - w.closest_point(o, &q)).normalize();
            assert!((f.normalize() - away).norm() < 1e-9, "at {q:?}: {f:?} not along {away:?}");
            assert!((f.norm() - p.magnitude_at(rho[o])).abs() < 1e-9 * f.norm());
            inside_range += 1;
        }
    }
    assert!(inside_range > 200 && outside_range > 200, "{inside_range} {outside_range}");
}

#[test]
fn avoidance_field_follows_the_configured_kind() {
    let mut c = Obstacles { list: vec![column(0.0, 0.0, 1.0)], ..Obstacles::default() };
    let q = V::new(2.0, 0.0, 4.0);
    let flux = AvoidanceField::from_config(&c).expect("flux");
    assert_eq!(flux.kind(), FieldKind::Flux);
    c.field = FieldKind::Potential;
    let pot = AvoidanceField::from_config(&c).expect("potential");
    assert_eq!(pot.kind(), FieldKind::Potential);
    let rho: f64 = 1.2;
    assert!((pot.force(&q).x - (1.0 / rho - 0.5) / (rho * rho)).abs() < 1e-12);
    assert!(flux.force(&q).x > 0.0 && flux.force(&q).yz().norm() < 1e-9 * flux.force(&q).x);
    assert!(flux.potential(&q) > flux.potential(&(q * 2.0)) && pot.potential(&q) > 0.0);
}

// ---------------------------------------------------------------------------------------------------
// Magnitudes with the default parameters, to tune k_obs and eta.

#[test]
fn magnitudes_near_a_wall_and_a_column() {
    let walls = world(vec![wall(1.0)]);
    let columns = world(vec![column(0.0, 0.0, 1.0)]);
    let k = cfg::FluxField::default().k_obs;
    for (name, w, origin, area) in [
        ("wall 8 x 6 x 0.4 m, from the face centre", &walls, V::new(0.2, 0.0, 0.0), 107.2),
        ("column r 0.8 m, h 8 m, from the side at mid-height", &columns, V::new(0.8, 0.0, 4.0), 2.0 * PI * 0.8 * 8.8),
    ] {
        let f = default_flux(w);
        // A converged reference for the uniformly charged surface: fine panels, little softening.
        let reference = flux(w, 0.04, 0.04);
        let p = default_potential(w);
        println!("{name}: {} charges, k_obs sigma = {:.4} N (sigma = W / {area:.1} m^2)", f.charge_count(), k / area);
        println!("  d (m)   flux (N)   continuous surface (N)   point charge W at centroid (N)   Khatib (N)");
        for d in [0.0, 0.25, 0.5, 1.0, 2.0, 5.0] {
            let q = origin + V::x() * d;
            let (a, b) = (f.force(&q), reference.force(&q));
            let r = (q - w.centroid(0)).norm();
            let pc = k / (4.0 * PI * r * r);
            let kh = p.force(&q).norm();
            println!(
                "  {d:5.2}   {:8.4}   {:8.4}                 {pc:8.4}                         {kh:8.4}",
                a.norm(),
                b.norm()
            );
            // By symmetry the field is normal to the face (along x).
            assert!(a.yz().norm() < 1e-9 * a.norm() && a.x > 0.0);
            // Beyond a few spacings the panels blur into a continuous surface; what remains is the softening,
            // which weakens a plate's field by 1 - d / sqrt(d^2 + s^2) ~ s^2 / (2 d^2).
            if d >= 1.0 {
                let tol = 0.25f64.powi(2) / (d * d) + 0.005;
                assert!((a.norm() / b.norm() - 1.0).abs() < tol, "d {d}: {} vs {}", a.norm(), b.norm());
            }
        }
        let (mut best, mut at) = (0.0, 0.0);
        for i in 0..=600 {
            let d = -0.4 + i as f64 * 0.01;
            let m = f.force(&(origin + V::x() * d)).norm();
            if m > best {
                (best, at) = (m, d);
            }
        }
        println!("  max {best:.4} N at d = {at:.2} m; Khatib caps at {:.1} N (rho <= 0.1 m)", p.max_magnitude());
        // The barrier a UAV must climb to reach the surface: finite, as the field is.
        println!(
            "  potential at the surface {:.4} J, 2 m out {:.4} J",
            f.potential(&origin),
            f.potential(&(origin + V::x() * 2.0))
        );
        // Softened, the field is finite and of the order of k sigma: it does not grow towards the surface.
        assert!(best.is_finite() && best < 1.5 * k / area && best > 0.5 * k / area, "max {best}");
    }
}
