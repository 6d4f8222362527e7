//! The topology negotiation as state machines: the coordinator's decisions and the members' votes
//! and switches, driven message by message (no network, no physics).

use nalgebra::Vector3;
use std::collections::BTreeSet;
use teleswarm_agents::negotiation::{Coordinator, Member};
use teleswarm_agents::obstacles::ObstacleWorld;
use teleswarm_config::{Negotiation, ObstacleSpec, ShapeSpec, TopologyMode};
use teleswarm_proto::{
    Arc, Body, Outgoing, PeerEvent, PeerId, SimTime, TopologyCommit, TopologyPrepare, TopologyReport, TopologyVote,
};

type V = Vector3<f64>;

/// The paper's initial positions (section 5.2).
fn paper() -> Vec<(u16, V)> {
    vec![
        (1, V::new(3.0, 3.0, 2.5)),
        (2, V::new(0.0, 0.0, 0.0)),
        (3, V::new(6.0, 4.0, 0.0)),
        (4, V::new(0.0, 5.0, 0.0)),
        (5, V::new(5.0, 0.0, -1.0)),
    ]
}

fn s(t: f64) -> SimTime {
    SimTime::from_secs_f64(t)
}

fn coordinator(mode: TopologyMode, world: ObstacleWorld, planned: &[(u16, V)]) -> Coordinator {
    Coordinator::new(1, mode, world, None, &Negotiation::default(), planned)
}

fn no_obstacles() -> ObstacleWorld {
    ObstacleWorld::from_specs(&[]).unwrap()
}

fn prepares(out: &[Outgoing]) -> Vec<(PeerId, TopologyPrepare)> {
    out.iter()
        .filter_map(|o| match &o.body {
            Body::TopologyPrepare(p) => Some((o.dst, p.clone())),
            _ => None,
        })
        .collect()
}

fn commits(out: &[Outgoing]) -> Vec<(PeerId, TopologyCommit)> {
    out.iter()
        .filter_map(|o| match &o.body {
            Body::TopologyCommit(c) => Some((o.dst, c.clone())),
            _ => None,
        })
        .collect()
}

fn events(c: &mut Coordinator) -> Vec<PeerEvent> {
    let mut e = Vec::new();
    c.drain_events(&mut e);
    e
}

fn yes(epoch: u64, id: u16) -> TopologyVote {
    TopologyVote { epoch, id, accept: true }
}

fn report(id: u16, p: V, epoch: u64) -> TopologyReport {
    TopologyReport { id, epoch, position_m: p.into(), silent: vec![] }
}

/// Runs the initial round at t = 0 with every member voting yes at `t_vote`; returns the commit.
fn initial_round(c: &mut Coordinator, t_vote: f64) -> TopologyCommit {
    let mut out = Vec::new();
    c.step(SimTime::ZERO, paper()[0].1, &mut out);
    let p = prepares(&out);
    assert_eq!(p.len(), 4, "a prepare to each member but the leader: {out:?}");
    let epoch = p[0].1.epoch;
    let mut out = Vec::new();
    for id in 2..=5 {
        c.on_vote(&yes(epoch, id), s(t_vote), &mut out);
    }
    let cs = commits(&out);
    assert_eq!(cs.len(), 5, "a commit to every member, the leader included");
    cs[0].1.clone()
}

