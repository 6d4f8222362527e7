//! `run.mcap`: the run as an MCAP recording, simulated time as log time, in Foxglove's schemas.
//! Uncompressed chunks: zstd cost more than the views' budget (docs/performance.md).
//!
//! | topic | schema | one message per |
//! | --- | --- | --- |
//! | `/obstacles` | foxglove.SceneUpdate | run (at t = 0): boxes, vertical cylinders, balls |
//! | `/scene` | foxglove.SceneUpdate | row of the longest UAV trace: a sphere (the leader orange) and the formation controller's force as an arrow (20 m/N, at most 2 m) per live UAV, the UAV -> UAV links in force as lines |
//! | `/uav<N>/tf` | foxglove.FrameTransform | row of `trace/uav<N>.csv`: `world` -> `uav<N>` (position, attitude) |
//! | `/uav<N>/state` | teleswarm.UavState | row of `trace/uav<N>.csv`: every column but the pose (in `tf`), for the Plot panel |
//! | `/operator/state` | teleswarm.OperatorState | row of `trace/operator.csv`: stylus, forces, joints |
//! | `/energy` | teleswarm.RadioEnergy | row of `energy.csv` |
//! | `/events` | foxglove.Log | row of `events.csv` |

use crate::derived::{LinkTimeline, Positions};
use crate::foxglove::*;
use crate::run_data::{RunData, Trace};
use crate::scene::SceneWriter;
use crate::topics;
use anyhow::{Context, Result};
use mcap::records::MessageHeader;
use std::collections::BTreeMap;
use std::path::Path;

/// Simulated seconds (the traces' exact decimals) to nanoseconds.
fn ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// What one message is made from.
#[derive(Clone, Copy)]
enum Source<'a> {
    Obstacles,
    Scene(usize),
    /// Row, trace, UAV id, channel.
    Tf(usize, &'a Trace, u16, u16),
    /// Row, trace, its keys, channel.
    State(usize, &'a Trace, &'a [Option<String>], u16),
    Event(usize),
}

/// Writes `run.mcap` of `run` to `out` (through a temporary file beside it, renamed at the end).
pub fn write_mcap(run: &RunData, out: &Path) -> Result<()> {
    let tmp = out.with_extension("mcap.partial");
    let file = std::fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    let opts = mcap::WriteOptions::new().compression(None).library("teleswarm");
    let mut w = opts.create(std::io::BufWriter::new(file)).context("cannot start the MCAP file")?;
    let result = write_all(run, &mut w).and_then(|()| w.finish().map(|_| ()).context("cannot finish the MCAP file"));
    drop(w);
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, out).with_context(|| format!("cannot write {}", out.display()))
}

struct Channels {
    obstacles: u16,
    scene: u16,
    events: u16,
    /// Per trace name: (tf channel for UAVs, state channel).
    traces: BTreeMap<String, (Option<u16>, u16)>,
}

fn channels<W: std::io::Write + std::io::Seek>(run: &RunData, w: &mut mcap::Writer<W>) -> Result<Channels> {
    let none = BTreeMap::new();
    let scene = w.add_schema(topics::SCENE_UPDATE, "jsonschema", scene_update_schema().as_bytes())?;
    let tf = w.add_schema(topics::FRAME_TRANSFORM, "jsonschema", frame_transform_schema().as_bytes())?;
    let log = w.add_schema(topics::LOG, "jsonschema", log_schema().as_bytes())?;
    let mut c = Channels {
        obstacles: w.add_channel(scene, topics::OBSTACLES, "json", &none)?,
        scene: w.add_channel(scene, topics::SCENE, "json", &none)?,
        events: w.add_channel(log, topics::EVENTS, "json", &none)?,
        traces: BTreeMap::new(),
    };
    for (name, trace) in run.traces.iter().map(|(n, t)| (n.as_str(), t)).chain(run.energy.iter().map(|e| ("energy", e)))
    {
        let id = name.strip_prefix("uav").and_then(|n| n.parse::<u16>().ok());
        let (title, topic) = match (name, id) {
            ("operator", _) => (topics::OPERATOR_STATE_SCHEMA, topics::OPERATOR_STATE.to_string()),
            ("energy", _) => (topics::RADIO_ENERGY, topics::ENERGY.to_string()),
            (_, Some(id)) => (topics::UAV_STATE, topics::uav_state(id)),
            (other, None) => anyhow::bail!("trace/{other}.csv: not a peer's trace (operator, uav<N>)"),
        };
        let uav = name.starts_with("uav");
        let columns: Vec<String> =
            trace.columns.iter().filter(|c| !(uav && POSE.contains(&c.as_str()))).cloned().collect();
        let schema = w.add_schema(title, "jsonschema", flat_schema(title, &columns).as_bytes())?;
        let state = w.add_channel(schema, &topic, "json", &none)?;
        let tf_channel = match id {
            Some(id) => Some(w.add_channel(tf, &topics::uav_tf(id), "json", &none)?),
            None => None,
        };
        c.traces.insert(name.to_string(), (tf_channel, state));
    }
    Ok(c)
}

