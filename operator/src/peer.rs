//! The operator peer: a simulated Omni held by a scripted hand, closing the master loop of eq. (18)
//! and sending the stylus position to the leader (which flies at r_s = k_n q_m, ERRATA eq. 14);
//! with `operator.channel = "wave"`, the wave master of wave.rs and the forward wave instead.
//!
//! Per physics tick t (in this order): integrate the device from the previous tick to t, with the
//! hand's force evaluated continuously and f_m held since the last haptic instant; take in the
//! leader's feedback; at haptic instants recompute f_m; at command instants send q_m.
//! With `operator.feedback = "swarm-force"` it also takes every UAV's EnvironmentReport, and f_m
//! adds their sum (swarm_force.rs).

use crate::error::positive;
use crate::mapping::{stylus_to_world, survey_workspace, world_to_stylus};
use crate::{LiveTarget, MasterChannel, Omni, OperatorError, ScriptedHand, StylusFrame, SwarmForce};
use nalgebra::Vector3;
use teleswarm_config::{Channel, Feedback, OperatorInput, Scenario};
use teleswarm_proto::energy::{EnergyMeter, distance_m};
use teleswarm_proto::live_input::{LIVE_SAMPLE_LEN, LiveInput, LiveTally};
use teleswarm_proto::{
    Body, Envelope, Handover, InformationAge, MasterCommand, Observation, Outgoing, PROTOCOL_VERSION, Peer, PeerEvent,
    PeerId, RateSchedule, SimTime,
};

/// Points per axis of the workspace survey done at construction.
const SURVEY_POINTS_PER_AXIS: usize = 9;

/// Trace columns, in the order `trace_row` writes them. World axes except the joint angles.
pub const TRACE_COLUMNS: [&str; 18] = [
    "qm_x", "qm_y", "qm_z", // stylus position q_m, m
    "qmdot_x", "qmdot_y", "qmdot_z", // stylus velocity, m/s
    "ref_x", "ref_y", "ref_z", // the hand's reference p_ref (script or live target), m
    "fm_x", "fm_y", "fm_z", // saturated feedback force f_m (eq. 18), N
    "fh_x", "fh_y", "fh_z", // hand force f_h, N
    "theta_1", "theta_2", "theta_3", // joint angles, rad
];

#[derive(Clone, Debug)]
pub struct OperatorPeer {
    leader: PeerId,
    step_ns: u64,
    omni: Omni,
    frame: StylusFrame,
    hand: ScriptedHand,
    /// With `operator.input = "zenoh"`: the target the hand pulls to instead of the script.
    live: Option<LiveTarget>,
    /// Eq. (18), or the wave channel's master (`operator.channel`).
    controller: MasterChannel,
    /// With `operator.feedback = "swarm-force"`: the UAVs' environment reports, added to f_m.
    swarm: Option<SwarmForce>,
    haptic: RateSchedule,
    command: RateSchedule,
    last_tick: SimTime,
    // Sampled at the last tick, for observe() and the trace.
    q_m: Vector3<f64>,
    q_m_dot: Vector3<f64>,
    p_ref: Vector3<f64>,
    hand_force: Vector3<f64>,
    rejected: u64,
    stale: u64,
    events: Vec<PeerEvent>,
    /// The radio ledger of the ground station (`radio.ground_station_m`).
    energy: EnergyMeter,
    /// The ground station's distance to the leader, as far as it knows: the feedback carries the
    /// leader's velocity, not its position, so the distance from the leader's initial position.
    leader_distance_m: f64,
    /// UAVs netem reported lost; while the leader is among them and no new leader has offered,
    /// no command is sent.
    lost: std::collections::BTreeSet<u16>,
    /// Each UAV's initial distance to the ground station (for the energy of a new leader's link).
    uav_distance_m: Vec<(u16, f64)>,
    /// Whose feedback the controller's v_1 is (None before the first, and once its leader is lost).
    feedback_from: Option<PeerId>,
    /// The age of the feedback in use at each haptic instant, per source.
    ages: InformationAge,
}