#[test]
fn initial_round_prepares_votes_and_commits_the_persistent_graph() {
    let mut c = coordinator(TopologyMode::Persistent, no_obstacles(), &paper());
    let mut out = Vec::new();
    c.step(SimTime::ZERO, paper()[0].1, &mut out);
    let p = prepares(&out);
    let dst: Vec<PeerId> = p.iter().map(|(d, _)| *d).collect();
    assert_eq!(dst, vec![PeerId::Uav(2), PeerId::Uav(3), PeerId::Uav(4), PeerId::Uav(5)]);
    let prep = &p[0].1;
    assert_eq!(prep.epoch, 1);
    assert_eq!(prep.switch_at, s(3.8), "switch_delay_s after the prepare");
    assert_eq!(prep.arcs.len(), 9, "3n - 6 directed links");
    // Out-degrees 0 (leader), 1, 2, 3, 3.
    let mut deg: Vec<usize> = (1..=5).map(|i| prep.arcs.iter().filter(|a| a.listener == i).count()).collect();
    assert_eq!(deg[0], 0, "the leader hears no one");
    deg.sort_unstable();
    assert_eq!(deg, vec![0, 1, 2, 3, 3]);
    // K5 minus UAV2-UAV3.
    assert!(!prep.arcs.iter().any(|a| (a.listener, a.source) == (2, 3) || (a.listener, a.source) == (3, 2)));
    // No commit before every vote is in.
    let mut out = Vec::new();
    for id in 2..=4 {
        c.on_vote(&yes(1, id), s(0.5), &mut out);
    }
    assert!(commits(&out).is_empty());
    c.on_vote(&yes(1, 5), s(1.25), &mut out);
    let cs = commits(&out);
    assert_eq!(cs.len(), 5);
    assert_eq!(cs[0].1.arcs, prep.arcs);
    assert_eq!(cs[0].1.switch_at, prep.switch_at);
    let ev = events(&mut c);
    let epoch = ev.iter().find(|e| e.kind == "topology_epoch").expect("an epoch event");
    assert!(epoch.detail.contains("epoch=1 reason=initial links=9"), "{}", epoch.detail);
    assert!(epoch.detail.contains("weight_m=45.934"), "{}", epoch.detail);
    assert!(epoch.detail.contains("agreement_s=1.25"), "{}", epoch.detail);
}

#[test]
fn min_weighted_mode_uses_every_edge_both_ways() {
    let mut c = coordinator(TopologyMode::MinWeighted, no_obstacles(), &paper());
    let commit = initial_round(&mut c, 1.0);
    assert_eq!(commit.arcs.len(), 18);
    for a in &commit.arcs {
        assert!(commit.arcs.contains(&Arc { listener: a.source, source: a.listener }), "{a:?} one way only");
    }
}

#[test]
fn a_member_that_does_not_vote_is_dropped_and_the_graph_recomputed_without_it() {
    let mut c = coordinator(TopologyMode::Persistent, no_obstacles(), &paper());
    let mut out = Vec::new();
    c.step(SimTime::ZERO, paper()[0].1, &mut out);
    let mut out = Vec::new();
    for id in [2, 3, 5] {
        c.on_vote(&yes(1, id), s(0.4), &mut out);
    }
    // Before the vote timeout (2.5 s): nothing.
    c.step(s(2.49), paper()[0].1, &mut out);
    assert!(prepares(&out).is_empty() && commits(&out).is_empty());
    // At each vote timeout the prepare goes again to uav4 only (vote_retries = 2), with a switch
    // time switch_delay (3.8 s) from then; a lost prepare or vote is not a failed member.
    // Everyone keeps reporting (uav4 too: its link to the leader works, only its vote is lost).
    let all_report = |c: &mut Coordinator, t: f64| {
        for id in 2..=5u16 {
            c.on_report(&report(id, paper()[id as usize - 1].1, 0), s(t));
        }
    };
    for (k, t) in [(1, 2.5), (2, 5.0)] {
        all_report(&mut c, t);
        let mut out = Vec::new();
        c.step(s(t), paper()[0].1, &mut out);
        let p = prepares(&out);
        assert_eq!(p.len(), 1, "t = {t}: {out:?}");
        assert_eq!((p[0].0, p[0].1.epoch, p[0].1.switch_at), (PeerId::Uav(4), 1, s(t + 3.8)));
        let ev = events(&mut c);
        assert_eq!(ev.len(), 1);
        assert_eq!(
            (ev[0].kind.as_str(), ev[0].detail.clone()),
            ("topology_retry", format!("epoch=1 retry={k} to=uav4"))
        );
    }
    // After the last retry's timeout: uav4 is failed, a new round among the four others starts at once.
    all_report(&mut c, 7.5);
    let mut out = Vec::new();
    c.step(s(7.5), paper()[0].1, &mut out);
    let ev = events(&mut c);
    assert!(ev.iter().any(|e| e.kind == "topology_timeout" && e.detail == "epoch=1 no_vote_from=uav4"), "{ev:?}");
    let p = prepares(&out);
    assert_eq!(p.iter().map(|(d, _)| *d).collect::<Vec<_>>(), vec![PeerId::Uav(2), PeerId::Uav(3), PeerId::Uav(5)]);
    let prep = &p[0].1;
    assert_eq!(prep.epoch, 2);
    assert_eq!(prep.arcs.len(), 3 * 4 - 6, "3(n-1) - 6 directed links without uav4");
    assert!(prep.arcs.iter().all(|a| a.listener != 4 && a.source != 4));
    let mut out = Vec::new();
    for id in [2, 3, 5] {
        c.on_vote(&yes(2, id), s(8.0), &mut out);
    }
    assert_eq!(commits(&out).len(), 4);
    let ev = events(&mut c);
    // Nothing was committed before: the first graph is still the initial one, without uav4.
    assert!(
        ev.iter().any(|e| e.kind == "topology_epoch" && e.detail.contains("epoch=2 reason=initial links=6")),
        "{ev:?}"
    );
    // uav4 reports again after its failure: it rejoins at the next decision.
    c.on_report(&report(4, paper()[3].1, 0), s(8.5));
    for id in [2, 3, 5] {
        c.on_report(&report(id, paper()[id as usize - 1].1, 2), s(8.5));
    }
    let mut out = Vec::new();
    c.step(s(8.6), paper()[0].1, &mut out);
    let p = prepares(&out);
    assert_eq!(p.len(), 4, "uav4 is asked again");
    assert_eq!(p[0].1.arcs.len(), 9);
}

