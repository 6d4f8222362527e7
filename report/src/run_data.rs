//! A run directory as the report and the recording read it: `scenario.toml`, `trace/*.csv`,
//! `events.csv`, `summary.json` (docs/summary.md), and `energy.csv` when the run wrote one.
//! Only what is on disk is used, so any finished run directory can be reported on again.

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use teleswarm_config::Scenario;

/// One `trace/<peer>.csv`, by column: `t[k]` is row k's simulated time, `col(name)[k]` its value.
#[derive(Clone, Debug)]
pub struct Trace {
    pub columns: Vec<String>,
    /// `values[c][k]`: column c (after `t_s`) of row k.
    pub values: Vec<Vec<f64>>,
    pub t: Vec<f64>,
    /// The file as read, and row k's line in it (byte range): the recording copies the numbers'
    /// text, which is already their shortest round-trip form, instead of formatting them again.
    text: String,
    rows: Vec<(usize, usize)>,
}

impl Trace {
    /// Parses a trace file: a header `t_s,...`, then one row of numbers per instant.
    pub fn parse(text: &str, what: &str) -> Result<Trace> {
        let text = text.to_string();
        let mut rows = Vec::new();
        let mut lines = text.lines();
        let header = lines.next().with_context(|| format!("{what}: empty, expected a header `t_s,...`"))?;
        let mut names = header.split(',');
        if names.next() != Some("t_s") {
            bail!("{what}: the header must start with `t_s`, found `{header}`");
        }
        let columns: Vec<String> = names.map(str::to_string).collect();
        let mut values = vec![Vec::new(); columns.len()];
        let mut t = Vec::new();
        for (n, line) in lines.enumerate() {
            let start = line.as_ptr() as usize - text.as_ptr() as usize;
            rows.push((start, start + line.len()));
            let mut cells = line.split(',');
            let number = |cell: Option<&str>| -> Result<f64> {
                let cell = cell.with_context(|| {
                    format!("{what} line {}: {} cells, expected {}", n + 2, line.split(',').count(), columns.len() + 1)
                })?;
                cell.parse().with_context(|| format!("{what} line {}: `{cell}` is not a number", n + 2))
            };
            t.push(number(cells.next())?);
            for v in values.iter_mut() {
                v.push(number(cells.next())?);
            }
        }
        Ok(Trace { columns, values, t, text, rows })
    }

    /// Row k's cells as written: `t_s`, then the columns.
    pub fn raw_cells(&self, k: usize) -> std::str::Split<'_, char> {
        let (a, b) = self.rows[k];
        self.text[a..b].split(',')
    }

    /// The column `name`, or an error naming the trace and its columns.
    pub fn col(&self, name: &str) -> Result<&[f64]> {
        self.columns
            .iter()
            .position(|c| c == name)
            .map(|i| self.values[i].as_slice())
            .with_context(|| format!("no column `{name}` in the trace (it has t_s,{})", self.columns.join(",")))
    }

    /// Rows in the trace.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether the trace has no rows.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Row k's values of three columns (a position, a velocity, a force).
    pub fn vec3(&self, cols: [&[f64]; 3], k: usize) -> [f64; 3] {
        [cols[0][k], cols[1][k], cols[2][k]]
    }
}

/// One row of `events.csv`: `t_s,source,kind,detail` (commas in a detail were written as `;`).
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    pub t: f64,
    pub source: String,
    pub kind: String,
    pub detail: String,
}

impl Event {
    /// The value of `key=value` in the detail, if there.
    pub fn field(&self, key: &str) -> Option<&str> {
        let at = self.detail.find(&format!("{key}="))?;
        // Only a whole key: at the start or after a space.
        if at > 0 && !self.detail[..at].ends_with(' ') {
            return None;
        }
        let rest = &self.detail[at + key.len() + 1..];
        Some(rest.split(' ').next().unwrap_or(""))
    }
}

/// Parses `events.csv`.
pub fn parse_events(text: &str, what: &str) -> Result<Vec<Event>> {
    let mut lines = text.lines();
    match lines.next() {
        Some("t_s,source,kind,detail") => {}
        other => bail!("{what}: the header must be `t_s,source,kind,detail`, found {other:?}"),
    }
    lines
        .enumerate()
        .map(|(n, line)| {
            let mut cells = line.splitn(4, ',');
            let t = cells.next().unwrap_or("");
            let t: f64 = t.parse().with_context(|| format!("{what} line {}: `{t}` is not a time", n + 2))?;
            let mut next = || cells.next().unwrap_or("").to_string();
            Ok(Event { t, source: next(), kind: next(), detail: next() })
        })
        .collect()
}

