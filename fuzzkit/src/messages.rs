//! Strategies for valid wire messages: every envelope body, every observation kind, energy
//! ledgers with links, and floats of every class the wire allows (finite ones, signed zeros and
//! subnormals included).

use proptest::prelude::*;
use teleswarm_proto::energy::{Direction, LinkTally, Tally};
use teleswarm_proto::{
    Arc, Body, EnergyLedger, Envelope, EnvironmentReport, Handover, LeaderFeedback, MasterCommand, Observation,
    PROTOCOL_VERSION, PeerId, PeerLost, SimTime, TopologyCommit, TopologyPrepare, TopologyReport, TopologyVote,
    UavState,
};

/// Any finite f64 (a non-finite draw becomes -0.0, which the wire must keep bit for bit).
pub fn finite() -> impl Strategy<Value = f64> {
    any::<f64>().prop_map(|x| if x.is_finite() { x } else { -0.0 })
}

pub fn vec3() -> impl Strategy<Value = [f64; 3]> {
    [finite(), finite(), finite()]
}

/// Any peer the wire can name (a UAV id is 1..=65535).
pub fn peer() -> impl Strategy<Value = PeerId> {
    prop_oneof![Just(PeerId::Operator), Just(PeerId::Netem), (1u16..=u16::MAX).prop_map(PeerId::Uav)]
}

fn sim_time() -> impl Strategy<Value = SimTime> {
    any::<u64>().prop_map(SimTime::from_nanos)
}

fn arcs() -> impl Strategy<Value = Vec<Arc>> {
    prop::collection::vec((any::<u16>(), any::<u16>()).prop_map(|(listener, source)| Arc { listener, source }), 0..6)
}

/// Every kind of body, with any field values.
pub fn body() -> impl Strategy<Value = Body> {
    prop_oneof![
        (any::<u16>(), vec3(), vec3(), vec3(), finite()).prop_map(|(id, p, v, r, yaw)| Body::UavState(UavState {
            id,
            position_m: p,
            velocity_m_s: v,
            reference_velocity_m_s: r,
            yaw_rad: yaw
        })),
        vec3().prop_map(|p| Body::MasterCommand(MasterCommand { stylus_position_m: p })),
        vec3().prop_map(|v| Body::LeaderFeedback(LeaderFeedback { velocity_m_s: v })),
        (any::<u16>(), any::<u64>(), vec3(), prop::collection::vec(any::<u16>(), 0..6)).prop_map(
            |(id, epoch, p, silent)| Body::TopologyReport(TopologyReport { id, epoch, position_m: p, silent })
        ),
        (any::<u64>(), sim_time(), arcs())
            .prop_map(|(epoch, switch_at, arcs)| Body::TopologyPrepare(TopologyPrepare { epoch, switch_at, arcs })),
        (any::<u64>(), any::<u16>(), any::<bool>()).prop_map(|(epoch, id, accept)| Body::TopologyVote(TopologyVote {
            epoch,
            id,
            accept
        })),
        (any::<u64>(), sim_time(), arcs()).prop_map(|(epoch, switch_at, arcs)| Body::TopologyCommit(TopologyCommit {
            epoch,
            switch_at,
            arcs
        })),
        peer().prop_map(|peer| Body::PeerLost(PeerLost { peer })),
        any::<u16>().prop_map(|leader| Body::HandoverOffer(Handover { leader })),
        any::<u16>().prop_map(|leader| Body::HandoverAccept(Handover { leader })),
        vec3().prop_map(|f| Body::EnvironmentReport(EnvironmentReport { force_n: f })),
    ]
}

/// A valid envelope of the current protocol version with any body.
pub fn envelope() -> impl Strategy<Value = Envelope> {
    (peer(), any::<u64>(), any::<u64>(), sim_time(), body()).prop_map(|(src, run_id, seq, sent_at, body)| Envelope {
        version: PROTOCOL_VERSION,
        run_id,
        src,
        seq,
        sent_at,
        body,
    })
}

fn tally() -> impl Strategy<Value = Tally> {
    (any::<u64>(), any::<u64>(), finite()).prop_map(|(messages, bits, joules)| Tally { messages, bits, joules })
}

/// A ledger with up to five links (distinct (peer, direction) pairs, as a ledger holds them).
pub fn ledger() -> impl Strategy<Value = EnergyLedger> {
    let direction = prop_oneof![Just(Direction::Tx), Just(Direction::Rx)];
    let links = prop::collection::vec((peer(), direction, tally()), 0..6);
    (tally(), tally(), any::<u64>(), any::<u64>(), links).prop_map(|(tx, rx, transmissions, unknown, links)| {
        let links = links.into_iter().map(|(peer, direction, tally)| LinkTally { peer, direction, tally });
        EnergyLedger::from_parts(tx, rx, transmissions, unknown, links)
    })
}

/// Every kind of observation, with any field values.
pub fn observation() -> impl Strategy<Value = Observation> {
    prop_oneof![
        (any::<u16>(), vec3(), vec3(), prop::option::of(vec3()), ledger()).prop_map(|(id, p, v, c, energy)| {
            Observation::Uav { id, position_m: p, velocity_m_s: v, commanded_velocity_m_s: c, energy }
        }),
        (vec3(), vec3(), vec3(), ledger()).prop_map(|(s, f, h, energy)| Observation::Operator {
            stylus_position_m: s,
            feedback_force_n: f,
            hand_force_n: h,
            energy
        }),
    ]
}