#[test]
fn a_refused_prepare_aborts_the_round() {
    let mut c = coordinator(TopologyMode::Persistent, no_obstacles(), &paper());
    let mut out = Vec::new();
    c.step(SimTime::ZERO, paper()[0].1, &mut out);
    let mut out = Vec::new();
    c.on_vote(&yes(1, 2), s(0.3), &mut out);
    c.on_vote(&TopologyVote { epoch: 1, id: 3, accept: false }, s(0.4), &mut out);
    for id in [4, 5] {
        c.on_vote(&yes(1, id), s(0.5), &mut out);
    }
    assert!(commits(&out).is_empty(), "a refusal means no commit");
    let ev = events(&mut c);
    assert!(ev.iter().any(|e| e.kind == "topology_abort" && e.detail == "epoch=1 refused_by=uav3"), "{ev:?}");
    // The next period tries again with a new epoch.
    let mut out = Vec::new();
    c.step(s(1.0), paper()[0].1, &mut out);
    assert_eq!(prepares(&out)[0].1.epoch, 2);
}

/// The formation of the paper's template around a leader position, scaled by `k` in the plane.
fn pyramid(leader: V, k: f64) -> Vec<(u16, V)> {
    let d = [[0.0, 0.0, 0.0], [-1.0, -1.0, -2.0], [1.0, 1.0, -2.0], [-1.0, 1.0, -2.0], [1.0, -1.0, -2.0]];
    d.iter().enumerate().map(|(i, o)| (i as u16 + 1, leader + V::new(k * o[0], k * o[1], o[2]))).collect()
}

fn commit_at(c: &mut Coordinator, positions: &[(u16, V)], t: f64) -> Option<TopologyCommit> {
    for &(id, p) in &positions[1..] {
        c.on_report(&report(id, p, 1), s(t));
    }
    let mut out = Vec::new();
    c.step(s(t), positions[0].1, &mut out);
    let p = prepares(&out);
    let epoch = p.first()?.1.epoch;
    let mut out = Vec::new();
    for (dst, _) in &p {
        let PeerId::Uav(id) = *dst else { unreachable!() };
        c.on_vote(&yes(epoch, id), s(t + 0.5), &mut out);
    }
    commits(&out).first().map(|(_, c)| c.clone())
}

fn has_pair(arcs: &[Arc], a: u16, b: u16) -> bool {
    arcs.iter().any(|x| (x.listener, x.source) == (a, b) || (x.listener, x.source) == (b, a))
}

