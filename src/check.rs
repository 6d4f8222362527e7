//! `teleswarm check`: the scenario is valid, and Theorem 1 holds (or fails) with these margins.

use std::collections::BTreeSet;
use std::fmt::Write;
use teleswarm_agents::obstacles::ObstacleWorld;
use teleswarm_agents::topology::{Screen, Topology};
use teleswarm_config::stability::{StabilityReport, full_graph, theorem1};
use teleswarm_config::{Scenario, TopologyMode};

pub struct CheckOutcome {
    pub report: StabilityReport,
    pub text: String,
    /// The process exit status: non-zero when a condition fails, unless the scenario says it is
    /// meant to be unstable.
    pub exit_code: i32,
}

/// The graph the formation starts with: for each UAV, the UAVs it hears. `full`: everyone; the
/// negotiated modes: the coordinator's first graph, computed from the planned initial positions
/// screened by the obstacles, as the leader computes it at t = 0.
pub fn initial_graph(s: &Scenario) -> Result<Vec<(u16, Vec<u16>)>, String> {
    if s.formation.topology == TopologyMode::Full {
        return Ok(full_graph(s));
    }
    let world = ObstacleWorld::new(&s.obstacles).map_err(|e| e.to_string())?;
    let positions: Vec<_> = s.uavs.iter().map(|u| (u.id, nalgebra::Vector3::from(u.initial_position_m))).collect();
    let (none, nobody) = (BTreeSet::new(), BTreeSet::new());
    let screen = Screen { world: &world, range_m: None, silent_pairs: &none, down: &nobody };
    let at = |id: u16| positions.iter().find(|p| p.0 == id).map(|p| p.1).expect("an id of the scenario");
    let t = Topology::compute(&positions, s.formation.leader, |a, b| screen.check(a, &at(a), b, &at(b)).is_none())
        .map_err(|e| format!("no initial {} graph: {e}", s.formation.topology.name()))?;
    let hears = |i: u16| -> Vec<u16> {
        let mut v: Vec<u16> = t
            .edges
            .iter()
            .filter_map(|e| match s.formation.topology {
                TopologyMode::Persistent => (e.listener == i).then_some(e.source),
                _ if e.listener == i => Some(e.source),
                _ if e.source == i => Some(e.listener),
                _ => None,
            })
            .collect();
        v.sort_unstable();
        v
    };
    Ok(s.uav_ids().into_iter().map(|i| (i, hears(i))).collect())
}

pub fn check(s: &Scenario, source: &str) -> CheckOutcome {
    let mut t = String::new();
    let graph = match initial_graph(s) {
        Ok(g) => g,
        Err(e) => {
            let _ = writeln!(t, "{source}: {e}");
            return CheckOutcome { report: theorem1(s, &full_graph(s)), text: t, exit_code: 1 };
        }
    };
    let report = theorem1(s, &graph);
    let _ = writeln!(
        t,
        "{source}: valid scenario `{}` ({} UAVs, topology {}, {} directed links at t = 0)",
        s.name,
        s.uavs.len(),
        s.formation.topology.name(),
        graph.iter().map(|(_, h)| h.len()).sum::<usize>()
    );
    let _ = writeln!(
        t,
        "Theorem 1 with P = {} I, Q = {} I, delta = {}, epsilon = {}:",
        s.stability.p, s.stability.q, s.stability.delta, s.stability.epsilon
    );
    for c in &report.master {
        let _ = writeln!(t, "  {:<4} {}  value {:+.4}, margin {:+.4}", verdict(c.holds()), c.label, c.value, -c.value);
    }
    let _ = writeln!(
        t,
        "  position gain in the vertex conditions: {:.4} = {}",
        report.position_gain, report.position_gain_note
    );
    let _ = writeln!(t, "  per vertex: beta_i > required (margin = beta_i - required)");
    let _ = writeln!(t, "    {:<22} {:<26} {:<26}", "", "paper (45)", "conservative");
    let _ = writeln!(
        t,
        "    {:<6} {:>6} {:>8} {:>12} {:>8} {:<4} {:>12} {:>8} {:<4}",
        "vertex", "degree", "beta", "required", "margin", "", "required", "margin", ""
    );
    for v in &report.vertices {
        let _ = writeln!(
            t,
            "    {:<6} {:>6} {:>8.3} {:>12.3} {:>+8.3} {:<4} {:>12.3} {:>+8.3} {:<4}",
            format!("uav{}", v.id),
            v.degree,
            v.beta,
            v.paper_required,
            v.paper_margin(),
            verdict(v.paper_margin() > 0.0),
            v.conservative_required,
            v.conservative_margin(),
            verdict(v.conservative_margin() > 0.0),
        );
    }
    let holds = report.all_hold();
    let exit_code = match (holds, s.stability.expect_unstable) {
        (true, _) => {
            let _ = writeln!(t, "all conditions hold");
            0
        }
        (false, true) => {
            let _ = writeln!(t, "some conditions fail, as the scenario expects (stability.expect_unstable = true)");
            0
        }
        (false, false) => {
            let _ = writeln!(t, "some conditions FAIL (set stability.expect_unstable = true if this is intended)");
            1
        }
    };
    CheckOutcome { report, text: t, exit_code }
}

fn verdict(ok: bool) -> &'static str {
    if ok { "ok" } else { "FAIL" }
}
