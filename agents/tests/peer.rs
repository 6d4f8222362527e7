//! The UAV peer (agents/src/peer.rs) as a driver sees it: the k_n mapping of the leader's
//! command (ERRATA eq. 14), the failsafes (a stale command is no command, a stale neighbour
//! does not steer) and which neighbour sample counts (the newest by send time).

use nalgebra::Vector3;
use teleswarm_agents::AgentPeer;
use teleswarm_config::{Scenario, TopologyMode, default_scenario};
use teleswarm_proto::{
    Body, Envelope, MasterCommand, Observation, Outgoing, PROTOCOL_VERSION, Peer, PeerId, SimTime, UavState,
};

/// The default scenario with every UAV hearing every other (no negotiation) and no obstacles,
/// so that the only forces are the formation controller's.
fn scenario() -> Scenario {
    let mut s = default_scenario();
    s.formation.topology = TopologyMode::Full;
    s.obstacles.list.clear();
    s
}

fn envelope(src: PeerId, seq: u64, sent_at: SimTime, body: Body) -> Envelope {
    Envelope { version: PROTOCOL_VERSION, run_id: 7, src, seq, sent_at, body }
}

fn command(seq: u64, sent_at: SimTime, q_m: [f64; 3]) -> Envelope {
    envelope(PeerId::Operator, seq, sent_at, Body::MasterCommand(MasterCommand { stylus_position_m: q_m }))
}

fn state(id: u16, seq: u64, sent_at: SimTime, position_m: [f64; 3]) -> Envelope {
    let body = Body::UavState(UavState {
        id,
        position_m,
        velocity_m_s: [0.0; 3],
        reference_velocity_m_s: [0.0; 3],
        yaw_rad: 0.0,
    });
    envelope(PeerId::Uav(id), seq, sent_at, body)
}

fn ms(k: u64) -> SimTime {
    SimTime::from_millis(k)
}

/// The leader's commanded velocity as it reports it (`None` for a follower).
fn commanded(peer: &AgentPeer) -> Option<Vector3<f64>> {
    match peer.observe() {
        Observation::Uav { commanded_velocity_m_s, .. } => commanded_velocity_m_s.map(Vector3::from),
        other => panic!("a UAV observed {other:?}"),
    }
}

/// Trace columns of `peer` by name, at its last tick.
fn trace(peer: &AgentPeer, names: [&str; 3]) -> Vector3<f64> {
    let columns = peer.trace_columns();
    let mut row = Vec::new();
    peer.trace_row(&mut row);
    Vector3::from_fn(|i, _| row[columns.iter().position(|c| c == names[i]).expect("a trace column")])
}

/// The reference velocity in the states the peer sent in `out` (all equal).
fn broadcast_reference(out: &[Outgoing]) -> Option<Vector3<f64>> {
    out.iter().find_map(|o| match &o.body {
        Body::UavState(s) => Some(Vector3::from(s.reference_velocity_m_s)),
        _ => None,
    })
}

#[test]
fn the_leader_flies_at_k_n_times_the_stylus_position() {
    // A k_n other than the paper's 10, so that a constant written into the code would show.
    for k_n in [10.0, 7.0] {
        let mut s = scenario();
        s.gains.k_n = k_n;
        let leader = s.formation.leader;
        let mut peer = AgentPeer::new(&s, leader).unwrap();
        let q_m = [0.03, -0.01, 0.02];
        let mut out = Vec::new();
        peer.step(ms(0), &[command(0, ms(0), q_m)], &mut out);
        let expected = k_n * Vector3::from(q_m);
        // Eq. (14) as corrected: r_s = k_n q_m, the stylus POSITION times k_n, in world axes.
        assert_eq!(commanded(&peer), Some(expected), "k_n = {k_n}");
        assert_eq!(trace(&peer, ["rref_x", "rref_y", "rref_z"]), expected, "the reference it flies by");
        assert_eq!(broadcast_reference(&out), Some(expected), "the reference it relays to the followers");
        // The leader law pulls it toward r_s: its force points along the command (it is at rest).
        let f = trace(&peer, ["fx", "fy", "fz"]);
        assert!(f.normalize().dot(&expected.normalize()) > 0.99, "force {f} for command {expected}");

        // A follower takes no command: it is not the operator's to steer.
        let mut follower = AgentPeer::new(&s, 2).unwrap();
        follower.step(ms(0), &[command(0, ms(0), q_m)], &mut out);
        assert_eq!(commanded(&follower), None);
        assert_eq!(trace(&follower, ["rref_x", "rref_y", "rref_z"]), Vector3::zeros());
    }
}

