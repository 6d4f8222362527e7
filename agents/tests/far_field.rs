//! The flux field's opt-in far field (agents/src/obstacles/far_field.rs) against the exact sum:
//! its force stays within `far_field_tolerance_n` of the exact one wherever the UAV is, and it
//! really does take distant cells whole (so the bound is tested where it is used).

use nalgebra::Vector3;
use proptest::prelude::*;
use teleswarm_agents::obstacles::{FluxField, ObstacleWorld};
use teleswarm_config::{self as cfg, ObstacleSpec, ShapeSpec};

/// The default scenario's corner and column, and a ball, with the given fluxes.
fn world(fluxes: [f64; 3]) -> ObstacleWorld {
    let cuboid = |c: [f64; 3], h: [f64; 3]| ShapeSpec::Cuboid { center_m: c, half_extents_m: h };
    let specs = vec![
        ObstacleSpec {
            name: "corner".into(),
            flux: fluxes[0],
            parts: vec![cuboid([24.0, 6.0, 1.0], [4.0, 0.2, 3.0]), cuboid([20.2, 9.0, 1.0], [0.2, 3.0, 3.0])],
        },
        ObstacleSpec {
            name: "column".into(),
            flux: fluxes[1],
            parts: vec![ShapeSpec::Cylinder { center_m: [42.0, 2.0, 1.0], radius_m: 0.8, half_height_m: 4.0 }],
        },
        ObstacleSpec {
            name: "ball".into(),
            flux: fluxes[2],
            parts: vec![ShapeSpec::Ball { center_m: [32.0, -4.0, 2.0], radius_m: 1.5 }],
        },
    ];
    ObstacleWorld::from_specs(&specs).expect("valid obstacles")
}

fn field(w: &ObstacleWorld, spacing: f64, softening: f64, tolerance: Option<f64>) -> FluxField {
    let p = cfg::FluxField {
        k_obs: 60.0,
        charge_spacing_m: spacing,
        softening_m: softening,
        far_field_tolerance_n: tolerance,
    };
    FluxField::new(w, &p).expect("valid field")
}

/// How far apart two forces are, and the slack that summation rounding in a different order may
/// add to it (the sum of the exact terms' magnitudes is at most the charges' total over s^2).
fn error(approx: Vector3<f64>, exact: Vector3<f64>) -> (f64, f64) {
    ((approx - exact).norm(), 1e-12 * (1.0 + exact.norm()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Wherever the UAV is (far off, beside the obstacles, inside them), whatever the tolerance,
    /// softening and fluxes, the far field errs by at most the tolerance.
    #[test]
    fn the_force_is_within_the_tolerance_of_the_exact_sum(
        fluxes in prop::array::uniform3(0.1..6.0f64),
        softening in 0.0..0.5f64,
        spacing in 0.2..0.6f64,
        log_tolerance in -6.0..-1.0f64,
        points in prop::collection::vec(prop::array::uniform3(-1.0..1.0f64), 12),
        scale in prop::sample::select(vec![3.0, 12.0, 40.0, 200.0]),
    ) {
        let w = world(fluxes);
        let tolerance = 10f64.powf(log_tolerance);
        let exact = field(&w, spacing, softening, None);
        let far = field(&w, spacing, softening, Some(tolerance));
        for p in points {
            // Around the obstacles' middle, out to `scale` metres.
            let q = Vector3::new(31.0 + scale * p[0], 3.0 + scale * p[1], 1.0 + scale * p[2]);
            let (err, slack) = error(far.force(&q), exact.force(&q));
            prop_assert!(err <= tolerance + slack, "at {q:?}: error {err:e} N over the tolerance {tolerance:e} N");
            // The field without the tree is the exact one, bit for bit.
            prop_assert_eq!(exact.force(&q), exact.exact_force(&q));
        }
    }
}

/// The tree is used and does approximate: at a UAV of the default lattice (clear of the obstacles)
/// cells are taken whole, the force differs from the exact one, and by no more than the tolerance.
/// Beside a wall, that wall's own leaves are summed charge by charge.
#[test]
fn distant_cells_are_taken_whole_and_near_ones_are_summed_charge_by_charge() {
    let w = world([1.0, 1.5, 1.0]);
    let tolerance = 1e-4;
    let far = field(&w, 0.25, 0.25, Some(tolerance));
    let exact = field(&w, 0.25, 0.25, None);
    assert_eq!(exact.far_field_terms(&Vector3::zeros()), None);
    let n = far.charge_count();
    for q in [Vector3::new(8.0, 8.0, 2.0), Vector3::new(-200.0, 300.0, 50.0), Vector3::new(24.0, 6.3, 1.0)] {
        let (approx, truth) = (far.force(&q), exact.force(&q));
        let (err, slack) = error(approx, truth);
        let t = far.far_field_terms(&q).expect("the tree is on");
        println!("at {q:?}: |f| = {:.3e} N, error {err:.3e} N, {t:?} of {n} charges", truth.norm());
        assert!(err <= tolerance + slack, "at {q:?}: error {err:e} N");
        assert!(t.cells_whole > 0, "at {q:?} no cell was taken whole");
        assert_ne!(approx, truth, "at {q:?} the far field gave the exact bits: it was not used");
    }
    // Far off, a handful of cells stand for everything; at the lattice, most charges are in cells.
    let off = far.far_field_terms(&Vector3::new(-200.0, 300.0, 50.0)).unwrap();
    assert_eq!(off.charges_apart, 0, "{off:?}");
    assert!(off.cells_whole < 16, "{off:?}");
    assert!(far.far_field_terms(&Vector3::new(8.0, 8.0, 2.0)).unwrap().charges_apart < n / 10);
    // 0.3 m from the wall's face (0.5 m from its charges) the wall's nearby leaves are opened.
    assert!(far.far_field_terms(&Vector3::new(24.0, 6.5, 1.0)).unwrap().charges_apart >= 16);
}

/// A looser tolerance sums fewer charges one by one; the error stays within each tolerance.
#[test]
fn a_looser_tolerance_sums_fewer_charges_apart() {
    let w = world([1.0, 1.5, 1.0]);
    let exact = field(&w, 0.25, 0.25, None);
    let q = Vector3::new(10.0, 2.0, 3.0);
    let truth = exact.force(&q);
    let mut apart = Vec::new();
    for tolerance in [1e-9, 1e-7, 1e-5, 1e-3, 1e-1] {
        let far = field(&w, 0.25, 0.25, Some(tolerance));
        let (err, slack) = error(far.force(&q), truth);
        let t = far.far_field_terms(&q).unwrap();
        println!("tolerance {tolerance:e} N: error {err:.3e} N, {t:?}");
        assert!(err <= tolerance + slack, "tolerance {tolerance:e}: error {err:e}");
        apart.push(t.charges_apart + t.cells_whole);
    }
    assert!(apart.windows(2).all(|w| w[1] <= w[0]), "terms per tolerance: {apart:?}");
    assert!(apart[4] * 10 < apart[0], "terms per tolerance: {apart:?}");
}
