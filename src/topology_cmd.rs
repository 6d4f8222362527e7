//! `teleswarm topology POSITIONS [--scenario FILE] [--json]`: the minimum-weight minimally rigid graph
//! of a set of UAV positions and its minimally persistent orientation (section 4 as corrected in
//! ERRATA), for a configuration typed in by hand or taken from a run.
//!
//! POSITIONS is a CSV file with the header `id,x,y,z` or a JSON array of `{"id", "x", "y", "z"}`
//! objects (metres, ids 1..=65535, each once, at least 2 UAVs), told apart by the extension `.csv` or
//! `.json`, otherwise by the first character (`[` is JSON). With a scenario, its leader is the
//! leader, and an edge is usable only if the segment between its UAVs passes through no obstacle of
//! the scenario and is no longer than `radio.range_m` (when set). Without one, the smallest id leads
//! and every edge is usable.
//!
//! In the orientation an arc `from -> to` means `from` listens to `to` (`to` transmits its state to
//! `from`), so a UAV's out-degree is the number of UAVs it hears: 0 for the leader, 1 and 2 for the
//! first two followers, 3 for every other.

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use teleswarm_agents::obstacles::ObstacleWorld;
use teleswarm_agents::topology::{
    CandidateSet, DENSE_MAX_UAVS, Refusals, Topology, TopologyError, chosen_rigid_graph, orient, pairs_farther_than,
};
use teleswarm_config::Scenario;

/// What the command prints and the process's exit status.
pub struct Outcome {
    pub text: String,
    /// 0: a graph; 1: the configuration (or its screening) admits no rigid graph.
    pub exit_code: i32,
}

/// Reads POSITIONS; every error names the file and the line or entry and field.
pub fn read_positions(path: &Path) -> Result<Vec<(u16, Vector3<f64>)>> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("{file}: cannot read the positions"))?;
    // Spreadsheets write a UTF-8 byte-order mark; it is not part of the header.
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let json = match ext.as_deref() {
        Some("json") => true,
        Some("csv") => false,
        _ => text.trim_start().starts_with('['),
    };
    parse_positions(text, &file, json)
}

/// Parses POSITIONS text: JSON if `json`, else CSV; `file` names it in every error. The part of
/// [`read_positions`] that needs no file system (the fuzz targets call it directly).
pub fn parse_positions(text: &str, file: &str, json: bool) -> Result<Vec<(u16, Vector3<f64>)>> {
    let (positions, lines) = if json { parse_json(text, file)? } else { parse_csv(text, file)? };
    let mut seen: BTreeMap<u16, &str> = BTreeMap::new();
    for ((id, _), place) in positions.iter().zip(&lines) {
        if let Some(first) = seen.insert(*id, place) {
            bail!("{file}: {place}: uav id {id} appears twice (first at {first}); each id may appear once");
        }
    }
    if positions.len() < 2 {
        bail!("{file}: a rigid graph needs at least 2 UAVs, the file has {}", positions.len());
    }
    Ok(positions)
}

type Parsed = (Vec<(u16, Vector3<f64>)>, Vec<String>);

fn parse_id(raw: &str, file: &str, place: &str) -> Result<u16> {
    raw.trim()
        .parse::<u16>()
        .ok()
        .filter(|&id| id >= 1)
        .ok_or_else(|| anyhow!("{file}: {place}: field `id`: `{}` is not a UAV id (an integer 1..=65535)", raw.trim()))
}

fn check_finite(v: f64, field: &str, file: &str, place: &str) -> Result<f64> {
    if v.is_finite() { Ok(v) } else { bail!("{file}: {place}: field `{field}`: {v} is not a finite number of metres") }
}

fn parse_csv(text: &str, file: &str) -> Result<Parsed> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((hn, header)) = lines.next() else { bail!("{file}: empty file; expected the CSV header `id,x,y,z`") };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols != ["id", "x", "y", "z"] {
        bail!("{file}: line {}: the header is `{}`, expected `id,x,y,z`", hn + 1, header.trim());
    }
    let (mut positions, mut places) = (Vec::new(), Vec::new());
    for (k, line) in lines {
        let place = format!("line {}", k + 1);
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != 4 {
            bail!("{file}: {place}: {} fields, expected 4 (id,x,y,z)", fields.len());
        }
        let id = parse_id(fields[0], file, &place)?;
        let mut q = [0.0; 3];
        for (i, name) in ["x", "y", "z"].iter().enumerate() {
            let raw = fields[i + 1].trim();
            let v: f64 = raw
                .parse()
                .map_err(|_| anyhow!("{file}: {place}: field `{name}`: `{raw}` is not a number (metres)"))?;
            q[i] = check_finite(v, name, file, &place)?;
        }
        positions.push((id, Vector3::from(q)));
        places.push(place);
    }
    Ok((positions, places))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonUav {
    id: serde_json::Value,
    x: f64,
    y: f64,
    z: f64,
}

