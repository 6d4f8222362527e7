//! `teleswarm bench scale`: what an in-process run costs as the swarm grows.
//!
//! For each agent count N it writes a generated lattice scenario (below), runs it as a user
//! would, `teleswarm run --transport inproc --no-views` in a child process, and reads the child's
//! wall time and envelope count from its summary.json (`wall_time_s`, `windows.sent`) and its
//! peak resident memory from the kernel (`wait4`'s `ru_maxrss`). The growth exponent is the
//! least-squares slope of ln(wall time per simulated second) against ln N over the rows.
//! Nothing here asserts a figure: speed is measured, not tested (DESIGN.md).

use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::{Path, PathBuf};
use teleswarm_config::Scenario;

/// What to measure.
#[derive(Clone, Debug)]
pub struct ScaleOptions {
    pub agents: Vec<usize>,
    /// Simulated seconds of every run [default: [`default_scale_sim_s`]].
    pub sim_s: Option<f64>,
    /// The executable whose `run` is measured.
    pub exe: PathBuf,
    /// `KEY=VALUE` overrides of every generated scenario (as `run --set`), e.g. the flux field's
    /// `obstacles.flux_field.far_field_tolerance_n`.
    pub sets: Vec<String>,
}

/// One agent count's run.
#[derive(Clone, Debug, Serialize)]
pub struct ScaleRow {
    pub agents: usize,
    pub sim_s: f64,
    /// The run's own `wall_time_s` (the driver, not the process start or the directory's files).
    pub wall_s: f64,
    pub wall_s_per_sim_s: f64,
    pub real_time_factor: f64,
    /// Envelopes the peers sent, per simulated second.
    pub envelopes_per_sim_s: f64,
    pub us_per_envelope: f64,
    /// Peak resident memory of the whole `teleswarm run` process, MiB.
    pub max_rss_mib: f64,
}

/// Every row, with the fitted growth of the cost.
#[derive(Clone, Debug, Serialize)]
pub struct ScaleReport {
    /// The overrides every run was measured with.
    pub sets: Vec<String>,
    pub rows: Vec<ScaleRow>,
    /// d ln(wall s per simulated s) / d ln N, least squares over the rows (`None` below two).
    pub wall_exponent: Option<f64>,
    /// The same for the envelopes per simulated second: the work the links carry.
    pub envelope_exponent: Option<f64>,
}

/// Short enough that 1,000 UAVs finish in minutes, long enough that the small swarms time seconds.
pub fn default_scale_sim_s(n: usize) -> f64 {
    (200.0 / n as f64).clamp(1.0, 10.0)
}

/// The default scenario with `n` UAVs on a lattice 2 m apart, eight by eight per layer and
/// layers 2 m above one another, from the origin (clear of the obstacles, like `bench virtual`'s
/// grid), each point moved by up to 0.1 m on each axis by a fixed hash of its index so that no
/// four points are coplanar by construction and a rigid graph exists (a flat grid has none). The
/// formation template is the same lattice; `sim_s` simulated seconds.
pub fn lattice_scenario(n: usize, sim_s: f64) -> Scenario {
    let at = |k: usize| {
        let jitter = |axis: u64| 0.1 * (2.0 * unit_hash(k as u64 * 3 + axis) - 1.0);
        let cell = [k % 8, (k / 8) % 8, k / 64];
        [0, 1, 2].map(|a| 2.0 * cell[a] as f64 + jitter(a as u64))
    };
    crate::bench::formation_scenario(&format!("lattice{n}"), (0..n).map(at).collect(), sim_s)
}

/// A number in [0, 1) from `x` (splitmix64's finaliser).
fn unit_hash(x: u64) -> f64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) as f64 / 2f64.powi(64)
}