impl OperatorPeer {
    pub fn new(scenario: &Scenario) -> Result<Self, OperatorError> {
        let rates = &scenario.time;
        if rates.physics_step_ms == 0 {
            return Err(OperatorError::invalid("time.physics_step_ms", "must be > 0"));
        }
        for (key, r) in [("time.haptic_rate_hz", rates.haptic_rate_hz), ("time.command_rate_hz", rates.command_rate_hz)]
        {
            if r == 0 {
                return Err(OperatorError::invalid(key, "must be >= 1 Hz"));
            }
        }
        let op = &scenario.operator;
        let omni = Omni::new(&op.device)?;
        positive("operator.workspace_half_m", &op.workspace_half_m)?;
        // The script may go anywhere in this box: make sure the arm can follow it there.
        survey_workspace(&omni, &Vector3::from(op.workspace_half_m), SURVEY_POINTS_PER_AXIS)?;
        let step = SimTime::from_millis(rates.physics_step_ms as u64);
        let hand = ScriptedHand::new(&op.hand, &op.script)?;
        let (p_ref, _) = hand.reference(0.0);
        let swarm = match (op.feedback, op.channel) {
            (Feedback::LeaderVelocity, _) => None,
            (Feedback::SwarmForce, Channel::LocalDamping) => Some(SwarmForce::new(&op.swarm_force)?),
            (Feedback::SwarmForce, Channel::Wave) => {
                return Err(OperatorError::invalid(
                    "operator.feedback",
                    "\"swarm-force\" needs the local-damping channel",
                ));
            }
        };
        Ok(OperatorPeer {
            leader: PeerId::Uav(scenario.formation.leader),
            step_ns: step.as_nanos(),
            frame: StylusFrame::new(&op.device),
            omni,
            hand,
            live: match op.input {
                OperatorInput::Script => None,
                OperatorInput::Zenoh => Some(LiveTarget::new(scenario)?),
            },
            controller: MasterChannel::new(scenario)?,
            swarm,
            haptic: RateSchedule::new(rates.haptic_rate_hz, step),
            command: RateSchedule::new(rates.command_rate_hz, step),
            last_tick: SimTime::ZERO,
            q_m: Vector3::zeros(),
            q_m_dot: Vector3::zeros(),
            p_ref,
            hand_force: Vector3::zeros(),
            rejected: 0,
            stale: 0,
            events: Vec::new(),
            energy: EnergyMeter::new(scenario.radio.radio()),
            leader_distance_m: scenario
                .uavs
                .iter()
                .find(|u| u.id == scenario.formation.leader)
                .map_or(0.0, |u| distance_m(&u.initial_position_m, &scenario.radio.ground_station_m)),
            lost: Default::default(),
            uav_distance_m: {
                let mut d: Vec<(u16, f64)> = scenario
                    .uavs
                    .iter()
                    .map(|u| (u.id, distance_m(&u.initial_position_m, &scenario.radio.ground_station_m)))
                    .collect();
                d.sort_by_key(|&(id, _)| id);
                d
            },
            feedback_from: None,
            ages: InformationAge::default(),
        })
    }

    pub fn omni(&self) -> &Omni {
        &self.omni
    }
    pub fn frame(&self) -> &StylusFrame {
        &self.frame
    }
    pub fn controller(&self) -> &MasterChannel {
        &self.controller
    }
    /// The swarm-force term's reports (None with the `leader-velocity` feedback).
    pub fn swarm_force(&self) -> Option<&SwarmForce> {
        self.swarm.as_ref()
    }
    pub fn leader(&self) -> PeerId {
        self.leader
    }
    /// q_m at the last tick, world axes, m.
    pub fn stylus_position(&self) -> Vector3<f64> {
        self.q_m
    }
    /// qdot_m at the last tick, world axes, m/s.
    pub fn stylus_velocity(&self) -> Vector3<f64> {
        self.q_m_dot
    }
    /// The hand's reference p_ref at the last tick (the script's, or the live target), world axes, m.
    pub fn reference(&self) -> Vector3<f64> {
        self.p_ref
    }
    /// Envelopes dropped: wrong version, feedback not from the leader, or a body the operator
    /// does not take.
    pub fn rejected_envelopes(&self) -> u64 {
        self.rejected
    }
    /// Leader feedback (and environment reports) dropped for being older than the one in use
    /// (or not finite).
    pub fn stale_feedback(&self) -> u64 {
        self.stale
    }

