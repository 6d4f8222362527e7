//! `teleswarm sweep`: a grid of in-process runs, the cartesian product of every `--set` list times
//! a range of seeds, on every core, into one CSV row per run (docs/experiments.md).
//!
//! Every grid point's scenario is loaded and validated before the first run starts, through the
//! same override machinery as `run --set`. The runs are independent and each is deterministic, so
//! the CSV is the same whatever the number of workers and the order in which the runs finish: the
//! rows are gathered as runs complete and written once, sorted by run index, when all succeeded.
//! Everything goes into a staging directory that replaces DIR only at the end (all or nothing).

use crate::run::{RunMode, run_scenario};
use crate::run_dir::StagedRunDir;
use crate::summary::Summary;
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;
use teleswarm_config::Scenario;

/// One swept key and its values, as written after `KEY=` (trimmed).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<String>,
}

/// Parses `KEY=V1,V2,...`. A comma separates values only outside brackets, braces and quotes, so
/// that TOML arrays, inline tables and strings stay whole: `uavs[1].initial_position_m=[0,0,1],[1,0,1]`
/// is two values.
pub fn parse_axis(spec: &str) -> Result<Axis> {
    let Some((key, raw)) = spec.split_once('=') else {
        bail!("--set {spec}: expected KEY=V1,V2,..., e.g. gains.k_c=0.05,0.08");
    };
    let key = key.trim();
    if key.is_empty() {
        bail!("--set {spec}: the key is empty");
    }
    let values = split_values(raw).map_err(|e| anyhow::anyhow!("--set {spec}: {e}"))?;
    Ok(Axis { key: key.to_string(), values })
}

/// Splits a value list at the commas that are outside `[...]`, `{...}`, `"..."` and `'...'`.
pub fn split_values(raw: &str) -> std::result::Result<Vec<String>, String> {
    if raw.trim().is_empty() {
        return Err("the list of values is empty".into());
    }
    let mut values = Vec::new();
    let mut depth: Vec<char> = Vec::new();
    let mut quote: Option<char> = None;
    let mut escaped = false;
    let mut current = String::new();
    for c in raw.chars() {
        if let Some(q) = quote {
            current.push(c);
            if escaped {
                escaped = false;
            } else if c == '\\' && q == '"' {
                escaped = true;
            } else if c == q {
                quote = None;
            }
            continue;
        }
        match c {
            '"' | '\'' => quote = Some(c),
            '[' => depth.push(']'),
            '{' => depth.push('}'),
            ']' | '}' if depth.last() == Some(&c) => {
                depth.pop();
            }
            ']' | '}' => return Err(format!("unbalanced `{c}`")),
            ',' if depth.is_empty() => {
                values.push(std::mem::take(&mut current));
                continue;
            }
            _ => {}
        }
        current.push(c);
    }
    if let Some(q) = quote {
        return Err(format!("unterminated {q}quote{q}"));
    }
    if let Some(close) = depth.last() {
        return Err(format!("`{close}` missing"));
    }
    values.push(current);
    let values: Vec<String> = values.into_iter().map(|v| v.trim().to_string()).collect();
    if let Some(i) = values.iter().position(String::is_empty) {
        return Err(format!("value {} of the list is empty", i + 1));
    }
    Ok(values)
}

/// One run of the grid.
#[derive(Clone, Debug)]
pub struct GridPoint {
    /// Position in the grid order: the first `--set` varies slowest, the seed fastest.
    pub index: usize,
    pub seed: u64,
    /// One value per axis, in axis order.
    pub values: Vec<String>,
    /// The overrides this run's scenario was loaded with (`KEY=VALUE`..., then `seed=S`).
    pub overrides: Vec<String>,
    pub scenario: Scenario,
}

/// The validated grid.
#[derive(Clone, Debug)]
pub struct SweepPlan {
    /// The scenario without any sweep override (written to DIR/scenario.toml).
    pub base: Scenario,
    pub source: String,
    pub axes: Vec<Axis>,
    pub seeds: Vec<u64>,
    pub points: Vec<GridPoint>,
}

