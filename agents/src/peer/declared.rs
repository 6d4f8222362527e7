//! What a UAV tells the conductor about its next sends (netem/src/lookahead.rs, "Declared
//! destinations"): the peers it may send to, and when it may next send a control message on its
//! own. Both only hold until a control message reaches it, which is when they change: a prepare
//! or commit (pending listeners), a lost peer's notice (a new leader), a hand-over accept.

use super::AgentPeer;
use teleswarm_proto::{Destinations, PeerId, SimTime};

impl AgentPeer {
    /// Its listeners, current and pending; its leader (reports, votes); the operator when it
    /// sends there (leader feedback, environment reports, a hand-over offer); every UAV when it
    /// coordinates (prepares, commits) or beacons to all.
    pub(super) fn declared_destinations(&self) -> Destinations {
        if self.coordinator.is_some() || self.proximity.listens() {
            return Destinations::Any;
        }
        let mut peers: Vec<PeerId> = self.listeners.clone();
        if let Some(m) = &self.member {
            peers.extend(m.pending_listeners().iter().map(|&j| PeerId::Uav(j)));
        }
        if self.leader != self.id {
            peers.push(PeerId::Uav(self.leader));
        }
        if self.is_leader() || self.environment_report.is_some() || self.handover.is_some() {
            peers.push(PeerId::Operator);
        }
        Destinations::only(peers)
    }

    /// The coordinator's next decision or vote timeout, and the next hand-over offer; a member's
    /// votes only answer prepares.
    pub(super) fn declared_next_control_send(&self) -> SimTime {
        let coordinating = self.coordinator.as_ref().map_or(SimTime::MAX, |c| c.next_control_send());
        let offering = self.handover.as_ref().filter(|h| !h.accepted).map_or(SimTime::MAX, |h| h.next_offer);
        coordinating.min(offering)
    }
}
