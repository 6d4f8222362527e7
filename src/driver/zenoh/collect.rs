//! After the run: the figures from the peers' observation logs, and the result from their
//! reports, their events logs and netem's report.
//!
//! The figures come from the logs (`--obs-log`), not from the live stream, which is for the
//! progress bar and for observers: a sample the stream loses (a link closed under load, a peer's
//! death rerouting the mesh) must not change a figure.

use super::PeerFiles;
use super::faults::Kills;
use crate::metrics::MetricsRecorder;
use crate::run_result::RunResult;
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::SystemTime;
use teleswarm_config::Scenario;
use teleswarm_netem_peer::process::NetemReport;
use teleswarm_proto::reject::Rejects;
use teleswarm_proto::{Observation, PeerEvent, PeerId, SimTime};
use teleswarm_wire::clock::decode_obs_sample;

/// The part of a peer's `--report` JSON the supervisor reads.
#[derive(serde::Deserialize)]
struct PeerProcessReport {
    events: Vec<PeerEvent>,
    /// Samples the peer published on `obs`.
    #[serde(default)]
    observed: u64,
    #[serde(default)]
    rejected: Rejects,
    #[serde(default)]
    information_age: teleswarm_proto::InformationAge,
    /// Wall time: how the peer kept to the clock.
    #[serde(flatten)]
    clock: crate::run_result::PeerClock,
    /// Wall time: when it heard netem's `clock/start`, by its clock.
    #[serde(default)]
    start_heard_unix_ns: Option<u64>,
    /// A live-steered operator: its input's tally.
    #[serde(default)]
    live_input: Option<teleswarm_proto::LiveTally>,
}

/// Records every peer's observation log into `recorder`, then removes the logs. Samples of one
/// instant are recorded in peer order, as the in-process driver does; a killed peer's log holds
/// what it published before the kill (each sample is written before it is published), and its
/// last instants are dropped as in process.
pub(super) fn record_obs_logs(
    recorder: &mut MetricsRecorder,
    peers: &[PeerId],
    kills: &Kills,
    files: &PeerFiles,
) -> Result<()> {
    let mut pending: BTreeMap<SimTime, BTreeMap<PeerId, Observation>> = BTreeMap::new();
    for &p in peers {
        let was_killed = kills.at(p).is_some();
        let samples = read_obs_log(&files.obs_log(p), was_killed)?;
        if !was_killed {
            let published = read_report(&files.report(p)).with_context(|| format!("{p}'s report"))?.observed;
            if published != samples.len() as u64 {
                bail!(
                    "{p} published {published} observation samples but its log {} holds {}",
                    files.obs_log(p).display(),
                    samples.len()
                );
            }
        }
        for (t, obs) in samples.into_iter().filter(|(t, _)| kills.alive_at(p, *t)) {
            pending.entry(t).or_default().insert(p, obs);
        }
        // Read: an intermediate file (one sample per control step of the peer).
        let _ = std::fs::remove_file(files.obs_log(p));
    }
    for (t, by_peer) in pending {
        recorder.record(t, peers.iter().filter_map(|p| by_peer.get(p).cloned()));
    }
    Ok(())
}

/// What the supervisor itself contributes to the result.
pub(super) struct Supervisor {
    pub metrics: MetricsRecorder,
    /// The process faults' events.
    pub events: Vec<PeerEvent>,
    /// What the recorder dropped from the wire.
    pub rejected: Rejects,
    /// When the command started, for the wall clock's start.
    pub command_start: SystemTime,
}

