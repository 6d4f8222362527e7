//! The obstacles' checks: the two fields' parameters, a coarse bound on the flux field's surface
//! charges, and each obstacle's name, flux and parts.

use super::{Check, fail, positive, positive3};
use crate::limits::MAX_CHARGE_ESTIMATE;
use crate::{Scenario, ShapeSpec};
use std::collections::BTreeSet;

pub(super) fn obstacles(s: &Scenario) -> Check {
    let o = &s.obstacles;
    positive("obstacles.flux_field.k_obs", o.flux_field.k_obs)?;
    positive("obstacles.flux_field.charge_spacing_m", o.flux_field.charge_spacing_m)?;
    positive("obstacles.flux_field.softening_m", o.flux_field.softening_m)?;
    if let Some(t) = o.flux_field.far_field_tolerance_n.filter(|t| !(t.is_finite() && *t > 0.0)) {
        return fail(
            "obstacles.flux_field.far_field_tolerance_n",
            format!("must be a force > 0 N (got {t}); leave it out for the exact sum"),
        );
    }
    positive("obstacles.potential_field.eta", o.potential_field.eta)?;
    positive("obstacles.potential_field.influence_m", o.potential_field.influence_m)?;
    positive("obstacles.potential_field.min_clearance_m", o.potential_field.min_clearance_m)?;
    if o.potential_field.min_clearance_m >= o.potential_field.influence_m {
        return fail(
            "obstacles.potential_field.min_clearance_m",
            format!("must be below influence_m = {}", o.potential_field.influence_m),
        );
    }
    // A coarse bound on the flux field's surface charges (area / spacing^2): far past it, even
    // counting the charges exactly takes minutes (one cap ring per spacing of a cylinder's
    // radius). The exact limit is the agents' (2,000,000), which `check` and `run` test by building
    // the field; this guard only keeps absurd spacings from hanging them first.
    if o.field == crate::FieldKind::Flux {
        let h = o.flux_field.charge_spacing_m;
        let area: f64 = o.list.iter().flat_map(|ob| &ob.parts).map(ShapeSpec::surface_area_m2).sum();
        let estimate = area / (h * h);
        // Too big even at the default spacing: the obstacle is to blame, not the spacing.
        if area / (0.25 * 0.25) > MAX_CHARGE_ESTIMATE {
            let parts =
                o.list.iter().enumerate().flat_map(|(i, ob)| ob.parts.iter().enumerate().map(move |(j, p)| (i, j, p)));
            let (i, j, p) =
                parts.max_by(|a, b| a.2.surface_area_m2().total_cmp(&b.2.surface_area_m2())).expect("area > 0");
            return fail(
                format!("obstacles.list[{i}].parts[{j}]"),
                format!(
                    "{:.3e} m^2 of surface: even at charge_spacing_m = 0.25 m the flux field would need about {:.3e} charges, over {MAX_CHARGE_ESTIMATE:.0e}; make it smaller",
                    p.surface_area_m2(),
                    p.surface_area_m2() / 0.0625
                ),
            );
        }
        if estimate > MAX_CHARGE_ESTIMATE {
            return fail(
                "obstacles.flux_field.charge_spacing_m",
                format!(
                    "{h} m is too fine for {area:.1} m^2 of obstacle surface: about {estimate:.3e} surface charges, over {MAX_CHARGE_ESTIMATE:.0e}; raise it (the default is 0.25 m)"
                ),
            );
        }
    }
    let mut names = BTreeSet::new();
    for (i, ob) in o.list.iter().enumerate() {
        let key = format!("obstacles.list[{i}]");
        if !names.insert(ob.name.as_str()) {
            return fail(format!("{key}.name"), format!("duplicate obstacle name `{}`", ob.name));
        }
        positive(&format!("{key}.flux"), ob.flux)?;
        if ob.parts.is_empty() {
            return fail(format!("{key}.parts"), "an obstacle needs at least one part");
        }
        for (j, p) in ob.parts.iter().enumerate() {
            let pk = format!("{key}.parts[{j}]");
            match p {
                ShapeSpec::Cuboid { half_extents_m, .. } => {
                    positive3(&format!("{pk}.half_extents_m"), *half_extents_m)?
                }
                ShapeSpec::Cylinder { radius_m, half_height_m, .. } => {
                    positive(&format!("{pk}.radius_m"), *radius_m)?;
                    positive(&format!("{pk}.half_height_m"), *half_height_m)?;
                }
                ShapeSpec::Ball { radius_m, .. } => positive(&format!("{pk}.radius_m"), *radius_m)?,
            }
        }
    }
    Ok(())
}
