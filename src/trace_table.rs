//! One peer's trace (`trace/<peer>.csv`, docs/summary.md) read back as numbers, for the figures
//! computed from the traces after a run (src/evaluation.rs).

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use std::path::Path;

/// A trace: its column names (`t_s` first) and its rows.
#[derive(Clone, Debug, PartialEq)]
pub struct TraceTable {
    pub name: String,
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl TraceTable {
    /// Reads `dir/<peer>.csv`. Every row must have a number in every column.
    pub fn read(dir: &Path, peer: &str) -> Result<Self> {
        let path = dir.join(format!("{peer}.csv"));
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        Self::parse(peer, &text).with_context(|| format!("{}", path.display()))
    }

    /// Parses the text of a trace named `name`.
    pub fn parse(name: &str, text: &str) -> Result<Self> {
        let mut lines = text.lines();
        let columns: Vec<String> = lines.next().unwrap_or_default().split(',').map(str::to_string).collect();
        if columns.first().map(String::as_str) != Some("t_s") {
            bail!("the first column is not `t_s`");
        }
        let mut rows = Vec::new();
        for (k, line) in lines.enumerate() {
            let row: Vec<f64> = line
                .split(',')
                .map(|x| x.parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("row {} is not all numbers", k + 2))?;
            if row.len() != columns.len() {
                bail!("row {} has {} fields for {} columns", k + 2, row.len(), columns.len());
            }
            rows.push(row);
        }
        Ok(TraceTable { name: name.to_string(), columns, rows })
    }

    /// The index of column `name`.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.columns.iter().position(|c| c == name).with_context(|| format!("{}: no `{name}` column", self.name))
    }

    /// Every row's time, s.
    pub fn times(&self) -> Vec<f64> {
        self.rows.iter().map(|r| r[0]).collect()
    }

    /// The vector made of columns `names` (x, y, z), one per row.
    pub fn vectors(&self, names: [&str; 3]) -> Result<Vec<Vector3<f64>>> {
        let c = [self.column(names[0])?, self.column(names[1])?, self.column(names[2])?];
        Ok(self.rows.iter().map(|r| Vector3::new(r[c[0]], r[c[1]], r[c[2]])).collect())
    }
}

/// The trace period, s, from the first two rows; an error when there are fewer, or when any
/// later row is not at that spacing (within 1 us), since the figures assume a uniform rate.
pub fn uniform_period(t: &[f64]) -> Result<f64> {
    if t.len() < 2 {
        bail!("{} trace rows; a rate needs 2", t.len());
    }
    let dt = t[1] - t[0];
    if let Some(k) = (1..t.len()).find(|&k| (t[k] - t[k - 1] - dt).abs() > 1e-6) {
        bail!("trace rows {} and {} are {} s apart, not {dt} s", k, k + 1, t[k] - t[k - 1]);
    }
    Ok(dt)
}
