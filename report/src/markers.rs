//! The instants a report marks on its time axes: each fault's start, its detection, the new
//! topology committed after it and the formation's recovery (summary.json `faults`, whose
//! figures come from events.csv), and the topology switches (events.csv `topology_epoch`).

use crate::plot::Marker;
use crate::run_data::RunData;
use plotters::style::RGBColor;

pub const FAULT: RGBColor = RGBColor(200, 0, 0);
pub const DETECTED: RGBColor = RGBColor(230, 130, 0);
pub const TOPOLOGY: RGBColor = RGBColor(120, 60, 170);
pub const RECOVERED: RGBColor = RGBColor(0, 140, 60);
pub const SWITCH: RGBColor = RGBColor(150, 150, 150);

/// One fault as the report marks it: when it started, and the instants after it (absolute
/// simulated times; `None` when it did not happen).
#[derive(Clone, Debug, PartialEq)]
pub struct FaultMarks {
    pub index: u64,
    pub description: String,
    pub at_s: f64,
    pub detected_s: Option<f64>,
    pub topology_s: Option<f64>,
    pub recovered_s: Option<f64>,
}

/// The faults of `summary.json`, with their instants made absolute.
pub fn faults(run: &RunData) -> Vec<FaultMarks> {
    let Some(list) = run.summary.get("faults").and_then(|f| f.as_array()) else { return Vec::new() };
    list.iter()
        .filter_map(|f| {
            let at_s = f.get("at_s")?.as_f64()?;
            let after = |key: &str| f.get(key).and_then(|v| v.as_f64()).map(|d| at_s + d);
            Some(FaultMarks {
                index: f.get("index").and_then(|v| v.as_u64()).unwrap_or(0),
                description: f.get("description").and_then(|v| v.as_str()).unwrap_or("").to_string(),
                at_s,
                detected_s: after("detection_latency_s"),
                topology_s: after("time_to_topology_s"),
                recovered_s: after("recovery_time_s"),
            })
        })
        .collect()
}

/// The topology switches: (instant the new graph took over, epoch), from `topology_epoch`.
pub fn switches(run: &RunData) -> Vec<(f64, String)> {
    run.events
        .iter()
        .filter(|e| e.kind == "topology_epoch")
        .map(|e| {
            let at = e.field("switch_at_s").and_then(|v| v.parse().ok()).unwrap_or(e.t);
            (at, e.field("epoch").unwrap_or("?").to_string())
        })
        .collect()
}

/// The fault markers of a run for a time axis; `prefix` tells runs apart in an overlay.
pub fn fault_markers(run: &RunData, prefix: &str) -> Vec<Marker> {
    let mut out = Vec::new();
    for f in faults(run) {
        let k = f.index;
        let mut mark = |t: Option<f64>, label: String, colour| {
            if let Some(t) = t {
                out.push(Marker { t, label: format!("{prefix}{label}"), colour });
            }
        };
        mark(Some(f.at_s), format!("fault {k}"), FAULT);
        mark(f.detected_s, format!("{k}: detected"), DETECTED);
        mark(f.topology_s, format!("{k}: new topology"), TOPOLOGY);
        mark(f.recovered_s, format!("{k}: recovered"), RECOVERED);
    }
    out
}

/// The topology switches as markers (the links chart).
pub fn switch_markers(run: &RunData, prefix: &str) -> Vec<Marker> {
    switches(run).into_iter().map(|(t, e)| Marker { t, label: format!("{prefix}e{e}"), colour: SWITCH }).collect()
}
