//! The figures against time: formation error, closest pair and clearance, the yaws, the leader's velocity
//! against the commanded r_s per axis, the master and hand forces, links in use and epochs,
//! cumulative radio energy. Every one marks the faults (start, detection, new topology, recovery).

use crate::derived::SwarmSeries;
use crate::figures::{Figure, Prepared, points, series};
use crate::markers::switch_markers;
use crate::plot::{Axes, Marker, Series, colour, time_chart};
use anyhow::Result;

const WIDE: (u32, u32) = (960, 320);

fn t_axis(y: &str) -> Axes<'_> {
    Axes { x: "simulated time t (s)", y, size: WIDE }
}

fn fault_markers(runs: &[Prepared]) -> Vec<Marker> {
    runs.iter().flat_map(Prepared::faults).collect()
}

/// One series per run (its colour, its label) of a swarm figure.
fn per_run(runs: &[Prepared], pick: impl Fn(&SwarmSeries) -> &[f64], name: &str) -> Vec<Series> {
    runs.iter()
        .map(|p| {
            let label = if runs.len() > 1 { format!("{}{}", p.prefix, p.run.label) } else { name.to_string() };
            series(label, p.colour, points(&p.swarm.t, pick(&p.swarm)), false)
        })
        .collect()
}

fn formation_error(runs: &[Prepared]) -> Result<Figure> {
    let s = per_run(runs, |s| &s.formation_error_m, "formation error");
    let svg = time_chart(&t_axis("formation error (m)"), &s, &fault_markers(runs), true)?;
    Ok(Figure::new(
        "formation-error",
        "Formation error",
        "Paper Figure 16 (the relative distances between the UAVs), as one number: the RMS over every pair of live UAVs \
         of |q_i - q_j| - |d_ij| at each trace instant (summary.json's formation figures use the same error at the \
         control instants)."
            .to_string(),
        svg,
    ))
}

fn distances(runs: &[Prepared]) -> Result<Figure> {
    let mut s = Vec::new();
    for p in runs {
        let tag = if runs.len() > 1 { format!("{}{}: ", p.prefix, p.run.label) } else { String::new() };
        s.push(series(
            format!("{tag}min inter-UAV distance"),
            p.colour,
            points(&p.swarm.t, &p.swarm.min_distance_m),
            false,
        ));
        if !p.run.scenario.obstacles.list.is_empty() {
            let c = if runs.len() > 1 { p.colour } else { colour(1) };
            s.push(series(
                format!("{tag}min obstacle clearance"),
                c,
                points(&p.swarm.t, &p.swarm.min_clearance_m),
                true,
            ));
        }
    }
    let svg = time_chart(&t_axis("distance (m)"), &s, &fault_markers(runs), true)?;
    Ok(Figure::new(
        "distances",
        "Closest pair and obstacle clearance",
        "Paper Figure 16: the minimum distance between two live UAVs (thick) and the minimum clearance from a UAV's \
         centre to the nearest obstacle surface (thin; negative inside one), at each trace instant."
            .to_string(),
        svg,
    ))
}

/// Every UAV's yaw (the trace's `yaw`, the airframe's ZYX yaw), one line per UAV and run.
fn yaw(runs: &[Prepared]) -> Result<Figure> {
    let mut s = Vec::new();
    for p in runs {
        for (n, (id, tr)) in p.run.uavs().into_iter().enumerate() {
            let tag = if runs.len() > 1 { format!("{}{}: ", p.prefix, p.run.label) } else { String::new() };
            let c = if runs.len() > 1 { p.colour } else { colour(n) };
            s.push(series(format!("{tag}uav{id}"), c, points(&tr.t, tr.col("yaw")?), false));
        }
    }
    let svg = time_chart(&t_axis("yaw (rad)"), &s, &fault_markers(runs), false)?;
    Ok(Figure::new(
        "yaw",
        "Yaw angles",
        "Paper Figure 17: every UAV's yaw (ZYX Euler of its attitude), which the yaw consensus (eqs 20-21 as \
         corrected, docs/scenario.md \"Yaw\") drives to the leader's reference; the field's torque turns it near the \
         obstacles."
            .to_string(),
        svg,
    ))
}

fn velocity(runs: &[Prepared], axis: usize) -> Result<Figure> {
    let a = ["x", "y", "z"][axis];
    let mut s = Vec::new();
    for p in runs {
        let id = p.run.leader();
        let Some(tr) = p.run.traces.get(&format!("uav{id}")) else { continue };
        let tag = if runs.len() > 1 { format!("{}{}: ", p.prefix, p.run.label) } else { String::new() };
        let (cv, cr) = if runs.len() > 1 { (p.colour, p.colour) } else { (colour(0), colour(1)) };
        s.push(series(format!("{tag}v_1{a} (leader)"), cv, points(&tr.t, tr.col(&format!("v{a}"))?), false));
        s.push(series(format!("{tag}r_s{a} (commanded)"), cr, points(&tr.t, tr.col(&format!("rref_{a}"))?), true));
    }
    let svg = time_chart(&t_axis(&format!("velocity, {a} (m/s)")), &s, &fault_markers(runs), false)?;
    let sub = ["a", "b", "c"][axis];
    Ok(Figure::new(
        ["velocity-x", "velocity-y", "velocity-z"][axis],
        &format!("Leader velocity against the commanded r_s, {a} axis"),
        format!(
            "Paper Figure 18({sub}): the leader's velocity v_1{a} (thick) and the commanded velocity r_s{a} = k_n q_m(t - T_m1) \
             it received from the operator (thin; the leader's rref_{a})."
        ),
        svg,
    ))
}

