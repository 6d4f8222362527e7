//! The operator peer as the drivers see it: ticks in, commands out.

mod common;

use nalgebra::Vector3;
use teleswarm_config::{Interpolation, Scenario, StylusScript, Waypoint, default_scenario};
use teleswarm_operator::{OperatorError, OperatorPeer, TRACE_COLUMNS};
use teleswarm_proto::{
    Body, Envelope, LeaderFeedback, MasterCommand, Observation, Outgoing, PROTOCOL_VERSION, Peer, PeerId, SimTime,
    UavState,
};

const H_MS: u64 = 1;

fn scenario(interpolation: Interpolation, waypoints: &[(f64, [f64; 3])]) -> Scenario {
    let mut s = default_scenario();
    s.operator.script = StylusScript {
        interpolation,
        waypoints: waypoints.iter().map(|&(t_s, position_m)| Waypoint { t_s, position_m }).collect(),
    };
    s
}

/// A tour of the whole workspace box (world axes, m).
const TOUR: [(f64, [f64; 3]); 6] = [
    (0.5, [0.0, 0.0, 0.0]),
    (2.0, [0.075, 0.0, 0.0]),
    (3.5, [0.075, 0.055, 0.03]),
    (5.0, [-0.075, -0.055, -0.03]),
    (6.5, [-0.075, 0.055, 0.03]),
    (8.0, [0.0, 0.0, 0.0]),
];

fn feedback(src: PeerId, seq: u64, sent_at: SimTime, v: [f64; 3]) -> Envelope {
    Envelope {
        version: PROTOCOL_VERSION,
        run_id: 7,
        src,
        seq,
        sent_at,
        body: Body::LeaderFeedback(LeaderFeedback { velocity_m_s: v }),
    }
}

fn state(peer: &OperatorPeer) -> (Vector3<f64>, Vector3<f64>, [f64; 3], [f64; 3]) {
    match peer.observe() {
        Observation::Operator { stylus_position_m, feedback_force_n, hand_force_n, .. } => {
            (Vector3::from(stylus_position_m), peer.stylus_velocity(), feedback_force_n, hand_force_n)
        }
        other => panic!("the operator observed {other:?}"),
    }
}

fn norm(v: [f64; 3]) -> f64 {
    Vector3::from(v).norm()
}

/// Runs `ms` ticks; `leader(k, peer)` may answer with a leader velocity sent at the previous tick.
fn run<F>(peer: &mut OperatorPeer, ms: u64, mut leader: F, mut each: impl FnMut(u64, &OperatorPeer, &[Outgoing]))
where
    F: FnMut(u64, &OperatorPeer) -> Option<[f64; 3]>,
{
    let mut out = Vec::new();
    let mut inbox = Vec::new();
    for k in 0..=ms {
        out.clear();
        peer.step(SimTime::from_millis(k * H_MS), &inbox, &mut out);
        each(k, peer, &out);
        inbox.clear();
        if let Some(v) = leader(k, peer) {
            inbox.push(feedback(PeerId::Uav(1), k, SimTime::from_millis(k * H_MS), v));
        }
    }
}

