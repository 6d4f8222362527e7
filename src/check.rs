//! `teleswarm check`: the scenario is valid, and Theorem 1 holds (or fails) with these margins.

use std::collections::BTreeSet;
use std::fmt::Write;
use teleswarm_agents::AgentPeer;
use teleswarm_agents::obstacles::{AvoidanceField, FluxField, ObstacleError, ObstacleWorld};
use teleswarm_agents::topology::{Screen, Topology};
use teleswarm_config::stability::{StabilityReport, full_graph, theorem1};
use teleswarm_config::{ConfigError, Scenario, TopologyMode};
use teleswarm_netem::{NetemError, Relay};
use teleswarm_operator::{OperatorError, OperatorPeer};
use teleswarm_proto::PeerId;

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
    let cost = Cost::of(s);
    let _ = writeln!(
        t,
        "{source}: valid scenario `{}` ({} UAVs, topology {}, {} directed links at t = 0)",
        s.name,
        s.uavs.len(),
        s.formation.topology.name(),
        graph.iter().map(|(_, h)| h.len()).sum::<usize>()
    );
    let _ = writeln!(t, "{}", cost.line());
    if let Some(w) = cost.warning() {
        let _ = writeln!(t, "{w}");
    }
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

/// Above this many envelopes over a run, `check` warns: about 28 times the default scenario's
/// 0.72 million (docs/scenario.md, "Limits"; its wall time is in README.md).
pub const COST_WARN_ENVELOPES: f64 = 2e7;

/// What a run costs, from the number of UAVs and links alone: an upper bound, taking the most
/// links the run can fly at once for its whole duration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cost {
    pub uavs: usize,
    /// The most directed UAV -> UAV links flown at once: N (N - 1) with topology `full`; else the
    /// larger of the bootstrap graph's arcs (config's bootstrap.rs) and a minimally rigid graph's
    /// (3N - 6 edges, both ways for `min-weighted`, one way for `persistent`).
    pub links: usize,
    /// Envelopes per simulated second with that many links: links x control rate, plus the
    /// operator's commands and the leader's feedback.
    pub envelopes_per_s: f64,
    /// Physics steps of the run (every peer takes each).
    pub steps: f64,
    /// Envelopes over the whole run at the bootstrap rate.
    pub envelopes: f64,
}

impl Cost {
    pub fn of(s: &Scenario) -> Cost {
        let n = s.uavs.len();
        let t = &s.time;
        let rigid_edges = if n <= 3 { n * n.saturating_sub(1) / 2 } else { 3 * n - 6 };
        let bootstrap = || teleswarm_config::bootstrap_arcs(s).len();
        let links = match s.formation.topology {
            TopologyMode::Full => n * n.saturating_sub(1),
            TopologyMode::MinWeighted => bootstrap().max(2 * rigid_edges),
            TopologyMode::Persistent => bootstrap().max(rigid_edges),
        };
        let envelopes_per_s =
            (links as f64) * t.control_rate_hz as f64 + (t.command_rate_hz + t.feedback_rate_hz) as f64;
        Cost {
            uavs: n,
            links,
            envelopes_per_s,
            steps: (s.duration_s * 1000.0 / t.physics_step_ms as f64).ceil(),
            envelopes: envelopes_per_s * s.duration_s,
        }
    }

    /// The one-line estimate `check` prints.
    pub fn line(&self) -> String {
        format!(
            "cost: {} UAVs; with at most {} directed UAV links at once, {:.0} envelopes per simulated second; {:.0} physics steps x {} peers; {:.3e} envelopes in all (at most)",
            self.uavs,
            self.links,
            self.envelopes_per_s,
            self.steps,
            self.uavs + 2,
            self.envelopes
        )
    }

    /// A warning when the run is large (over [`COST_WARN_ENVELOPES`]).
    pub fn warning(&self) -> Option<String> {
        (self.envelopes > COST_WARN_ENVELOPES).then(|| {
            format!(
                "warning: a large run: {:.3e} envelopes, over {COST_WARN_ENVELOPES:.0e} (the default scenario sends 7.2e5); expect about {:.0}x its wall time",
                self.envelopes,
                self.envelopes / 7.2e5
            )
        })
    }
}

