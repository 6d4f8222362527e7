//! The 3D scene of `run.mcap` as foxglove.SceneUpdate messages: the obstacles once, then at every
//! trace instant a sphere and a force arrow per live UAV and the UAV -> UAV links in force.

use crate::derived::{LinkTimeline, Positions};
use crate::foxglove::*;
use crate::run_data::RunData;
use anyhow::Result;
use teleswarm_config::{ObstacleSpec, ShapeSpec};

const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];
/// Arrow length per newton of the formation controller's force (a few mN in formation, tenths
/// of a newton past the obstacles), and the longest arrow drawn.
const ARROW_M_PER_N: f64 = 20.0;
const ARROW_MAX_M: f64 = 2.0;

fn entity_head(out: &mut String, ns: u64, id: &str) {
    out.push_str("{\"timestamp\":");
    push_time(out, ns);
    out.push_str(",\"frame_id\":\"world\",\"id\":");
    push_str(out, id);
    out.push_str(",\"lifetime\":{\"sec\":0,\"nsec\":0},\"frame_locked\":false");
}

/// A sphere, cube or cylinder primitive: pose, size, colour (and the cylinder's scales).
fn solid(out: &mut String, centre: [f64; 3], size: [f64; 3], colour: [f64; 4], cylinder: bool) {
    out.push_str("{\"pose\":");
    push_pose(out, centre, IDENTITY);
    out.push_str(",\"size\":");
    push_vec3(out, size);
    if cylinder {
        out.push_str(",\"bottom_scale\":1,\"top_scale\":1");
    }
    out.push_str(",\"color\":");
    push_color(out, colour);
    out.push('}');
}

/// The obstacles as one SceneUpdate: an entity per obstacle, its parts as cubes, vertical
/// cylinders and spheres.
pub fn obstacles(list: &[ObstacleSpec], out: &mut String) {
    const GREY: [f64; 4] = [0.55, 0.55, 0.6, 0.6];
    out.push_str("{\"deletions\":[],\"entities\":[");
    for (i, o) in list.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        entity_head(out, 0, &format!("obstacle/{}", o.name));
        let mut kinds: [Vec<String>; 3] = Default::default();
        for part in &o.parts {
            let mut s = String::new();
            match *part {
                ShapeSpec::Cuboid { center_m, half_extents_m: h } => {
                    solid(&mut s, center_m, h.map(|v| 2.0 * v), GREY, false);
                    kinds[0].push(s);
                }
                ShapeSpec::Cylinder { center_m, radius_m: r, half_height_m: hh } => {
                    solid(&mut s, center_m, [2.0 * r, 2.0 * r, 2.0 * hh], GREY, true);
                    kinds[1].push(s);
                }
                ShapeSpec::Ball { center_m, radius_m: r } => {
                    solid(&mut s, center_m, [2.0 * r; 3], GREY, false);
                    kinds[2].push(s);
                }
            }
        }
        for (name, parts) in ["cubes", "cylinders", "spheres"].iter().zip(&kinds) {
            out.push_str(&format!(",\"{name}\":[{}]", parts.join(",")));
        }
        out.push('}');
    }
    out.push_str("]}");
}

/// The per-instant scene of one run.
pub struct SceneWriter<'a> {
    pos: &'a Positions,
    links: &'a LinkTimeline,
    forces: Vec<[&'a [f64]; 3]>,
}

impl<'a> SceneWriter<'a> {
    pub fn new(run: &'a RunData, pos: &'a Positions, links: &'a LinkTimeline) -> Result<Self> {
        let forces =
            run.uavs().iter().map(|(_, t)| Ok([t.col("fx")?, t.col("fy")?, t.col("fz")?])).collect::<Result<_>>()?;
        Ok(SceneWriter { pos, links, forces })
    }

    /// The SceneUpdate of row `k` (see [`scene_update`]); a killed UAV's trace has ended: it is
    /// no longer there.
    pub fn write(&self, k: usize, out: &mut String) {
        let (t, row) = (self.pos.t[k], &self.pos.at[k]);
        // A killed UAV's columns end with its trace.
        let forces: Vec<Option<[f64; 3]>> =
            self.forces.iter().map(|f| (k < f[0].len()).then(|| [f[0][k], f[1][k], f[2][k]])).collect();
        let index = |id: u16| self.pos.ids.iter().position(|&x| x == id);
        let links: Vec<(usize, usize)> = self
            .links
            .at(t)
            .iter()
            .filter_map(|&(listener, source)| Some((index(listener)?, index(source)?)))
            .collect();
        scene_update(out, (t * 1e9).round() as u64, row, &forces, &links);
    }
}

