//! How many directed UAV links the formation uses over time, read back from the traces: each UAV's
//! trace has `links_out`, the number of UAVs it sends its state to at that instant.

use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::Path;

/// Directed UAV -> UAV links in use (the sum of every UAV's `links_out` at a trace instant).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkUsage {
    /// Mean over the trace instants of the whole run.
    pub mean: f64,
    pub max: usize,
    /// At the last trace instant.
    pub at_end: usize,
}

pub fn link_usage(trace_dir: &Path, uav_ids: &[u16]) -> Result<LinkUsage> {
    let mut sums: Vec<usize> = Vec::new();
    for id in uav_ids {
        let path = trace_dir.join(format!("uav{id}.csv"));
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        let mut lines = text.lines();
        let header = lines.next().unwrap_or_default();
        let Some(col) = header.split(',').position(|c| c == "links_out") else {
            bail!("{}: no `links_out` column", path.display());
        };
        for (k, line) in lines.enumerate() {
            let v: f64 = line
                .split(',')
                .nth(col)
                .and_then(|x| x.parse().ok())
                .with_context(|| format!("{}: row {} has no number in `links_out`", path.display(), k + 2))?;
            if k >= sums.len() {
                sums.push(0);
            }
            sums[k] += v as usize;
        }
    }
    let n = sums.len().max(1) as f64;
    Ok(LinkUsage {
        mean: sums.iter().sum::<usize>() as f64 / n,
        max: sums.iter().copied().max().unwrap_or(0),
        at_end: sums.last().copied().unwrap_or(0),
    })
}
