//! The topology negotiation over Zenoh queries (DESIGN.md, "Topology"), the peer's side.
//!
//! A request ([`Body::is_request`]: prepare, commit) is not published on `tx`: the peer sends it as
//! a query on netem's proxy `net/<me>/<dst>`. Netem submits it to the link model me -> dst and, at
//! its delivery instant, forwards it as a query to `ctl/<dst>/topology`, the queryable every peer
//! declares here. The receiving peer hands the request to its state machine like any delivery;
//! the state machine's answer ([`Body::answers`]: the vote on a prepare) leaves as the reply to
//! that query, which netem carries back over the link dst -> me and returns as the reply to the
//! first query. A request with no answer (a commit, a prepare the state machine ignored) has its
//! query dropped after the step that took it, which ends it without a reply.
//!
//! Everything the state machine sees is still an [`Envelope`] with its source and sequence: the
//! virtual-time tick names a forwarded request or a returned reply like any other delivery, so
//! the negotiation is as deterministic as the rest of the run.

use std::sync::Arc;
use std::time::Duration;
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter};
use teleswarm_proto::{Body, Envelope, Keys, PeerId};
use teleswarm_wire::{accept_envelope, encode_envelope_zbytes};
use zenoh::Session;
use zenoh::query::{ConsolidationMode, Query, QueryTarget, Queryable};

use super::DriverError;

/// How long a query may wait for its reply. Netem ends every query it drops (a loss, a fault, a
/// commit), so this never decides anything in a healthy run; it only has to outlast the slowest
/// virtual-time round trip (a 2 s vote timeout at a real-time factor of 0.05 is 40 s of wall time).
pub const QUERY_TIMEOUT: Duration = Duration::from_secs(3600);

/// A request delivered to this peer whose query is still open: its reply, if the state machine
/// answers, goes back on it.
pub struct HeldRequest {
    pub src: PeerId,
    pub request: Body,
    pub query: Query,
}

/// Declares `ctl/<me>/topology`: each query whose payload is an envelope of this run from another
/// peer goes to `deliver` with its query; anything else is counted under `ctl/topology` and its
/// query dropped (ended without a reply).
pub async fn declare_ctl_queryable(
    session: &Session,
    keys: &Keys,
    me: PeerId,
    run_id: u64,
    rejects: &Arc<RejectCounter>,
    deliver: impl Fn(Envelope, Query) + Send + Sync + 'static,
) -> Result<Queryable<()>, DriverError> {
    let rejects = Arc::clone(rejects);
    session
        .declare_queryable(keys.ctl_topology(me))
        .callback(move |query| {
            let accepted = match query.payload() {
                Some(p) => accept_envelope(p, run_id).and_then(|env| {
                    if env.src == me || !env.body.is_request() { Err(Cause::WrongKey) } else { Ok(env) }
                }),
                None => Err(Cause::Malformed),
            };
            match accepted {
                Ok(env) => deliver(env, query),
                Err(cause) => rejects.count(KeyFamily::Ctl, cause),
            }
        })
        .await
        .map_err(DriverError::zenoh)
}

/// Sends the request `env` from `me` to `dst` through netem's proxy. A reply that is an envelope
/// of this run from `dst` goes to `deliver`; anything else is counted under `net`.
pub async fn send_request(
    session: &Session,
    keys: &Keys,
    dst: PeerId,
    env: &Envelope,
    rejects: &Arc<RejectCounter>,
    deliver: impl Fn(Envelope) + Send + Sync + 'static,
) -> Result<(), DriverError> {
    let run_id = env.run_id;
    let rejects = Arc::clone(rejects);
    session
        .get(keys.net(env.src, dst))
        .payload(encode_envelope_zbytes(env))
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(QUERY_TIMEOUT)
        .callback(move |reply| {
            // An error reply (a timeout) carries no envelope: nothing to deliver or to count.
            if let Ok(sample) = reply.result() {
                match accept_envelope(sample.payload(), run_id) {
                    Ok(answer) if answer.src == dst => deliver(answer),
                    Ok(_) => rejects.count(KeyFamily::Net, Cause::WrongKey),
                    Err(cause) => rejects.count(KeyFamily::Net, cause),
                }
            }
        })
        .await
        .map_err(DriverError::zenoh)
}

/// Takes the held request from `dst` that `answer` replies to, if any.
pub fn take_answered(held: &mut Vec<HeldRequest>, dst: PeerId, answer: &Body) -> Option<Query> {
    let i = held.iter().position(|h| h.src == dst && answer.answers(&h.request))?;
    Some(held.remove(i).query)
}

/// Replies `env` on `query` (on the query's own key, as Zenoh requires).
pub async fn reply(query: &Query, env: &Envelope) -> Result<(), DriverError> {
    query.reply(query.key_expr().clone(), encode_envelope_zbytes(env)).await.map_err(DriverError::zenoh)
}