/// Everything the report and the recording read from one run directory.
pub struct RunData {
    pub dir: PathBuf,
    /// The run's label in overlays: its directory's name.
    pub label: String,
    pub scenario: Scenario,
    /// `summary.json` as written; read as JSON so that figures added later show up too.
    pub summary: serde_json::Value,
    /// `trace/<peer>.csv` by peer name (`operator`, `uav1`, ...).
    pub traces: BTreeMap<String, Trace>,
    pub events: Vec<Event>,
    /// `energy.csv`: the radio energy of every peer so far, J, against time (absent in run
    /// directories written before it existed).
    pub energy: Option<Trace>,
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

impl RunData {
    /// Reads the run directory `dir`; the error names the file that is missing or wrong.
    pub fn load(dir: &Path) -> Result<RunData> {
        if !dir.join("summary.json").is_file() || !dir.join("scenario.toml").is_file() {
            bail!(
                "{}: not a run directory (a run directory holds scenario.toml, summary.json, events.csv and trace/)",
                dir.display()
            );
        }
        let scenario = teleswarm_config::load_file(&dir.join("scenario.toml"))
            .map_err(|e| anyhow::anyhow!("{}: {e}", dir.join("scenario.toml").display()))?;
        let summary_path = dir.join("summary.json");
        let summary = serde_json::from_str(&read(&summary_path)?)
            .with_context(|| format!("{}: not valid JSON", summary_path.display()))?;
        let events_path = dir.join("events.csv");
        let events = parse_events(&read(&events_path)?, &events_path.display().to_string())?;
        let trace_dir = dir.join("trace");
        let entries = std::fs::read_dir(&trace_dir).with_context(|| format!("cannot read {}", trace_dir.display()))?;
        let mut files: Vec<(Option<String>, PathBuf)> = Vec::new();
        for entry in entries {
            let path = entry?.path();
            if path.extension().is_some_and(|e| e == "csv") {
                let peer = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
                files.push((Some(peer), path));
            }
        }
        let energy_path = dir.join("energy.csv");
        if energy_path.is_file() {
            files.push((None, energy_path));
        }
        // One file per task: the parsing is most of the reading, and the files are alike in size.
        let parsed: Vec<(Option<String>, Trace)> = files
            .into_par_iter()
            .map(|(peer, path)| Ok((peer, Trace::parse(&read(&path)?, &path.display().to_string())?)))
            .collect::<Result<_>>()?;
        let mut traces = BTreeMap::new();
        let mut energy = None;
        for (peer, trace) in parsed {
            match peer {
                Some(peer) => traces.insert(peer, trace),
                None => energy.replace(trace),
            };
        }
        let label = dir
            .canonicalize()
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| dir.display().to_string());
        Ok(RunData { dir: dir.to_path_buf(), label, scenario, summary, traces, events, energy })
    }

    /// The UAVs' traces in id order, with their ids.
    pub fn uavs(&self) -> Vec<(u16, &Trace)> {
        self.scenario
            .uav_ids()
            .into_iter()
            .filter_map(|id| self.traces.get(&format!("uav{id}")).map(|t| (id, t)))
            .collect()
    }

    /// The leader's id: the smallest (UAV1 in the paper).
    pub fn leader(&self) -> u16 {
        self.scenario.uav_ids().first().copied().unwrap_or(1)
    }

    /// The operator's trace, if the run has one.
    pub fn operator(&self) -> Option<&Trace> {
        self.traces.get("operator")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_is_read_by_column() {
        let t = Trace::parse("t_s,x,y\n0.000000000,1,2\n0.020000000,1.5,-2e-3\n", "t").unwrap();
        assert_eq!(t.t, [0.0, 0.02]);
        assert_eq!(t.col("x").unwrap(), [1.0, 1.5]);
        assert_eq!(t.col("y").unwrap(), [2.0, -0.002]);
        let e = t.col("z").unwrap_err().to_string();
        assert!(e.contains("`z`") && e.contains("t_s,x,y"), "{e}");
    }

    #[test]
    fn a_short_row_names_its_line() {
        let e = Trace::parse("t_s,x,y\n0,1\n", "uav1.csv").unwrap_err().to_string();
        assert!(e.contains("uav1.csv line 2") && e.contains("expected 3"), "{e}");
        let e = Trace::parse("x,y\n", "uav1.csv").unwrap_err().to_string();
        assert!(e.contains("`t_s`"), "{e}");
    }

    #[test]
    fn events_keep_their_detail_whole() {
        let text = "t_s,source,kind,detail\n0.000000000,driver,run_start,scenario paper seed 1\n\
                    5.000000000,netem,fault_start,fault=0 link-down uav1->uav2 5 s .. 5.5 s\n";
        let ev = parse_events(text, "events.csv").unwrap();
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[1].t, 5.0);
        assert_eq!(ev[1].kind, "fault_start");
        assert_eq!(ev[1].field("fault"), Some("0"));
        assert_eq!(ev[1].detail, "fault=0 link-down uav1->uav2 5 s .. 5.5 s");
        let ep = Event { t: 1.0, source: "uav1".into(), kind: "k".into(), detail: "epoch=2 reason=obstacle".into() };
        assert_eq!(ep.field("epoch"), Some("2"));
        assert_eq!(ep.field("poch"), None);
    }
}
