//! The UAV peer: one quadrotor, its attitude loop, its formation controller and its avoidance
//! field, behind the deterministic [`Peer`] interface.
//!
//! At every physics tick it integrates its dynamics (RK4, attitude loop at every step); at the
//! control rate it runs the formation controller on the newest sample of each neighbour and
//! broadcasts its state to the UAVs that hear it; the leader also feeds its velocity back to the
//! operator at the feedback rate. With `operator.feedback = "swarm-force"` every UAV also reports
//! its avoidance-field force to the operator at `operator.swarm_force.report_rate_hz`.

mod declared;
mod handover;
mod setup;

pub use setup::SwarmSetup;
use setup::initial_quadrotor;

use crate::attitude::AttitudeController;
use crate::avoidance::Proximity;
use crate::command::LeaderChannel;
use crate::formation::{ControlInput, FormationController, NeighbourSample};
use crate::negotiation::{Coordinator, Member};
use crate::obstacles::{AvoidanceField, ObstacleWorld};
use crate::quadrotor::Quadrotor;
use crate::yaw::{YawLaw, environment_torque};
use nalgebra::Vector3;
use std::collections::{BTreeMap, BTreeSet};
use teleswarm_config::{Scenario, TopologyMode};
use teleswarm_proto::energy::EnergyMeter;
use teleswarm_proto::{
    Body, Envelope, EnvironmentReport, InformationAge, LeaderFeedback, Observation, Outgoing, Peer, PeerEvent, PeerId,
    RateSchedule, SimTime, UavState,
};

#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("uav{0} is not in the scenario")]
    UnknownUav(u16),
    #[error("obstacles: {0}")]
    Obstacles(String),
    #[error("operator.wave: {0}")]
    Channel(String),
}

pub struct AgentPeer {
    id: u16,
    quad: Quadrotor,
    attitude: AttitudeController,
    /// The yaw reference psi_r and its consensus law (eqs 20-21 as corrected, yaw.rs).
    yaw: YawLaw,
    /// psi_L (`attitude.yaw_reference_rad`), for a new leader after a hand-over.
    leader_yaw_rad: f64,
    /// l of tau_e (`yaw.lever_arm_m`).
    lever_arm_m: f64,
    /// 1 / `time.control_rate_hz`: the yaw law's step.
    control_period_s: f64,
    controller: FormationController,
    field: std::sync::Arc<AvoidanceField>,
    h_s: f64,
    /// Who hears this UAV (its state goes to each of them).
    listeners: Vec<PeerId>,
    /// Who this UAV hears: with topology `full`, every other UAV; otherwise its epoch's sources.
    hears: Vec<u16>,
    /// The negotiated topologies only: this UAV's side of the negotiation.
    member: Option<Member>,
    /// The leader in the negotiated topologies only.
    coordinator: Option<Coordinator>,
    leader: u16,
    report_period: SimTime,
    next_report: SimTime,
    events: Vec<PeerEvent>,
    neighbours: BTreeMap<u16, NeighbourSample>,
    /// The age of the samples the controller used, per source.
    ages: InformationAge,
    /// Leader only: the operator's commands as the channel carries them (`operator.channel`).
    command: LeaderChannel,
    control: RateSchedule,
    feedback: RateSchedule,
    /// `operator.feedback = "swarm-force"` only: when to report the environment force.
    environment_report: Option<RateSchedule>,
    last_tick: Option<SimTime>,
    force: Vector3<f64>,
    obstacle_force: Vector3<f64>,
    reference_velocity: Vector3<f64>,
    rejected: u64,
    /// The radio ledger; distances from this UAV's position to the newest positions its neighbours
    /// reported, and to the operator's ground station (`radio.ground_station_m`).
    energy: EnergyMeter,
    ground_station: Vector3<f64>,
    /// UAVs netem reported lost (their liveliness token is gone).
    lost: BTreeSet<u16>,
    /// Every UAV of the scenario: the next leader is the smallest id not lost.
    uav_ids: Vec<u16>,
    /// What a new coordinator needs after a hand-over.
    mode: TopologyMode,
    obstacles: teleswarm_config::Obstacles,
    range_m: Option<f64>,
    negotiation_cfg: teleswarm_config::Negotiation,
    /// Failsafes: commands and neighbour samples older than these (by send time) are ignored.
    command_timeout: SimTime,
    neighbour_timeout: SimTime,
    /// A new leader's offer to the operator, repeated every report period until accepted.
    handover: Option<Handover>,
    /// The silent sources of the last report (a newly silent one is an event).
    silent_reported: Vec<u16>,
    /// The repulsion between UAVs (beyond the paper) and its beacons.
    proximity: Proximity,
}

