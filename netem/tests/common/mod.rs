//! Helpers shared by the relay tests.

use teleswarm_proto::{Body, Envelope, LeaderFeedback, PROTOCOL_VERSION, PeerId, SimTime};

/// An envelope of run 1 from `src`, numbered `seq`, sent at `sent_at`; its body carries `seq`.
pub fn envelope(src: PeerId, seq: u64, sent_at: SimTime) -> Envelope {
    Envelope {
        version: PROTOCOL_VERSION,
        run_id: 1,
        src,
        seq,
        sent_at,
        body: Body::LeaderFeedback(LeaderFeedback { velocity_m_s: [seq as f64, 0.0, 0.0] }),
    }
}