fn norm(tr: &crate::run_data::Trace, c: [&str; 3]) -> Result<Vec<f64>> {
    let (x, y, z) = (tr.col(c[0])?, tr.col(c[1])?, tr.col(c[2])?);
    Ok((0..tr.len()).map(|k| (x[k] * x[k] + y[k] * y[k] + z[k] * z[k]).sqrt()).collect())
}

fn forces(runs: &[Prepared]) -> Result<Figure> {
    let mut s = Vec::new();
    for p in runs {
        let Some(op) = p.run.operator() else { continue };
        if runs.len() == 1 {
            for (k, a) in ["x", "y", "z"].iter().enumerate() {
                s.push(series(format!("f_m{a}"), colour(k), points(&op.t, op.col(&format!("fm_{a}"))?), false));
                s.push(series(
                    format!("f_h{a} (hand)"),
                    colour(k + 3),
                    points(&op.t, op.col(&format!("fh_{a}"))?),
                    true,
                ));
            }
        } else {
            let tag = format!("{}{}", p.prefix, p.run.label);
            s.push(series(
                format!("{tag}: |f_m|"),
                p.colour,
                points(&op.t, &norm(op, ["fm_x", "fm_y", "fm_z"])?),
                false,
            ));
            s.push(series(
                format!("{tag}: |f_h|"),
                p.colour,
                points(&op.t, &norm(op, ["fh_x", "fh_y", "fh_z"])?),
                true,
            ));
        }
    }
    let svg = time_chart(&t_axis("force (N)"), &s, &fault_markers(runs), false)?;
    Ok(Figure::new(
        "forces",
        "Master force and hand force",
        "Paper Figure 18(d): the feedback force f_m the Omni applies (after saturation, eq. 18; thick) and the force of \
         the operator's hand f_h (thin), per axis; in an overlay their norms."
            .to_string(),
        svg,
    ))
}

fn links(runs: &[Prepared]) -> Result<Figure> {
    let mut s = per_run(runs, |s| &s.links_in_use, "UAV -> UAV links in use");
    let mut markers = fault_markers(runs);
    for p in runs {
        let id = p.run.leader();
        if let Some(tr) = p.run.traces.get(&format!("uav{id}")) {
            let name =
                if runs.len() > 1 { format!("{}epoch", p.prefix) } else { "topology epoch (leader)".to_string() };
            let c = if runs.len() > 1 { p.colour } else { colour(1) };
            s.push(series(name, c, points(&tr.t, tr.col("epoch")?), true));
        }
        markers.extend(switch_markers(p.run, &p.prefix));
    }
    let svg = time_chart(&t_axis("links / epoch"), &s, &markers, true)?;
    Ok(Figure::new(
        "links",
        "Links in use and topology epochs",
        "Paper Figures 21 and 22: the directed UAV -> UAV links in use (the traces' links_out summed; full: n(n-1), \
         persistent: 3n-6) and the leader's topology epoch (thin); grey lines: the switches (e<epoch>)."
            .to_string(),
        svg,
    ))
}

/// Cumulative radio energy against time (after the energy bars in the page).
pub fn energy_time(runs: &[Prepared]) -> Result<Figure> {
    let mut s = Vec::new();
    let mut missing = Vec::new();
    for p in runs {
        match &p.run.energy {
            Some(e) => {
                let name = if runs.len() > 1 { format!("{}{}", p.prefix, p.run.label) } else { "all peers".into() };
                s.push(series(name, p.colour, points(&e.t, e.col("radio_energy_j")?), false));
            }
            None => missing.push(p.run.label.clone()),
        }
    }
    let caption = "Paper Figure 22 (communication costs): the radio energy spent by every peer so far (tx + rx, \
                   first-order radio model, ERRATA eqs 48-49), from energy.csv."
        .to_string();
    if s.is_empty() {
        let why = format!("no energy.csv in {} (written by runs since the report exists)", missing.join(", "));
        return Ok(Figure {
            id: "energy-time",
            title: "Cumulative radio energy".into(),
            caption,
            svg: None,
            missing: Some(why),
        });
    }
    let svg = time_chart(&t_axis("radio energy (J)"), &s, &fault_markers(runs), true)?;
    Ok(Figure::new("energy-time", "Cumulative radio energy", caption, svg))
}

/// The figures against time up to the links, in page order.
pub fn figures(runs: &[Prepared]) -> Result<Vec<Figure>> {
    Ok(vec![
        formation_error(runs)?,
        distances(runs)?,
        yaw(runs)?,
        velocity(runs, 0)?,
        velocity(runs, 1)?,
        velocity(runs, 2)?,
        forces(runs)?,
        links(runs)?,
    ])
}
