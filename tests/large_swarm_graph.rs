//! The coordinator and `check` above `DENSE_MAX_UAVS` UAVs, where the rigid graph is the
//! large-swarm computation's (agents/src/topology/choice.rs). Oracle: the dense greedy over every
//! usable pair (`min_weight_rigid_graph`), the graph they computed before; and when the large
//! computation cannot certify its graph, the negotiation's event and `check` say so.

use nalgebra::Vector3;
use std::collections::BTreeSet;
use teleswarm::scale_bench::lattice_scenario;
use teleswarm_agents::negotiation::Coordinator;
use teleswarm_agents::obstacles::ObstacleWorld;
use teleswarm_agents::topology::{DENSE_MAX_UAVS, Screen, Topology, min_weight_rigid_graph};
use teleswarm_config::Scenario;
use teleswarm_proto::{Body, PeerEvent, SimTime, TopologyVote};

type Edges = BTreeSet<(u16, u16)>;

fn planned(s: &Scenario) -> Vec<(u16, Vector3<f64>)> {
    s.uavs.iter().map(|u| (u.id, Vector3::from(u.initial_position_m))).collect()
}

/// The coordinator's first round at t = 0, every member voting yes: the committed graph as
/// undirected edges, and the `topology_epoch` event's detail.
fn committed(s: &Scenario) -> (Edges, String) {
    let world = ObstacleWorld::new(&s.obstacles).unwrap();
    let q = planned(s);
    let leader = s.formation.leader;
    let mut c = Coordinator::new(leader, s.formation.topology, world, s.radio.range_m, &s.negotiation, &q);
    let mut out = Vec::new();
    let at_leader = q.iter().find(|p| p.0 == leader).unwrap().1;
    c.step(SimTime::ZERO, at_leader, &mut out);
    let epoch = out
        .iter()
        .find_map(|o| match &o.body {
            Body::TopologyPrepare(p) => Some(p.epoch),
            _ => None,
        })
        .expect("a prepare at t = 0");
    let mut out = Vec::new();
    for &(id, _) in q.iter().filter(|p| p.0 != leader) {
        c.on_vote(&TopologyVote { epoch, id, accept: true }, SimTime::from_millis(100), &mut out);
    }
    let arcs = out
        .iter()
        .find_map(|o| match &o.body {
            Body::TopologyCommit(c) => Some(c.arcs.clone()),
            _ => None,
        })
        .expect("a commit once every member voted");
    let mut events: Vec<PeerEvent> = Vec::new();
    c.drain_events(&mut events);
    let detail = events.into_iter().find(|e| e.kind == "topology_epoch").expect("an epoch event").detail;
    (arcs.iter().map(|a| (a.listener.min(a.source), a.listener.max(a.source))).collect(), detail)
}

/// The dense greedy over every pair the coordinator's screen lets through, and whether
/// [`Topology::compute`] (what the coordinator and `check` call) took the large-swarm path.
fn dense(s: &Scenario) -> (Edges, bool) {
    let world = ObstacleWorld::new(&s.obstacles).unwrap();
    let q = planned(s);
    let (none, nobody) = (BTreeSet::new(), BTreeSet::new());
    let screen = Screen { world: &world, range_m: s.radio.range_m, silent_pairs: &none, down: &nobody };
    let at = |id: u16| q[id as usize - 1].1;
    let usable = |a: u16, b: u16| screen.check(a, &at(a), b, &at(b)).is_none();
    let g = min_weight_rigid_graph(&q, usable).unwrap();
    let t = Topology::compute(&q, s.formation.leader, s.radio.range_m, usable).unwrap();
    (g.edges.iter().map(|&(a, b, _)| (a, b)).collect(), t.candidates.nearest.is_some())
}

/// `check`'s initial graph as undirected edges.
fn checked(s: &Scenario) -> Edges {
    let g = teleswarm::check::initial_graph(s).unwrap();
    g.iter().flat_map(|(l, hears)| hears.iter().map(move |&h| ((*l).min(h), (*l).max(h)))).collect()
}

#[test]
fn above_the_threshold_the_coordinator_and_check_commit_the_dense_greedys_graph() {
    for n in [150, 200] {
        assert!(n > DENSE_MAX_UAVS, "the test must exercise the large-swarm path");
        let mut s = lattice_scenario(n, 1.0);
        for range_m in [None, Some(3.2)] {
            // 3.2 m: past every face diagonal of the jittered 2 m lattice (at most 3.12 m), short of
            // most body diagonals, so the range screens nearly every pair.
            s.radio.range_m = range_m;
            let (want, large) = dense(&s);
            assert_eq!(want.len(), 3 * n - 6, "n = {n}: minimally rigid");
            assert!(large, "n = {n}: above the threshold the graph is the large-swarm computation's");
            let (got, detail) = committed(&s);
            assert_eq!(got, want, "n = {n}, range {range_m:?}: the coordinator's graph");
            assert!(!detail.contains("not-certified"), "n = {n}: certified, and says nothing: {detail}");
            assert_eq!(checked(&s), want, "n = {n}, range {range_m:?}: check's graph");
        }
    }
}

#[test]
fn a_graph_the_large_computation_cannot_certify_is_reported_as_such() {
    // 600 UAVs and one 1 km away: certifying needs every pair within 1 km, all 179,700, more than
    // 256 per UAV (agents/src/topology/large_swarm.rs), so the graph is rigid but not certified.
    let mut s = lattice_scenario(600, 1.0);
    s.uavs[599].initial_position_m = [1000.0, 5.0, 7.0];
    s.formation.template_m[599] = [1000.0, 5.0, 7.0];
    let (got, detail) = committed(&s);
    assert_eq!(got.len(), 3 * 600 - 6, "rigid");
    let head = &detail[..detail.find("arcs=").unwrap()];
    assert!(detail.contains(" minimal=not-certified arcs="), "{head}");
    let graphs = teleswarm::check::flown_graphs(&s).unwrap();
    let initial = graphs.iter().find(|(label, _)| label.starts_with("initial")).expect("an initial graph");
    assert!(initial.0.contains("rigid, not certified minimal"), "{}", initial.0);
    // Without the outlier the same swarm is certified and check's label says nothing of it.
    let s = lattice_scenario(600, 1.0);
    assert!(!committed(&s).1.contains("not-certified"));
    let graphs = teleswarm::check::flown_graphs(&s).unwrap();
    assert!(graphs.iter().all(|(label, _)| !label.contains("certified")), "{graphs:?}");
}
