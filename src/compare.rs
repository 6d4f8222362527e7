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

/// The comparison as Markdown: the figures per topology, the tracking figures (Fig. 19), the
/// passage of each obstacle (Fig. 25), then the radio energy per peer (J, tx + rx).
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
    tracking_table(&mut t, runs);
    passage_table(&mut t, runs);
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

/// Fig. 19's figures per topology: velocity tracking (cross-correlation peak and lag, rms error)
/// and force tracking (rms error, mean JND and the share of noticeable samples).
fn tracking_table(t: &mut String, runs: &[ModeRun]) {
    let _ = writeln!(t);
    let _ = writeln!(
        t,
        "| topology | velocity xcorr peak | its lag (s) | velocity rms error (m/s) | force rms error (N) | force error (mean JND) | force error noticeable (share) |"
    );
    let _ = writeln!(t, "| --- | ---: | ---: | ---: | ---: | ---: | ---: |");
    for r in runs {
        let s = &r.summary;
        let v = s.velocity_tracking.as_ref();
        let f = s.force_tracking.as_ref();
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} |",
            r.mode.name(),
            v.map_or("n/a".into(), |v| format!("{:.4}", v.xcorr_peak)),
            v.map_or("n/a".into(), |v| format!("{:.2}", v.xcorr_lag_s)),
            v.map_or("n/a".into(), |v| format!("{:.4}", v.rms_error_m_s)),
            f.map_or("n/a".into(), |f| format!("{:.4}", f.rms_error_n)),
            f.map_or("n/a".into(), |f| format!("{:.2}", f.jnd_mean)),
            f.map_or("n/a".into(), |f| format!("{:.3}", f.jnd_noticeable_fraction)),
        );
    }
}

/// Fig. 25's figures per topology and obstacle: the runtime RT and the smoothness SN of the
/// passage of its neighbourhood.
fn passage_table(t: &mut String, runs: &[ModeRun]) {
    let names: Vec<&String> = runs.first().map(|r| r.summary.obstacle_passages.keys().collect()).unwrap_or_default();
    if names.is_empty() {
        return;
    }
    let _ = writeln!(t);
    let _ = write!(t, "| topology |");
    for n in &names {
        let _ = write!(t, " {n} RT (s) | {n} SN (m^2/s^5) |");
    }
    let _ = writeln!(t);
    let _ = writeln!(t, "| --- |{}", " ---: | ---: |".repeat(names.len()));
    for r in runs {
        let _ = write!(t, "| {} |", r.mode.name());
        for n in &names {
            let p = r.summary.obstacle_passages.get(*n).and_then(Option::as_ref);
            let rt = p.and_then(|p| p.runtime_s).map_or("n/a".into(), |x| format!("{x:.2}"));
            let sn = p.map_or("n/a".into(), |p| format!("{:.4}", p.smoothness_m2_s5));
            let _ = write!(t, " {rt} | {sn} |");
        }
        let _ = writeln!(t);
    }
}