/// Builds the grid and validates every point's scenario; the first bad point is the error, and
/// nothing has run. Seeds are `first_seed + 0 .. first_seed + seeds` (`first_seed` defaults to the
/// scenario's own `seed`, so `--seeds 1` runs what `teleswarm run` runs).
pub fn plan(
    text: &str,
    label: &str,
    base_dir: &Path,
    axes: Vec<Axis>,
    seeds: u64,
    first_seed: Option<u64>,
) -> Result<SweepPlan> {
    if seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let mut seen = HashSet::new();
    for a in &axes {
        if a.key == "seed" {
            bail!("--set seed=...: the seeds are swept by --seeds N (and --first-seed S), not by --set");
        }
        if !seen.insert(a.key.as_str()) {
            bail!("--set {}: the key is given twice; put every value in one list", a.key);
        }
    }
    let base = teleswarm_config::load_str_with(text, label, base_dir, &[]).map_err(|e| anyhow::anyhow!("{e}"))?;
    let first = first_seed.unwrap_or(base.seed);
    let last = first.checked_add(seeds - 1).context("--first-seed + --seeds overflows a u64")?;
    let seed_list: Vec<u64> = (first..=last).collect();
    let mut total: usize = seed_list.len();
    for a in &axes {
        total = total.checked_mul(a.values.len()).context("the grid is too large")?;
    }
    let mut points = Vec::with_capacity(total);
    for index in 0..total {
        // Mixed radix: the seed is the fastest digit, then the last axis, ..., the first axis.
        let mut rest = index;
        let seed = seed_list[rest % seed_list.len()];
        rest /= seed_list.len();
        let mut values = vec![String::new(); axes.len()];
        for (k, a) in axes.iter().enumerate().rev() {
            values[k] = a.values[rest % a.values.len()].clone();
            rest /= a.values.len();
        }
        let mut overrides: Vec<String> = axes.iter().zip(&values).map(|(a, v)| format!("{}={v}", a.key)).collect();
        overrides.push(format!("seed={seed}"));
        let scenario = teleswarm_config::load_str_with(text, label, base_dir, &overrides).map_err(|e| {
            let at: Vec<String> = overrides[..axes.len()].to_vec();
            let at = if at.is_empty() { String::new() } else { format!(", {}", at.join(" ")) };
            anyhow::anyhow!("sweep run {index} (seed {seed}{at}) is not valid, nothing was run: {e}")
        })?;
        points.push(GridPoint { index, seed, values, overrides, scenario });
    }
    Ok(SweepPlan { base, source: label.to_string(), axes, seeds: seed_list, points })
}

/// How to run the grid.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Worker threads (each runs one in-process run at a time).
    pub jobs: usize,
    /// Keep each run's directory as DIR/runs/<index>/ (otherwise only the CSV keeps its figures).
    pub keep_runs: bool,
}

/// Where a sweep stands, for a progress bar (called from the worker threads).
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub done: usize,
    pub total: usize,
    /// Runs done plus the fractions of the runs under way, in runs.
    pub fraction_runs: f64,
}

/// One finished run: its flattened summary, without `wall_time_s`, and its wall time.
#[derive(Clone, Debug)]
pub struct RunRow {
    pub figures: Vec<(String, String)>,
    pub wall_time_s: f64,
}

/// The results: one row per grid point, in index order, and the columns of the CSV.
pub struct SweepOutcome {
    pub dir: PathBuf,
    pub rows: Vec<RunRow>,
    pub columns: Vec<String>,
    pub wall_time_s: f64,
    pub jobs: usize,
}

/// The leading columns; the summary's own `seed` is the same number and is not repeated.
fn leading_columns(plan: &SweepPlan) -> Vec<String> {
    let mut c = vec!["run".to_string(), "seed".to_string()];
    c.extend(plan.axes.iter().map(|a| a.key.clone()));
    c
}