fn verdict(ok: bool) -> &'static str {
    if ok { "ok" } else { "FAIL" }
}

/// Builds everything `run` builds before its first step (the obstacle world and field, the
/// operator peer, every UAV peer, netem's relay, the metrics recorder) without running any of
/// it, and turns the first refusal into a [`ConfigError`] naming `file` and the dotted key.
/// Config validation cannot do this itself: the peers' crates depend on teleswarm-config, not
/// the reverse. `check` and `run` call it right after loading, so nothing `run` would refuse
/// gets past `check`.
pub fn preflight(s: &Scenario, file: &str) -> Result<(), ConfigError> {
    let err = |(key, problem): (String, String)| ConfigError { file: file.to_string(), key, problem };
    let world = ObstacleWorld::new(&s.obstacles).map_err(|e| err(obstacle_key(s, &e)))?;
    AvoidanceField::new(&world, &s.obstacles).map_err(|e| err(obstacle_key(s, &e)))?;
    operator_reach(s).map_err(err)?;
    OperatorPeer::new(s).map_err(|e| err(operator_key(&e)))?;
    for (i, u) in s.uavs.iter().enumerate() {
        AgentPeer::new(s, u.id)
            .map_err(|e| err((format!("uavs[{i}]"), format!("uav{} cannot be built: {e}", u.id))))?;
    }
    Relay::new(s).map_err(|e| err(link_key(s, &e)))?;
    crate::metrics::MetricsRecorder::new(s).map_err(|e| err(("metrics".into(), format!("{e:#}"))))?;
    Ok(())
}

/// The dotted key of an obstacle error: the obstacle or part it names, or the field parameter.
fn obstacle_key(s: &Scenario, e: &ObstacleError) -> (String, String) {
    let index = |name: &str| s.obstacles.list.iter().position(|o| o.name == name).unwrap_or(0);
    match e {
        ObstacleError::NoParts { obstacle } => (format!("obstacles.list[{}].parts", index(obstacle)), e.to_string()),
        ObstacleError::BadGeometry { obstacle, part, what, .. } => {
            let i = index(obstacle);
            let key = match *what {
                "flux" => format!("obstacles.list[{i}].flux"),
                "outer surface area" => format!("obstacles.list[{i}].parts"),
                w => format!("obstacles.list[{i}].parts[{part}].{w}"),
            };
            (key, e.to_string())
        }
        ObstacleError::BadParameter { what, .. } => (format!("obstacles.{what}"), e.to_string()),
        ObstacleError::TooManyCharges { needed } => too_many_charges(s, *needed),
    }
}

/// The flux field's charge count over its limit. Blame `charge_spacing_m` when the default
/// spacing would fit; otherwise the obstacle is too big for any sensible spacing, so blame the
/// part that needs the most charges.
fn too_many_charges(s: &Scenario, needed: usize) -> (String, String) {
    let h = s.obstacles.flux_field.charge_spacing_m;
    let default = teleswarm_config::FluxField { charge_spacing_m: 0.25, ..s.obstacles.flux_field.clone() };
    let count = |specs: &[teleswarm_config::ObstacleSpec], params: &teleswarm_config::FluxField| {
        let world = ObstacleWorld::from_specs(specs).ok()?;
        match FluxField::new(&world, params) {
            Ok(f) => Some(f.charge_count()),
            Err(ObstacleError::TooManyCharges { needed }) => Some(needed),
            Err(_) => None,
        }
    };
    let limit = teleswarm_agents::obstacles::flux_field::MAX_CHARGES;
    let why = format!("the flux field's surface sampling needs {needed} charges at this spacing (limit {limit})");
    if count(&s.obstacles.list, &default).is_some_and(|n| n <= limit) {
        return (
            "obstacles.flux_field.charge_spacing_m".into(),
            format!("{h} m is too fine: {why}; raise it (the default, 0.25 m, fits)"),
        );
    }
    let mut worst = (0, 0, 0);
    for (i, ob) in s.obstacles.list.iter().enumerate() {
        for (j, part) in ob.parts.iter().enumerate() {
            let one = teleswarm_config::ObstacleSpec { name: ob.name.clone(), flux: 1.0, parts: vec![part.clone()] };
            let n = count(std::slice::from_ref(&one), &default).unwrap_or(0);
            if n > worst.2 {
                worst = (i, j, n);
            }
        }
    }
    let (i, j, n) = worst;
    (
        format!("obstacles.list[{i}].parts[{j}]"),
        format!("{why}; even at 0.25 m this part alone needs {n}: make it smaller or split the scenario"),
    )
}