#[test]
fn hysteresis_keeps_the_graph_until_the_new_one_is_clearly_lighter() {
    let start = pyramid(V::zeros(), 1.0);
    let mut c = coordinator(TopologyMode::Persistent, no_obstacles(), &start);
    let first = commit_at(&mut c, &start, 0.0).expect("initial commit");
    // The square's two diagonals are equally long: the graph holds one of them.
    let (kept, dropped) = if has_pair(&first.arcs, 4, 5) { ((4, 5), (2, 3)) } else { ((2, 3), (4, 5)) };
    assert!(has_pair(&first.arcs, kept.0, kept.1) && !has_pair(&first.arcs, dropped.0, dropped.1));
    // Stretch the kept diagonal by 0.2 m: the other one is now shorter, so the minimum-weight graph
    // changes, but it is lighter by far less than the 10 % hysteresis: no switch.
    let mut skewed = pyramid(V::new(1.0, 0.0, 0.0), 1.0);
    let (a, b) = (skewed[kept.0 as usize - 1].1, skewed[kept.1 as usize - 1].1);
    skewed[kept.0 as usize - 1].1 = a + 0.2 * (a - b).normalize();
    let candidate = teleswarm_agents::topology::Topology::compute(&skewed, 1, None, |_, _| true).unwrap();
    let has = |t: &teleswarm_agents::topology::Topology, (x, y): (u16, u16)| {
        t.edges.iter().any(|e| (e.listener, e.source) == (x, y) || (e.listener, e.source) == (y, x))
    };
    assert!(has(&candidate, dropped) && !has(&candidate, kept), "the lighter graph swaps the diagonals");
    assert!(commit_at(&mut c, &skewed, 1.0).is_none(), "within the hysteresis: the graph stays");
    // A geometry where another graph is lighter by far: UAV2 strays 8 m away, so that dropping one
    // of its long edges instead of the short diagonal saves more than 10 %.
    let mut moved = pyramid(V::new(2.0, 0.0, 0.0), 1.0);
    moved[1].1 += V::new(0.0, -8.0, 0.0);
    let next = commit_at(&mut c, &moved, 2.0).expect("a re-optimization");
    assert_ne!(next.arcs, first.arcs);
    let ev = events(&mut c);
    assert!(ev.iter().any(|e| e.kind == "topology_epoch" && e.detail.contains("reason=re-optimization")), "{ev:?}");
    // The same geometry again: nothing to do (no flapping).
    assert!(commit_at(&mut c, &moved, 3.0).is_none());
}

#[test]
fn an_edge_that_loses_line_of_sight_is_switched_away_at_once() {
    // A wall between UAV2 and UAV5 (x in [-0.1, 0.1] at y = -1, z = -2 of the pyramid at the origin)
    // appears only when the formation is at x = 10: a wall at x = 10 crossing y = -1.
    let wall = ObstacleSpec {
        name: "wall".into(),
        flux: 1.0,
        parts: vec![ShapeSpec::Cuboid { center_m: [10.0, -1.0, -2.0], half_extents_m: [0.05, 0.3, 0.3] }],
    };
    let world = ObstacleWorld::from_specs(&[wall]).unwrap();
    let start = pyramid(V::zeros(), 1.0);
    let mut c = coordinator(TopologyMode::Persistent, world, &start);
    let first = commit_at(&mut c, &start, 0.0).expect("initial commit");
    assert!(has_pair(&first.arcs, 2, 5));
    let at_wall = pyramid(V::new(10.0, 0.0, 0.0), 1.0);
    let next = commit_at(&mut c, &at_wall, 1.0).expect("an obstacle switch");
    assert!(!has_pair(&next.arcs, 2, 5));
    assert_eq!(next.arcs.len(), 9);
    let ev = events(&mut c);
    assert!(ev.iter().any(|e| e.kind == "topology_epoch" && e.detail.contains("reason=obstacle")), "{ev:?}");
}

#[test]
fn a_member_that_stops_reporting_is_lost() {
    let start = pyramid(V::zeros(), 1.0);
    let mut c = coordinator(TopologyMode::Persistent, no_obstacles(), &start);
    commit_at(&mut c, &start, 0.0).expect("initial commit");
    // Everyone but uav5 keeps reporting; its last report is the one at t = 0.
    for k in 1..=2 {
        let t = k as f64;
        for &(id, p) in &start[1..4] {
            c.on_report(&report(id, p, 1), s(t));
        }
        let mut out = Vec::new();
        c.step(s(t), start[0].1, &mut out);
        assert!(prepares(&out).is_empty(), "t = {t}: uav5 is not lost before the member timeout (2.5 s)");
    }
    for &(id, p) in &start[1..4] {
        c.on_report(&report(id, p, 1), s(3.0));
    }
    let mut out = Vec::new();
    c.step(s(3.0), start[0].1, &mut out);
    let p = prepares(&out);
    assert_eq!(p.len(), 3);
    assert!(p[0].1.arcs.iter().all(|a| a.listener != 5 && a.source != 5));
}

