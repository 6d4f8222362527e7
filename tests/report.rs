//! A run to look at (issue 10): every run directory gets report.html and run.mcap. One run of the
//! default scenario with uav3 killed at 60 s (topology switches, a fault detected, a new topology,
//! a recovery, a trace that ends early) is shared by the tests below:
//!
//! - run.mcap read back in Rust: one message per trace row on each channel, the traces' positions
//!   exactly, simulated time as log time; and read by the Python `mcap` package;
//! - report.html: every figure's SVG, the fault's instants on the time axes, nothing from outside;
//! - headless Chromium renders it: every figure's SVG in the DOM, a screenshot that is not blank;
//! - `teleswarm report` on several runs overlays them, and refuses what is not a run directory.

mod common;

use common::skip::skip;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use teleswarm::run::{RunMode, run_scenario};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str};
use teleswarm_report::RunData;

const KILL_UAV3: &str = "\n[[faults]]\nkind = \"kill\"\npeer = \"uav3\"\nat_s = 60.0\n";

/// The shared run's directory (made once per test process, kept until it exits).
fn run_dir() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let s = load_str(&format!("{DEFAULT_SCENARIO_TOML}{KILL_UAV3}"), "kill.toml", Path::new(".")).unwrap();
        let (_, dir) = run_scenario(&s, &tmp.path().join("kill"), RunMode::INPROC, |_| {}).expect("the run succeeds");
        (tmp, dir)
    })
    .1
}

/// Every message of a recording: (topic, log time, JSON body), in file order. Each channel's
/// messages are numbered 1, 2, 3, ... in that order (they are formatted in batches on several
/// threads and must come out whole and in order).
fn messages(path: &Path) -> Vec<(String, u64, serde_json::Value)> {
    let bytes = std::fs::read(path).unwrap();
    let mut sequence: BTreeMap<String, u32> = BTreeMap::new();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let n = sequence.entry(m.channel.topic.clone()).or_default();
            *n += 1;
            assert_eq!(m.sequence, *n, "{}: message {n} is numbered {}", m.channel.topic, m.sequence);
            (m.channel.topic.clone(), m.log_time, serde_json::from_slice(&m.data).unwrap())
        })
        .collect()
}

fn ns(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

#[test]
fn the_recording_holds_one_message_per_trace_row_with_the_traces_positions() {
    let dir = run_dir();
    let run = RunData::load(dir).unwrap();
    let msgs = messages(&dir.join("run.mcap"));
    let mut by_topic: BTreeMap<&str, Vec<(u64, &serde_json::Value)>> = BTreeMap::new();
    for (topic, t, body) in &msgs {
        by_topic.entry(topic.as_str()).or_default().push((*t, body));
    }
    assert!(msgs.windows(2).all(|w| w[0].1 <= w[1].1), "written in simulated-time order");
    let uav1 = &run.traces["uav1"];
    assert_eq!(by_topic["/scene"].len(), uav1.len(), "a scene per row of the longest UAV trace");
    assert_eq!(by_topic["/obstacles"].len(), 1);
    assert_eq!(by_topic["/events"].len(), run.events.len());
    assert_eq!(by_topic["/energy"].len(), run.energy.as_ref().unwrap().len());
    assert_eq!(by_topic["/operator/state"].len(), run.traces["operator"].len());
    let uav3 = &run.traces["uav3"];
    assert!(uav3.len() < uav1.len() && *uav3.t.last().unwrap() <= 60.0, "uav3's trace ends at its kill");
    for (id, trace) in run.uavs() {
        let tf = &by_topic[format!("/uav{id}/tf").as_str()];
        let state = &by_topic[format!("/uav{id}/state").as_str()];
        assert_eq!((tf.len(), state.len()), (trace.len(), trace.len()), "uav{id}: one message per trace row");
        let (x, y, z) = (trace.col("x").unwrap(), trace.col("y").unwrap(), trace.col("z").unwrap());
        for (k, (t, m)) in tf.iter().enumerate() {
            assert_eq!(*t, ns(trace.t[k]), "uav{id} row {k}: log time is simulated time");
            let p = &m["translation"];
            let got = [p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap(), p["z"].as_f64().unwrap()];
            assert_eq!(got, [x[k], y[k], z[k]], "uav{id} row {k}: the trace's position, bit for bit");
            assert_eq!(m["child_frame_id"], format!("uav{id}"));
            assert_eq!(state[k].1["vx"].as_f64().unwrap(), trace.col("vx").unwrap()[k]);
        }
    }
    // The scene at the last instant: a sphere for each of the four survivors where its trace
    // ends (uav3 gone), and the peer-loss graph's 3n-6 = 6 links between them.
    let (_, last) = by_topic["/scene"].last().unwrap();
    let entities = last["entities"].as_array().unwrap();
    let uavs = entities.iter().find(|e| e["id"] == "uavs").unwrap();
    let spheres = uavs["spheres"].as_array().unwrap();
    assert_eq!(spheres.len(), 4);
    for (s, id) in spheres.iter().zip(["uav1", "uav2", "uav4", "uav5"]) {
        let p = &s["pose"]["position"];
        let trace = &run.traces[id];
        assert_eq!(p["y"].as_f64().unwrap(), *trace.col("y").unwrap().last().unwrap(), "{id}");
    }
    let links = entities.iter().find(|e| e["id"] == "links").unwrap();
    assert_eq!(links["lines"][0]["points"].as_array().unwrap().len(), 4);
    assert_eq!(links["lines"][0]["indices"].as_array().unwrap().len(), 2 * 6);
    // Mid-flight, before the kill: five spheres, and an arrow per UAV along its force.
    let (_, mid) = by_topic["/scene"][1500];
    let arrows = mid["entities"][0]["arrows"].as_array().unwrap();
    assert_eq!(arrows.len(), 5);
    let (fx, fy) = (uav1.col("fx").unwrap()[1500], uav1.col("fy").unwrap()[1500]);
    let q = &arrows[0]["pose"]["orientation"];
    // The arrow's +x turned onto the force: its heading in the x-y plane is the force's.
    let (x, y, z, w) =
        (q["x"].as_f64().unwrap(), q["y"].as_f64().unwrap(), q["z"].as_f64().unwrap(), q["w"].as_f64().unwrap());
    let (hx, hy) = (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z));
    assert!((hy.atan2(hx) - fy.atan2(fx)).abs() < 1e-3, "arrow heading {} vs force {}", hy.atan2(hx), fy.atan2(fx));
}

