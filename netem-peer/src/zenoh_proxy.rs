//! The Zenoh side of netem's proxies for the topology negotiation (proxy.rs holds the sans-IO
//! bookkeeping and explains the protocol): declaring `net/*/*`, checking a request that arrives
//! there, and forwarding a delivered request to `ctl/<dst>/topology` as a query.
//!
//! The handle the bookkeeping holds here is the sender's open query, boxed: a Zenoh query is a
//! few hundred bytes, an event should not be.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use teleswarm_netem::proxy::{MessageKey, Route};
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter};
use teleswarm_proto::{Envelope, Keys, PeerId};
use teleswarm_runner::queries::QUERY_TIMEOUT;
use teleswarm_wire::accept_envelope;
use teleswarm_wire::encode_envelope_zbytes;
use zenoh::Session;
use zenoh::handlers::Callback;
use zenoh::query::{ConsolidationMode, Query, QueryTarget, Reply};
use zenoh::session::SessionGetBuilder;

/// A route whose requests hold the sender's Zenoh query.
pub type ZenohRoute = Route<Box<Query>>;

/// What a forwarded query brings back.
pub enum Forwarded {
    /// The receiver's reply: `env` from the receiver, to the request's sender `dst`.
    #[allow(missing_docs)]
    Reply { dst: PeerId, env: Envelope, answers: MessageKey },
    /// The forwarded query of `request` is over; `replied` says whether a reply came.
    #[allow(missing_docs)]
    Ended { request: MessageKey, replied: bool },
}

/// An envelope on `tx/<src>/<dst>` (or a request's on `net/<src>/<dst>`), checked: it decodes, is of this run, comes from the key's
/// `src` (a peer of the run) and goes to a peer named by the key. Whether `src -> dst` is a link is
/// the relay's to say.
pub(crate) fn accept_tx(
    key: &str,
    payload: &zenoh::bytes::ZBytes,
    run_id: u64,
    peers: &[PeerId],
) -> Result<(PeerId, Envelope), Cause> {
    let env = accept_envelope(payload, run_id)?;
    match (Keys::second_last_peer(key), Keys::last_peer(key)) {
        (Some(src), Some(dst)) if env.src == src && peers.contains(&src) => Ok((dst, env)),
        _ => Err(Cause::WrongKey),
    }
}

/// A query on `net/<src>/<dst>`, checked: its payload is an envelope of this run from the key's
/// `src`, a peer of the run, and a request; `dst` is a peer the key names (whether src -> dst is a
/// link is the relay's to say).
pub fn accept_request(query: &Query, run_id: u64, peers: &[PeerId]) -> Result<(PeerId, Envelope), Cause> {
    let payload = query.payload().ok_or(Cause::Malformed)?;
    let (dst, env) = accept_tx(query.key_expr().as_str(), payload, run_id, peers)?;
    if !env.body.is_request() {
        return Err(Cause::WrongKey);
    }
    Ok((dst, env))
}

/// Declares netem's proxies `net/*/*`: each request [`accept_request`] takes goes to `on_request`
/// (receiver, envelope, the sender's open query); anything else is counted under `net` and its
/// query dropped, which ends it without a reply. The callback never blocks.
pub async fn declare_proxies(
    session: &Session,
    keys: &Keys,
    run_id: u64,
    peers: &[PeerId],
    rejects: &Arc<RejectCounter>,
    on_request: impl Fn(PeerId, Envelope, Box<Query>) + Send + Sync + 'static,
) -> zenoh::Result<zenoh::query::Queryable<()>> {
    let rejects = Arc::clone(rejects);
    let known = peers.to_vec();
    session
        .declare_queryable(keys.net_all())
        .callback(move |query| match accept_request(&query, run_id, &known) {
            Ok((dst, env)) => on_request(dst, env, Box::new(query)),
            Err(cause) => rejects.count(KeyFamily::Net, cause),
        })
        .await
}

/// Sets `replied` when its callback saw a reply and reports the end when the callback is dropped
/// (Zenoh drops it after the query's final answer).
struct EndGuard<F: Fn(Forwarded)> {
    request: MessageKey,
    replied: AtomicBool,
    report: Arc<F>,
}

impl<F: Fn(Forwarded)> Drop for EndGuard<F> {
    fn drop(&mut self) {
        (self.report)(Forwarded::Ended { request: self.request, replied: self.replied.load(Ordering::Relaxed) });
    }
}

/// The query that forwards the request `env` to `ctl/<dst>/topology`; run it with `.await` or
/// `.wait()`. A reply that is an envelope of this run from `dst` answering `env` goes to `report`
/// as [`Forwarded::Reply`]; anything else is counted under `ctl/topology`.
pub fn forward<'a, F>(
    session: &'a Session,
    keys: &Keys,
    dst: PeerId,
    env: &Envelope,
    rejects: &Arc<RejectCounter>,
    report: F,
) -> SessionGetBuilder<'a, 'static, Callback<Reply>>
where
    F: Fn(Forwarded) + Send + Sync + 'static,
{
    let request = env.body.clone();
    let key = (env.src, env.seq);
    let (run_id, sender) = (env.run_id, env.src);
    let rejects = Arc::clone(rejects);
    let report = Arc::new(report);
    let guard = EndGuard { request: key, replied: AtomicBool::new(false), report: Arc::clone(&report) };
    session
        .get(keys.ctl_topology(dst))
        .payload(encode_envelope_zbytes(env))
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(QUERY_TIMEOUT)
        .callback(move |reply: Reply| {
            let Ok(sample) = reply.result() else { return };
            match accept_envelope(sample.payload(), run_id) {
                Ok(answer) if answer.src == dst && answer.body.answers(&request) => {
                    guard.replied.store(true, Ordering::Relaxed);
                    report(Forwarded::Reply { dst: sender, env: answer, answers: guard.request });
                }
                Ok(_) => rejects.count(KeyFamily::Ctl, Cause::WrongKey),
                Err(cause) => rejects.count(KeyFamily::Ctl, cause),
            }
        })
}
