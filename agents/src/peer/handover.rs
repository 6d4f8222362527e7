//! A lost peer, and the hand-over when it was the leader: the smallest id alive takes the
//! operator (offer / accept) and the coordination over.

use super::{AgentPeer, Handover};
use crate::negotiation::Coordinator;
use crate::obstacles::ObstacleWorld;
use nalgebra::Vector3;
use teleswarm_proto::{Body, Outgoing, PeerEvent, PeerId, SimTime};

impl AgentPeer {
    /// netem says `peer`'s liveliness token is gone. A lost neighbour stops steering at once; the
    /// coordinator recomputes without it; a lost leader is replaced by the smallest id alive,
    /// which takes the operator over (offer / accept) and the coordination.
    pub(super) fn on_peer_lost(&mut self, peer: PeerId, now: SimTime, out: &mut Vec<Outgoing>) {
        let PeerId::Uav(j) = peer else {
            if peer == PeerId::Operator {
                self.events.push(PeerEvent { time: now, kind: "peer_lost".into(), detail: "peer=operator".into() });
            }
            return;
        };
        if j == self.id || !self.lost.insert(j) {
            return;
        }
        self.events.push(PeerEvent { time: now, kind: "peer_lost".into(), detail: format!("peer=uav{j}") });
        self.neighbours.remove(&j);
        self.proximity.forget(j);
        self.hears.retain(|&x| x != j);
        self.listeners.retain(|&p| p != peer);
        if let Some(c) = self.coordinator.as_mut() {
            c.lose(j, now);
        }
        if j != self.leader {
            return;
        }
        let Some(next) = self.uav_ids.iter().copied().find(|id| !self.lost.contains(id)) else { return };
        self.leader = next;
        if next == self.id {
            self.take_lead(now);
        } else if let Some(m) = &self.member {
            // Report to the new coordinator now rather than at the next period: it decides soon.
            let report = m.report(now, self.quad.position().into());
            out.push(Outgoing { dst: PeerId::Uav(next), body: Body::TopologyReport(report) });
        }
    }

    /// This UAV leads from now on: the leader law, the coordination (negotiated topologies), and
    /// an offer to the operator.
    fn take_lead(&mut self, now: SimTime) {
        self.controller.set_leader(true);
        self.yaw.set_leader(true, self.leader_yaw_rad);
        self.command.reset();
        self.handover = Some(Handover { since: now, next_offer: now, accepted: false });
        self.events.push(PeerEvent {
            time: now,
            kind: "handover_start".into(),
            detail: format!("leader=uav{}", self.id),
        });
        if let Some(m) = &self.member {
            let mut known: Vec<(u16, Vector3<f64>)> = self.neighbours.iter().map(|(&j, s)| (j, s.position)).collect();
            known.push((self.id, self.quad.position()));
            let cfg = &self.negotiation_cfg;
            // Members report to the new leader as soon as they learn of the loss; the first
            // decision waits for those reports (member timeout minus report period exceeds the
            // members' delay bound, by validation).
            let wait = SimTime::from_secs_f64((cfg.member_timeout_s - cfg.report_period_s).max(0.0));
            let world = ObstacleWorld::new(&self.obstacles).expect("the obstacles were built once already");
            self.coordinator = Some(Coordinator::take_over(
                self.id,
                self.mode,
                world,
                self.range_m,
                cfg,
                &known,
                m.epoch().arcs.clone(),
                &self.lost,
                m.highest_epoch(),
                now,
                now + wait,
            ));
        }
    }
}
