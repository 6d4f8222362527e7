//! Per-fault figures for summary.json (`faults`): how fast the swarm noticed, how fast it agreed
//! on a new topology, how far the formation was thrown and how long it took to close up again.
//! Definitions are in docs/summary.md ("faults").

use crate::metrics::Sample;
use crate::run_result::RunResult;
use serde::Serialize;
use teleswarm_config::{Fault, Scenario};
use teleswarm_netem::WindowMessages;

/// The formation counts as recovered once its error stays under this (the acceptance figure).
pub const RECOVERED_BELOW_M: f64 = 0.1;

#[derive(Debug, Clone, Serialize)]
pub struct FaultReport {
    pub index: usize,
    pub kind: &'static str,
    pub description: String,
    pub at_s: f64,
    pub until_s: Option<f64>,
    /// The window the figures below cover: from `at_s` to the next fault's start or the end.
    pub window_end_s: f64,
    /// First sign of the fault in the swarm: a `peer_lost` or `link_silent` event, s after `at_s`.
    pub detection_latency_s: Option<f64>,
    /// The first topology committed after `at_s` (its commit, `topology_epoch`), s after `at_s`.
    pub time_to_topology_s: Option<f64>,
    /// Directed links of that topology.
    pub topology_links: Option<u64>,
    /// A hand-over of the operator to a new leader, s after `at_s` (leader kills).
    pub handover_s: Option<f64>,
    /// Peak formation error of the UAVs alive, within the window, m.
    pub peak_formation_error_m: f64,
    /// From `at_s` until the formation error is under 0.1 m for the rest of the window, s; `null`
    /// when it never is.
    pub recovery_time_s: Option<f64>,
    pub min_clearance_m: Option<f64>,
    /// Radio energy spent by every peer within the window, J.
    pub radio_energy_j: f64,
    /// The messages netem was handed within the window (by send time) and what became of them.
    pub messages: Messages,
}

/// netem's tally of one fault window (netem/src/fault_tally.rs), with the undelivered total.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Messages {
    pub sent: u64,
    /// Never delivered: `lost + dropped_by_fault + to_lost_peer`.
    pub undelivered: u64,
    /// Lost by the link's own loss model.
    pub lost: u64,
    /// Dropped by a link fault in force at the send time.
    pub dropped_by_fault: u64,
    /// From or to a peer that was lost (killed).
    pub to_lost_peer: u64,
}

impl From<WindowMessages> for Messages {
    fn from(w: WindowMessages) -> Self {
        Messages {
            sent: w.sent,
            undelivered: w.undelivered(),
            lost: w.lost,
            dropped_by_fault: w.dropped_by_fault,
            to_lost_peer: w.to_lost_peer,
        }
    }
}

fn detail_field<'a>(detail: &'a str, key: &str) -> Option<&'a str> {
    detail.split_whitespace().find_map(|w| w.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
}

pub fn fault_reports(s: &Scenario, r: &RunResult) -> Vec<FaultReport> {
    let series: &[Sample] = r.metrics.series();
    let end = r.sim_time.as_secs_f64();
    let mut starts: Vec<f64> = s.faults.iter().map(Fault::at_s).collect();
    starts.sort_by(f64::total_cmp);
    s.faults
        .iter()
        .enumerate()
        .map(|(index, f)| {
            let at = f.at_s();
            let window_end = starts.iter().copied().find(|&t| t > at).unwrap_or(end);
            let in_window: Vec<&Sample> =
                series.iter().filter(|x| x.t.as_secs_f64() >= at && x.t.as_secs_f64() < window_end).collect();
            let after = |kind: &str| {
                r.events
                    .iter()
                    .map(|(_, e)| e)
                    .find(|e| e.kind == kind && e.time.as_secs_f64() >= at && e.time.as_secs_f64() < window_end)
            };
            let detection = ["peer_lost", "link_silent"]
                .iter()
                .filter_map(|k| after(k))
                .map(|e| e.time.as_secs_f64() - at)
                .min_by(f64::total_cmp);
            let topology = after("topology_epoch");
            let peak = in_window.iter().map(|x| x.formation_error_m).fold(0.0, f64::max);
            // The last sample at or above the threshold; recovered at the sample after it.
            let recovery = match in_window.iter().rposition(|x| x.formation_error_m >= RECOVERED_BELOW_M) {
                None => Some(0.0),
                Some(i) if i + 1 < in_window.len() => Some(in_window[i + 1].t.as_secs_f64() - at),
                Some(_) => None,
            };
            let clearance = in_window.iter().map(|x| x.min_clearance_m).fold(f64::INFINITY, f64::min);
            let energy = match (in_window.first(), in_window.last()) {
                (Some(a), Some(b)) => b.energy_j - a.energy_j,
                _ => 0.0,
            };
            FaultReport {
                index,
                kind: f.kind(),
                description: f.describe(),
                at_s: at,
                until_s: f.until_s(),
                window_end_s: window_end,
                detection_latency_s: detection,
                time_to_topology_s: topology.map(|e| e.time.as_secs_f64() - at),
                topology_links: topology.and_then(|e| detail_field(&e.detail, "links")?.parse().ok()),
                handover_s: after("handover").map(|e| e.time.as_secs_f64() - at),
                peak_formation_error_m: peak,
                recovery_time_s: recovery,
                min_clearance_m: clearance.is_finite().then_some(clearance),
                radio_energy_j: energy,
                messages: r.fault_messages.get(index).copied().unwrap_or_default().into(),
            }
        })
        .collect()
}
