//! `teleswarm record --connect EP`: the recorder of a run whose peers were started elsewhere (by
//! `teleswarm plan`'s commands or launch scripts, on other hosts).
//!
//! It joins the run through netem's endpoint, listening where the plan's peers connect to it, and
//! declares the recorder's token, which
//! netem (`--await-recorder`) waits for before t = 0, as it waits for `teleswarm run`'s own. It
//! follows the progress on `obs`, and every peer (`--hand-over`) hands its files over when its run
//! ends (runner/src/handover.rs, docs/wire.md "Handing the files over"). The files land in the
//! same layout `teleswarm run`'s peers write them in, and from there the same code (collect.rs)
//! makes the same result; only once the run directory is in place does the recorder confirm to
//! each peer that it holds its files ([`Recorded::confirm`]).
//!
//! A peer whose handover token goes before its files came was lost: the recorder names it, with
//! the host it announced and the last simulated instant heard from it, and fails.

use super::PeerFiles;
use super::collect;
use super::faults::{FaultSchedule, Kills};
use super::recorder::Recorder;
use super::supervise::{Progress, Watch};
use crate::metrics::MetricsRecorder;
use crate::run_result::RunResult;
use anyhow::{Context, Result, bail};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::time::{Duration, SystemTime};
use teleswarm_config::Scenario;
use teleswarm_proto::{Keys, PeerId, SimTime};
use teleswarm_runner::handover::{CONFIRM, bundle_sha256};
use teleswarm_runner::{ClockMode, ZenohEndpoints, open_client_session, open_session, runtime};
use teleswarm_wire::handover::{HandoverFile, decode_bundle};
use tokio::sync::mpsc::UnboundedReceiver;
use zenoh::sample::SampleKind;

/// How `teleswarm record` joins a run, and where it puts what it collects.
pub struct RecordOptions {
    /// The endpoint it connects to: netem's (any peer's would route, netem's is the one every
    /// peer connects to).
    pub connect: String,
    /// Where it listens for the peers, which connect to it directly (`plan` has them do so); `None`:
    /// it joins as netem's client, and hears a lost peer's token go only through netem.
    pub listen: Option<String>,
    /// The run's name, the key prefix (`teleswarm plan --run`, default the scenario's name).
    pub run: String,
    pub clock: ClockMode,
    /// How long it waits with nothing happening before it gives up, and for each answer.
    pub patience: Duration,
    pub trace_dir: PathBuf,
    pub log_dir: PathBuf,
    pub netem_report: PathBuf,
}

/// A recorded run whose peers still wait to hear that the recorder holds their files.
pub struct Recorded {
    pub result: RunResult,
    /// Where each peer said it runs (`--host-label`, default its host name).
    pub hosts: BTreeMap<PeerId, String>,
    shas: BTreeMap<PeerId, String>,
    recorder: Recorder,
    keys: Keys,
    patience: Duration,
    rt: tokio::runtime::Runtime,
}

/// What the liveliness of the handover says about a peer.
enum Handed {
    Alive {
        peer: PeerId,
        host: String,
        present: bool,
    },
    Ready(PeerId),
    /// Its run failed, for this reason: it stops on an error, it was not lost.
    Failed(PeerId, String),
}

/// A peer lost before it handed its files over.
struct Lost {
    peer: PeerId,
    last_heard: Option<SimTime>,
    /// Why it stopped, when it said so before its token went: it was not lost but failed.
    failed: Option<String>,
}

