//! The recorder: the supervisor's own Zenoh session. It hears the live `obs` stream (for the
//! progress bar, the live view of `--live`, and in wall time for the simulated time), netem's
//! `clock/passed` (the progress bar in virtual time) and netem's grants (the simulated time in
//! virtual time, for the process faults). The figures do not come from here but from the
//! peers' observation logs (collect.rs): a stream may lose samples under load.

use super::endpoints::Endpoints;
use anyhow::Result;
use std::sync::Arc;
use teleswarm_live::LiveSink;
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter, Rejects};
use teleswarm_proto::{Keys, PeerId, SimTime};
use teleswarm_runner::{TlsIdentity, ZenohEndpoints, open_session};
use teleswarm_wire::clock::decode_obs_sample;
use tokio::sync::mpsc::UnboundedReceiver;

pub(super) struct Recorder {
    /// Each sample on `obs/*` of one of the run's peers, as (peer, its time).
    pub samples: UnboundedReceiver<(PeerId, SimTime)>,
    /// The end of each of netem's grants (only when there are process faults to place).
    pub grants: UnboundedReceiver<SimTime>,
    /// Each instant netem says every live peer has passed (virtual time, `clock/passed`).
    pub passed: UnboundedReceiver<SimTime>,
    /// What the recorder drops from `obs/*` (docs/wire.md, "Bad input").
    rejects: Arc<RejectCounter>,
    _token: zenoh::liveliness::LivelinessToken,
    _grants: Option<zenoh::pubsub::Subscriber<()>>,
    _passed: zenoh::pubsub::Subscriber<()>,
    _obs: zenoh::pubsub::Subscriber<()>,
    session: zenoh::Session,
}

impl Recorder {
    /// Joins the run, subscribes, and then declares the recorder alive: netem starts the clock
    /// only once it sees that token, so no sample is published unheard. In an `mtls` run it
    /// authenticates as `recorder` with `tls`. With `live`, every observation heard goes on to
    /// that live view too.
    pub async fn join(
        ep: &Endpoints,
        keys: &Keys,
        peers: &[PeerId],
        hear_grants: bool,
        live: Option<LiveSink>,
        tls: Option<TlsIdentity>,
    ) -> Result<Self> {
        let session = open_session(&ZenohEndpoints {
            listen: vec![ep.recorder.clone()],
            connect: ep.netem_at.clone(),
            tls,
            ..Default::default()
        })
        .await
        .map_err(|e| anyhow::anyhow!("the supervisor cannot join the run: {e}"))?;
        Self::join_session(session, keys, peers, hear_grants, live).await
    }

    /// [`Recorder::join`] on a session already open (`teleswarm record`'s client session).
    pub async fn join_session(
        session: zenoh::Session,
        keys: &Keys,
        peers: &[PeerId],
        hear_grants: bool,
        live: Option<LiveSink>,
    ) -> Result<Self> {
        let rejects = Arc::new(RejectCounter::default());
        let (tx, samples) = tokio::sync::mpsc::unbounded_channel();
        // The callback only counts what it drops.
        let counter = Arc::clone(&rejects);
        let observed = peers.to_vec();
        let obs = session
            .declare_subscriber(keys.obs_all())
            .callback(move |sample| {
                let peer = Keys::last_peer(sample.key_expr().as_str()).filter(|p| observed.contains(p));
                match (peer, decode_obs_sample(sample.payload())) {
                    (Some(peer), Ok((t, obs))) if obs.peer() == peer => {
                        let _ = tx.send((peer, t));
                        if let Some(live) = &live {
                            live.offer(t, obs);
                        }
                    }
                    (_, Err(e)) => counter.count(KeyFamily::Obs, Cause::of(&e)),
                    (_, Ok(_)) => counter.count(KeyFamily::Obs, Cause::WrongKey),
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot subscribe to obs: {e}"))?;
        // In virtual time the clock waits at a kill's tick until the victim is gone, so the ends
        // of the grants say when a fault is due.
        let (grant_tx, grants) = tokio::sync::mpsc::unbounded_channel();
        let grant_key = keys.tick(PeerId::Operator).replace("/clock/tick/operator", "/clock/tick/*");
        let grants_sub = if hear_grants {
            Some(
                session
                    .declare_subscriber(grant_key)
                    .callback(move |sample| {
                        if let Ok(g) = teleswarm_wire::clock::decode_grant(sample.payload()) {
                            let _ = grant_tx.send(g.to);
                        }
                    })
                    .await
                    .map_err(|e| anyhow::anyhow!("cannot subscribe to the clock: {e}"))?,
            )
        } else {
            None
        };
        let (passed_tx, passed) = tokio::sync::mpsc::unbounded_channel();
        let counter = Arc::clone(&rejects);
        let passed_sub = session
            .declare_subscriber(keys.passed())
            .callback(move |sample| match teleswarm_wire::clock::decode_passed(sample.payload()) {
                Ok(t) => {
                    let _ = passed_tx.send(t);
                }
                Err(e) => counter.count(KeyFamily::Passed, Cause::of(&e)),
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot subscribe to the clock's progress: {e}"))?;
        let token = session
            .liveliness()
            .declare_token(keys.recorder_alive())
            .await
            .map_err(|e| anyhow::anyhow!("cannot declare the recorder: {e}"))?;
        Ok(Recorder {
            samples,
            grants,
            passed,
            rejects,
            _token: token,
            _grants: grants_sub,
            _passed: passed_sub,
            _obs: obs,
            session,
        })
    }

    /// The recorder's session, for what else it asks of the run (record.rs).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// What the recorder has dropped so far.
    pub fn rejects(&self) -> Rejects {
        self.rejects.snapshot()
    }

    /// Leaves the run; returns what the recorder dropped.
    pub async fn close(self) -> Rejects {
        let _ = self.session.close().await;
        self.rejects.snapshot()
    }
}