fn write_all<W: std::io::Write + std::io::Seek>(run: &RunData, w: &mut mcap::Writer<W>) -> Result<()> {
    let c = channels(run, w)?;
    let pos = Positions::of(run)?;
    let links = LinkTimeline::of(run);
    let scene = SceneWriter::new(run, &pos, &links)?;
    // Every message as (log time, source), in time order; within an instant in this order.
    let mut plan: Vec<(u64, Source)> = vec![(0, Source::Obstacles)];
    plan.extend(pos.t.iter().enumerate().map(|(k, &t)| (ns(t), Source::Scene(k))));
    let traces: Vec<(&str, &Trace)> =
        run.traces.iter().map(|(n, t)| (n.as_str(), t)).chain(run.energy.iter().map(|e| ("energy", e))).collect();
    let keys: Vec<Vec<Option<String>>> =
        traces.iter().map(|(name, t)| state_keys(t, name.starts_with("uav"))).collect();
    for ((name, trace), keys) in traces.iter().copied().zip(&keys) {
        let id = name.strip_prefix("uav").and_then(|n| n.parse::<u16>().ok());
        let (tf, state) = c.traces[name];
        for (k, &t) in trace.t.iter().enumerate() {
            if let (Some(id), Some(tf)) = (id, tf) {
                plan.push((ns(t), Source::Tf(k, trace, id, tf)));
            }
            plan.push((ns(t), Source::State(k, trace, keys, state)));
        }
    }
    plan.extend(run.events.iter().enumerate().map(|(k, e)| (ns(e.t), Source::Event(k))));
    plan.sort_by_key(|(t, _)| *t);
    let mut seq: BTreeMap<u16, u32> = BTreeMap::new();
    let mut buf = String::with_capacity(4096);
    for (t, src) in plan {
        buf.clear();
        let channel = match src {
            Source::Obstacles => {
                obstacles(run, &mut buf);
                c.obstacles
            }
            Source::Scene(k) => {
                scene.write(k, &mut buf);
                c.scene
            }
            Source::Tf(k, trace, id, channel) => {
                transform(trace, k, id, &mut buf)?;
                channel
            }
            Source::State(k, trace, keys, channel) => {
                state(trace, keys, k, &mut buf);
                channel
            }
            Source::Event(k) => {
                event(run, k, &mut buf);
                c.events
            }
        };
        let n = seq.entry(channel).or_default();
        *n += 1;
        w.write_to_known_channel(
            &MessageHeader { channel_id: channel, sequence: *n, log_time: t, publish_time: t },
            buf.as_bytes(),
        )?;
    }
    Ok(())
}

fn transform(trace: &Trace, k: usize, id: u16, out: &mut String) -> Result<()> {
    let col = |n: &str| trace.col(n).map(|c| c[k]);
    let q = quat_from_euler(col("roll")?, col("pitch")?, col("yaw")?);
    push_frame_transform(out, ns(trace.t[k]), id, [col("x")?, col("y")?, col("z")?], q);
    Ok(())
}

/// A trace row as a flat JSON object. The cells are copied as the trace wrote them: Rust's
/// shortest round-trip decimals, which are JSON numbers (a non-finite one becomes `null`).
/// `keys[c]` is `None` for a column left out (a UAV's pose, which its `tf` carries).
fn state(trace: &Trace, keys: &[Option<String>], k: usize, out: &mut String) {
    for (key, cell) in keys.iter().zip(trace.raw_cells(k)) {
        let Some(key) = key else { continue };
        out.push_str(key);
        match cell.as_bytes().first() {
            Some(b'0'..=b'9' | b'-') if !cell.ends_with("inf") => out.push_str(cell),
            _ => out.push_str("null"),
        }
    }
    out.push('}');
}

/// The pose columns of a UAV trace, in `/uav<N>/tf` rather than in its state.
const POSE: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// `{"t_s":`, `,"vx":`, ...: the keys of a trace's state messages, written once; `None` for
/// the columns left out (`uav`: the pose).
fn state_keys(trace: &Trace, uav: bool) -> Vec<Option<String>> {
    let mut keys = vec![Some("{\"t_s\":".to_string())];
    for c in &trace.columns {
        if uav && POSE.contains(&c.as_str()) {
            keys.push(None);
            continue;
        }
        let mut k = String::from(",");
        push_str(&mut k, c);
        k.push(':');
        keys.push(Some(k));
    }
    keys
}

/// Foxglove's log levels: a fault or a lost peer is a warning, the rest information.
fn level(kind: &str) -> u8 {
    match kind {
        "fault_start"
        | "peer_lost"
        | "link_silent"
        | "topology_timeout"
        | "topology_abort"
        | "topology_unavailable" => 3,
        _ => 2,
    }
}

fn event(run: &RunData, k: usize, out: &mut String) {
    let e = &run.events[k];
    out.push_str("{\"timestamp\":");
    push_time(out, ns(e.t));
    out.push_str(&format!(",\"level\":{},\"message\":", level(&e.kind)));
    push_str(out, &format!("{} {}", e.kind, e.detail).trim_end().to_string());
    out.push_str(",\"name\":");
    push_str(out, &e.source);
    // The row's line in events.csv (after the header).
    out.push_str(&format!(",\"file\":\"events.csv\",\"line\":{}}}", k + 2));
}

fn obstacles(run: &RunData, out: &mut String) {
    crate::scene::obstacles(&run.scenario.obstacles.list, out);
}