/// Records the run of `s` named in `o` until every peer has handed its files over.
pub fn record(s: &Scenario, o: &RecordOptions, mut progress: impl FnMut(f64)) -> Result<Recorded> {
    let command_start = SystemTime::now();
    recordable(s)?;
    let keys = Keys::new(&o.run).map_err(|e| anyhow::anyhow!("--run {}: {e}", o.run))?;
    let tls = s.checked_tls_identity(teleswarm_runner::acl::RECORDER).map_err(anyhow::Error::msg)?;
    for dir in [&o.trace_dir, &o.log_dir] {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let observed: Vec<PeerId> =
        std::iter::once(PeerId::Operator).chain(s.uav_ids().into_iter().map(PeerId::Uav)).collect();
    let rt = runtime()?;
    let (recorder, hosts, shas) = rt.block_on(async {
        let session = match &o.listen {
            Some(listen) => {
                let endpoints = ZenohEndpoints {
                    listen: vec![listen.clone()],
                    connect: vec![o.connect.clone()],
                    tls,
                    ..Default::default()
                };
                open_session(&endpoints).await
            }
            None => open_client_session(&o.connect, tls).await,
        }
        .map_err(|e| anyhow::anyhow!("cannot join the run at {}: {e}", o.connect))?;
        // Every peer is seen, on its own link, before the recorder's token lets netem start.
        let (tx, mut handed) = tokio::sync::mpsc::unbounded_channel();
        let _subscribers = subscribe(&session, &keys, tx).await?;
        let mut follow = Follow::new(s, &observed);
        follow.await_everyone(&mut handed, o.patience).await?;
        let mut recorder = Recorder::join_session(session, &keys, &observed, false, None).await?;
        follow.run(&mut recorder, handed, &keys, o, &mut progress).await?;
        anyhow::Ok((recorder, follow.hosts, follow.collected))
    })?;
    let mut metrics = MetricsRecorder::new(s)?;
    let no_kills = Kills(Vec::new());
    collect::record_obs_logs(&mut metrics, &observed, &no_kills, &PeerFiles(&o.log_dir))?;
    let sup = collect::Supervisor { metrics, events: Vec::new(), rejected: recorder.rejects(), command_start };
    let result = collect::result(s, (&o.log_dir, &o.netem_report), sup, &observed, &no_kills, &hosts)?;
    Ok(Recorded { result, hosts, shas, recorder, keys, patience: o.patience, rt })
}

/// Errors unless `record` can record a run of `s`: process faults need the supervisor that owns
/// the processes.
pub fn recordable(s: &Scenario) -> Result<()> {
    if !FaultSchedule::new(s).is_empty() {
        bail!(
            "scenario `{}` has process faults (kill, freeze): only `teleswarm run`, which owns the peer processes, \
             can apply them; `record` records runs it did not start",
            s.name
        );
    }
    Ok(())
}

impl Recorded {
    /// Tells every peer that the recorder holds its files (call once they are in the run
    /// directory), and leaves the run. Returns the peers that did not answer: they keep their
    /// files and stop waiting after their own timeout.
    pub fn confirm(self) -> Vec<String> {
        let Recorded { shas, recorder, keys, patience, rt, .. } = self;
        rt.block_on(async {
            let mut unanswered = Vec::new();
            for (peer, sha) in &shas {
                let asked = format!("{}?{CONFIRM}={sha}", keys.handover_files(*peer));
                if let Err(e) = ask(recorder.session(), &asked, patience).await {
                    unanswered.push(format!("{peer}: {e}"));
                }
            }
            let _ = recorder.close().await;
            unanswered
        })
    }
}

/// The one answer to `selector`'s query.
async fn ask(session: &zenoh::Session, selector: &str, patience: Duration) -> Result<Vec<u8>> {
    let replies = session.get(selector).timeout(patience).await.map_err(|e| anyhow::anyhow!("{e}"))?;
    match replies.recv_async().await {
        Ok(reply) => match reply.result() {
            Ok(sample) => Ok(sample.payload().to_bytes().to_vec()),
            Err(e) => bail!("{}", String::from_utf8_lossy(&e.payload().to_bytes())),
        },
        Err(_) => bail!("no answer within {patience:?}"),
    }
}

/// The state of the handover while the run goes on.
struct Follow {
    everyone: Vec<PeerId>,
    observed: Vec<PeerId>,
    end: SimTime,
    hosts: BTreeMap<PeerId, String>,
    present: BTreeSet<PeerId>,
    collected: BTreeMap<PeerId, String>,
    lost: Vec<Lost>,
    failed: BTreeMap<PeerId, String>,
    last_heard: BTreeMap<PeerId, SimTime>,
}

impl Follow {
    fn new(s: &Scenario, observed: &[PeerId]) -> Self {
        Follow {
            everyone: std::iter::once(PeerId::Netem).chain(observed.iter().copied()).collect(),
            observed: observed.to_vec(),
            end: s.end_time(),
            hosts: BTreeMap::new(),
            present: BTreeSet::new(),
            collected: BTreeMap::new(),
            lost: Vec::new(),
            failed: BTreeMap::new(),
            last_heard: BTreeMap::new(),
        }
    }

    fn settled(&self, p: PeerId) -> bool {
        self.collected.contains_key(&p) || self.lost.iter().any(|l| l.peer == p)
    }

    /// Every peer has handed over, or nothing more can come: every peer is settled, or netem is
    /// and the rest are settled or were never seen.
    fn over(&self) -> bool {
        let netem_settled = self.settled(PeerId::Netem);
        self.everyone.iter().all(|&p| self.settled(p) || (netem_settled && !self.hosts.contains_key(&p)))
    }

    /// Waits until every peer's handover token is there (each peer connects to the recorder
    /// directly, and may do so after netem has seen it).
    async fn await_everyone(&mut self, handed: &mut UnboundedReceiver<Handed>, patience: Duration) -> Result<()> {
        let deadline = tokio::time::Instant::now() + patience;
        while self.everyone.iter().any(|p| !self.present.contains(p)) {
            match tokio::time::timeout_at(deadline, handed.recv()).await {
                Ok(Some(Handed::Alive { peer, host, present })) => {
                    self.hosts.insert(peer, host);
                    if present {
                        self.present.insert(peer);
                    } else {
                        self.present.remove(&peer);
                    }
                }
                Ok(Some(_)) => {}
                Ok(None) | Err(_) => {
                    let missing: Vec<String> =
                        self.everyone.iter().filter(|p| !self.present.contains(p)).map(|p| p.to_string()).collect();
                    bail!("the run did not start: no sign of {} within {patience:?}", missing.join(", "));
                }
            }
        }
        Ok(())
    }

    /// Follows the run until [`Follow::over`]; errors when a peer was lost or the run went silent.
    async fn run(
        &mut self,
        recorder: &mut Recorder,
        mut handed: UnboundedReceiver<Handed>,
        keys: &Keys,
        o: &RecordOptions,
        progress: &mut impl FnMut(f64),
    ) -> Result<()> {
        let no_kills = Kills(Vec::new());
        let observed = self.observed.clone();
        let watch = Watch { peers: &observed, kills: &no_kills, clock: o.clock, end: self.end };
        let mut shown = Progress::new(self.end);
        let mut deadline = tokio::time::Instant::now() + o.patience;
        while !self.over() {
            tokio::select! {
                Some((peer, t)) = recorder.samples.recv() => {
                    shown.heard(peer, t);
                    self.last_heard.insert(peer, t);
                    if let Some(f) = shown.advance(&watch) {
                        progress(f);
                    }
                }
                Some(t) = recorder.passed.recv() => {
                    shown.passed(t);
                    if let Some(f) = shown.advance(&watch) {
                        progress(f);
                    }
                }
                Some(event) = handed.recv() => {
                    // What a peer published before it went counts as heard before it went.
                    while let Ok((peer, t)) = recorder.samples.try_recv() {
                        shown.heard(peer, t);
                        self.last_heard.insert(peer, t);
                    }
                    self.on(event, recorder.session(), keys, o).await?
                }
                _ = tokio::time::sleep_until(deadline) => break,
            }
            deadline = tokio::time::Instant::now() + o.patience;
        }
        self.verdict(o.patience)
    }

    async fn on(&mut self, event: Handed, session: &zenoh::Session, keys: &Keys, o: &RecordOptions) -> Result<()> {
        match event {
            Handed::Alive { peer, host, present: true } => {
                self.hosts.insert(peer, host);
                self.present.insert(peer);
            }
            Handed::Alive { peer, present: false, .. } => {
                self.present.remove(&peer);
                if !self.settled(peer) {
                    self.lose(peer);
                }
            }
            Handed::Ready(peer) if !self.settled(peer) => {
                match ask(session, &keys.handover_files(peer), o.patience).await {
                    Ok(bundle) => {
                        store(peer, &bundle, o).with_context(|| format!("{peer}'s files"))?;
                        self.collected.insert(peer, bundle_sha256(&bundle));
                    }
                    // Ready, then gone before it answered.
                    Err(_) if !self.present.contains(&peer) => self.lose(peer),
                    Err(e) => bail!("{peer} did not hand its files over: {e}"),
                }
            }
            Handed::Ready(_) => {}
            // The token says it failed, the publication (when it came) why.
            Handed::Failed(peer, why) => {
                let known = self.failed.entry(peer).or_default();
                if known.is_empty() {
                    *known = why;
                }
            }
        }
        Ok(())
    }

    fn lose(&mut self, peer: PeerId) {
        let failed = self.failed.get(&peer).cloned();
        self.lost.push(Lost { peer, last_heard: self.last_heard.get(&peer).copied(), failed });
    }

    fn named(&self, p: PeerId) -> String {
        match self.hosts.get(&p) {
            Some(h) => format!("{p} (host {h})"),
            None => p.to_string(),
        }
    }

    /// Ok when every peer handed over; otherwise the error that names who was lost, and where.
    fn verdict(&self, patience: Duration) -> Result<()> {
        if self.everyone.iter().all(|p| self.collected.contains_key(p)) {
            return Ok(());
        }
        let mut lines = Vec::new();
        for l in self.lost.iter().filter(|l| l.failed.is_none()) {
            let when =
                l.last_heard.map_or("before it was heard on obs".to_string(), |t| format!("last heard at t = {t} s"));
            lines.push(format!("  {} disappeared while the run went on ({when})", self.named(l.peer)));
        }
        for l in &self.lost {
            match l.failed.as_deref() {
                Some("") => {
                    lines.push(format!("  then {} stopped on an error (its stderr says which)", self.named(l.peer)))
                }
                Some(why) => lines.push(format!("  then {} stopped: {why}", self.named(l.peer))),
                None => {}
            }
        }
        let never: Vec<String> =
            self.everyone.iter().filter(|p| !self.hosts.contains_key(p)).map(|p| p.to_string()).collect();
        if !never.is_empty() {
            lines.push(format!("  never seen: {}", never.join(", ")));
        }
        let waiting: Vec<String> = self
            .everyone
            .iter()
            .filter(|&&p| self.hosts.contains_key(&p) && !self.settled(p))
            .map(|&p| self.named(p))
            .collect();
        if !waiting.is_empty() {
            lines.push(format!(
                "  nothing heard for {patience:?} from the run; still waiting for {}",
                waiting.join(", ")
            ));
        }
        bail!(
            "the run was not recorded, {} of {} peers handed their files over:\n{}\n  every peer keeps its own files where it ran",
            self.collected.len(),
            self.everyone.len(),
            lines.join("\n")
        )
    }
}

/// The handover's liveliness, as [`Handed`] events (the callbacks only decode and push).
async fn subscribe(
    session: &zenoh::Session,
    keys: &Keys,
    tx: tokio::sync::mpsc::UnboundedSender<Handed>,
) -> Result<[zenoh::pubsub::Subscriber<()>; 4]> {
    let alive_tx = tx.clone();
    let failed_tx = tx.clone();
    let alive = session
        .liveliness()
        .declare_subscriber(keys.handover_alive_all())
        .history(true)
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            if let (Some(peer), Some(host)) = (Keys::last_peer(key), Keys::handover_host(key)) {
                let present = sample.kind() == SampleKind::Put;
                let _ = alive_tx.send(Handed::Alive { peer, host: host.to_string(), present });
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch the handover: {e}"))?;
    let ready = session
        .liveliness()
        .declare_subscriber(keys.handover_ready_all())
        .history(true)
        .callback(move |sample| {
            if let (Some(peer), SampleKind::Put) = (Keys::last_peer(sample.key_expr().as_str()), sample.kind()) {
                let _ = tx.send(Handed::Ready(peer));
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch the handover: {e}"))?;
    let failed_token_tx = failed_tx.clone();
    let failed_token = session
        .liveliness()
        .declare_subscriber(keys.handover_failed_all())
        .callback(move |sample| {
            if let (Some(peer), SampleKind::Put) = (Keys::last_peer(sample.key_expr().as_str()), sample.kind()) {
                let _ = failed_token_tx.send(Handed::Failed(peer, String::new()));
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch the handover: {e}"))?;
    let failed = session
        .declare_subscriber(keys.handover_failed_all())
        .callback(move |sample| {
            if let Some(peer) = Keys::last_peer(sample.key_expr().as_str()) {
                let why = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
                let _ = failed_tx.send(Handed::Failed(peer, why));
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch the handover: {e}"))?;
    Ok([alive, ready, failed, failed_token])
}

/// Writes `peer`'s bundle where `teleswarm run`'s peers write the same files.
fn store(peer: PeerId, bundle: &[u8], o: &RecordOptions) -> Result<()> {
    let files = PeerFiles(&o.log_dir);
    let wanted: &[HandoverFile] = if peer == PeerId::Netem { &[HandoverFile::Report] } else { &HandoverFile::ALL };
    let got = decode_bundle(bundle).map_err(|e| anyhow::anyhow!("the bundle does not decode: {e}"))?;
    let tags: Vec<HandoverFile> = got.iter().map(|(f, _)| *f).collect();
    if tags != wanted {
        bail!("the bundle holds {tags:?}, a {peer} hands over {wanted:?}");
    }
    for (file, bytes) in got {
        let path = match (peer, file) {
            (PeerId::Netem, _) => o.netem_report.clone(),
            (_, HandoverFile::Trace) => o.trace_dir.join(format!("{peer}.csv")),
            (_, HandoverFile::Report) => files.report(peer),
            (_, HandoverFile::ObsLog) => files.obs_log(peer),
            (_, HandoverFile::EventsLog) => files.events_log(peer),
        };
        std::fs::write(&path, bytes).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