/// Every waypoint of the script within the Omni's reach. The operator peer surveys the whole
/// stylus workspace and fails on its first unreachable point; naming the waypoint that is out
/// of reach, when one is, says more.
fn operator_reach(s: &Scenario) -> Result<(), (String, String)> {
    use teleswarm_operator::kinematics::inverse_kinematics;
    let op = &s.operator;
    let omni = teleswarm_operator::Omni::new(&op.device).map_err(|e| operator_key(&e))?;
    let frame = teleswarm_operator::StylusFrame::new(&op.device);
    for (i, w) in op.script.waypoints.iter().enumerate() {
        let hip = frame.hip(&nalgebra::Vector3::from(w.position_m));
        let reachable = inverse_kinematics(&op.device, &hip).is_ok_and(|th| omni.limits().contains(&th));
        if !reachable {
            return Err((
                format!("operator.script.waypoints[{i}].position_m"),
                format!("{:?} m is beyond the Omni's reach (or outside its joint limits)", w.position_m),
            ));
        }
    }
    Ok(())
}

/// The dotted key of an operator error: the parameter it names, the stylus workspace when a
/// point of it is out of reach, the device otherwise.
fn operator_key(e: &OperatorError) -> (String, String) {
    match e {
        OperatorError::InvalidParameter { key, problem } => (key.clone(), problem.clone()),
        OperatorError::Unreachable { .. } => (
            "operator.workspace_half_m".into(),
            format!("the Omni cannot reach every point of the stylus workspace: {e}; shrink it"),
        ),
        _ => ("operator.device".into(), e.to_string()),
    }
}

/// The dotted key of a link error: the `[[network.links]]` override of that link, or its class.
fn link_key(s: &Scenario, e: &NetemError) -> (String, String) {
    let NetemError::Link { from, to, source } = e else { return ("network".into(), e.to_string()) };
    let (f, t) = (from.to_string(), to.to_string());
    let key = match s.network.links.iter().position(|l| l.from == f && l.to == t) {
        Some(i) => format!("network.links[{i}]"),
        None => match (from, to) {
            (PeerId::Operator, _) => "network.master_to_leader".into(),
            (_, PeerId::Operator) => "network.leader_to_master".into(),
            _ => "network.uav_to_uav".into(),
        },
    };
    (key, format!("link {from} -> {to}: {source}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleswarm_config::Bootstrap;

    #[test]
    fn the_cost_counts_the_most_links_the_run_can_fly_at_once() {
        let mut s = crate::bench::grid_scenario(50, 1.0);
        assert_eq!(s.formation.topology, TopologyMode::Persistent);
        let nearest = teleswarm_config::bootstrap_arcs(&s).len();
        // Each UAV hears at least its 6 nearest; the symmetric closure at most doubles that.
        assert!((6 * 50..=2 * 6 * 50).contains(&nearest), "{nearest}");
        let cost = Cost::of(&s);
        assert_eq!(cost.links, nearest);
        assert_eq!(cost.envelopes_per_s, (nearest * 200 + 30 + 200) as f64);
        s.negotiation.bootstrap = Bootstrap::Full;
        assert_eq!(Cost::of(&s).links, 50 * 49);
        // A sparser bootstrap than the rigid graph: the rigid graph bounds it.
        s.negotiation.bootstrap = Bootstrap::Nearest;
        s.negotiation.bootstrap_neighbours = 1;
        assert!(teleswarm_config::bootstrap_arcs(&s).len() < 3 * 50 - 6);
        assert_eq!(Cost::of(&s).links, 3 * 50 - 6);
        s.formation.topology = TopologyMode::MinWeighted;
        assert_eq!(Cost::of(&s).links, 2 * (3 * 50 - 6));
        s.formation.topology = TopologyMode::Full;
        assert_eq!(Cost::of(&s).links, 50 * 49);
    }
}