/// The new leader's side of the hand-over.
#[derive(Clone, Copy, Debug)]
struct Handover {
    since: SimTime,
    next_offer: SimTime,
    accepted: bool,
}

impl AgentPeer {
    pub fn new(scenario: &Scenario, id: u16) -> Result<Self, AgentError> {
        Self::with_setup(scenario, id, &SwarmSetup::new(scenario)?)
    }

    /// UAV `id` of `scenario`, with the parts every UAV shares built once in `setup`.
    pub fn with_setup(scenario: &Scenario, id: u16, setup: &SwarmSetup) -> Result<Self, AgentError> {
        let spec = scenario.uavs.iter().find(|u| u.id == id).ok_or(AgentError::UnknownUav(id))?;
        let field = setup.field.clone();
        let h = teleswarm_proto::SimTime::from_millis(scenario.time.physics_step_ms as u64);
        let leader = scenario.formation.leader;
        let negotiated = scenario.formation.topology != TopologyMode::Full;
        let bootstrap = &setup.bootstrap;
        let hears: Vec<u16> = bootstrap.iter().filter(|a| a.listener == id).map(|a| a.source).collect();
        let listeners: Vec<PeerId> =
            bootstrap.iter().filter(|a| a.source == id).map(|a| PeerId::Uav(a.listener)).collect();
        let n = &scenario.negotiation;
        let member =
            negotiated.then(|| Member::new(id, bootstrap.clone(), SimTime::from_secs_f64(n.silent_link_timeout_s)));
        let coordinator = if negotiated && id == leader {
            let world = ObstacleWorld::new(&scenario.obstacles).map_err(|e| AgentError::Obstacles(e.to_string()))?;
            let planned: Vec<_> = scenario.uavs.iter().map(|u| (u.id, Vector3::from(u.initial_position_m))).collect();
            Some(Coordinator::new(leader, scenario.formation.topology, world, scenario.radio.range_m, n, &planned))
        } else {
            None
        };
        Ok(AgentPeer {
            id,
            quad: initial_quadrotor(scenario, spec),
            attitude: AttitudeController::new(&scenario.airframe, &scenario.attitude),
            yaw: YawLaw::new(scenario, id),
            leader_yaw_rad: scenario.attitude.yaw_reference_rad,
            lever_arm_m: scenario.yaw.lever_arm_m,
            control_period_s: 1.0 / scenario.time.control_rate_hz as f64,
            controller: FormationController::new(scenario, id),
            field,
            h_s: h.as_secs_f64(),
            listeners,
            hears,
            member,
            coordinator,
            leader,
            report_period: SimTime::from_secs_f64(n.report_period_s),
            next_report: SimTime::ZERO,
            events: Vec::new(),
            neighbours: BTreeMap::new(),
            ages: InformationAge::default(),
            command: LeaderChannel::new(scenario).map_err(AgentError::Channel)?,
            control: RateSchedule::new(scenario.time.control_rate_hz, h),
            feedback: RateSchedule::new(scenario.time.feedback_rate_hz, h),
            environment_report: (scenario.operator.feedback == teleswarm_config::Feedback::SwarmForce)
                .then(|| RateSchedule::new(scenario.operator.swarm_force.report_rate_hz, h)),
            last_tick: None,
            force: Vector3::zeros(),
            obstacle_force: Vector3::zeros(),
            reference_velocity: Vector3::zeros(),
            rejected: 0,
            energy: EnergyMeter::new(scenario.radio.radio()),
            ground_station: Vector3::from(scenario.radio.ground_station_m),
            lost: BTreeSet::new(),
            uav_ids: scenario.uav_ids(),
            mode: scenario.formation.topology,
            obstacles: scenario.obstacles.clone(),
            range_m: scenario.radio.range_m,
            negotiation_cfg: scenario.negotiation.clone(),
            command_timeout: SimTime::from_secs_f64(scenario.failsafe.command_timeout_s),
            neighbour_timeout: SimTime::from_secs_f64(scenario.failsafe.neighbour_timeout_s),
            handover: None,
            silent_reported: Vec::new(),
            proximity: Proximity::new(scenario),
        })
    }

    /// The UAV this one takes as leader.
    pub fn leader(&self) -> u16 {
        self.leader
    }