/// The run's result, as the in-process driver returns it.
pub(super) fn result(
    s: &Scenario,
    (log_dir, netem_report): (&Path, &Path),
    mut sup: Supervisor,
    peers: &[PeerId],
    kills: &Kills,
    hosts: &BTreeMap<PeerId, String>,
) -> Result<RunResult> {
    let files = PeerFiles(log_dir);
    let netem_report: NetemReport = serde_json::from_str(
        &std::fs::read_to_string(netem_report)
            .with_context(|| format!("netem wrote no report ({})", netem_report.display()))?,
    )?;
    // As the in-process driver orders them: by time, and within one instant by peer, then netem's link-fault events, then the recorder.
    let mut events: Vec<(String, PeerEvent)> = sup.events.into_iter().map(|e| ("driver".to_string(), e)).collect();
    let mut clocks = BTreeMap::new();
    let mut heard = BTreeMap::new();
    let mut information_age = BTreeMap::new();
    let mut live_input = None;
    let mut rejected =
        BTreeMap::from([("netem".to_string(), netem_report.rejects.clone()), ("recorder".to_string(), sup.rejected)]);
    for &p in peers {
        if let Some(at) = kills.at(p) {
            events.extend(killed_events(&files.events_log(p), p, at)?);
            continue;
        }
        let report = read_report(&files.report(p)).with_context(|| format!("{p}'s report"))?;
        events.extend(report.events.into_iter().map(|e| (p.to_string(), e)));
        rejected.insert(p.to_string(), report.rejected);
        clocks.insert(p.to_string(), report.clock);
        if let Some(at) = report.start_heard_unix_ns {
            heard.insert(p, at);
        }
        information_age.insert(p, report.information_age);
        live_input = live_input.or(report.live_input);
    }
    let wall_clock = netem_report.clock_start_unix_ns.map(|start| {
        let since_epoch = sup.command_start.duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        let start_after_s = (start as f64 - since_epoch.as_nanos() as f64) / 1e9;
        let published = netem_report.clock_start_published_unix_ns.unwrap_or(start);
        let (start_offset_s, host_offset_s) = start_offsets(&heard, published, hosts);
        crate::run_result::WallClock { start_after_s, peers: clocks, start_offset_s, host_offset_s, live_input }
    });
    events.extend(netem_report.events.into_iter().map(|e| ("netem".to_string(), e)));
    events.extend(sup.metrics.take_events().into_iter().map(|e| ("recorder".to_string(), e)));
    events.sort_by_key(|(_, e)| e.time);
    Ok(RunResult {
        metrics: sup.metrics,
        link_stats: netem_report
            .links
            .into_iter()
            .filter_map(|(k, v)| {
                let (a, b) = k.split_once("->")?;
                Some((a.parse().ok()?, b.parse().ok()?, v))
            })
            .collect(),
        fault_messages: netem_report.fault_messages,
        events,
        sim_time: s.end_time(),
        killed: kills.0.clone(),
        rejected,
        queries: netem_report.queries,
        wall_clock,
        windows: netem_report.windows,
        information_age,
    })
}

/// Each peer's `start_offset_s` (when it heard `clock/start` by its clock, less when netem
/// published it by netem's), and per host the smallest of its peers'.
fn start_offsets(
    heard: &BTreeMap<PeerId, u64>,
    published: u64,
    hosts: &BTreeMap<PeerId, String>,
) -> (BTreeMap<String, f64>, BTreeMap<String, f64>) {
    let mut by_peer = BTreeMap::new();
    let mut by_host: BTreeMap<String, f64> = BTreeMap::new();
    for (&p, &at) in heard {
        let offset = (at as i128 - published as i128) as f64 / 1e9;
        by_peer.insert(p.to_string(), offset);
        if let Some(h) = hosts.get(&p) {
            let o = by_host.entry(h.clone()).or_insert(offset);
            *o = o.min(offset);
        }
    }
    (by_peer, by_host)
}

/// A killed peer wrote no report, but its events log holds what it raised before the kill (a
/// line cut off by the SIGKILL is dropped).
fn killed_events(path: &Path, p: PeerId, at: SimTime) -> Result<Vec<(String, PeerEvent)>> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let whole = text.rfind('\n').map_or("", |i| &text[..i]);
    let mut out = Vec::new();
    for line in whole.lines() {
        let e: PeerEvent =
            serde_json::from_str(line).with_context(|| format!("{p}'s events log {}", path.display()))?;
        if e.time < at {
            out.push((p.to_string(), e));
        }
    }
    Ok(out)
}

/// The samples of an `--obs-log` file, in order. A cut-off last record is what a SIGKILL in the
/// middle of a write leaves: accepted (and dropped) only when the peer was killed.
fn read_obs_log(path: &Path, killed: bool) -> Result<Vec<(SimTime, Observation)>> {
    let bytes = std::fs::read(path).with_context(|| format!("no observation log at {}", path.display()))?;
    let mut out = Vec::new();
    let mut rest = &bytes[..];
    while !rest.is_empty() {
        let whole = rest.len() >= 4 && {
            let n = u32::from_le_bytes(rest[..4].try_into().expect("4 bytes")) as usize;
            rest.len() >= 4 + n
        };
        if !whole {
            if killed {
                break;
            }
            bail!("{}: the last record is cut off", path.display());
        }
        let n = u32::from_le_bytes(rest[..4].try_into().expect("4 bytes")) as usize;
        let sample = decode_obs_sample(&zenoh::bytes::ZBytes::from(rest[4..4 + n].to_vec()))
            .with_context(|| format!("{}: record {} does not decode", path.display(), out.len()))?;
        out.push(sample);
        rest = &rest[4 + n..];
    }
    Ok(out)
}

fn read_report(path: &Path) -> Result<PeerProcessReport> {
    let text = std::fs::read_to_string(path).with_context(|| format!("no report at {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a valid report", path.display()))
}