fn parse_json(text: &str, file: &str) -> Result<Parsed> {
    let entries: Vec<JsonUav> = serde_json::from_str(text).map_err(|e| {
        anyhow!(
            "{file}: line {} column {}: {e}; expected a JSON array of {{\"id\", \"x\", \"y\", \"z\"}}",
            e.line(),
            e.column()
        )
    })?;
    let (mut positions, mut places) = (Vec::new(), Vec::new());
    for (k, u) in entries.iter().enumerate() {
        let place = format!("entry [{k}]");
        let id = parse_id(&u.id.to_string(), file, &place)?;
        let mut q = [0.0; 3];
        for (i, (name, v)) in [("x", u.x), ("y", u.y), ("z", u.z)].into_iter().enumerate() {
            q[i] = check_finite(v, name, file, &place)?;
        }
        positions.push((id, Vector3::from(q)));
        places.push(place);
    }
    Ok((positions, places))
}

/// The machine-readable form (`--json`).
#[derive(Debug, Serialize)]
pub struct TopologyJson {
    pub leader: u16,
    /// In the order the greedy accepted them (non-decreasing weight); `a < b`.
    pub edges: Vec<JsonEdge>,
    /// `from` listens to `to`.
    pub directed: Vec<JsonArc>,
    pub out_degree: BTreeMap<String, usize>,
    pub rank: usize,
    pub required_rank: usize,
    pub total_weight: f64,
    pub acyclic: bool,
    pub screened: Screened,
    /// Candidate edges the rank tolerance refused although rounding does not explain it
    /// (docs/topology.md); `null` above [`DENSE_MAX_UAVS`], where the rank is exact and has no tolerance.
    pub refused_by_tolerance: Option<RefusedByTolerance>,
    /// The candidate edges the greedy chose from, and whether the graph is certified to be the
    /// greedy's over every usable pair (`nearest`, `radius_m`: `null` when every pair was a candidate).
    #[serde(serialize_with = "candidates_json")]
    pub candidates: CandidateSet,
}

/// [`CandidateSet`] as JSON, in its field order: `{"count", "nearest", "radius_m", "certified"}`.
fn candidates_json<S: serde::Serializer>(c: &CandidateSet, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeStruct;
    let mut j = s.serialize_struct("Candidates", 4)?;
    j.serialize_field("count", &c.count)?;
    j.serialize_field("nearest", &c.nearest)?;
    j.serialize_field("radius_m", &c.radius_m)?;
    j.serialize_field("certified", &c.certified)?;
    j.end()
}

/// The text line of a large swarm's candidates (empty when every pair was a candidate).
fn candidates_line(c: &CandidateSet, n: usize) -> String {
    let (Some(nearest), radius) = (c.nearest, c.radius_m) else { return String::new() };
    let within = radius.map_or("every pair".to_string(), |r| format!("every pair within {r:.3} m"));
    let verdict = if c.certified {
        "the same graph as the greedy over every usable pair (its longest edge is within that radius)"
    } else {
        "rigid, but not certified minimal: the pairs needed to certify it are more than the budget"
    };
    format!(
        "  {n} UAVs: exact sparse rank (modulo 2^61 - 1) over {} candidate edges ({nearest} nearest of every UAV, {within}): {verdict}\n",
        c.count
    )
}

/// [`teleswarm_agents::topology::ToleranceRefusals`] as JSON.
#[derive(Debug, Serialize)]
pub struct RefusedByTolerance {
    pub count: usize,
    /// `null` when `count` is 0.
    pub smallest_sine: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct JsonEdge {
    pub a: u16,
    pub b: u16,
    pub weight: f64,
}

#[derive(Debug, Serialize)]
pub struct JsonArc {
    pub from: u16,
    pub to: u16,
}

/// Candidate edges refused by the screening, by cause.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct Screened {
    pub through_obstacle: usize,
    pub beyond_range: usize,
}

/// The most UAVs `topology` takes: a third of what 16-bit ids can number, where the large-swarm
/// computation still answers within a minute on the project's 2-core machine (docs/topology.md, "The
/// rigid graph at scale").
pub const MAX_TOPOLOGY_UAVS: usize = 20_000;

