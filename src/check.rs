//! `teleswarm check`: the scenario is valid; Theorem 1's conditions with their margins on every
//! graph the run flies at t = 0; and whether the theorem covers the run at all.

use std::collections::BTreeSet;
use std::fmt::Write;
use teleswarm_agents::obstacles::{AvoidanceField, FluxField, ObstacleError, ObstacleWorld};
use teleswarm_agents::topology::{Screen, Topology};
use teleswarm_agents::{AgentPeer, SwarmSetup};
use teleswarm_config::coverage::Graph;
use teleswarm_config::stability::{StabilityReport, full_graph, master_feasibility, theorem1};
use teleswarm_config::{ConfigError, Scenario, TopologyMode};
use teleswarm_netem::{NetemError, Relay};
use teleswarm_operator::{OperatorError, OperatorPeer};
use teleswarm_proto::PeerId;

mod cost;

pub use cost::{COST_WARN_ENVELOPES, Cost, INPROC_US_PER_ENVELOPE};

/// What `check` found: the conditions of Theorem 1 on every graph the run can fly at t = 0, and
/// whether the proof covers the run at all.
pub struct CheckOutcome {
    /// One per graph, in the order flown (the bootstrap graph first).
    pub graphs: Vec<GraphCheck>,
    pub verdict: Verdict,
    pub text: String,
    /// The process exit status: non-zero when a condition of a covered run fails, unless the
    /// scenario says it is meant to be unstable.
    pub exit_code: i32,
}

/// Theorem 1's conditions on one graph.
pub struct GraphCheck {
    pub label: String,
    pub hears: Vec<(u16, Vec<u16>)>,
    pub report: StabilityReport,
}

/// The certificate `check` gives, and only ever for what is flown.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// The proof covers the run and every condition holds on every graph flown from t = 0.
    Holds,
    /// The proof covers the run and some condition fails.
    Fails,
    /// The proof does not apply, for these reasons (config/src/coverage.rs): the conditions are
    /// evaluated all the same, and certify nothing.
    NotCovered(Vec<String>),
}

/// Every graph the run can fly at t = 0, labelled: `full`, the complete graph; the negotiated
/// modes, the bootstrap graph (config's `bootstrap_arcs`, flown until the first switch) and the
/// coordinator's first graph ([`initial_graph`]), when that differs from it.
pub fn flown_graphs(s: &Scenario) -> Result<Vec<(String, Graph)>, String> {
    let full = full_graph(s);
    if s.formation.topology == TopologyMode::Full {
        return Ok(vec![("full".into(), full)]);
    }
    let (first, certified) = initial_topology(s)?;
    let arcs = teleswarm_config::bootstrap_arcs(s);
    let boot: Graph = s
        .uav_ids()
        .into_iter()
        .map(|i| (i, arcs.iter().filter(|a| a.listener == i).map(|a| a.source).collect()))
        .collect();
    let label = if boot == full {
        "bootstrap (complete, until the first switch)"
    } else {
        "bootstrap (nearest, until the first switch)"
    };
    // The large-swarm computation can return a rigid graph it cannot certify is the lightest.
    let note = if certified { "" } else { "; rigid, not certified minimal" };
    let mut graphs = vec![(label.to_string(), boot.clone())];
    if first != boot {
        graphs.push((format!("initial {} (from the first switch{note})", s.formation.topology.name()), first));
    } else if !certified {
        graphs[0].0 = format!("{label}, also the initial {} graph{note}", s.formation.topology.name());
    }
    Ok(graphs)
}

/// The graph the formation starts with: for each UAV, the UAVs it hears. `full`: everyone; the
/// negotiated modes: the coordinator's first graph, computed from the planned initial positions
/// screened by the obstacles and the radio range, as the leader computes it at t = 0.
pub fn initial_graph(s: &Scenario) -> Result<Vec<(u16, Vec<u16>)>, String> {
    initial_topology(s).map(|(g, _)| g)
}

