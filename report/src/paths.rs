//! The top (x-y) and side (x-z) views of every UAV's path, with the obstacles drawn and, on the
//! leader's path, where the topology switched and where each fault began.

use crate::derived::Positions;
use crate::figures::{Figure, Prepared, series};
use crate::markers::{FAULT, SWITCH, faults, switches};
use crate::plot::{Axes, PointMark, Series, colour, plane_chart, thin};
use anyhow::Result;
use teleswarm_config::ShapeSpec;

/// Which plane: the two coordinates shown.
#[derive(Clone, Copy)]
enum View {
    Top,
    Side,
}

impl View {
    fn pick(self, p: [f64; 3]) -> (f64, f64) {
        match self {
            View::Top => (p[0], p[1]),
            View::Side => (p[0], p[2]),
        }
    }
}

/// A circle of radius `r` around `c`, as a polygon.
fn circle(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..48).map(|k| k as f64 * std::f64::consts::TAU / 48.0).map(|a| (c.0 + r * a.cos(), c.1 + r * a.sin())).collect()
}

fn rect(c: (f64, f64), h: (f64, f64)) -> Vec<(f64, f64)> {
    vec![(c.0 - h.0, c.1 - h.1), (c.0 + h.0, c.1 - h.1), (c.0 + h.0, c.1 + h.1), (c.0 - h.0, c.1 + h.1)]
}

/// An obstacle primitive's outline in the view (cylinders stand vertical).
fn outline(shape: &ShapeSpec, view: View) -> Vec<(f64, f64)> {
    match (shape.clone(), view) {
        (ShapeSpec::Cuboid { center_m: c, half_extents_m: h }, v) => rect(v.pick(c), v.pick(h)),
        (ShapeSpec::Cylinder { center_m: c, radius_m: r, .. }, View::Top) => circle(View::Top.pick(c), r),
        (ShapeSpec::Cylinder { center_m: c, radius_m: r, half_height_m: hh }, View::Side) => {
            rect(View::Side.pick(c), (r, hh))
        }
        (ShapeSpec::Ball { center_m: c, radius_m: r }, v) => circle(v.pick(c), r),
    }
}

/// The leader's position at `t` (its last row at or before `t`).
fn leader_at(pos: &Positions, t: f64) -> Option<[f64; 3]> {
    let k = pos.t.partition_point(|&x| x <= t).checked_sub(1)?;
    pos.at[k].first().copied().flatten()
}

fn view(runs: &[Prepared], v: View) -> Result<String> {
    let mut paths: Vec<Series> = Vec::new();
    let mut marks = Vec::new();
    for p in runs {
        let pos = Positions::of(p.run)?;
        for (i, id) in pos.ids.iter().enumerate() {
            let pts: Vec<(f64, f64)> = pos.at.iter().filter_map(|row| row[i]).map(|q| v.pick(q)).collect();
            // One run: a colour per UAV; an overlay: a colour per run, named once.
            let (name, c) = match runs.len() {
                1 => (format!("uav{id}"), colour(i)),
                _ => (if i == 0 { p.run.label.clone() } else { String::new() }, p.colour),
            };
            paths.push(series(name, c, thin(&pts, crate::figures::MAX_POINTS), false));
        }
        for (t, epoch) in switches(p.run) {
            if let Some(q) = leader_at(&pos, t) {
                marks.push(PointMark { at: v.pick(q), label: format!("{}e{epoch}", p.prefix), colour: SWITCH });
            }
        }
        for f in faults(p.run) {
            if let Some(q) = leader_at(&pos, f.at_s) {
                marks.push(PointMark { at: v.pick(q), label: format!("{}fault {}", p.prefix, f.index), colour: FAULT });
            }
        }
    }
    let obstacles = runs.first().map(|p| p.run.scenario.obstacles.list.clone()).unwrap_or_default();
    let outlines: Vec<_> = obstacles.iter().flat_map(|o| &o.parts).map(|s| outline(s, v)).collect();
    let (y, size) = match v {
        View::Top => ("y (m)", (960, 420)),
        View::Side => ("z (m)", (960, 300)),
    };
    plane_chart(&Axes { x: "x (m)", y, size }, &paths, &outlines, &marks)
}

/// The two views.
pub fn figures(runs: &[Prepared]) -> Result<Vec<Figure>> {
    let marks = "Grey dots on the leader's path: topology switches (e<epoch>, the instant the new graph took over); \
                 red: where a fault began. Obstacles in grey (the first run's, in an overlay).";
    Ok(vec![
        Figure::new(
            "paths-top",
            "Paths, top view (x-y)",
            format!(
                "Paper Figure 15 (the trajectories of the consensus formation; Figure 23 with the optimal persistent graph), seen from above. {marks}"
            ),
            view(runs, View::Top)?,
        ),
        Figure::new(
            "paths-side",
            "Paths, side view (x-z)",
            format!("Paper Figures 15 and 23 (and the left views of Figure 24), seen from the side. {marks}"),
            view(runs, View::Side)?,
        ),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outlines_follow_the_view() {
        let cyl = ShapeSpec::Cylinder { center_m: [1.0, 2.0, 3.0], radius_m: 0.5, half_height_m: 2.0 };
        let side = outline(&cyl, View::Side);
        assert_eq!(side, rect((1.0, 3.0), (0.5, 2.0)));
        let top = outline(&cyl, View::Top);
        assert!(top.iter().all(|p| ((p.0 - 1.0).hypot(p.1 - 2.0) - 0.5).abs() < 1e-12));
        let cube = ShapeSpec::Cuboid { center_m: [0.0; 3], half_extents_m: [1.0, 2.0, 3.0] };
        assert_eq!(outline(&cube, View::Side)[2], (1.0, 3.0));
    }
}
