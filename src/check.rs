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

/// Above this many envelopes over a run, `check` warns: about 28 times the default scenario's
/// 0.72 million (docs/scenario.md, "Limits"; its wall time is in README.md).
pub const COST_WARN_ENVELOPES: f64 = 2e7;

/// Wall time per envelope of an in-process run of a generated grid of 50 UAVs (rows of 8, 2 m
/// apart, 4 s simulated), in microseconds: `timed s` x 1e6 / envelopes sent, the `us/env` column of
/// `teleswarm bench virtual`'s row `grid50 inproc lookahead` on the project's 2-core machine
/// (docs/performance.md, "Per-envelope cost"). Every cost of the run is charged to its
/// envelopes, physics included.
pub const INPROC_US_PER_ENVELOPE: f64 = 1.8;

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
    /// operator's commands, the leader's feedback and, when the topology is negotiated, every
    /// member's report to the leader (N - 1 per `negotiation.report_period_s`). A switch of graph
    /// adds a prepare, a vote and a commit per member, which this leaves out.
    pub envelopes_per_s: f64,
    /// Physics steps of the run (every peer takes each).
    pub steps: f64,
    /// Envelopes over the whole run at that rate.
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
        let reports = match s.formation.topology {
            TopologyMode::Full => 0.0,
            _ => n.saturating_sub(1) as f64 / s.negotiation.report_period_s,
        };
        // `operator.feedback = "swarm-force"`: every UAV reports its environment force to the operator.
        let environment = match s.operator.feedback {
            teleswarm_config::Feedback::LeaderVelocity => 0.0,
            teleswarm_config::Feedback::SwarmForce => (n as u64 * s.operator.swarm_force.report_rate_hz as u64) as f64,
        };
        let envelopes_per_s = (links as f64) * t.control_rate_hz as f64
            + (t.command_rate_hz + t.feedback_rate_hz) as f64
            + reports
            + environment;
        Cost {
            uavs: n,
            links,
            envelopes_per_s,
            steps: (s.duration_s * 1000.0 / t.physics_step_ms as f64).ceil(),
            envelopes: envelopes_per_s * s.duration_s,
        }
    }

    /// The one-line count `check` prints.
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

    /// In-process wall time at [`INPROC_US_PER_ENVELOPE`], s.
    pub fn estimated_inproc_wall_s(&self) -> f64 {
        self.envelopes * INPROC_US_PER_ENVELOPE * 1e-6
    }

    /// The estimated wall time line.
    pub fn estimate(&self) -> String {
        let per_sim_s = self.envelopes_per_s * INPROC_US_PER_ENVELOPE * 1e-6;
        format!(
            "estimated wall time in process: about {:.0} s ({:.2} s per simulated second) = the envelopes above x {INPROC_US_PER_ENVELOPE} us, the wall time per envelope `teleswarm bench virtual` measured for 50 UAVs in process on a 2-core machine (docs/performance.md); an estimate, not a bound: the cost per envelope moves with the machine, its load and the swarm's size (about 3 us at 200 UAVs and 6-8 us at 1,000 in `teleswarm bench scale`), and a run over Zenoh is slower",
            self.estimated_inproc_wall_s(),
            per_sim_s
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
        assert_eq!(cost.estimated_inproc_wall_s(), cost.envelopes * INPROC_US_PER_ENVELOPE * 1e-6);
        assert!(cost.estimate().contains("an estimate, not a bound"), "{}", cost.estimate());
        // The state on every link, the commands, the feedback, 49 members' reports at 1 Hz.
        assert_eq!(cost.envelopes_per_s, (nearest * 200 + 30 + 200 + 49) as f64);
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