#[test]
fn the_python_mcap_package_reads_the_same_counts_and_positions() {
    let probe = Command::new("python3").args(["-c", "import mcap"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        return skip("the_python_mcap_package_reads_the_same_counts_and_positions", "python3 -m pip install mcap");
    }
    let dir = run_dir();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_mcap.py");
    let out = Command::new("python3").arg(script).arg(dir.join("run.mcap")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let run = RunData::load(dir).unwrap();
    for (id, trace) in run.uavs() {
        assert_eq!(got["counts"][format!("/uav{id}/tf")], trace.len(), "uav{id}");
        let last = &got["last_position"][format!("uav{id}")];
        let want =
            [trace.col("x").unwrap(), trace.col("y").unwrap(), trace.col("z").unwrap()].map(|c| *c.last().unwrap());
        assert_eq!([0, 1, 2].map(|k| last[k].as_f64().unwrap()), want, "uav{id}");
    }
    assert_eq!(got["counts"]["/scene"], run.traces["uav1"].len());
    assert_eq!(got["counts"]["/events"], run.events.len());
    assert_eq!(got["schemas"]["/scene"], "foxglove.SceneUpdate");
    assert_eq!(got["schemas"]["/uav1/tf"], "foxglove.FrameTransform");
    assert_eq!(got["schemas"]["/events"], "foxglove.Log");
}

/// The SVG of the figure `id` in the page.
fn figure<'a>(html: &'a str, id: &str) -> &'a str {
    let start = html.find(&format!("<figure id=\"{id}\">")).unwrap_or_else(|| panic!("no figure {id}"));
    let end = start + html[start..].find("</figure>").unwrap();
    &html[start..end]
}

#[test]
fn the_report_has_every_figure_and_marks_the_fault_on_the_time_axes() {
    let dir = run_dir();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for id in teleswarm_report::FIGURE_IDS {
        let f = figure(&html, id);
        assert!(f.contains("<svg") && f.contains("</svg>"), "{id}: an inline SVG");
        assert!(f.contains("Paper Figure"), "{id}: captioned with the paper's figure");
    }
    // The kill's instants from summary.json, on every chart against time.
    for id in ["formation-error", "distances", "velocity-x", "forces", "links", "energy-time"] {
        let f = figure(&html, id);
        for mark in ["fault 0", "0: detected", "0: new topology", "0: recovered"] {
            assert!(f.contains(mark), "{id}: no `{mark}` marker");
        }
    }
    assert!(figure(&html, "paths-top").contains("fault 0"), "the fault on the leader's path");
    assert!(figure(&html, "links").contains(">\ne1\n</text>"), "the topology switches on the links chart");
    // The table of summary.json first.
    let table = html.find("<table class=\"summary\">").unwrap();
    assert!(table < html.find("<figure").unwrap());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(html.contains(summary["trace_sha256"].as_str().unwrap()));
    // Nothing from outside: no script, no link, no URL but the SVG namespace.
    let outside = html.replace("http://www.w3.org/2000/svg", "");
    for bad in ["<script", "<link", "http://", "https://", "url(", "@import", "src="] {
        assert!(!outside.contains(bad), "report.html contains `{bad}`");
    }
}