#[test]
fn a_command_older_than_the_timeout_is_no_command_and_the_leader_comes_to_rest() {
    let s = scenario();
    let timeout_ms = (s.failsafe.command_timeout_s * 1000.0).round() as u64;
    let mut peer = AgentPeer::new(&s, s.formation.leader).unwrap();
    let (newer, older) = ([0.05, 0.0, 0.0], [-0.05, 0.02, 0.0]);
    let r = s.gains.k_n * Vector3::from(newer);
    let mut out = Vec::new();
    let mut speed_at_expiry = 0.0;
    for k in 0..=4000 {
        let inbox = match k {
            100 => vec![command(0, ms(100), newer)],
            // Reordered by the network: sent before the one in use, so it is dropped.
            200 => vec![command(1, ms(50), older)],
            _ => vec![],
        };
        out.clear();
        peer.step(ms(k), &inbox, &mut out);
        let c = commanded(&peer).unwrap();
        if (100..=100 + timeout_ms).contains(&k) {
            assert_eq!(c, r, "at {k} ms the command sent at 100 ms is fresh");
        } else {
            // Before the first command and once it is older than the timeout: hold still.
            assert_eq!(c, Vector3::zeros(), "at {k} ms there is no fresh command");
        }
        if k == 100 + timeout_ms {
            speed_at_expiry = trace(&peer, ["vx", "vy", "vz"]).norm();
        }
    }
    // It was flying toward r_s (time constant (m + alpha_s)/(k_s + beta) = 0.45 s, so ~0.8 r
    // after 1 s); 3 s after the command expired it has come to rest (e^-6.6).
    assert!(speed_at_expiry > 0.5 * r.norm(), "the command moved the leader: {speed_at_expiry} m/s");
    let v = trace(&peer, ["vx", "vy", "vz"]).norm();
    println!("speed when the command expired {speed_at_expiry} m/s (r_s = {} m/s), 3 s later {v} m/s", r.norm());
    assert!(v < 0.05 * speed_at_expiry, "the leader should hold still without commands: {v} m/s");
}

/// A follower (uav2) hears uav1 displaced by 2 m from its template place; `extra` is delivered
/// at 10 ms. Returns, per control instant (every 5 ms) up to 3 s, the force minus what the
/// controller gives with no neighbour at all (-beta v: relative damping with r_hat = 0), and
/// every trace row.
fn follower_with_a_displaced_neighbour(s: &Scenario, extra: Option<Envelope>) -> (Vec<(u64, f64)>, Vec<Vec<f64>>) {
    let mut peer = AgentPeer::new(s, 2).unwrap();
    let p1 = Vector3::from(s.uavs[1].initial_position_m) + Vector3::from(s.desired_offset(1, 2));
    let displaced: [f64; 3] = (p1 + Vector3::new(2.0, 0.0, 0.0)).into();
    let (mut excess, mut rows, mut out) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=3000 {
        let inbox: Vec<Envelope> = match k {
            5 => vec![state(1, 0, ms(4), displaced)],
            10 => extra.clone().into_iter().collect(),
            _ => vec![],
        };
        out.clear();
        peer.step(ms(k), &inbox, &mut out);
        let mut row = Vec::new();
        peer.trace_row(&mut row);
        rows.push(row);
        if k % 5 == 0 {
            let (f, v) = (trace(&peer, ["fx", "fy", "fz"]), trace(&peer, ["vx", "vy", "vz"]));
            excess.push((k, (f + s.gains.beta * v).norm()));
        }
    }
    (excess, rows)
}

#[test]
fn a_neighbour_steers_only_while_fresh_and_only_by_its_newest_sample() {
    let s = scenario();
    let timeout_ms = (s.failsafe.neighbour_timeout_s * 1000.0).round() as u64;
    // An older sample of uav1 (sent at 2 ms, before the one sent at 4 ms), displaced another way
    // and delivered after the newer one: it must change nothing.
    let p1 = Vector3::from(s.uavs[1].initial_position_m) + Vector3::from(s.desired_offset(1, 2));
    let stale = state(1, 1, ms(2), (p1 + Vector3::new(0.0, -2.0, 0.0)).into());
    let (excess, rows) = follower_with_a_displaced_neighbour(&s, Some(stale.clone()));
    let (_, alone) = follower_with_a_displaced_neighbour(&s, None);
    assert!(rows == alone, "an older sample delivered later must not replace the newest");

    let fresh = |k: &u64| (5..=4 + timeout_ms).contains(k);
    let weakest = excess.iter().filter(|(k, _)| fresh(k)).map(|&(_, e)| e).fold(f64::INFINITY, f64::min);
    println!("weakest pull of the fresh neighbour: {weakest} N");
    for (k, e) in excess {
        if fresh(&k) {
            // The 2 m displacement pulls with k_c (and k_v) on top of the damping.
            assert!(e > 0.5 * 2.0 * s.gains.k_c, "at {k} ms the neighbour (sent at 4 ms) is fresh: excess {e} N");
        } else {
            // Failsafe: no fresh neighbour, so only the damping: it hovers where it is.
            assert!(e < 1e-12, "at {k} ms no neighbour should steer: excess {e} N");
        }
    }
    // The older sample alone would have steered differently: the comparison above has teeth.
    let mut peer = AgentPeer::new(&s, 2).unwrap();
    let mut out = Vec::new();
    peer.step(ms(0), &[], &mut out);
    let before = trace(&peer, ["fx", "fy", "fz"]);
    let mut with_stale = AgentPeer::new(&s, 2).unwrap();
    with_stale.step(ms(0), &[stale], &mut out);
    assert!((trace(&with_stale, ["fx", "fy", "fz"]) - before).norm() > 1e-3);
}