/// Runs the whole grid into `out` (which must not exist or be empty) and writes `out/sweep.csv`,
/// `out/sweep.json` and `out/scenario.toml`. On the first failed run, the workers stop taking new
/// runs and the error names the grid point; `out` is then left as it was.
pub fn sweep(
    plan: &SweepPlan,
    out: &Path,
    opts: &SweepOptions,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<SweepOutcome> {
    if opts.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    if out.exists() && std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(true) {
        bail!("--out {}: exists and is not empty; nothing was run", out.display());
    }
    let staged = StagedRunDir::create(out)?;
    let _ = std::fs::remove_dir(staged.trace_dir());
    std::fs::write(staged.path().join("scenario.toml"), plan.base.to_toml()).context("cannot write scenario.toml")?;
    let width = plan.points.len().saturating_sub(1).to_string().len().max(4);
    let run_dir = |i: usize| {
        let name = format!("{i:0width$}");
        if opts.keep_runs { staged.path().join("runs").join(name) } else { staged.path().join(".scratch").join(name) }
    };

    let total = plan.points.len();
    let jobs = opts.jobs.min(total).max(1);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    // The fraction (f64 bits) of the run each worker has under way.
    let in_flight: Vec<AtomicU64> = (0..jobs).map(|_| AtomicU64::new(0)).collect();
    let rows: Mutex<Vec<Option<RunRow>>> = Mutex::new(vec![None; total]);
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let report = || {
        let d = done.load(Ordering::Relaxed);
        let f: f64 = in_flight.iter().map(|a| f64::from_bits(a.load(Ordering::Relaxed))).sum();
        progress(Progress { done: d, total, fraction_runs: d as f64 + f });
    };
    let started = Instant::now();
    std::thread::scope(|scope| {
        for w in 0..jobs {
            let (next, done, stop, in_flight, rows, failure, report, run_dir) =
                (&next, &done, &stop, &in_flight, &rows, &failure, &report, &run_dir);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(point) = plan.points.get(i) else { break };
                    let dir = run_dir(i);
                    // A kept run gets its report and recording; a scratch one is deleted unseen.
                    let mode = RunMode { views: opts.keep_runs, ..RunMode::INPROC };
                    let result = run_scenario(&point.scenario, &dir, mode, |f| {
                        in_flight[w].store(f.clamp(0.0, 1.0).to_bits(), Ordering::Relaxed);
                        report();
                    })
                    .and_then(|(summary, _)| {
                        if !opts.keep_runs {
                            std::fs::remove_dir_all(&dir)
                                .with_context(|| format!("cannot remove {}", dir.display()))?;
                        }
                        row(&summary)
                    });
                    in_flight[w].store(0f64.to_bits(), Ordering::Relaxed);
                    match result {
                        Ok(r) => {
                            rows.lock().expect("no worker panics holding it")[i] = Some(r);
                            done.fetch_add(1, Ordering::Relaxed);
                            report();
                        }
                        Err(e) => {
                            stop.store(true, Ordering::Relaxed);
                            let at = point.overrides.join(" ");
                            let mut f = failure.lock().expect("no worker panics holding it");
                            if f.is_none() {
                                *f = Some(e.context(format!("sweep run {i} ({at}) failed; nothing was written")));
                            }
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().expect("workers are done") {
        return Err(e);
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    let rows: Vec<RunRow> = rows
        .into_inner()
        .expect("workers are done")
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.with_context(|| format!("sweep run {i} has no result")))
        .collect::<Result<_>>()?;
    let _ = std::fs::remove_dir(staged.path().join(".scratch"));

    let columns = columns(&leading_columns(plan), &rows);
    std::fs::write(staged.path().join("sweep.csv"), csv(plan, &columns, &rows)).context("cannot write sweep.csv")?;
    let meta = serde_json::json!({
        "scenario": plan.base.name,
        "source": plan.source,
        "seeds": plan.seeds,
        "axes": plan.axes.iter().map(|a| serde_json::json!({"key": a.key, "values": a.values})).collect::<Vec<_>>(),
        "runs": total,
        "keep_runs": opts.keep_runs,
        "columns": columns,
    });
    std::fs::write(staged.path().join("sweep.json"), serde_json::to_string_pretty(&meta)? + "\n")
        .context("cannot write sweep.json")?;
    let dir = staged.commit()?;
    Ok(SweepOutcome { dir, rows, columns, wall_time_s, jobs })
}

/// A summary flattened to `(dotted key, value)` in summary.json's order, without `wall_time_s`.
pub fn row(summary: &Summary) -> Result<RunRow> {
    let text = serde_json::to_string(summary)?;
    let tree: Node = serde_json::from_str(&text)?;
    let mut figures = Vec::new();
    flatten("", &tree, &mut figures);
    let wall = figures.iter().position(|(k, _)| k == "wall_time_s");
    if let Some(p) = wall {
        figures.remove(p);
    }
    Ok(RunRow { figures, wall_time_s: summary.wall_time_s })
}

/// A JSON value that keeps its objects' key order (serde_json's own `Value` sorts them).
enum Node {
    Leaf(String),
    Null,
    Map(Vec<(String, Node)>),
    Seq(Vec<Node>),
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Node;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON value")
            }
            fn visit_bool<E>(self, v: bool) -> std::result::Result<Node, E> {
                Ok(Node::Leaf(v.to_string()))
            }
            fn visit_i64<E>(self, v: i64) -> std::result::Result<Node, E> {
                Ok(Node::Leaf(v.to_string()))
            }
            fn visit_u64<E>(self, v: u64) -> std::result::Result<Node, E> {
                Ok(Node::Leaf(v.to_string()))
            }
            fn visit_f64<E>(self, v: f64) -> std::result::Result<Node, E> {
                // serde_json's own (shortest round-trip) form, as in summary.json.
                Ok(serde_json::Number::from_f64(v).map_or(Node::Null, |n| Node::Leaf(n.to_string())))
            }
            fn visit_str<E>(self, v: &str) -> std::result::Result<Node, E> {
                Ok(Node::Leaf(v.to_string()))
            }
            fn visit_unit<E>(self) -> std::result::Result<Node, E> {
                Ok(Node::Null)
            }
            fn visit_none<E>(self) -> std::result::Result<Node, E> {
                Ok(Node::Null)
            }
            fn visit_some<D: serde::Deserializer<'de>>(self, d: D) -> std::result::Result<Node, D::Error> {
                Node::deserialize(d)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> std::result::Result<Node, A::Error> {
                let mut v = Vec::new();
                while let Some(n) = a.next_element()? {
                    v.push(n);
                }
                Ok(Node::Seq(v))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut a: A) -> std::result::Result<Node, A::Error> {
                let mut v = Vec::new();
                while let Some((k, n)) = a.next_entry::<String, Node>()? {
                    v.push((k, n));
                }
                Ok(Node::Map(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// Arrays of more scalars than this are series or distributions, not figures, and stay out of the CSV.
pub const MAX_SCALAR_ARRAY: usize = 16;

/// Flattens objects with dots and arrays with their index (`final_positions_m.uav1.0`,
/// `faults.0.recovery_time_s`); `null` is an empty value. Left out, as distributions rather than
/// figures: objects under a key ending in `histogram` (`links.*.delay_histogram`) and arrays of more
/// than [`MAX_SCALAR_ARRAY`] scalars.
fn flatten(prefix: &str, node: &Node, out: &mut Vec<(String, String)>) {
    let key = |k: &str| if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
    match node {
        Node::Leaf(v) => out.push((prefix.to_string(), v.clone())),
        Node::Null => out.push((prefix.to_string(), String::new())),
        Node::Map(entries) => {
            for (k, n) in entries {
                if !k.ends_with("histogram") {
                    flatten(&key(k), n, out);
                }
            }
        }
        Node::Seq(items)
            if items.len() > MAX_SCALAR_ARRAY && items.iter().all(|n| matches!(n, Node::Leaf(_) | Node::Null)) => {}
        Node::Seq(items) => {
            for (i, n) in items.iter().enumerate() {
                flatten(&key(&i.to_string()), n, out);
            }
        }
    }
}

/// The CSV's columns: the leading ones, then the union of every row's figures (a key first seen
/// in a later row goes right after the key that precedes it in that row, so that `faults.1.*`
/// follows `faults.0.*`), then `wall_time_s`. A figure named like a leading column (the summary's
/// `seed`) is left out.
fn columns(leading: &[String], rows: &[RunRow]) -> Vec<String> {
    let mut order: Vec<String> = Vec::new();
    let mut known: HashSet<String> = leading.iter().cloned().collect();
    for r in rows {
        let mut after: Option<usize> = None;
        for (k, _) in &r.figures {
            if let Some(p) = order.iter().position(|c| c == k) {
                after = Some(p);
                continue;
            }
            if !known.insert(k.clone()) {
                continue;
            }
            let at = after.map_or(0, |p| p + 1);
            order.insert(at, k.clone());
            after = Some(at);
        }
    }
    let mut all = leading.to_vec();
    all.extend(order);
    all.push("wall_time_s".into());
    all
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

fn csv(plan: &SweepPlan, columns: &[String], rows: &[RunRow]) -> String {
    let mut t = String::new();
    let header: Vec<String> = columns.iter().map(|c| csv_field(c)).collect();
    let _ = writeln!(t, "{}", header.join(","));
    let lead = 2 + plan.axes.len();
    for (p, r) in plan.points.iter().zip(rows) {
        let mut fields: Vec<String> = vec![p.index.to_string(), p.seed.to_string()];
        fields.extend(p.values.iter().map(|v| csv_field(v)));
        let figures: std::collections::HashMap<&str, &str> =
            r.figures.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        for c in &columns[lead..columns.len() - 1] {
            fields.push(figures.get(c.as_str()).map_or(String::new(), |v| csv_field(v)));
        }
        fields.push(r.wall_time_s.to_string());
        let _ = writeln!(t, "{}", fields.join(","));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_split_at_top_level_commas_only() {
        assert_eq!(split_values("0.1, 0.2,0.3").unwrap(), ["0.1", "0.2", "0.3"]);
        assert_eq!(split_values("[0,0,1],[1,0,1]").unwrap(), ["[0,0,1]", "[1,0,1]"]);
        assert_eq!(
            split_values("\"a,b\",'c,d',{ x = 1, y = [2,3] }").unwrap(),
            ["\"a,b\"", "'c,d'", "{ x = 1, y = [2,3] }"]
        );
        assert_eq!(split_values("flux").unwrap(), ["flux"]);
        for bad in ["", " ", "1,,2", "1,", "[1,2", "1]", "\"a", "[1}"] {
            assert!(split_values(bad).is_err(), "{bad}");
        }
        assert!(parse_axis("gains.k_c").is_err());
        assert!(parse_axis("=1,2").is_err());
        assert_eq!(
            parse_axis(" gains.k_c = 1,2").unwrap(),
            Axis { key: "gains.k_c".into(), values: vec!["1".into(), "2".into()] }
        );
    }

    #[test]
    fn columns_keep_row_order_and_put_late_keys_after_their_predecessor() {
        let r = |keys: &[&str]| RunRow {
            figures: keys.iter().map(|k| (k.to_string(), "1".to_string())).collect(),
            wall_time_s: 0.0,
        };
        let rows = [
            r(&["a", "seed", "b", "z"]),
            r(&["a", "b", "faults.0.x", "faults.0.y", "z"]),
            r(&["a", "b", "faults.0.x", "faults.0.y", "faults.1.x", "z"]),
        ];
        let c = columns(&["run".into(), "seed".into()], &rows);
        assert_eq!(c, ["run", "seed", "a", "b", "faults.0.x", "faults.0.y", "faults.1.x", "z", "wall_time_s"]);
    }

    #[test]
    fn flattening_keeps_the_order_and_leaves_out_distributions() {
        let json = r#"{"b": 1.5, "a": {"z": null, "y": [1, 2, 3]}, "faults": [{"t": 2}, {"t": 3.25}],
            "links": {"x->y": {"sent": 4, "delay_histogram": {"bin_width_s": 0.1, "counts": [1, 2]}}},
            "series": [1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17], "ok": true, "name": "p"}"#;
        let tree: Node = serde_json::from_str(json).unwrap();
        let mut out = Vec::new();
        flatten("", &tree, &mut out);
        let flat: Vec<(&str, &str)> = out.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        assert_eq!(
            flat,
            [
                ("b", "1.5"),
                ("a.z", ""),
                ("a.y.0", "1"),
                ("a.y.1", "2"),
                ("a.y.2", "3"),
                ("faults.0.t", "2"),
                ("faults.1.t", "3.25"),
                ("links.x->y.sent", "4"),
                ("ok", "true"),
                ("name", "p"),
            ]
        );
    }

    #[test]
    fn the_grid_is_the_product_with_the_seed_fastest() {
        let axes =
            vec![parse_axis("gains.k_c=0.05,0.08").unwrap(), parse_axis("obstacles.field=flux,potential").unwrap()];
        let p = plan(teleswarm_config::DEFAULT_SCENARIO_TOML, "default", Path::new("."), axes, 3, Some(7)).unwrap();
        assert_eq!(p.points.len(), 12);
        assert_eq!(p.seeds, [7, 8, 9]);
        let first: Vec<(u64, &str, &str)> =
            p.points.iter().take(4).map(|g| (g.seed, g.values[0].as_str(), g.values[1].as_str())).collect();
        assert_eq!(first, [(7, "0.05", "flux"), (8, "0.05", "flux"), (9, "0.05", "flux"), (7, "0.05", "potential")]);
        assert_eq!(p.points[11].values, ["0.08", "potential"]);
        assert_eq!(p.points[11].scenario.seed, 9);
        assert_eq!(p.points[11].scenario.gains.k_c, 0.08);
    }
}