/// One instant's foxglove.SceneUpdate (`/scene`, in run.mcap and in the live view): entity `uavs`
/// with a sphere per live UAV (`at[i]`, `None` if gone; the first is the leader, in orange) and
/// the formation controller's force as an arrow where `forces[i]` is known; entity `links` with
/// the links `(listener, source)`, as indices into `at`, between live UAVs.
pub fn scene_update(
    out: &mut String,
    ns: u64,
    at: &[Option<[f64; 3]>],
    forces: &[Option<[f64; 3]>],
    links: &[(usize, usize)],
) {
    // Each live UAV's position as JSON, formatted once for its sphere, arrow and links.
    let at: Vec<Option<String>> = at
        .iter()
        .map(|p| {
            p.map(|p| {
                let mut s = String::with_capacity(64);
                push_vec3(&mut s, p);
                s
            })
        })
        .collect();
    out.push_str("{\"deletions\":[],\"entities\":[");
    entity_head(out, ns, "uavs");
    out.push_str(",\"spheres\":[");
    let mut first = true;
    for (i, p) in at.iter().enumerate() {
        let Some(p) = p else { continue };
        out.push_str(if std::mem::take(&mut first) { "{\"pose\":{\"position\":" } else { ",{\"pose\":{\"position\":" });
        out.push_str(p);
        out.push_str(IDENTITY_ORIENTATION);
        // The leader in orange, the followers in blue.
        out.push_str(if i == 0 { LEADER_LOOK } else { FOLLOWER_LOOK });
    }
    out.push_str("],\"arrows\":[");
    let mut first = true;
    for (p, f) in at.iter().zip(forces) {
        let (Some(p), Some(f)) = (p, f) else { continue };
        let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        if n > 1e-9 {
            out.push_str(if std::mem::take(&mut first) { "" } else { "," });
            arrow(out, p, *f, n);
        }
    }
    out.push_str("]},");
    link_lines(out, ns, &at, links);
    out.push_str("]}");
}

/// The links as one LINE_LIST: the live UAVs' positions once each, and per link a pair of
/// indices into them (source, listener).
fn link_lines(out: &mut String, ns: u64, at: &[Option<String>], links: &[(usize, usize)]) {
    entity_head(out, ns, "links");
    out.push_str(",\"lines\":[{\"type\":2,\"pose\":{\"position\":{\"x\":0,\"y\":0,\"z\":0}");
    out.push_str(IDENTITY_ORIENTATION);
    out.push_str(",\"thickness\":2,\"scale_invariant\":true,\"points\":[");
    // index[i]: UAV i's place among the points, if it is alive.
    let mut index = vec![None; at.len()];
    let mut n = 0u32;
    for (i, p) in at.iter().enumerate() {
        let Some(p) = p else { continue };
        out.push_str(if n == 0 { "" } else { "," });
        out.push_str(p);
        index[i] = Some(n);
        n += 1;
    }
    out.push_str("],\"color\":{\"r\":0.2,\"g\":0.2,\"b\":0.2,\"a\":0.8},\"colors\":[],\"indices\":[");
    let mut first = true;
    for &(listener, source) in links {
        let (Some(Some(a)), Some(Some(b))) = (index.get(listener), index.get(source)) else { continue };
        out.push_str(if std::mem::take(&mut first) { "" } else { "," });
        out.push_str(itoa::Buffer::new().format(*b));
        out.push(',');
        out.push_str(itoa::Buffer::new().format(*a));
    }
    out.push_str("]}]}");
}

const IDENTITY_ORIENTATION: &str = ",\"orientation\":{\"x\":0,\"y\":0,\"z\":0,\"w\":1}}";
const LEADER_LOOK: &str =
    ",\"size\":{\"x\":0.25,\"y\":0.25,\"z\":0.25},\"color\":{\"r\":0.85,\"g\":0.3,\"b\":0.1,\"a\":1}}";
const FOLLOWER_LOOK: &str =
    ",\"size\":{\"x\":0.25,\"y\":0.25,\"z\":0.25},\"color\":{\"r\":0.1,\"g\":0.4,\"b\":0.8,\"a\":1}}";

/// The formation controller's force `f` (norm `n`) as an arrow from the UAV's position `p` (JSON).
fn arrow(out: &mut String, p: &str, f: [f64; 3], n: f64) {
    // A drawing: its direction and length to 0.1 mm and 1e-4 are plenty (and compress better).
    let round = |v: f64| (v * 1e4).round() / 1e4;
    let len = (n * ARROW_M_PER_N).min(ARROW_MAX_M);
    out.push_str("{\"pose\":{\"position\":");
    out.push_str(p);
    out.push_str(",\"orientation\":");
    push_quat(out, quat_from_x_to(f.map(|v| v / n)).map(round));
    out.push_str("},\"shaft_length\":");
    push_num(out, round(len * 0.8));
    out.push_str(",\"shaft_diameter\":0.02,\"head_length\":");
    push_num(out, round(len * 0.2));
    out.push_str(",\"head_diameter\":0.05,\"color\":{\"r\":0.1,\"g\":0.7,\"b\":0.2,\"a\":1}}");
}