    /// Integrates the device from `from` to `to` in steps of at most h.
    fn integrate(&mut self, from: SimTime, to: SimTime) {
        // f_m is a sampled-data output: held constant (zero-order hold) over the interval.
        let f_m_device = world_to_stylus(&self.controller.force());
        // A live target is held over the interval too; it changes only at steps.
        let live_target = self.live.as_ref().map(LiveTarget::target);
        let mut t = from.as_nanos();
        while t < to.as_nanos() {
            let dt = self.step_ns.min(to.as_nanos() - t);
            let t0 = SimTime::from_nanos(t).as_secs_f64();
            let (frame, hand) = (&self.frame, &self.hand);
            let force = |s: f64, hip: &Vector3<f64>, hip_vel: &Vector3<f64>| {
                let (q, qd) = (frame.q_m(hip), stylus_to_world(hip_vel));
                let f_h = match &live_target {
                    Some(p) => hand.force_toward(p, &Vector3::zeros(), &q, &qd),
                    None => hand.force(t0 + s, &q, &qd),
                };
                world_to_stylus(&f_h) + f_m_device
            };
            if let Err(e) = self.omni.step(dt as f64 * 1e-9, force) {
                // Cannot happen inside validated limits; if it does, stop the arm rather than
                // propagate garbage, and say so.
                let theta = self.omni.theta();
                let _ = self.omni.set_state(theta, Vector3::zeros());
                self.events.push(PeerEvent {
                    time: SimTime::from_nanos(t + dt),
                    kind: "omni-fault".to_string(),
                    detail: e.to_string(),
                });
            }
            t += dt;
        }
    }

    fn leader_lost(&self) -> bool {
        matches!(self.leader, PeerId::Uav(l) if self.lost.contains(&l))
    }

    /// The hand-over: the leader is lost, and the smallest id alive offers to lead; the operator
    /// takes the offer (and answers every repeat, in case an answer was lost).
    fn on_offer(&mut self, env: &Envelope, offered: u16, out: &mut Vec<Outgoing>) {
        let next = self.uav_distance_m.iter().map(|&(id, _)| id).find(|id| !self.lost.contains(id));
        let from_offerer = env.src == PeerId::Uav(offered);
        if !from_offerer || next != Some(offered) || !(self.leader_lost() || self.leader == env.src) {
            self.rejected += 1;
            return;
        }
        if self.leader != env.src {
            self.events.push(PeerEvent {
                time: self.last_tick,
                kind: "handover_accept".into(),
                detail: format!("from={} to={}", self.leader, env.src),
            });
            self.leader = env.src;
            self.leader_distance_m =
                self.uav_distance_m.iter().find(|&&(id, _)| id == offered).map_or(0.0, |&(_, d)| d);
        }
        out.push(Outgoing { dst: env.src, body: Body::HandoverAccept(Handover { leader: offered }) });
    }

    fn take_in(&mut self, env: &Envelope, out: &mut Vec<Outgoing>) {
        if env.version != PROTOCOL_VERSION {
            self.rejected += 1;
            return;
        }
        match &env.body {
            Body::PeerLost(l) if env.src == PeerId::Netem => {
                if let PeerId::Uav(j) = l.peer
                    && self.lost.insert(j)
                {
                    self.events.push(PeerEvent {
                        time: self.last_tick,
                        kind: "peer_lost".into(),
                        detail: format!("peer={}", l.peer),
                    });
                    if self.leader == l.peer {
                        self.controller.forget_leader();
                        self.feedback_from = None;
                    }
                    if let Some(swarm) = self.swarm.as_mut() {
                        swarm.forget(j);
                    }
                }
            }
            Body::HandoverOffer(o) => self.on_offer(env, o.leader, out),
            Body::LeaderFeedback(fb) if env.src == self.leader => {
                if self.controller.offer_feedback(env.sent_at, env.seq, fb.velocity_m_s) {
                    self.feedback_from = Some(env.src);
                } else {
                    self.stale += 1;
                }
            }
            Body::EnvironmentReport(r) if self.swarm.is_some() => match env.src {
                PeerId::Uav(j) if !self.lost.contains(&j) => {
                    let swarm = self.swarm.as_mut().expect("checked");
                    if !swarm.offer(j, env.sent_at, env.seq, r.force_n) {
                        self.stale += 1;
                    }
                }
                _ => self.rejected += 1,
            },
            _ => self.rejected += 1,
        }
    }
}

