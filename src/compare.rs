//! `teleswarm compare`: the same scenario and seed under the three topologies (section 4), side by
//! side: links in use, formation error, clearance, time to pass the obstacles (and, with the energy
//! ledger, radio energy).

use crate::run::{RunMode, run_scenario};
use crate::summary::Summary;
use anyhow::Result;
use std::fmt::Write;
use std::path::Path;
use teleswarm_config::{Scenario, TopologyMode};

pub const MODES: [TopologyMode; 3] = [TopologyMode::Full, TopologyMode::MinWeighted, TopologyMode::Persistent];

pub struct ModeRun {
    pub mode: TopologyMode,
    pub summary: Summary,
}

/// Runs every mode in-process into `out/<mode>/`, one after the other, then writes their overlaid
/// report to `out/report.html`. Each mode's scenario is the
/// resolved scenario reloaded with `formation.topology` overridden, so it is validated as any
/// `--set` is (the negotiation timeouts are checked only for the negotiated modes). `base_dir`
/// resolves relative paths (delay traces) as for the original file.
pub fn compare(
    s: &Scenario,
    label: &str,
    base_dir: &Path,
    out: &Path,
    mut progress: impl FnMut(TopologyMode, f64),
) -> Result<Vec<ModeRun>> {
    let text = s.to_toml();
    let mut runs = Vec::new();
    for mode in MODES {
        let set = format!("formation.topology={}", mode.name());
        let sc = teleswarm_config::load_str_with(&text, label, base_dir, &[set])
            .map_err(|e| anyhow::anyhow!("{} mode: {e}", mode.name()))?;
        let (summary, _) = run_scenario(&sc, &out.join(mode.name()), RunMode::INPROC, |f| progress(mode, f))?;
        runs.push(ModeRun { mode, summary });
    }
    // The three overlaid, one plot per quantity (each run also has its own report.html).
    let dirs: Vec<_> = MODES.iter().map(|m| out.join(m.name())).collect();
    teleswarm_report::write_report(&dirs, &out.join(teleswarm_report::REPORT_HTML))?;
    Ok(runs)
}

/// The comparison as Markdown: the figures per topology, then the radio energy per peer (J, tx + rx).
pub fn table(runs: &[ModeRun]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| topology | UAV links (mean) | UAV links (max) | radio energy, all peers (J) | formation rms error (m) | min inter-UAV (m) | min clearance (m) | all passed at (s) | tracking corr |"
    );
    let _ = writeln!(t, "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for r in runs {
        let s = &r.summary;
        let _ = writeln!(
            t,
            "| {} | {:.2} | {} | {:.3} | {} | {} | {} | {} | {} |",
            r.mode.name(),
            s.uav_links_in_use.mean,
            s.uav_links_in_use.max,
            s.energy.total_j,
            s.formation_rms_error_m.map_or("n/a".into(), |v| format!("{v:.4}")),
            s.min_inter_uav_distance_m.map_or("n/a".into(), |v| format!("{v:.3}")),
            s.min_obstacle_clearance_m.map_or("-".into(), |c| format!("{c:.3}")),
            s.all_passed_at_s.map_or("never".into(), |t| format!("{t:.2}")),
            s.leader_velocity_tracking_corr.map_or("n/a".into(), |v| format!("{v:.4}")),
        );
    }
    let peers: Vec<&String> = runs.first().map(|r| r.summary.energy.peers.keys().collect()).unwrap_or_default();
    let _ = writeln!(t);
    let _ = write!(t, "| radio energy per peer (J, tx + rx) |");
    for p in &peers {
        let _ = write!(t, " {p} |");
    }
    let _ = writeln!(t);
    let _ = writeln!(t, "| --- |{}", " ---: |".repeat(peers.len()));
    for r in runs {
        let _ = write!(t, "| {} |", r.mode.name());
        for p in &peers {
            let e = r.summary.energy.peers.get(*p);
            let _ = write!(t, " {} |", e.map_or("-".into(), |e| format!("{:.3}", e.tx_j + e.rx_j)));
        }
        let _ = writeln!(t);
    }
    t
}
