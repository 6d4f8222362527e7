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
use rayon::prelude::*;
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
    let mut w = opts.create(std::io::BufWriter::with_capacity(1 << 20, file)).context("cannot start the MCAP file")?;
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

fn channels<W: std::io::Write + std::io::Seek + Send>(run: &RunData, w: &mut mcap::Writer<W>) -> Result<Channels> {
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

fn write_all<W: std::io::Write + std::io::Seek + Send>(run: &RunData, w: &mut mcap::Writer<W>) -> Result<()> {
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
    let fmt = Formatter { run, c: &c, scene };
    // Batch k + 1 is formatted (on the pool's threads) while batch k is written.
    let mut batches = plan.chunks(TASK_MESSAGES * BATCH_TASKS);
    let mut seq: BTreeMap<u16, u32> = BTreeMap::new();
    let mut pending = fmt.batch(batches.next().unwrap_or_default())?;
    for next in batches {
        let (written, formatted) = rayon::join(|| write_batch(w, &pending, &mut seq), || fmt.batch(next));
        written?;
        pending = formatted?;
    }
    write_batch(w, &pending, &mut seq)
}

/// Messages per formatting task, and tasks per batch: a batch is a few MB of text in memory.
const TASK_MESSAGES: usize = 2048;
const BATCH_TASKS: usize = 8;

/// Consecutive messages formatted into one text: (log time, channel, end of its bytes in `text`).
struct Formatted {
    text: String,
    messages: Vec<(u64, u16, usize)>,
}

/// What formats a message from its source.
struct Formatter<'a> {
    run: &'a RunData,
    c: &'a Channels,
    scene: SceneWriter<'a>,
}

impl Formatter<'_> {
    /// The messages of `plan`, in its order, formatted on the pool's threads.
    fn batch(&self, plan: &[(u64, Source)]) -> Result<Vec<Formatted>> {
        plan.par_chunks(TASK_MESSAGES).map(|task| self.task(task)).collect()
    }

    fn task(&self, plan: &[(u64, Source)]) -> Result<Formatted> {
        let mut f =
            Formatted { text: String::with_capacity(plan.len() * 512), messages: Vec::with_capacity(plan.len()) };
        for &(t, src) in plan {
            let channel = self.message(src, &mut f.text)?;
            f.messages.push((t, channel, f.text.len()));
        }
        Ok(f)
    }

    /// Appends the message of `src` to `out`; returns its channel.
    fn message(&self, src: Source, out: &mut String) -> Result<u16> {
        Ok(match src {
            Source::Obstacles => {
                obstacles(self.run, out);
                self.c.obstacles
            }
            Source::Scene(k) => {
                self.scene.write(k, out);
                self.c.scene
            }
            Source::Tf(k, trace, id, channel) => {
                transform(trace, k, id, out)?;
                channel
            }
            Source::State(k, trace, keys, channel) => {
                state(trace, keys, k, out);
                channel
            }
            Source::Event(k) => {
                event(self.run, k, out);
                self.c.events
            }
        })
    }
}

/// Writes formatted messages in order, numbering each channel's from 1.
fn write_batch<W: std::io::Write + std::io::Seek + Send>(
    w: &mut mcap::Writer<W>,
    batch: &[Formatted],
    seq: &mut BTreeMap<u16, u32>,
) -> Result<()> {
    for f in batch {
        let mut start = 0;
        for &(t, channel, end) in &f.messages {
            let n = seq.entry(channel).or_default();
            *n += 1;
            let header = MessageHeader { channel_id: channel, sequence: *n, log_time: t, publish_time: t };
            w.write_to_known_channel(&header, &f.text.as_bytes()[start..end])?;
            start = end;
        }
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
    push_str(out, format!("{} {}", e.kind, e.detail).trim_end());
    out.push_str(",\"name\":");
    push_str(out, &e.source);
    // The row's line in events.csv (after the header).
    out.push_str(&format!(",\"file\":\"events.csv\",\"line\":{}}}", k + 2));
}

fn obstacles(run: &RunData, out: &mut String) {
    crate::scene::obstacles(&run.scenario.obstacles.list, out);
}