#[test]
fn the_hand_brings_the_stylus_along_the_script_when_the_leader_keeps_up() {
    let base = scenario(Interpolation::MinJerk, &TOUR);
    let g = base.gains.clone();
    // (script, tracking tolerance m, |f_m| bound N), from measurements (see below) with ~2x margin.
    for (interpolation, tolerance_m, fm_bound_n) in
        [(Interpolation::MinJerk, 1e-3, 0.01), (Interpolation::Linear, 4e-3, 0.2)]
    {
        let s = scenario(interpolation, &TOUR);
        let mut peer = OperatorPeer::new(&s).unwrap();
        // A leader that flies exactly what eq. (18) asks for, k_n q_m + (alpha_m / k_m) qdot_m, so
        // f_m vanishes up to the one tick the answer takes.
        let echo = |_: u64, p: &OperatorPeer| {
            let v = g.k_n * p.stylus_position() + g.alpha_m / g.k_m * p.stylus_velocity();
            Some([v[0], v[1], v[2]])
        };
        let (mut worst, mut worst_fm, mut final_err) = (0.0f64, 0.0f64, 0.0);
        run(&mut peer, 9000, echo, |_, p, _| {
            let (q, _, fm, _) = state(p);
            worst = worst.max((q - p.reference()).norm());
            worst_fm = worst_fm.max(norm(fm));
            final_err = (q - p.reference()).norm();
        });
        println!(
            "{interpolation:?}: worst tracking error {worst:e} m, final {final_err:e} m, worst |f_m| {worst_fm:e} N"
        );
        // Min-jerk: the 0.2 m diagonal in 1.5 s peaks at 0.5 m/s^2; accelerating the arm's ~0.15 kg
        // effective mass takes ~0.08 N, i.e. 0.3 mm of stretch of the 250 N/m hand: measured
        // 0.44 mm. Linear: every waypoint is a velocity step of up to 0.13 m/s that the hand's
        // damper and spring absorb over tens of ms: measured 2.3 mm. The echo answers one tick
        // late: measured |f_m| 2.7e-3 N (min-jerk) and 0.08 N (at linear's velocity steps).
        assert!(worst < tolerance_m, "{interpolation:?}: tracking error {worst} m");
        assert!(final_err < 1e-5, "{interpolation:?}: the stylus did not settle on the last point ({final_err} m)");
        assert!(worst_fm < fm_bound_n, "{interpolation:?}: the echoing leader should leave f_m ~ 0, got {worst_fm} N");
    }
}

#[test]
fn the_stylus_is_really_moved_by_the_feedback() {
    // Hand holding the centre, leader reporting a constant velocity: eq. (18) pulls the stylus
    // toward v_1 / k_n and the hand's spring holds it back. At rest the balance is
    // K (0 - q) - k_m (k_n q - v_1) = 0, i.e. q = k_m v_1 / (K + k_m k_n), on every world axis.
    let s = scenario(Interpolation::MinJerk, &[(0.0, [0.0; 3])]);
    let v1 = [0.5, -0.3, 0.2];
    let mut peer = OperatorPeer::new(&s).unwrap();
    run(&mut peer, 4000, |_, _| Some(v1), |_, _, _| {});
    let (q, qd, _, _) = state(&peer);
    let expected = s.gains.k_m * Vector3::from(v1) / (s.operator.hand.stiffness_n_m + s.gains.k_m * s.gains.k_n);
    assert!((q - expected).norm() < 1e-6 * expected.norm() + 1e-9, "stylus at {q}, expected {expected}");
    assert!(qd.norm() < 1e-6);
    // On the device: forward (+x world) is away from the operator (-z), rightward (v_1 has -y
    // world) is +x, up is +y.
    let hip = peer.omni().hip_position() - peer.frame().home_hip();
    assert!(hip[2] < -5e-4 && hip[0] > 3e-4 && hip[1] > 2e-4, "device-axes offset {hip}");
    assert!((hip - teleswarm_operator::world_to_stylus(&q)).norm() < 1e-15);
}

#[test]
fn feedback_force_saturates_when_the_leader_feedback_is_absurd() {
    let s = scenario(Interpolation::MinJerk, &TOUR);
    let max = s.gains.max_feedback_force_n;
    let mut peer = OperatorPeer::new(&s).unwrap();
    let mut saturated = 0;
    run(
        &mut peer,
        3000,
        |k, _| Some(if k % 2 == 0 { [1e6, -1e6, 1e6] } else { [-1e9, 1e9, 3.0] }),
        |k, p, _| {
            let (q, _, fm, fh) = state(p);
            assert!(norm(fm) <= max * (1.0 + 1e-12), "|f_m| = {} N at tick {k}", norm(fm));
            if k > 0 && (norm(fm) - max).abs() < 1e-9 {
                saturated += 1;
            }
            assert!(q.iter().chain(fh.iter()).all(|v| v.is_finite()));
            assert!(norm(fh) <= s.operator.hand.max_force_n * (1.0 + 1e-12));
        },
    );
    assert_eq!(saturated, 3000, "every tick after the first should be at the saturation");
    // Non-finite feedback is refused and counted, never used.
    let mut out = Vec::new();
    peer.step(
        SimTime::from_millis(3001),
        &[feedback(PeerId::Uav(1), 9999, SimTime::from_millis(3001), [f64::NAN, 0.0, 0.0])],
        &mut out,
    );
    assert!(peer.controller().feedback().iter().all(|v| v.is_finite()));
    assert_eq!(peer.stale_feedback(), 1);
}

