//! What a run produced, whichever driver ran it (the in-process loop, src/driver/inproc.rs, or the
//! Zenoh supervisor, src/driver/zenoh/collect.rs): the figures, the links' statistics, the events,
//! the rejects, and in wall time how the run kept to the clock. The summary (src/summary.rs) and
//! the fault report (src/fault_report.rs) read it; this file imports neither, nor any driver.

use crate::metrics::MetricsRecorder;
use serde::Serialize;
use std::collections::BTreeMap;
use teleswarm_netem::LinkStats;
use teleswarm_netem::conductor::WindowStats;
use teleswarm_netem::proxy::QueryCounts;
use teleswarm_proto::reject::Rejects;
use teleswarm_proto::{InformationAge, PeerEvent, PeerId, SimTime};

pub struct RunResult {
    pub metrics: MetricsRecorder,
    pub link_stats: Vec<(PeerId, PeerId, LinkStats)>,
    /// Per fault, in scenario order: the messages sent in its window and their fates.
    pub fault_messages: Vec<teleswarm_netem::WindowMessages>,
    /// (source, event): a peer id, or `recorder` for the metrics' own events.
    pub events: Vec<(String, PeerEvent)>,
    pub sim_time: SimTime,
    /// Peers killed by a fault, with when: their traces stop there and are not hashed.
    pub killed: Vec<(PeerId, SimTime)>,
    /// What each receiver dropped from the wire (`netem`, `operator`, `uav<N>`, `recorder`), by key
    /// and cause. In process nothing crosses a wire, so every count is zero.
    pub rejected: BTreeMap<String, Rejects>,
    /// The negotiation's requests and replies as netem's proxies carried them (over Zenoh) or as
    /// the same bookkeeping counts them here.
    pub queries: QueryCounts,
    /// Wall time only (so never in process): how the run kept to the clock.
    pub wall_clock: Option<WallClock>,
    /// Virtual time: the conductor's rounds, grants and steps (in process, or netem's over Zenoh).
    pub windows: Option<WindowStats>,
    /// Per peer that ran to the end, the age of the samples its controller used, per source.
    pub information_age: BTreeMap<PeerId, InformationAge>,
}

/// Wall time only: how the run kept to the clock (`summary.json` `wall_clock`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct WallClock {
    /// From the command's start to simulated time 0 (netem's `clock/start` instant): starting
    /// the processes, waiting for their liveliness, the 0.5 s lead.
    pub start_after_s: f64,
    /// Per peer that ran to the end: steps taken after the next one was already due, and the
    /// largest lag of a step's start behind its due instant.
    pub peers: BTreeMap<String, PeerClock>,
    /// Per peer that heard it: when it heard netem's `clock/start` by its own clock, less when
    /// netem published it by netem's, in seconds: its host's clock offset from netem's plus the
    /// announcement's one-way delay (the two cannot be told apart from one message).
    pub start_offset_s: BTreeMap<String, f64>,
    /// `teleswarm record` only: per host (as each peer named its own), the smallest of its peers'
    /// `start_offset_s`, the tightest bound on that host's offset.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub host_offset_s: BTreeMap<String, f64>,
    /// `operator.input = "zenoh"` only: what became of the live input's samples (the operator's
    /// report's `live_input`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live_input: Option<teleswarm_proto::LiveTally>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct PeerClock {
    pub late_steps: u64,
    pub max_step_lag_ms: f64,
}