    /// Neighbour samples fresh enough to steer by (failsafe: a UAV without any hovers).
    fn fresh(&self, now: SimTime, s: &NeighbourSample) -> bool {
        now.saturating_sub(s.sent_at) <= self.neighbour_timeout
    }

    fn is_leader(&self) -> bool {
        self.controller.is_leader()
    }

    /// The age of every sample the controller uses at this control instant: each heard
    /// neighbour's, and the leader's command (the same timeout filter as `commanded_velocity`).
    fn record_ages(&mut self, now: SimTime, heard: &BTreeMap<u16, NeighbourSample>) {
        for (&j, s) in heard {
            self.ages.record(PeerId::Uav(j), now, s.sent_at);
        }
        if let Some(sent_at) = self.command.sent_at().filter(|t| now.saturating_sub(*t) <= self.command_timeout) {
            self.ages.record(PeerId::Operator, now, sent_at);
        }
    }

    /// The commanded velocity in force (command.rs): eq. (14) as corrected, r_s = k_n q_m(t - T_m1),
    /// or the wave channel's decoded one. Failsafe: a command older than the timeout is no
    /// command, and the leader holds still.
    fn commanded_velocity(&self) -> Option<Vector3<f64>> {
        self.command.commanded(self.last_tick.unwrap_or(SimTime::ZERO), self.command_timeout)
    }

    /// Charges this step's radio traffic: `inbox` received, `sent` sent from the current position.
    fn account_energy(&mut self, inbox: &[Envelope], sent: &[Outgoing]) {
        let here = self.quad.position();
        let (neighbours, ground_station, proximity) = (&self.neighbours, self.ground_station, &self.proximity);
        self.energy.account(inbox, sent, |dst| match dst {
            PeerId::Uav(j) => {
                neighbours.get(&j).map(|s| s.position).or_else(|| proximity.position_of(j)).map(|p| (p - here).norm())
            }
            PeerId::Operator => Some((ground_station - here).norm()),
            PeerId::Netem => None,
        });
    }

    fn take(&mut self, env: &Envelope, now: SimTime, out: &mut Vec<Outgoing>) {
        match &env.body {
            Body::UavState(s) if s.id != self.id && (self.hears.contains(&s.id) || self.pending_source(s.id)) => {
                // Keep the newest sample by send time: a reordered, older arrival is dropped.
                if self.neighbours.get(&s.id).is_some_and(|old| old.sent_at >= env.sent_at) {
                    return;
                }
                if let Some(m) = self.member.as_mut() {
                    m.heard(s.id, now);
                }
                if self.proximity.listens() {
                    self.proximity.take(env.sent_at, s);
                }
                self.neighbours.insert(
                    s.id,
                    NeighbourSample {
                        sent_at: env.sent_at,
                        position: Vector3::from(s.position_m),
                        velocity: Vector3::from(s.velocity_m_s),
                        reference_velocity: Vector3::from(s.reference_velocity_m_s),
                        yaw: s.yaw_rad,
                    },
                );
            }
            // A proximity beacon (`avoidance.sensing = "beacon"`): for the repulsion only.
            Body::UavState(s) if s.id != self.id && self.proximity.listens() => self.proximity.take(env.sent_at, s),
            Body::PeerLost(l) if env.src == PeerId::Netem => self.on_peer_lost(l.peer, now, out),
            Body::HandoverAccept(a) if env.src == PeerId::Operator && a.leader == self.id => {
                if let Some(h) = self.handover.as_mut().filter(|h| !h.accepted) {
                    h.accepted = true;
                    let took = now - h.since;
                    self.events.push(PeerEvent {
                        time: now,
                        kind: "handover".into(),
                        detail: format!("leader=uav{} took_s={took}", self.id),
                    });
                }
            }
            Body::MasterCommand(c) if self.is_leader() => self.command.offer(env.sent_at, env.seq, c.stylus_position_m),
            Body::TopologyPrepare(p) if self.member.is_some() && env.src == PeerId::Uav(self.leader) => {
                let vote = self.member.as_mut().expect("checked").on_prepare(p, now);
                out.push(Outgoing { dst: PeerId::Uav(self.leader), body: Body::TopologyVote(vote) });
            }
            Body::TopologyCommit(c) if self.member.is_some() && env.src == PeerId::Uav(self.leader) => {
                self.member.as_mut().expect("checked").on_commit(c);
            }
            Body::TopologyReport(r) if self.coordinator.is_some() && env.src == PeerId::Uav(r.id) => {
                self.coordinator.as_mut().expect("checked").on_report(r, now);
            }
            Body::TopologyVote(v) if self.coordinator.is_some() && env.src == PeerId::Uav(v.id) => {
                let mut sent = Vec::new();
                self.coordinator.as_mut().expect("checked").on_vote(v, now, &mut sent);
                self.route(sent, out);
            }
            _ => self.rejected += 1,
        }
    }

