//! The live view's messages, made from observation samples by run.mcap's own writers
//! (teleswarm-report: the schemas, `scene_update`, `push_frame_transform`, the topics). An
//! observation carries less than a trace row, so the live channels carry less too
//! (docs/viewing.md, "Live view"): the pose without the attitude, no force arrows, no links, and
//! no `/events` (the events are not on the obs stream).

use crate::assemble::{Assembler, Instant};
use crate::hub::Hub;
use std::collections::BTreeMap;
use std::sync::Arc;
use teleswarm_config::Scenario;
use teleswarm_proto::{Observation, PeerId, SimTime};
use teleswarm_report::foxglove::scene_update_schema;
use teleswarm_report::foxglove::{self, flat_schema, push_flat};
use teleswarm_report::scene::{obstacles, scene_update};
use teleswarm_report::topics;

/// The identity rotation: an observation has no attitude.
const LEVEL: [f64; 4] = [0.0, 0.0, 0.0, 1.0];
const UAV_COLUMNS: [&str; 6] = ["vx", "vy", "vz", "rref_x", "rref_y", "rref_z"];
const OPERATOR_COLUMNS: [&str; 9] = ["qm_x", "qm_y", "qm_z", "fm_x", "fm_y", "fm_z", "fh_x", "fh_y", "fh_z"];

fn columns(names: &[&str]) -> Vec<String> {
    names.iter().map(|c| c.to_string()).collect()
}

/// A peer's channels.
#[derive(Clone, Copy)]
enum PeerChannels {
    Uav { tf: u32, state: u32 },
    Operator { state: u32 },
}

/// Observations in, messages out to the hub.
pub struct LiveView {
    hub: Arc<Hub>,
    scene: u32,
    energy: u32,
    peers: BTreeMap<PeerId, PeerChannels>,
    assembler: Assembler,
    buf: String,
}

impl LiveView {
    /// Advertises the channels: with the scenario, the obstacles (latched, at t = 0) and every
    /// peer's channels at once; without, each peer's as it is first heard.
    pub fn new(hub: Arc<Hub>, scenario: Option<&Scenario>) -> Self {
        let scene_schema = scene_update_schema();
        let mut buf = String::new();
        if let Some(s) = scenario {
            let id = hub.advertise(topics::OBSTACLES, topics::SCENE_UPDATE, scene_schema.clone());
            obstacles(&s.obstacles.list, &mut buf);
            hub.publish(id, 0, buf.as_bytes(), true);
        }
        let scene = hub.advertise(topics::SCENE, topics::SCENE_UPDATE, scene_schema);
        let energy = hub.advertise(
            topics::ENERGY,
            topics::RADIO_ENERGY,
            flat_schema(topics::RADIO_ENERGY, &columns(&["radio_energy_j"])),
        );
        let mut view = LiveView { hub, scene, energy, peers: BTreeMap::new(), assembler: Assembler::default(), buf };
        if let Some(s) = scenario {
            view.channels_of(PeerId::Operator);
            for id in s.uav_ids() {
                view.channels_of(PeerId::Uav(id));
            }
        }
        view
    }

    fn channels_of(&mut self, peer: PeerId) -> PeerChannels {
        if let Some(c) = self.peers.get(&peer) {
            return *c;
        }
        let c = match peer {
            PeerId::Uav(id) => PeerChannels::Uav {
                tf: self.hub.advertise(
                    &topics::uav_tf(id),
                    topics::FRAME_TRANSFORM,
                    foxglove::frame_transform_schema(),
                ),
                state: self.hub.advertise(
                    &topics::uav_state(id),
                    topics::UAV_STATE,
                    flat_schema(topics::UAV_STATE, &columns(&UAV_COLUMNS)),
                ),
            },
            _ => PeerChannels::Operator {
                state: self.hub.advertise(
                    topics::OPERATOR_STATE,
                    topics::OPERATOR_STATE_SCHEMA,
                    flat_schema(topics::OPERATOR_STATE_SCHEMA, &columns(&OPERATOR_COLUMNS)),
                ),
            },
        };
        self.peers.insert(peer, c);
        self.assembler.expect(peer);
        c
    }

    /// One observation sample at `t`.
    pub fn observe(&mut self, t: SimTime, obs: &Observation) {
        let ns = t.as_nanos();
        let t_s = t.to_string();
        let energy = obs.energy().total_joules();
        match (obs, self.channels_of(obs.peer())) {
            (
                Observation::Uav { id, position_m, velocity_m_s: v, commanded_velocity_m_s: r, .. },
                PeerChannels::Uav { tf, state },
            ) => {
                if self.hub.wanted(tf) {
                    self.buf.clear();
                    foxglove::push_frame_transform(&mut self.buf, ns, *id, *position_m, LEVEL);
                    self.hub.publish(tf, ns, self.buf.as_bytes(), false);
                }
                if self.hub.wanted(state) {
                    let mut cells: Vec<(&str, f64)> = UAV_COLUMNS[..3].iter().copied().zip(*v).collect();
                    if let Some(r) = r {
                        cells.extend(UAV_COLUMNS[3..].iter().copied().zip(*r));
                    }
                    self.buf.clear();
                    push_flat(&mut self.buf, &t_s, &cells);
                    self.hub.publish(state, ns, self.buf.as_bytes(), false);
                }
                self.assembler.add(t, obs.peer(), Some(*position_m), energy);
            }
            (
                Observation::Operator { stylus_position_m, feedback_force_n, hand_force_n, .. },
                PeerChannels::Operator { state },
            ) => {
                if self.hub.wanted(state) {
                    let values = stylus_position_m.iter().chain(feedback_force_n).chain(hand_force_n);
                    let cells: Vec<(&str, f64)> = OPERATOR_COLUMNS.iter().copied().zip(values.copied()).collect();
                    self.buf.clear();
                    push_flat(&mut self.buf, &t_s, &cells);
                    self.hub.publish(state, ns, self.buf.as_bytes(), false);
                }
                self.assembler.add(t, obs.peer(), None, energy);
            }
            // A peer's observation is always of its own kind (its channels were made from it).
            _ => {}
        }
        for instant in self.assembler.take_ready(false) {
            self.instant(&instant);
        }
    }

    /// The end of the stream: the instants still waiting go out as they are.
    pub fn finish(&mut self) {
        for instant in self.assembler.take_ready(true) {
            self.instant(&instant);
        }
    }

    fn instant(&mut self, i: &Instant) {
        let ns = i.t.as_nanos();
        if self.hub.wanted(self.scene) {
            // Every UAV heard so far, in id order (the leader, the smallest, first).
            let at: Vec<Option<[f64; 3]>> = self
                .peers
                .keys()
                .filter_map(|p| match p {
                    PeerId::Uav(id) => Some(i.positions.get(id).copied()),
                    _ => None,
                })
                .collect();
            self.buf.clear();
            scene_update(&mut self.buf, ns, &at, &vec![None; at.len()], &[]);
            self.hub.publish(self.scene, ns, self.buf.as_bytes(), false);
        }
        if self.hub.wanted(self.energy) {
            self.buf.clear();
            push_flat(&mut self.buf, &i.t.to_string(), &[("radio_energy_j", i.energy_j)]);
            self.hub.publish(self.energy, ns, self.buf.as_bytes(), false);
        }
        if self.hub.has_clients() {
            self.hub.time(ns);
        }
    }
}