#[test]
fn a_released_stylus_at_rest_stays_at_rest() {
    // No hand (zero stiffness and damping), no feedback: only gravity, compensated by the device.
    let mut s = scenario(Interpolation::MinJerk, &[(0.0, [0.0; 3])]);
    s.operator.hand.stiffness_n_m = 0.0;
    s.operator.hand.damping_n_s_m = 0.0;
    let mut peer = OperatorPeer::new(&s).unwrap();
    let home = peer.omni().theta();
    run(
        &mut peer,
        5000,
        |_, _| None,
        |_, p, _| {
            let (q, qd, fm, fh) = state(p);
            assert!(q.norm() < 1e-15 && qd.norm() < 1e-15, "the stylus drifted to {q}");
            assert_eq!((norm(fm), norm(fh)), (0.0, 0.0));
        },
    );
    assert_eq!(peer.omni().theta(), home);

    // Teeth: the device really holds the arm up at home. Its g(theta) is the gradient of the
    // arm's potential energy (written from eq. 51's geometry, not from eq. 60) and not zero, and
    // the same device without the compensation falls: potential energy down, stylus down.
    let p = peer.omni().params().clone();
    let g = teleswarm_operator::dynamics::gravity(&p, &home);
    assert!((g - common::potential_gradient(&p, &home)).norm() < 1e-8, "g(home) = {:?}", g.as_slice());
    assert!(g.norm() > 0.05, "at home gravity pulls the arm with {:?} N m", g.as_slice());
    let mut falling = peer.omni().clone();
    falling.set_gravity_compensation(false);
    let z0 = peer.frame().q_m(&falling.hip_position())[2];
    for _ in 0..100 {
        falling.step(H_MS as f64 * 1e-3, |_, _, _| Vector3::zeros()).unwrap();
    }
    let drop_j = common::potential_energy(&p, &home) - common::potential_energy(&p, &falling.theta());
    let down_m = z0 - peer.frame().q_m(&falling.hip_position())[2];
    println!("uncompensated from home, 100 ms: potential energy -{drop_j:e} J, stylus {down_m:e} m down");
    assert!(drop_j > 0.0 && down_m > 5e-3, "an uncompensated stylus falls: {drop_j} J, {down_m} m down");
}

#[test]
fn commands_go_to_the_leader_at_the_command_rate_with_q_m() {
    let s = scenario(Interpolation::MinJerk, &[(0.0, [0.0; 3]), (1.0, [0.05, -0.02, 0.01])]);
    let mut peer = OperatorPeer::new(&s).unwrap();
    let mut sent = Vec::new();
    run(
        &mut peer,
        1000,
        |_, _| None,
        |k, p, out| {
            for o in out {
                assert_eq!(o.dst, PeerId::Uav(s.formation.leader));
                match &o.body {
                    Body::MasterCommand(MasterCommand { stylus_position_m }) => {
                        assert_eq!(Vector3::from(*stylus_position_m), p.stylus_position());
                        sent.push((k, *stylus_position_m));
                    }
                    other => panic!("unexpected {other:?}"),
                }
            }
        },
    );
    // 30 Hz on a 1 ms grid: ticks 0, 34, 67, 100, ... 1000.
    assert_eq!(sent.len(), 31);
    assert_eq!(sent.iter().take(4).map(|s| s.0).collect::<Vec<_>>(), vec![0, 34, 67, 100]);
    // The stylus was led forward, right and up, and the command says so in world axes.
    let last = sent.last().unwrap().1;
    assert!(last[0] > 0.04 && last[1] < -0.015 && last[2] > 0.005, "{last:?}");
}