#[test]
fn member_votes_switches_at_the_agreed_time_and_reports_silent_sources() {
    let all: BTreeSet<Arc> = (1..=3u16)
        .flat_map(|l| (1..=3u16).filter(move |&s| s != l).map(move |s| Arc { listener: l, source: s }))
        .collect();
    let mut m = Member::new(2, all, s(1.5));
    assert_eq!(m.sources(), vec![1, 3]);
    let arcs = vec![Arc { listener: 2, source: 1 }, Arc { listener: 3, source: 2 }];
    let prep = TopologyPrepare { epoch: 1, switch_at: s(3.8), arcs: arcs.clone() };
    assert!(m.on_prepare(&prep, s(0.5)).accept);
    assert!(m.on_prepare(&prep, s(0.6)).accept, "a prepare sent again gets the same answer");
    m.on_commit(&TopologyCommit { epoch: 1, switch_at: s(3.8), arcs });
    assert_eq!(m.pending_listeners(), [3], "make-before-break: send to the new listener from the commit on");
    assert_eq!(m.pending_sources(), [1]);
    assert!(!m.advance(s(3.799)));
    assert_eq!(m.epoch().number, 0);
    m.heard(1, s(3.7));
    assert!(m.advance(s(3.8)));
    assert_eq!(m.epoch().number, 1);
    assert_eq!(m.sources(), vec![1]);
    assert_eq!(m.listeners(), vec![3]);
    // uav1 last heard at 3.7, before the switch at 3.8: silent 1.5 s after the switch.
    assert!(m.silent(s(5.3)).is_empty());
    assert_eq!(m.silent(s(5.301)), vec![1]);
    let r = m.report(s(6.0), [1.0, 2.0, 3.0]);
    assert_eq!((r.id, r.epoch, r.silent.clone()), (2, 1, vec![1]));
    // A graph that makes it hear the silent source is refused; an older epoch too.
    let bad = TopologyPrepare { epoch: 2, switch_at: s(9.0), arcs: vec![Arc { listener: 2, source: 1 }] };
    assert!(!m.on_prepare(&bad, s(6.0)).accept);
    let old = TopologyPrepare { epoch: 1, switch_at: s(9.0), arcs: vec![] };
    assert!(!m.on_prepare(&old, s(6.0)).accept);
    // A commit of an older epoch is ignored.
    m.on_commit(&TopologyCommit { epoch: 1, switch_at: s(7.0), arcs: vec![] });
    assert!(!m.advance(s(8.0)));
}

/// The arcs among `ids` where everyone hears everyone (a member's bootstrap graph).
fn complete(ids: &[u16]) -> BTreeSet<Arc> {
    ids.iter()
        .flat_map(|&l| ids.iter().filter(move |&&s| s != l).map(move |&s| Arc { listener: l, source: s }))
        .collect()
}

/// uav4 flies epoch 1, then goes quiet and is left out of epoch 2 (committed at 3.5 s, switch at
/// 6.8 s, sent to the others only). Returns the coordinator, uav4's member state (still in epoch
/// 1, every source silent) and the commit of epoch 2.
fn left_out() -> (Coordinator, Member, TopologyCommit) {
    let mut c = coordinator(TopologyMode::Persistent, no_obstacles(), &paper());
    let first = initial_round(&mut c, 1.0);
    let mut m4 = Member::new(4, complete(&[1, 2, 3, 4, 5]), s(1.5));
    let prepare = TopologyPrepare { epoch: first.epoch, switch_at: first.switch_at, arcs: first.arcs.clone() };
    assert!(m4.on_prepare(&prepare, s(0.5)).accept);
    m4.on_commit(&first);
    assert!(m4.advance(s(3.8)));
    let others = |c: &mut Coordinator, t: f64, epoch: u64| {
        for id in [2, 3, 5] {
            c.on_report(&report(id, paper()[id as usize - 1].1, epoch), s(t));
        }
    };
    let mut out = Vec::new();
    for t in [1.0, 2.0] {
        others(&mut c, t, 0);
        c.step(s(t), paper()[0].1, &mut out);
    }
    others(&mut c, 3.0, 0);
    let mut out = Vec::new();
    c.step(s(3.0), paper()[0].1, &mut out);
    let p = prepares(&out);
    assert_eq!(p.len(), 3, "uav4 is lost after the member timeout: {p:?}");
    let mut out = Vec::new();
    for id in [2, 3, 5] {
        c.on_vote(&yes(p[0].1.epoch, id), s(3.5), &mut out);
    }
    let cs = commits(&out);
    assert!(cs.iter().all(|(d, _)| *d != PeerId::Uav(4)), "the commit goes to the graph's members only");
    let second = cs[0].1.clone();
    assert_eq!((second.epoch, second.switch_at), (2, s(6.8)));
    for t in [4.0, 5.0, 6.0] {
        others(&mut c, t, 1);
        c.step(s(t), paper()[0].1, &mut Vec::new());
    }
    assert!(!m4.silent(s(7.0)).is_empty(), "uav4's epoch-1 sources stopped sending to it");
    (c, m4, second)
}

