//! The paper's evaluation figures (Fig. 19: velocity and force tracking; Fig. 25: the passage of
//! each obstacle), computed from a run's traces after it ends, so that both drivers give them
//! from the same files. Definitions: src/tracking.rs, src/passage.rs, docs/summary.md.

use crate::passage::{Passage, Path, passage};
use crate::trace_table::{TraceTable, uniform_period};
use crate::tracking::{ForceTracking, VelocityTracking, force_tracking, velocity_tracking};
use anyhow::{Result, bail};
use nalgebra::Vector3;
use std::collections::BTreeMap;
use teleswarm_agents::obstacles::ObstacleWorld;
use teleswarm_config::Scenario;

/// A figure, or why it cannot be computed.
pub type Figure<T> = Result<T, String>;

/// What summary.json takes from the traces.
pub struct Evaluation {
    /// Directed UAV links in use (src/link_usage.rs).
    pub uav_links_in_use: crate::link_usage::LinkUsage,
    pub velocity_tracking: Figure<VelocityTracking>,
    pub force_tracking: Figure<ForceTracking>,
    /// Per obstacle name.
    pub passages: BTreeMap<String, Figure<Passage>>,
    /// The leader's path through its trace samples (src/path_length.rs).
    pub leader_path: crate::path_length::PathLength,
}

/// The evaluation of the run whose traces are in `trace_dir`. The leader is the scenario's
/// `formation.leader` (a hand-over is not followed). A killed UAV's trace is shorter: it counts
/// while it lasts.
pub fn evaluate(s: &Scenario, trace_dir: &std::path::Path) -> Result<Evaluation> {
    let operator = TraceTable::read(trace_dir, "operator")?;
    let uavs: Vec<TraceTable> =
        s.uav_ids().iter().map(|id| TraceTable::read(trace_dir, &format!("uav{id}"))).collect::<Result<_>>()?;
    let t = operator.times();
    for u in &uavs {
        let n = u.rows.len().min(t.len());
        if let Some(k) = (0..n).find(|&k| u.rows[k][0] != t[k]) {
            bail!("{} row {} is at t = {} s, the operator's at {} s", u.name, k + 2, u.rows[k][0], t[k]);
        }
    }
    let world = ObstacleWorld::new(&s.obstacles)?;
    let links = crate::link_usage::link_usage(trace_dir, &s.uav_ids())?;
    let leader = s.uav_ids().iter().position(|&id| id == s.formation.leader).expect("the leader is a UAV");
    let leader_path =
        crate::path_length::PathLength::new(&uavs[leader].times(), &uavs[leader].vectors(["x", "y", "z"])?);
    let dt = match uniform_period(&t) {
        Ok(dt) => dt,
        // A run shorter than two trace periods: every figure is undefined, with this reason.
        Err(e) => {
            let why = format!("the operator's trace: {e}");
            return Ok(Evaluation {
                uav_links_in_use: links,
                velocity_tracking: Err(why.clone()),
                force_tracking: Err(why.clone()),
                passages: (0..world.len()).map(|o| (world.name(o).to_string(), Err(why.clone()))).collect(),
                leader_path,
            });
        }
    };

    let commanded: Vec<Vector3<f64>> =
        operator.vectors(["qm_x", "qm_y", "qm_z"])?.into_iter().map(|q| s.gains.k_n * q).collect();
    let v1 = uavs[leader].vectors(["vx", "vy", "vz"])?;
    let velocity = velocity_tracking(&commanded, &v1, dt);

    let f_m = operator.vectors(["fm_x", "fm_y", "fm_z"])?;
    let mut f_e = vec![Vector3::zeros(); t.len()];
    for u in &uavs {
        for (k, f) in u.vectors(["fobs_x", "fobs_y", "fobs_z"])?.into_iter().enumerate().take(t.len()) {
            f_e[k] += f;
        }
    }
    let force = force_tracking(&f_m, &f_e);

    let positions: Vec<Vec<Vector3<f64>>> = uavs.iter().map(|u| u.vectors(["x", "y", "z"])).collect::<Result<_>>()?;
    let velocities: Vec<Vec<Vector3<f64>>> =
        uavs.iter().map(|u| u.vectors(["vx", "vy", "vz"])).collect::<Result<_>>()?;
    let times: Vec<Vec<f64>> = uavs.iter().map(TraceTable::times).collect();
    let mut passages = BTreeMap::new();
    for o in 0..world.len() {
        let paths: Vec<Path<'_>> = uavs
            .iter()
            .enumerate()
            .map(|(i, u)| Path {
                name: u.name.clone(),
                t: &times[i],
                velocity: &velocities[i],
                clearance: positions[i].iter().map(|p| world.clearance_of(o, p)).collect(),
            })
            .collect();
        passages.insert(world.name(o).to_string(), passage(&paths, s.metrics.neighbourhood_m, dt));
    }
    Ok(Evaluation {
        uav_links_in_use: links,
        velocity_tracking: velocity,
        force_tracking: force,
        passages,
        leader_path,
    })
}