/// Runs every agent count in turn, smallest first; `say` hears what is about to run.
pub fn scale(opts: &ScaleOptions, mut say: impl FnMut(&str)) -> Result<ScaleReport> {
    if opts.agents.is_empty() || opts.agents.iter().any(|&n| n == 0 || n > u16::MAX as usize) {
        bail!("--agents must list counts of 1 to 65535");
    }
    if opts.sim_s.is_some_and(|s| !(s.is_finite() && s > 0.0)) {
        bail!("--sim-s must be a positive number of seconds");
    }
    // Every override is checked on a first lattice, so a bad key fails before anything runs.
    let with_sets = |n: usize, sim_s: f64| {
        let s = lattice_scenario(n, sim_s);
        teleswarm_config::load_str_with(&s.to_toml(), &format!("<bench {}>", s.name), Path::new("."), &opts.sets)
            .map_err(|e| anyhow::anyhow!("{e}"))
    };
    with_sets(opts.agents[0], 1.0)?;
    let tmp = std::env::temp_dir().join(format!("teleswarm-bench-scale-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    let mut rows = Vec::new();
    for &n in &opts.agents {
        let sim_s = opts.sim_s.unwrap_or(default_scale_sim_s(n));
        say(&format!("{n} agents, {sim_s} s simulated, in process"));
        let row = with_sets(n, sim_s).and_then(|s| measure(&opts.exe, &s, &tmp));
        // Only this bench's own directory, whatever happened.
        let _ = std::fs::remove_dir_all(tmp.join(format!("run{n}")));
        let _ = std::fs::remove_file(tmp.join(format!("run{n}.stderr")));
        rows.push(row?);
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let ln = |f: fn(&ScaleRow) -> f64| rows.iter().map(|r| ((r.agents as f64).ln(), f(r).ln())).collect::<Vec<_>>();
    Ok(ScaleReport {
        sets: opts.sets.clone(),
        wall_exponent: slope(&ln(|r| r.wall_s_per_sim_s)),
        envelope_exponent: slope(&ln(|r| r.envelopes_per_sim_s)),
        rows,
    })
}

/// One child `teleswarm run`, its summary and its peak memory.
fn measure(exe: &Path, s: &Scenario, tmp: &Path) -> Result<ScaleRow> {
    // The generated scenario goes through the loader, as a user's file would.
    teleswarm_config::load_str(&s.to_toml(), &format!("<bench {}>", s.name), Path::new("."))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let n = s.uavs.len();
    let file = tmp.join(format!("{}.toml", s.name));
    std::fs::write(&file, s.to_toml()).with_context(|| format!("cannot write {}", file.display()))?;
    let out = tmp.join(format!("run{n}"));
    let log = tmp.join(format!("run{n}.stderr"));
    let child = std::process::Command::new(exe)
        .args(["run", "--transport", "inproc", "--no-views", "--out"])
        .arg(&out)
        .arg(&file)
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&log).with_context(|| format!("cannot create {}", log.display()))?)
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let (status, max_rss_kib) = wait_with_rusage(child.id())?;
    if status != 0 {
        let said = std::fs::read_to_string(&log).unwrap_or_default();
        bail!("`teleswarm run` of {n} agents failed (wait status {status}): {}", said.trim());
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).context("the run wrote no summary.json")?)?;
    let wall_s = summary["wall_time_s"].as_f64().context("summary.json has no wall_time_s")?;
    let sent = summary["windows"]["sent"].as_f64().context("summary.json has no windows.sent")?;
    let sim_s = s.duration_s;
    Ok(ScaleRow {
        agents: n,
        sim_s,
        wall_s,
        wall_s_per_sim_s: wall_s / sim_s,
        real_time_factor: sim_s / wall_s,
        envelopes_per_sim_s: sent / sim_s,
        us_per_envelope: wall_s * 1e6 / sent.max(1.0),
        max_rss_mib: max_rss_kib as f64 / 1024.0,
    })
}

/// Waits for the child `pid` and returns its wait status and its peak resident memory (KiB).
fn wait_with_rusage(pid: u32) -> Result<(i32, i64)> {
    let mut status = 0;
    // SAFETY: a zeroed rusage is a valid value; wait4 fills it for our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let got = unsafe { libc::wait4(pid as libc::pid_t, &mut status, 0, &mut usage) };
    if got != pid as libc::pid_t {
        bail!("waiting for the run failed: {}", std::io::Error::last_os_error());
    }
    Ok((status, usage.ru_maxrss))
}

/// The least-squares slope of y against x, or `None` with fewer than two distinct x.
fn slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (points.len() >= 2 && sxx > 0.0).then(|| sxy / sxx)
}

/// The figures as a table, then the exponents.
pub fn scale_table(r: &ScaleReport) -> String {
    let mut t = format!(
        "{:>7} {:>6} {:>9} {:>12} {:>9} {:>13} {:>7} {:>9}\n",
        "agents", "sim s", "wall s", "wall/sim s", "rtf", "env/sim s", "us/env", "max MiB"
    );
    for row in &r.rows {
        t += &format!(
            "{:>7} {:>6.1} {:>9.2} {:>12.3} {:>9.3} {:>13.0} {:>7.2} {:>9.1}\n",
            row.agents,
            row.sim_s,
            row.wall_s,
            row.wall_s_per_sim_s,
            row.real_time_factor,
            row.envelopes_per_sim_s,
            row.us_per_envelope,
            row.max_rss_mib
        );
    }
    let exp = |e: Option<f64>| e.map_or("n/a".to_string(), |e| format!("{e:.2}"));
    if !r.sets.is_empty() {
        t += &format!("every scenario with --set {}\n", r.sets.join(" --set "));
    }
    t += &format!(
        "growth exponent (least squares over ln N): wall time per simulated s {}, envelopes per simulated s {}\n",
        exp(r.wall_exponent),
        exp(r.envelope_exponent)
    );
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slope_of_a_power_law_is_its_exponent() {
        let points: Vec<(f64, f64)> =
            [5.0f64, 20.0, 200.0].iter().map(|&n| (n.ln(), (3.0 * n.powf(1.5)).ln())).collect();
        assert!((slope(&points).unwrap() - 1.5).abs() < 1e-12);
        assert_eq!(slope(&points[..1]), None);
    }

    #[test]
    fn the_lattice_is_a_valid_scenario_and_not_flat() {
        let s = lattice_scenario(130, 1.0);
        teleswarm_config::load_str(&s.to_toml(), "<test>", Path::new(".")).expect("valid");
        let z: Vec<f64> = s.uavs.iter().map(|u| u.initial_position_m[2]).collect();
        assert!(z.iter().any(|&z| z > 3.0), "three layers at 130 UAVs");
        assert!(s.uavs.iter().all(|u| u.initial_position_m.iter().all(|c| c.is_finite())));
    }
}