    fn pending_source(&self, id: u16) -> bool {
        self.member.as_ref().is_some_and(|m| m.pending_sources().contains(&id))
    }

    /// Sends the coordinator's messages, except a commit to the leader itself, which it takes here.
    fn route(&mut self, sent: Vec<Outgoing>, out: &mut Vec<Outgoing>) {
        for o in sent {
            match (&o.body, &mut self.member) {
                (Body::TopologyCommit(c), Some(m)) if o.dst == PeerId::Uav(self.id) => m.on_commit(c),
                _ => out.push(o),
            }
        }
    }

    /// Runs this UAV's side of the negotiation at `now`: the coordinator's decision (leader), the
    /// switch to a committed epoch, the periodic report. Messages the leader addresses to itself
    /// (its own commit, its own report) are taken here instead of being sent.
    fn negotiate(&mut self, now: SimTime, out: &mut Vec<Outgoing>) {
        if self.member.is_none() {
            return;
        }
        let position = self.quad.position();
        let mut sent = Vec::new();
        if let Some(c) = self.coordinator.as_mut() {
            c.step(now, position, &mut sent);
        }
        self.route(sent, out);
        if let Some(c) = self.coordinator.as_mut() {
            c.drain_events(&mut self.events);
        }
        let member = self.member.as_mut().expect("checked above");
        if member.advance(now) {
            let lost = &self.lost;
            self.hears = member.sources().into_iter().filter(|j| !lost.contains(j)).collect();
            self.listeners = member.listeners().into_iter().filter(|j| !lost.contains(j)).map(PeerId::Uav).collect();
            // Samples of UAVs no longer heard must not steer the controller.
            let hears = &self.hears;
            self.neighbours.retain(|j, _| hears.contains(j));
        }
        if now >= self.next_report {
            self.next_report = now + self.report_period;
            let report = member.report(now, position.into());
            for &j in report.silent.iter().filter(|j| !self.silent_reported.contains(j) && !self.lost.contains(j)) {
                self.events.push(PeerEvent {
                    time: now,
                    kind: "link_silent".into(),
                    detail: format!("listener=uav{} source=uav{j}", self.id),
                });
            }
            self.silent_reported = report.silent.clone();
            if self.id != self.leader {
                out.push(Outgoing { dst: PeerId::Uav(self.leader), body: Body::TopologyReport(report) });
            }
        }
    }
}

impl Peer for AgentPeer {
    fn id(&self) -> PeerId {
        PeerId::Uav(self.id)
    }

    fn destinations(&self) -> teleswarm_proto::Destinations {
        self.declared_destinations()
    }

    fn next_control_send(&self) -> SimTime {
        self.declared_next_control_send()
    }

