//! `teleswarm view --connect EP`: the live view (teleswarm-live) of a run already going, from its
//! obs stream. The view joins the run as a Zenoh client of the peer at EP, which routes to it;
//! it only subscribes (to `teleswarm/*/obs/*` and `teleswarm/*/clock/end`): it publishes nothing and
//! declares no liveliness token, so the run neither waits for it nor changes (docs/wire.md:
//! observers get `obs` as droppable samples).

use anyhow::{Context, Result};
use std::sync::{Arc, Mutex};
use teleswarm_live::{LiveSink, LiveStats};
use teleswarm_proto::{Keys, PeerId};
use teleswarm_runner::{TlsIdentity, open_client_session, runtime};
use teleswarm_wire::clock::decode_obs_sample;
use tokio::sync::Notify;

/// The run a view shows: the one named, or the first heard.
struct Pick {
    wanted: Option<String>,
    chosen: Mutex<Option<String>>,
}

impl Pick {
    /// Whether a sample of run `run` is shown (the first one heard fixes the run).
    fn shows(&self, run: &str) -> bool {
        if let Some(w) = &self.wanted {
            return w == run;
        }
        let mut chosen = self.chosen.lock().unwrap_or_else(|e| e.into_inner());
        match &*chosen {
            Some(c) => c == run,
            None => {
                *chosen = Some(run.to_string());
                true
            }
        }
    }

    /// Whether the end of run `run` ends this view: the run shown, or, before any sample was
    /// heard, the first run whose end is heard (a view that joined as its run ended).
    fn ends_with(&self, run: &str) -> bool {
        if let Some(w) = &self.wanted {
            return w == run;
        }
        let mut chosen = self.chosen.lock().unwrap_or_else(|e| e.into_inner());
        chosen.get_or_insert_with(|| run.to_string()) == run
    }
}

/// `teleswarm/<run>/<rest>`: the run's name and the rest.
fn split_key(key: &str) -> Option<(&str, &str)> {
    key.strip_prefix("teleswarm/")?.split_once('/')
}

/// How long the view tries to reach EP: a run announces netem's endpoint just before netem listens.
const JOIN_TRIES: u32 = 100;
const JOIN_PAUSE: std::time::Duration = std::time::Duration::from_millis(100);

/// A client session to the run at `connect` (as `tls` in an `mtls` run), retried for about ten
/// seconds.
async fn join(connect: &str, tls: Option<&TlsIdentity>) -> Result<zenoh::Session> {
    let mut last = String::new();
    for _ in 0..JOIN_TRIES {
        match open_client_session(connect, tls.cloned()).await {
            Ok(s) => return Ok(s),
            Err(e) => last = e.to_string(),
        }
        tokio::time::sleep(JOIN_PAUSE).await;
    }
    anyhow::bail!("cannot join the run at {connect} (tried for 10 s): {last}")
}

/// Feeds `sink` from the run at `connect` until that run ends or the process is interrupted;
/// `on_run` is told the run's name once it is heard. Returns the run's name. In an `mtls` run
/// `tls` is the view's identity (`observer`: the access control lets it listen only).
///
/// The run has ended when its `clock/end` is heard or when netem's liveliness token goes: a view
/// that joins too late for the one `clock/end` sample (a short virtual-time run) still ends.
pub fn watch(
    connect: &str,
    tls: Option<TlsIdentity>,
    run: Option<String>,
    sink: LiveSink,
    on_run: impl Fn(&str) + Send + Sync + 'static,
) -> Result<Option<String>> {
    teleswarm_config::parse_endpoint(connect).map_err(|e| anyhow::anyhow!("--connect: {e}"))?;
    let rt = runtime().context("cannot start the view's runtime")?;
    let pick = Arc::new(Pick { wanted: run, chosen: Mutex::new(None) });
    let ended = Arc::new(Notify::new());
    rt.block_on(async {
        let session = join(connect, tls.as_ref()).await?;
        let (p, on_run) = (Arc::clone(&pick), Arc::new(on_run));
        let obs = session
            .declare_subscriber("teleswarm/*/obs/*")
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let Some((run, _)) = split_key(key) else { return };
                let first = p.chosen.lock().unwrap_or_else(|e| e.into_inner()).is_none();
                if !p.shows(run) {
                    return;
                }
                if first {
                    on_run(run);
                }
                // What does not decode, or is not of the peer its key names, is not shown.
                let peer: Option<PeerId> = Keys::last_peer(key);
                if let Ok((t, o)) = decode_obs_sample(sample.payload())
                    && Some(o.peer()) == peer
                {
                    sink.offer(t, o);
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot subscribe to the obs stream: {e}"))?;
        let (p, done) = (Arc::clone(&pick), Arc::clone(&ended));
        let end = session
            .declare_subscriber("teleswarm/*/clock/end")
            .callback(move |sample| {
                if split_key(sample.key_expr().as_str()).is_some_and(|(run, _)| p.ends_with(run)) {
                    done.notify_one();
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot subscribe to the run's end: {e}"))?;
        let (p, done) = (Arc::clone(&pick), Arc::clone(&ended));
        let netem = session
            .liveliness()
            .declare_subscriber("teleswarm/*/alive/netem/netem")
            .history(true)
            .callback(move |sample| {
                let gone = sample.kind() == zenoh::sample::SampleKind::Delete;
                if gone && split_key(sample.key_expr().as_str()).is_some_and(|(run, _)| p.ends_with(run)) {
                    done.notify_one();
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot watch netem's liveliness token: {e}"))?;
        tokio::select! {
            () = ended.notified() => {}
            _ = tokio::signal::ctrl_c() => {}
        }
        drop((obs, end, netem));
        let _ = session.close().await;
        anyhow::Ok(())
    })?;
    let chosen = pick.chosen.lock().unwrap_or_else(|e| e.into_inner()).clone();
    Ok(pick.wanted.clone().or(chosen))
}

/// One line on what a live view served and dropped.
pub fn describe(s: &LiveStats) -> String {
    format!(
        "live view: {} messages sent to clients, {} dropped for slow clients, {} observation samples dropped for a slow view",
        s.queued, s.dropped_frames, s.dropped_samples
    )
}