#[test]
fn a_member_left_out_of_the_graph_that_refuses_gets_the_committed_graph_and_rejoins() {
    // Without the commit of the graph it was left out of, uav4 would judge silence against epoch 1
    // and refuse every graph that makes it hear anyone: a livelock (seen after burst loss).
    let (mut c, mut m4, second) = left_out();
    for id in [2, 3, 5] {
        c.on_report(&report(id, paper()[id as usize - 1].1, 2), s(7.0));
    }
    c.on_report(&report(4, paper()[3].1, 1), s(7.0));
    let mut out = Vec::new();
    c.step(s(7.0), paper()[0].1, &mut out);
    assert!(commits(&out).is_empty(), "7.0 s is within vote_timeout of the switch: no catch-up yet");
    let p = prepares(&out);
    assert_eq!(p.len(), 4, "the rejoin is proposed to uav4 too");
    // The first graph after the one it missed: uav4 takes it (it missed a round), but uav2 refuses.
    assert!(m4.on_prepare(&p[0].1, s(7.1)).accept);
    let mut out = Vec::new();
    c.on_vote(&TopologyVote { epoch: p[0].1.epoch, id: 2, accept: false }, s(7.2), &mut out);
    assert!(commits(&out).is_empty(), "uav2 flies the committed graph: no catch-up for it");
    // The next round follows the one uav4 voted on: it judges silence against epoch 1 and refuses.
    c.on_report(&report(4, paper()[3].1, 1), s(7.9));
    let mut out = Vec::new();
    c.step(s(8.0), paper()[0].1, &mut out);
    let p = prepares(&out);
    assert_eq!(p.len(), 4);
    let vote = m4.on_prepare(&p[0].1, s(8.1));
    assert!(!vote.accept, "uav4 refuses: it would hear sources silent in its own (old) graph");
    let mut out = Vec::new();
    c.on_vote(&vote, s(8.2), &mut out);
    assert_eq!(commits(&out), vec![(PeerId::Uav(4), second.clone())], "the refusal gets it the committed graph");
    m4.on_commit(&second);
    assert!(m4.advance(s(8.3)), "the switch time is past: at once");
    assert_eq!((m4.epoch().number, m4.sources()), (2, vec![]));
    c.on_report(&report(4, paper()[3].1, 2), s(8.8));
    let mut out = Vec::new();
    c.step(s(9.0), paper()[0].1, &mut out);
    let p = prepares(&out);
    assert_eq!(p.len(), 4);
    assert!(m4.on_prepare(&p[0].1, s(9.1)).accept, "judged against the graph the others fly, nothing is silent");
    let mut out = Vec::new();
    for id in [2, 3, 5] {
        c.on_vote(&yes(p[0].1.epoch, id), s(9.2), &mut out);
    }
    c.on_vote(&yes(p[0].1.epoch, 4), s(9.3), &mut out);
    let cs = commits(&out);
    assert_eq!(cs.len(), 5, "committed with uav4 back in");
    assert_eq!(cs[0].1.arcs.len(), 9);
}

#[test]
fn a_member_still_behind_long_after_the_switch_is_sent_the_committed_graph() {
    let (mut c, _m4, second) = left_out();
    // Reported at 9.4 s, after switch (6.8 s) + vote timeout (2.5 s): it was sent after the switch.
    for t in [7.0, 8.0, 9.4] {
        for id in [2, 3, 5] {
            c.on_report(&report(id, paper()[id as usize - 1].1, 2), s(t));
        }
    }
    c.on_report(&report(4, paper()[3].1, 1), s(9.4));
    let mut out = Vec::new();
    c.step(s(9.4), paper()[0].1, &mut out);
    assert!(commits(&out).contains(&(PeerId::Uav(4), second)), "{out:?}");
    // Members that fly the committed graph are never sent it again.
    assert!(commits(&out).iter().all(|(d, _)| *d == PeerId::Uav(4)));
}