    fn step(&mut self, now: SimTime, inbox: &[Envelope], out: &mut Vec<Outgoing>) {
        let first_sent = out.len();
        if let Some(prev) = self.last_tick {
            let ticks = ((now - prev).as_secs_f64() / self.h_s).round() as u64;
            for _ in 0..ticks {
                let cmd = self.attitude.control(self.quad.state(), &self.force, self.yaw.reference());
                self.quad.step(self.h_s, cmd.rotor_speed_cmd);
            }
        }
        self.last_tick = Some(now);
        for env in inbox {
            self.take(env, now, out);
        }
        self.negotiate(now, out);
        if self.control.fire(now) {
            let position = self.quad.position();
            self.obstacle_force = self.field.force(&position);
            let commanded = self.command.control(now, self.command_timeout, &self.quad.velocity());
            // Only the current epoch's sources steer; samples of pending sources wait for the switch.
            let heard: BTreeMap<u16, NeighbourSample> = self
                .neighbours
                .iter()
                .filter(|(j, s)| self.hears.contains(j) && self.fresh(now, s))
                .map(|(&j, s)| (j, s.clone()))
                .collect();
            self.record_ages(now, &heard);
            let output = self.controller.control(&ControlInput {
                position,
                velocity: self.quad.velocity(),
                neighbours: &heard,
                commanded_velocity: commanded,
                obstacle_force: self.obstacle_force,
            });
            // The repulsion (agents/src/avoidance.rs) acts on the airframe as it is, outside eq. (19)
            // and the leader's virtual mass; added only where it is not zero.
            let repulsion = self.proximity.force(now, position, &self.neighbours, self.neighbour_timeout);
            self.force = repulsion.map_or(output.force, |f| output.force + f);
            self.reference_velocity = output.reference_velocity;
            // Eq. (20): the yaw reference over the same samples; tau_e from the field's force.
            let b1 = self.quad.attitude() * Vector3::x();
            let tau_e = environment_torque(self.lever_arm_m, &b1, &self.obstacle_force);
            self.yaw.step(self.control_period_s, heard.values().map(|s| s.yaw), tau_e);
            let state = UavState {
                id: self.id,
                position_m: position.into(),
                velocity_m_s: self.quad.velocity().into(),
                reference_velocity_m_s: self.reference_velocity.into(),
                yaw_rad: self.quad.attitude().euler_angles().2,
            };
            for &dst in &self.listeners {
                out.push(Outgoing { dst, body: Body::UavState(state.clone()) });
            }
            let pending = self.member.as_ref().map(|m| m.pending_listeners().to_vec()).unwrap_or_default();
            for dst in pending.iter().map(|&j| PeerId::Uav(j)) {
                if !self.listeners.contains(&dst) {
                    out.push(Outgoing { dst, body: Body::UavState(state.clone()) });
                }
            }
            let (listeners, lost) = (&self.listeners, &self.lost);
            let skip = |j| lost.contains(&j) || pending.contains(&j) || listeners.contains(&PeerId::Uav(j));
            out.extend(self.proximity.beacons_due(now, &state, &self.uav_ids, skip));
        }
        // After the control instant, so the report carries the force the controller just used.
        if self.environment_report.as_mut().is_some_and(|r| r.fire(now)) {
            let body = Body::EnvironmentReport(EnvironmentReport { force_n: self.obstacle_force.into() });
            out.push(Outgoing { dst: PeerId::Operator, body });
        }
        if let Some(h) = self.handover.as_mut().filter(|h| !h.accepted && now >= h.next_offer) {
            h.next_offer = now + self.report_period;
            out.push(Outgoing {
                dst: PeerId::Operator,
                body: Body::HandoverOffer(teleswarm_proto::Handover { leader: self.id }),
            });
        }
        let feeding = self.handover.is_none_or(|h| h.accepted);
        if self.is_leader() && feeding && self.feedback.fire(now) {
            out.push(Outgoing {
                dst: PeerId::Operator,
                body: Body::LeaderFeedback(LeaderFeedback {
                    velocity_m_s: self.command.feedback(&self.quad.velocity()),
                }),
            });
        }
        self.account_energy(inbox, &out[first_sent..]);
    }

    fn observe(&self) -> Observation {
        Observation::Uav {
            id: self.id,
            position_m: self.quad.position().into(),
            velocity_m_s: self.quad.velocity().into(),
            commanded_velocity_m_s: if self.is_leader() {
                Some(self.commanded_velocity().unwrap_or_else(Vector3::zeros).into())
            } else {
                None
            },
            energy: self.energy.ledger().clone(),
        }
    }

    fn drain_events(&mut self, events: &mut Vec<PeerEvent>) {
        events.append(&mut self.events);
    }

    fn information_age(&self) -> InformationAge {
        self.ages.clone()
    }

    fn trace_columns(&self) -> Vec<String> {
        [
            "x",
            "y",
            "z",
            "vx",
            "vy",
            "vz",
            "roll",
            "pitch",
            "yaw",
            "yaw_ref",
            "fx",
            "fy",
            "fz",
            "fobs_x",
            "fobs_y",
            "fobs_z",
            "rref_x",
            "rref_y",
            "rref_z",
            "w1",
            "w2",
            "w3",
            "w4",
            "epoch",
            "links_out",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }

    fn trace_row(&self, row: &mut Vec<f64>) {
        let (roll, pitch, yaw) = self.quad.attitude().euler_angles();
        row.extend(self.quad.position().iter());
        row.extend(self.quad.velocity().iter());
        row.extend([roll, pitch, yaw, self.yaw.reference()]);
        row.extend(self.force.iter());
        row.extend(self.obstacle_force.iter());
        row.extend(self.reference_velocity.iter());
        row.extend(self.quad.rotor_speeds());
        // The topology in force: its epoch and how many UAVs this one sends its state to.
        row.push(self.member.as_ref().map_or(0, |m| m.epoch().number) as f64);
        row.push(self.listeners.iter().filter(|l| matches!(l, PeerId::Uav(_))).count() as f64);
    }
}