/// [`initial_graph`], and whether it is certified minimal (`full`: always).
fn initial_topology(s: &Scenario) -> Result<(Graph, bool), String> {
    if s.formation.topology == TopologyMode::Full {
        return Ok((full_graph(s), true));
    }
    let world = ObstacleWorld::new(&s.obstacles).map_err(|e| e.to_string())?;
    let positions: Vec<_> = s.uavs.iter().map(|u| (u.id, nalgebra::Vector3::from(u.initial_position_m))).collect();
    let (none, nobody) = (BTreeSet::new(), BTreeSet::new());
    let range_m = s.radio.range_m;
    let screen = Screen { world: &world, range_m, silent_pairs: &none, down: &nobody };
    // By id, not by a search of the list: above 100 UAVs the graph is near linear in n.
    let at: std::collections::BTreeMap<u16, nalgebra::Vector3<f64>> = positions.iter().copied().collect();
    let usable = |a: u16, b: u16| screen.check(a, &at[&a], b, &at[&b]).is_none();
    let t = Topology::compute(&positions, s.formation.leader, range_m, usable)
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
    Ok((s.uav_ids().into_iter().map(|i| (i, hears(i))).collect(), t.candidates.certified))
}

/// Theorem 1 for `s` (named `source` in the text): the master conditions, every graph's vertex
/// conditions, the verdict and the exit status.
pub fn check(s: &Scenario, source: &str) -> CheckOutcome {
    let mut t = String::new();
    let flown = match flown_graphs(s) {
        Ok(g) => g,
        Err(e) => {
            let _ = writeln!(t, "{source}: {e}");
            // What a run would cost does not need the graph: say it anyway (a flat swarm still runs).
            write_cost(&mut t, &Cost::of(s));
            let why = vec![format!("no initial graph: {e}")];
            return CheckOutcome { graphs: Vec::new(), verdict: Verdict::NotCovered(why), text: t, exit_code: 1 };
        }
    };
    let graphs: Vec<GraphCheck> = flown
        .iter()
        .map(|(label, g)| GraphCheck { label: label.clone(), hears: g.clone(), report: theorem1(s, g) })
        .collect();
    let cost = Cost::of(s);
    let links = |g: &GraphCheck| g.hears.iter().map(|(_, h)| h.len()).sum::<usize>();
    let _ = writeln!(
        t,
        "{source}: valid scenario `{}` ({} UAVs, topology {}, {} directed links at t = 0)",
        s.name,
        s.uavs.len(),
        s.formation.topology.name(),
        graphs.iter().map(links).map(|n| n.to_string()).collect::<Vec<_>>().join(" then ")
    );
    write_cost(&mut t, &cost);
    write_master(&mut t, s, &graphs[0].report);
    for g in &graphs {
        write_vertices(&mut t, g);
    }
    // The master conditions are the same on every graph: count them once.
    let failing = graphs[0].report.master.iter().filter(|c| !c.holds()).count()
        + graphs.iter().map(|g| vertex_failures(&g.report)).sum::<usize>();
    let why = teleswarm_config::coverage::not_covered(s, &flown);
    let verdict = if !why.is_empty() {
        Verdict::NotCovered(why)
    } else if failing == 0 {
        Verdict::Holds
    } else {
        Verdict::Fails
    };
    let exit_code = write_verdict(&mut t, s, &verdict, failing);
    CheckOutcome { graphs, verdict, text: t, exit_code }
}

/// The cost lines: envelopes, the estimated wall time, the warning for a large run.
fn write_cost(t: &mut String, cost: &Cost) {
    let _ = writeln!(t, "{}", cost.line());
    let _ = writeln!(t, "{}", cost.estimate());
    if let Some(w) = cost.warning() {
        let _ = writeln!(t, "{w}");
    }
}

/// How many vertex conditions of a report fail (each vertex has two: paper (45), conservative).
fn vertex_failures(r: &StabilityReport) -> usize {
    r.vertices.iter().map(|v| usize::from(v.paper_margin() <= 0.0) + usize::from(v.conservative_margin() <= 0.0)).sum()
}