#[test]
fn foreign_stale_and_malformed_envelopes_are_ignored() {
    let s = scenario(Interpolation::MinJerk, &[(0.0, [0.0; 3])]);
    let mut peer = OperatorPeer::new(&s).unwrap();
    let mut out = Vec::new();
    let t = SimTime::from_millis;
    let mut wrong_version = feedback(PeerId::Uav(1), 1, t(0), [9.0, 9.0, 9.0]);
    wrong_version.version = PROTOCOL_VERSION.wrapping_add(1);
    let not_leader = feedback(PeerId::Uav(2), 2, t(0), [9.0, 9.0, 9.0]);
    let command =
        Envelope { body: Body::MasterCommand(MasterCommand { stylus_position_m: [1.0; 3] }), ..not_leader.clone() };
    let uav_state = Envelope {
        body: Body::UavState(UavState {
            id: 1,
            position_m: [0.0; 3],
            velocity_m_s: [9.0; 3],
            reference_velocity_m_s: [9.0; 3],
            yaw_rad: 0.0,
        }),
        src: PeerId::Uav(1),
        ..not_leader.clone()
    };
    peer.step(t(0), &[wrong_version, not_leader, command, uav_state], &mut out);
    assert_eq!(peer.rejected_envelopes(), 4);
    assert_eq!(peer.controller().feedback(), Vector3::zeros());
    // Newest by send time wins; a late arrival of an older sample is dropped.
    peer.step(t(1), &[feedback(PeerId::Uav(1), 5, t(1), [0.2, 0.0, 0.0])], &mut out);
    peer.step(t(2), &[feedback(PeerId::Uav(1), 4, t(0), [0.9, 0.0, 0.0])], &mut out);
    assert_eq!(peer.controller().feedback(), Vector3::new(0.2, 0.0, 0.0));
    assert_eq!(peer.stale_feedback(), 1);
    // Feedback arrives, the next haptic instant uses it: f_m = -k_m (k_n q_m - v_1) - alpha_m qdot_m.
    let (q, qd, fm, _) = state(&peer);
    let expected = -s.gains.k_m * (s.gains.k_n * q - Vector3::new(0.2, 0.0, 0.0)) - s.gains.alpha_m * qd;
    assert!((Vector3::from(fm) - expected).norm() < 1e-12, "{fm:?} vs {expected}");
}