impl Peer for OperatorPeer {
    fn id(&self) -> PeerId {
        PeerId::Operator
    }

    /// Its commands go to its leader only; a hand-over offer (a control message) changes it.
    fn destinations(&self) -> teleswarm_proto::Destinations {
        teleswarm_proto::Destinations::only([self.leader])
    }

    /// Its only control message, the hand-over's accept, answers an offer.
    fn next_control_send(&self) -> SimTime {
        SimTime::MAX
    }

    fn step(&mut self, now: SimTime, inbox: &[Envelope], out: &mut Vec<Outgoing>) {
        let first_sent = out.len();
        if now > self.last_tick {
            self.integrate(self.last_tick, now);
            self.last_tick = now;
        }
        let (q, qd) = self.frame.stylus_state(&self.omni);
        let t = now.as_secs_f64();
        self.q_m = q;
        self.q_m_dot = qd;
        match self.live.as_mut() {
            Some(live) => {
                live.step(now, &mut self.events);
                self.p_ref = live.target();
                self.hand_force = self.hand.force_toward(&self.p_ref, &Vector3::zeros(), &q, &qd);
            }
            None => {
                self.p_ref = self.hand.reference(t).0;
                self.hand_force = self.hand.force(t, &q, &qd);
            }
        }
        for env in inbox {
            self.take_in(env, out);
        }
        if self.haptic.fire(now) {
            if let (Some(src), Some(sent_at)) = (self.feedback_from, self.controller.feedback_sent_at()) {
                self.ages.record(src, now, sent_at);
            }
            match &self.swarm {
                Some(swarm) => self.controller.update_with_environment(&q, &qd, &swarm.term(now)),
                None => self.controller.update(&q, &qd),
            };
        }
        if self.command.fire(now) && !self.leader_lost() {
            out.push(Outgoing {
                dst: self.leader,
                body: Body::MasterCommand(MasterCommand { stylus_position_m: self.controller.command(&q) }),
            });
        }
        let (leader, d) = (self.leader, self.leader_distance_m);
        self.energy.account(inbox, &out[first_sent..], |dst| (dst == leader).then_some(d));
    }

    fn observe(&self) -> Observation {
        Observation::Operator {
            stylus_position_m: self.q_m.into(),
            feedback_force_n: self.controller.force().into(),
            hand_force_n: self.hand_force.into(),
            energy: self.energy.ledger().clone(),
        }
    }

    fn trace_columns(&self) -> Vec<String> {
        TRACE_COLUMNS.iter().map(|c| c.to_string()).collect()
    }

    fn trace_row(&self, row: &mut Vec<f64>) {
        let th = self.omni.theta();
        for v in [self.q_m, self.q_m_dot, self.p_ref, self.controller.force(), self.hand_force, th] {
            row.extend_from_slice(v.as_slice());
        }
    }

    fn drain_events(&mut self, events: &mut Vec<PeerEvent>) {
        events.append(&mut self.events);
    }

    fn information_age(&self) -> InformationAge {
        self.ages.clone()
    }

    fn live_input(&mut self) -> Option<&mut dyn LiveInput> {
        self.live.is_some().then_some(self as &mut dyn LiveInput)
    }
}

impl LiveInput for OperatorPeer {
    fn offer_input(&mut self, payload: &[u8]) {
        if let Some(live) = self.live.as_mut() {
            live.offer(payload);
        }
    }

    fn feedback_due(&mut self, now_unix_ns: u64) -> Option<[u8; LIVE_SAMPLE_LEN]> {
        let f_m = self.controller.force();
        self.live.as_mut()?.feedback(&f_m, now_unix_ns)
    }

    fn tally(&self) -> LiveTally {
        self.live.as_ref().map(|l| l.tally().clone()).unwrap_or_default()
    }
}