/// The master/leader conditions (22.1) and (22.2), which do not depend on the graph, and whether
/// any P = p I, Q = q I would satisfy both.
fn write_master(t: &mut String, s: &Scenario, r: &StabilityReport) {
    let _ = writeln!(
        t,
        "Theorem 1 with P = {} I, Q = {} I, delta = {}, epsilon = {}, for the law as flown (variant {}):",
        s.stability.p,
        s.stability.q,
        s.stability.delta,
        s.stability.epsilon,
        crate::summary::label(&s.formation.variant)
    );
    let _ = writeln!(t, "  leader tracking gain in (22.2): k_s = {:.4} = {}", r.tracking_gain, r.tracking_gain_note);
    for c in &r.master {
        let _ = writeln!(t, "  {:<4} {}  value {:+.4}, margin {:+.4}", verdict(c.holds()), c.label, c.value, -c.value);
    }
    let f = master_feasibility(s);
    let _ = writeln!(
        t,
        "  some P = p I, Q = q I meets both iff alpha_m (m + alpha_s) > k_n k_s (Tbar_m1 + Tbar_1m)^2 k_m^2 / 4: {:.4} {} {:.4}{}",
        f.have,
        if f.feasible() { ">" } else { "<=" },
        f.need,
        if f.feasible() {
            format!(" (e.g. p = {:.4})", f.best_p)
        } else {
            " (none does: the gains must change)".to_string()
        }
    );
    let _ = writeln!(t, "  position gain in the vertex conditions: {:.4} = {}", r.position_gain, r.position_gain_note);
}

/// One graph's vertex conditions (45), both forms.
fn write_vertices(t: &mut String, g: &GraphCheck) {
    let _ = writeln!(t, "  graph {}: per vertex beta_i > required (margin = beta_i - required)", g.label);
    let _ = writeln!(t, "    {:<22} {:<26} {:<26}", "", "paper (45)", "conservative");
    let _ = writeln!(
        t,
        "    {:<6} {:>6} {:>8} {:>12} {:>8} {:<4} {:>12} {:>8} {:<4}",
        "vertex", "degree", "beta", "required", "margin", "", "required", "margin", ""
    );
    for v in &g.report.vertices {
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
}

/// The last lines: the certificate, or why there is none. Returns the exit status.
fn write_verdict(t: &mut String, s: &Scenario, v: &Verdict, failing: usize) -> i32 {
    match (v, s.stability.expect_unstable) {
        (Verdict::Holds, _) => {
            let _ = writeln!(t, "all conditions hold, on every graph flown from t = 0, and Theorem 1 covers this run");
            // The paper analyses the translational part only (section 3, before eq. 26).
            let _ = writeln!(
                t,
                "(its translational part: the yaw consensus, eqs 20-21 as corrected, is outside the proof)"
            );
            0
        }
        (Verdict::NotCovered(why), _) => {
            let _ = writeln!(t, "not covered by Theorem 1:");
            for w in why {
                let _ = writeln!(t, "  - {w}");
            }
            let _ = writeln!(
                t,
                "the conditions above ({failing} failing) are evaluated for the law as flown and certify nothing here"
            );
            0
        }
        (Verdict::Fails, true) => {
            let _ = writeln!(t, "some conditions fail, as the scenario expects (stability.expect_unstable = true)");
            0
        }
        (Verdict::Fails, false) => {
            let _ = writeln!(t, "some conditions FAIL (set stability.expect_unstable = true if this is intended)");
            1
        }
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
    // What every UAV shares is built once, as the in-process driver does (N times would cost
    // N surface samplings of the obstacles: seconds at a few hundred UAVs).
    let uav = |i: usize, e: &dyn std::fmt::Display| {
        err((format!("uavs[{i}]"), format!("uav{} cannot be built: {e}", s.uavs.get(i).map_or(0, |u| u.id))))
    };
    let setup = SwarmSetup::new(s).map_err(|e| uav(0, &e))?;
    for (i, u) in s.uavs.iter().enumerate() {
        AgentPeer::with_setup(s, u.id, &setup).map_err(|e| uav(i, &e))?;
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