#[test]
fn runs_are_bit_identical_and_traces_well_formed() {
    let s = scenario(Interpolation::MinJerk, &TOUR);
    let trace = || {
        let mut peer = OperatorPeer::new(&s).unwrap();
        let mut rows = Vec::new();
        run(
            &mut peer,
            3000,
            |k, _| Some([0.1 * (k % 7) as f64, -0.2, 0.05]),
            |_, p, _| {
                let mut row = Vec::new();
                p.trace_row(&mut row);
                rows.push(row);
            },
        );
        (peer.trace_columns(), rows)
    };
    let (cols, a) = trace();
    let (_, b) = trace();
    assert_eq!(cols.len(), TRACE_COLUMNS.len());
    assert_eq!(&cols[..3], &["qm_x", "qm_y", "qm_z"]);
    assert!(a.iter().all(|r| r.len() == cols.len() && r.iter().all(|v| v.is_finite())));
    let bits = |rows: &Vec<Vec<f64>>| rows.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn bad_scenarios_are_refused_with_an_error() {
    let ok = scenario(Interpolation::MinJerk, &[(0.0, [0.0; 3])]);
    let refuse = |edit: &dyn Fn(&mut Scenario)| {
        let mut s = ok.clone();
        edit(&mut s);
        OperatorPeer::new(&s).err()
    };
    // An invalid parameter, named by its key, with the problem said in `problem`.
    let invalid = |e: Option<OperatorError>, key: &str, problem: &str| match e {
        Some(OperatorError::InvalidParameter { key: k, problem: p }) if k == key && p.contains(problem) => {}
        other => panic!("expected `{key}`: ...{problem}..., got {other:?}"),
    };
    // A workspace the arm cannot reach: the survey meets a point of the box beyond the arm's reach.
    match refuse(&|s| s.operator.workspace_half_m = [0.2, 0.06, 0.035]) {
        Some(OperatorError::Unreachable { reason, .. }) if reason == "beyond the arm's reach" => {}
        other => panic!("expected an unreachable corner, got {other:?}"),
    }
    // Stops that let M(theta) lose positive definiteness (about 68 deg) or reach a singularity.
    let limits = "operator.device.joint_min_rad/joint_max_rad/max_joint_difference_rad";
    invalid(refuse(&|s| s.operator.device.max_joint_difference_rad = 1.3), limits, "not positive definite");
    invalid(
        refuse(&|s| s.operator.device.max_joint_difference_rad = 1.6),
        "operator.device.max_joint_difference_rad",
        "must be in (0, pi/2)",
    );
    invalid(
        refuse(&|s| s.operator.device.joint_min_rad[1] = 2.0),
        "operator.device.joint_max_rad[1]",
        "must exceed joint_min_rad",
    );
    invalid(refuse(&|s| s.operator.device.link_lengths_m[0] = f64::NAN), "operator.device.link_lengths_m[0]", "finite");
    invalid(refuse(&|s| s.time.haptic_rate_hz = 0), "time.haptic_rate_hz", "must be >= 1 Hz");
    invalid(refuse(&|s| s.time.physics_step_ms = 0), "time.physics_step_ms", "must be > 0");
    invalid(refuse(&|s| s.gains.max_feedback_force_n = 0.0), "gains.max_feedback_force_n[0]", "must be > 0");
    invalid(refuse(&|s| s.operator.script.waypoints.clear()), "operator.script.waypoints", "at least one waypoint");
    assert!(refuse(&|_| {}).is_none());
}

#[test]
fn information_age_is_the_age_of_the_feedback_in_use_at_each_haptic_instant() {
    let s = default_scenario();
    assert_eq!(s.time.haptic_rate_hz as u64 * H_MS, 1000, "every tick is a haptic instant");
    // The leader's feedback every 5 ms, each with its own delay in [0, 400] ms (a 64-bit LCG), so
    // arrivals overtake each other; after 1.5 s netem reports the leader lost.
    let (end_ms, lost_at) = (2000u64, 1500u64);
    let mut x = 5u64;
    let sends: Vec<(u64, u64)> = (0..lost_at / 5)
        .map(|k| {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (5 * k, 5 * k + (x >> 33) % 401)
        })
        .collect();
    let mut peer = OperatorPeer::new(&s).unwrap();
    let mut out = Vec::new();
    let mut expected = Vec::new();
    for t in 0..=end_ms {
        let mut inbox: Vec<Envelope> = sends
            .iter()
            .enumerate()
            .filter(|(_, (_, at))| *at == t && t < lost_at)
            .map(|(seq, &(sent, _))| feedback(PeerId::Uav(1), seq as u64, SimTime::from_millis(sent), [0.1, 0.0, 0.0]))
            .collect();
        if t == lost_at {
            let body = Body::PeerLost(teleswarm_proto::PeerLost { peer: PeerId::Uav(1) });
            inbox.push(Envelope {
                version: PROTOCOL_VERSION,
                run_id: 7,
                src: PeerId::Netem,
                seq: 0,
                sent_at: SimTime::from_millis(t),
                body,
            });
        }
        out.clear();
        peer.step(SimTime::from_millis(t), &inbox, &mut out);
        // Brute force: the newest feedback delivered so far, while the leader is not lost.
        let newest = sends.iter().filter(|&&(_, at)| at <= t && at < lost_at).map(|&(sent, _)| sent).max();
        if let (Some(sent), true) = (newest, t < lost_at) {
            expected.push(t - sent);
        }
    }
    let ages = peer.information_age();
    let by_source = ages.by_source();
    assert_eq!(by_source.keys().copied().collect::<Vec<_>>(), vec![PeerId::Uav(1)], "{ages:?}");
    let h = by_source[&PeerId::Uav(1)];
    assert_eq!(h.total(), expected.len() as u64, "one age per haptic instant with feedback in use, none once lost");
    let sum: u64 = expected.iter().sum();
    assert_eq!(h.mean(), Some(SimTime::from_nanos(sum * 1_000_000 / expected.len() as u64)));
    assert_eq!(h.max(), expected.iter().max().map(|&a| SimTime::from_millis(a)));
}