/// A small deterministic generator for the delays below (a 64-bit LCG's high bits).
fn delays_ms(seed: u64, n: usize, max_ms: u64) -> Vec<u64> {
    let mut x = seed;
    (0..n)
        .map(|_| {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 33) % (max_ms + 1)
        })
        .collect()
}

#[test]
fn information_age_is_the_age_of_the_newest_sample_at_each_control_instant() {
    let s = scenario();
    let timeout_ms = (s.failsafe.neighbour_timeout_s * 1000.0).round() as u64;
    // uav1 sends every 5 ms, each state with its own delay in [0, 300] ms, so arrivals overtake
    // each other; uav3 sends every 10 ms with a constant 20 ms. uav2 listens for 2 s.
    let (end_ms, max_delay) = (2000u64, 300u64);
    assert!(max_delay < timeout_ms, "every sample stays fresh, so every newest one steers");
    let d1 = delays_ms(11, (end_ms / 5) as usize, max_delay);
    let mut sends: Vec<(u16, u64, u64)> = (0..end_ms / 5).map(|k| (1, 5 * k, 5 * k + d1[k as usize])).collect();
    sends.extend((0..end_ms / 10).map(|k| (3, 10 * k, 10 * k + 20)));
    let mut peer = AgentPeer::new(&s, 2).unwrap();
    let mut out = Vec::new();
    // Brute force: at each control instant, the newest send time among what has arrived.
    let mut expected: Vec<(u16, u64)> = Vec::new();
    for t in 0..=end_ms {
        let inbox: Vec<Envelope> = sends
            .iter()
            .enumerate()
            .filter(|(_, (_, _, at))| *at == t)
            .map(|(seq, &(id, sent, _))| state(id, seq as u64, ms(sent), s.uavs[id as usize - 1].initial_position_m))
            .collect();
        out.clear();
        peer.step(ms(t), &inbox, &mut out);
        // A control instant is one at which uav2 broadcasts its state.
        if out.iter().any(|o| matches!(o.body, Body::UavState(_))) {
            for id in [1u16, 3] {
                let newest = sends.iter().filter(|&&(j, _, at)| j == id && at <= t).map(|&(_, sent, _)| sent).max();
                if let Some(sent) = newest {
                    expected.push((id, t - sent));
                }
            }
        }
    }
    let ages = peer.information_age();
    let by_source = ages.by_source();
    assert_eq!(by_source.len(), 2, "{ages:?}");
    for id in [1u16, 3] {
        let mine: Vec<u64> = expected.iter().filter(|(j, _)| *j == id).map(|&(_, a)| a).collect();
        let h = by_source[&PeerId::Uav(id)];
        assert_eq!(h.total(), mine.len() as u64, "uav{id}: one age per control instant");
        let sum: u64 = mine.iter().sum();
        assert_eq!(h.mean(), Some(SimTime::from_nanos(sum * 1_000_000 / mine.len() as u64)), "uav{id}");
        assert_eq!(h.max(), mine.iter().max().map(|&a| ms(a)), "uav{id}");
        let mut sorted = mine.clone();
        sorted.sort();
        let rank = (0.95 * sorted.len() as f64).ceil() as usize;
        // Whole milliseconds: the p95 is the upper edge of its 1 ms bin, clamped to the max.
        assert_eq!(h.percentile(0.95), Some(ms(sorted[rank - 1] + 1).min(h.max().unwrap())), "uav{id}");
    }
    // The constant link (20 ms, a sample every 10 ms, read every 5 ms): 20 ms, then 25 ms.
    let uav3 = by_source[&PeerId::Uav(3)];
    assert_eq!((uav3.min(), uav3.max()), (Some(ms(20)), Some(ms(25))));
    // The random link's mean age is well under its mean delay: the newest sample wins.
    let mean_delay = d1.iter().sum::<u64>() as f64 / d1.len() as f64;
    let mean_age = by_source[&PeerId::Uav(1)].mean().unwrap().as_secs_f64() * 1e3;
    println!("uav1->uav2: mean delay {mean_delay:.1} ms, mean information age {mean_age:.1} ms");
    assert!(mean_age < mean_delay, "{mean_age} vs {mean_delay}");
}