/// Computes and formats the topology of `positions` (see the module documentation).
pub fn topology(positions: &[(u16, Vector3<f64>)], scenario: Option<&Scenario>, json: bool) -> Result<Outcome> {
    topology_with_progress(positions, scenario, json, |_, _| {})
}

/// [`topology`], calling `progress(rank, required)` as the rigid graph grows. More than
/// [`MAX_TOPOLOGY_UAVS`] UAVs are refused before any work.
pub fn topology_with_progress(
    positions: &[(u16, Vector3<f64>)],
    scenario: Option<&Scenario>,
    json: bool,
    progress: impl FnMut(usize, usize),
) -> Result<Outcome> {
    if positions.len() > MAX_TOPOLOGY_UAVS {
        bail!(
            "{} UAVs: `teleswarm topology` takes at most {MAX_TOPOLOGY_UAVS}, because its time grows about as \
             n^1.6 plus n^2 for the orientation (17 s at 20,000 UAVs on a 2-core machine; \
             docs/topology.md, \"The rigid graph at scale\")",
            positions.len()
        );
    }
    let leader = match scenario {
        Some(s) => {
            let l = s.formation.leader;
            if !positions.iter().any(|&(id, _)| id == l) {
                bail!("the scenario's leader uav{l} (formation.leader) is not in the positions file");
            }
            l
        }
        None => positions.iter().map(|&(id, _)| id).min().expect("at least 2 UAVs"),
    };
    let world = match scenario {
        Some(s) => ObstacleWorld::new(&s.obstacles).context("the scenario's obstacles")?,
        None => ObstacleWorld::default(),
    };
    let range = scenario.and_then(|s| s.radio.range_m);
    let at: BTreeMap<u16, Vector3<f64>> = positions.iter().copied().collect();
    let mut screened = Screened::default();
    let usable = |a: u16, b: u16| {
        let (p, q) = (at[&a], at[&b]);
        if range.is_some_and(|r| (p - q).norm() > r) {
            screened.beyond_range += 1;
            false
        } else if !world.is_empty() && world.segment_blocked(&p, &q) {
            screened.through_obstacle += 1;
            false
        } else {
            true
        }
    };
    // Dense up to DENSE_MAX_UAVS, with the count of rows the rank tolerance refused.
    let chosen = chosen_rigid_graph(positions, range, usable, Refusals::Count, progress);
    if positions.len() > DENSE_MAX_UAVS {
        // Never candidates above it, so the predicate did not count them.
        screened.beyond_range = range.map_or(0, |r| pairs_farther_than(positions, r));
    }
    let computed = chosen.and_then(|g| Ok(Topology::from_parts(&g.graph, &orient(&g.graph, leader)?, g.candidates)));
    let t = match computed {
        Ok(t) => t,
        Err(
            e @ (TopologyError::Degenerate(_)
            | TopologyError::Flexible { .. }
            | TopologyError::FlexibleAmongCandidates { .. }
            | TopologyError::NoOrientation { .. }),
        ) => {
            let text = format!(
                "no rigid graph: {e} ({} edges through obstacles, {} beyond the range screened out)\n",
                screened.through_obstacle, screened.beyond_range
            );
            return Ok(Outcome { text, exit_code: 1 });
        }
        Err(e) => return Err(e.into()),
    };
    let text = if json {
        let j = TopologyJson {
            leader: t.leader,
            edges: t
                .edges
                .iter()
                .map(|e| JsonEdge { a: e.listener.min(e.source), b: e.listener.max(e.source), weight: e.length_m })
                .collect(),
            directed: t.edges.iter().map(|e| JsonArc { from: e.listener, to: e.source }).collect(),
            out_degree: t.out_degree.iter().map(|(id, d)| (id.to_string(), *d)).collect(),
            rank: t.rank,
            required_rank: t.required_rank,
            total_weight: t.total_weight_m,
            acyclic: t.acyclic,
            screened,
            refused_by_tolerance: t
                .refused_by_tolerance
                .map(|r| RefusedByTolerance { count: r.count, smallest_sine: r.smallest_sine }),
            candidates: t.candidates,
        };
        serde_json::to_string_pretty(&j)? + "\n"
    } else {
        format!(
            "{t}\n  screened out: {} edges through obstacles, {} beyond the range\n{}",
            screened.through_obstacle,
            screened.beyond_range,
            candidates_line(&t.candidates, positions.len())
        )
    };
    Ok(Outcome { text, exit_code: 0 })
}