#[test]
fn the_reports_own_series_agree_with_the_summary() {
    let run = RunData::load(run_dir()).unwrap();
    let swarm = teleswarm_report::derived::SwarmSeries::of(&run).unwrap();
    let min = |v: &[f64]| v.iter().copied().filter(|x| x.is_finite()).fold(f64::INFINITY, f64::min);
    // The summary takes the minima over the control instants (200 Hz), which include the trace
    // instants (50 Hz): never above them, and close.
    let s = &run.summary;
    let clearance = s["min_obstacle_clearance_m"].as_f64().unwrap();
    let closest = s["min_inter_uav_distance_m"].as_f64().unwrap();
    let (c, d) = (min(&swarm.min_clearance_m), min(&swarm.min_distance_m));
    assert!(c >= clearance - 1e-9 && c - clearance < 0.01, "clearance {c} vs summary {clearance} (parry3d)");
    assert!(d >= closest - 1e-9 && d - closest < 0.01, "closest pair {d} vs summary {closest}");
    // The links in use at the end: the summary's count, from the same traces.
    assert_eq!(*swarm.links_in_use.last().unwrap(), s["uav_links_in_use"]["at_end"].as_f64().unwrap());
    // energy.csv ends at the run's total.
    let e = run.energy.as_ref().unwrap();
    let spent = e.col("radio_energy_j").unwrap();
    assert!(spent.windows(2).all(|w| w[0] <= w[1]), "cumulative energy never decreases");
    let total = s["energy"]["total_j"].as_f64().unwrap();
    assert!((spent.last().unwrap() - total).abs() <= 1e-9 * total, "{} vs {total}", spent.last().unwrap());
}

/// Debian's `chromium`, if installed.
fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser"]
        .into_iter()
        .find(|c| Command::new(c).arg("--version").output().is_ok_and(|o| o.status.success()))
}

fn headless(browser: &str, profile: &Path) -> Command {
    let mut c = Command::new(browser);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

/// Distinct RGB colours in a PNG, and its size.
fn colours(png_path: &Path) -> (usize, u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png_path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let step = info.color_type.samples();
    let set: std::collections::HashSet<[u8; 3]> =
        buf[..info.buffer_size()].chunks(step).map(|p| [p[0], p[1], p[2]]).collect();
    (set.len(), info.width, info.height)
}

#[test]
fn headless_chromium_renders_every_figure() {
    let Some(browser) = chromium() else {
        return skip("headless_chromium_renders_every_figure", "no chromium (apt-get install -y chromium)");
    };
    let dir = run_dir();
    let tmp = tempfile::tempdir().unwrap();
    let page = format!("file://{}", dir.join("report.html").display());
    let dom = headless(browser, &tmp.path().join("profile-dom")).arg("--dump-dom").arg(&page).output().unwrap();
    assert!(dom.status.success(), "{}", String::from_utf8_lossy(&dom.stderr));
    let dom = String::from_utf8(dom.stdout).unwrap();
    for id in teleswarm_report::FIGURE_IDS {
        assert!(figure(&dom, id).contains("<svg"), "{id}: no SVG in the DOM Chromium built");
    }
    let shot = tmp.path().join("report.png");
    let out = headless(browser, &tmp.path().join("profile-shot"))
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=1100,1600")
        .arg(&page)
        .output()
        .unwrap();
    assert!(out.status.success() && shot.is_file(), "{}", String::from_utf8_lossy(&out.stderr));
    let (n, w, h) = colours(&shot);
    assert_eq!((w, h), (1100, 1600));
    // A blank page is one colour; text in one colour on white a handful with antialiasing.
    // The table and the first charts' coloured paths and grey obstacles give many more.
    assert!(n > 50, "only {n} distinct colours: the page did not render");
}

#[test]
fn teleswarm_report_overlays_runs_and_refuses_what_is_not_a_run() {
    let dir = run_dir();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("both.html");
    let st = common::teleswarm().arg("report").arg(dir).arg(dir).arg("--out").arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let html = std::fs::read_to_string(&out).unwrap();
    // Two runs, one chart per quantity: both in the legend, their faults told apart.
    let f = figure(&html, "formation-error");
    assert!(f.contains("[1] kill") && f.contains("[2] kill"), "both runs in the legend");
    assert!(f.contains("[1] fault 0") && f.contains("[2] 0: recovered"));
    let st = common::teleswarm().arg("report").arg(tmp.path()).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("not a run directory") && err.contains("summary.json"), "{err}");
}
