//! Handing a peer's files over to `teleswarm record`, the recorder of a run whose peers it did
//! not start (`--hand-over`; docs/wire.md, "Handing the files over").
//!
//! The protocol, from the peer's side:
//! 1. [`Handover::announce`], as soon as the session is open: a liveliness token
//!    `handover/alive/<host>/<peer>` says "I will hand over"; it goes away only when the peer is
//!    done, so a recorder that sees it go before the files came knows the peer was lost, and
//!    where it ran.
//! 2. The peer runs and writes its files to disk as a peer without a recorder does. If its run
//!    fails, it says why on `handover/failed/<peer>` (a publication, and a liveliness token
//!    declared before the handover token goes: [`Handover::fail`]) and stops.
//! 3. [`Handover::serve`]: the files are read into one bundle (teleswarm-wire's `handover`), a
//!    queryable `handover/files/<peer>` answers every query with it, and a liveliness token
//!    `handover/ready/<peer>` says it is there.
//! 4. A query with `confirm=<sha256 of the bundle>` is the recorder saying it holds them: the
//!    peer answers `ok` and is done. The files stay on disk whatever happens: a recorder lost
//!    before it confirmed loses nothing, and the peer says where they are.
//!
//! The queryable's callback only forwards each query into a channel; the task answers.

use std::path::PathBuf;
use std::time::Duration;
use teleswarm_proto::{Keys, PeerId};
use teleswarm_wire::handover::{HandoverFile, encode_bundle};
use zenoh::Session;
use zenoh::liveliness::LivelinessToken;
use zenoh::qos::CongestionControl;
use zenoh::query::Query;

/// The query parameter that confirms a bundle, with its sha256 in lowercase hex.
pub const CONFIRM: &str = "confirm";

/// A peer's promise to hand its files over (step 1 above), kept until it is done.
pub struct Handover {
    me: PeerId,
    keys: Keys,
    patience: Duration,
    _alive: LivelinessToken,
}

/// The sha256 of `bytes`, lowercase hex: what a recorder confirms a bundle with.
pub fn bundle_sha256(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// This host's name (its UTS namespace's), as the key chunk `handover/alive/<host>/...` takes.
pub fn this_host() -> String {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    Keys::host_chunk(name.trim())
}

impl Handover {
    /// Declares the peer's handover token (step 1). `patience` is how long [`Handover::serve`]
    /// waits for a recorder.
    pub async fn announce(
        session: &Session,
        keys: &Keys,
        me: PeerId,
        host: &str,
        patience: Duration,
    ) -> Result<Self, String> {
        let key = keys.handover_alive(me, &Keys::host_chunk(host));
        let alive = session
            .liveliness()
            .declare_token(key)
            .await
            .map_err(|e| format!("cannot declare the handover token: {e}"))?;
        Ok(Handover { me, keys: keys.clone(), patience, _alive: alive })
    }

    /// Says on `handover/failed/<peer>` why the peer's run failed, before it stops: what comes
    /// before the token goes on the same link, so a recorder tells a peer that stopped on an
    /// error (netem gone, a peer lost) from one that was lost.
    pub async fn fail(self, session: &Session, why: &str) {
        let key = self.keys.handover_failed(self.me);
        // The reason, then a token: declarations keep their order on a link, so the token is
        // there before the handover token goes (the put may be dropped by a closing session).
        let _ = session.put(&key, why.to_string()).congestion_control(CongestionControl::Block).await;
        let token = session.liveliness().declare_token(&key).await;
        drop(self._alive);
        drop(token);
    }

    /// Serves `files` (steps 3 and 4) until a recorder confirms it holds them. Errors when a file
    /// cannot be read, or when no recorder confirmed within the patience; the message names
    /// where the files are.
    pub async fn serve(self, session: &Session, files: &[(HandoverFile, PathBuf)]) -> Result<(), String> {
        let mut contents = Vec::with_capacity(files.len());
        for (file, path) in files {
            let bytes = std::fs::read(path).map_err(|e| format!("cannot hand over {}: {e}", path.display()))?;
            contents.push((*file, bytes));
        }
        let bundle = encode_bundle(&contents);
        let sha = bundle_sha256(&bundle);
        let key = self.keys.handover_files(self.me);
        let (tx, mut queries) = tokio::sync::mpsc::unbounded_channel::<Query>();
        let _queryable = session
            .declare_queryable(&key)
            .callback(move |q| {
                let _ = tx.send(q);
            })
            .await
            .map_err(|e| format!("cannot serve the handover: {e}"))?;
        let _ready = session
            .liveliness()
            .declare_token(self.keys.handover_ready(self.me))
            .await
            .map_err(|e| format!("cannot declare the handover ready: {e}"))?;
        let deadline = tokio::time::Instant::now() + self.patience;
        loop {
            let Ok(Some(query)) = tokio::time::timeout_at(deadline, queries.recv()).await else {
                let paths: Vec<String> = files.iter().map(|(_, p)| p.display().to_string()).collect();
                return Err(format!(
                    "no recorder confirmed it holds this peer's files within {:?}; they stay at {}",
                    self.patience,
                    paths.join(", ")
                ));
            };
            let confirm = query.parameters().get(CONFIRM).map(str::to_string);
            let answered = match confirm {
                None => query.reply(&key, bundle.clone()).await,
                Some(c) if c == sha => query.reply(&key, "ok").await,
                Some(c) => query.reply_err(format!("the bundle's sha256 is {sha}, not {c}")).await,
            };
            answered.map_err(|e| format!("cannot answer the recorder: {e}"))?;
            if query.parameters().get(CONFIRM) == Some(sha.as_str()) {
                return Ok(());
            }
        }
    }
}
