//! The example decoder of docs/wire.md, `docs/examples/decode.py`, against a live default run: a
//! reader in another language, with nothing but the page. It listens for `teleswarm run
//! --observer` with the `eclipse-zenoh` package and decodes every message with Python's `struct`;
//! it must decode every one with no error and hear all of them, its last positions must be the
//! trace's and its energy the summary's. The page's Python blocks are excerpts of that file,
//! checked here too, so that neither can rot.
//!
//! The live test is skipped (with a message in `cargo test`'s output) when `python3 -c "import
//! zenoh"` fails; CI installs the package and sets `TELESWARM_REQUIRE_ALL_TESTS`, which makes the
//! skip a failure (`tests/common/skip.rs`).

mod common;
use common::{Reaped, free_loopback_port, python_has_zenoh, skip};

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const EXAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/examples/decode.py");
const WIRE_MD: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/wire.md");

/// The fenced ```python blocks of the section `## Decoding in Python` of docs/wire.md.
fn python_blocks_of_the_page() -> Vec<String> {
    let page = std::fs::read_to_string(WIRE_MD).unwrap();
    let section = page.split("\n## Decoding in Python\n").nth(1).expect("docs/wire.md has `## Decoding in Python`");
    let section = section.split("\n## ").next().unwrap();
    let mut blocks = Vec::new();
    let mut rest = section;
    while let Some(start) = rest.find("```python\n") {
        let body = &rest[start + "```python\n".len()..];
        let end = body.find("\n```").expect("a closed block");
        blocks.push(body[..end + 1].to_string());
        rest = &body[end + 4..];
    }
    blocks
}

#[test]
fn the_pages_python_blocks_are_excerpts_of_the_example_file() {
    let file = std::fs::read_to_string(EXAMPLE).unwrap();
    let blocks = python_blocks_of_the_page();
    assert!(blocks.len() >= 5, "the decoders of envelopes, observations, Grant and Done, the run id: {blocks:?}");
    for block in &blocks {
        assert!(
            file.contains(block.as_str()),
            "a ```python block of docs/wire.md, \"Decoding in Python\", is not a verbatim excerpt of \
             docs/examples/decode.py (the file the live test runs): edit both\n{block}"
        );
    }
    for name in ["def decode_envelope", "def decode_obs_sample", "def decode_grant", "def decode_done", "def run_id"] {
        assert!(blocks.iter().any(|b| b.contains(name)), "the page shows `{name}`");
    }
}

/// `decode.py --example` prints what the comments of its `example()` say it prints: the page's
/// example envelope (whose bytes wire/tests/wire.rs checks against the Rust encoder) and the run
/// id of `teleswarm` (which proto/src/seed.rs checks against `run_id`). Needs python3 only.
#[test]
fn the_examples_own_example_prints_what_the_page_says() {
    let Ok(out) = Command::new("python3").args([EXAMPLE, "--example"]).output() else {
        skip::skip("the_examples_own_example_prints_what_the_page_says", "no python3");
        return;
    };
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let file = std::fs::read_to_string(EXAMPLE).unwrap();
    let body = file.split("def example():").nth(1).unwrap().split("\n\n\n").next().unwrap();
    let said: Vec<&str> = body.lines().filter_map(|l| l.trim().strip_prefix("# ")).collect();
    assert_eq!(said.len(), 2, "{body}");
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().collect::<Vec<_>>(), said);
}

/// `3.020000000` -> 3_020_000_000: the trace's time column is exact decimal seconds.
fn parse_t_ns(s: &str) -> u64 {
    let (secs, frac) = s.split_once('.').unwrap_or((s, "0"));
    let frac = format!("{frac:0<9}");
    secs.parse::<u64>().unwrap() * 1_000_000_000 + frac[..9].parse::<u64>().unwrap()
}

/// The trace rows of one peer: (t_ns, the three columns `cols`).
fn trace_rows(path: &Path, cols: [&str; 3]) -> Vec<(u64, [f64; 3])> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (ct, c) = (col("t_s"), cols.map(col));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (parse_t_ns(f[ct]), c.map(|i| f[i].parse::<f64>().unwrap()))
        })
        .collect()
}

fn assert_matches_trace(what: &str, obs: &Value, trace: &[(u64, [f64; 3])]) {
    let t = obs["t_ns"].as_u64().unwrap();
    let row = trace.iter().find(|(tt, _)| *tt == t).unwrap_or_else(|| panic!("{what}: no trace row at t = {t} ns"));
    let p: Vec<f64> = obs["position_m"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(p, row.1, "{what} at t = {t} ns: decoded, then the trace's");
}

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn count(v: &Value, key: &str) -> u64 {
    v.get(key).and_then(Value::as_u64).unwrap_or(0)
}

/// The sum of the counts of an object.
fn total(v: &Value) -> u64 {
    v.as_object().unwrap().values().map(|x| x.as_u64().unwrap()).sum()
}

/// The example, listening at `endpoint`, until the run it hears ends; `ready` read.
struct Listener {
    child: Reaped,
    lines: mpsc::Receiver<String>,
    stderr: std::path::PathBuf,
}

impl Listener {
    fn start(dir: &Path, endpoint: &str) -> Listener {
        let stderr = dir.join("decode.stderr");
        let mut child = Reaped(
            Command::new("python3")
                .args([EXAMPLE, "--listen", endpoint, "--seconds", "1200", "--idle", "120", "--fuzz", "50000"])
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(std::fs::File::create(&stderr).unwrap())
                .spawn()
                .expect("python3 starts"),
        );
        let stdout = child.0.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                if tx.send(line.unwrap_or_default()).is_err() {
                    break;
                }
            }
        });
        let l = Listener { child, lines, stderr };
        let ready = l.lines.recv_timeout(Duration::from_secs(60));
        assert_eq!(ready.as_deref().ok(), Some("ready"), "decode.py did not get ready; stderr:\n{}", l.stderr());
        l
    }

    fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Its one JSON line, once it has exited with status 0.
    fn report(mut self) -> Value {
        let line = self
            .lines
            .recv_timeout(Duration::from_secs(600))
            .unwrap_or_else(|e| panic!("no report from decode.py ({e}); stderr:\n{}", self.stderr()));
        let deadline = Instant::now() + Duration::from_secs(60);
        let status = loop {
            if let Some(s) = self.child.0.try_wait().unwrap() {
                break s;
            }
            assert!(Instant::now() < deadline, "decode.py did not exit after its report");
            std::thread::sleep(Duration::from_millis(20));
        };
        let report: Value = serde_json::from_str(&line)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {line}\nstderr:\n{}", self.stderr()));
        assert_eq!(report["errors"], serde_json::json!([]), "decode.py could not decode everything it heard");
        // Mutated messages are rejected as the page says, with `DecodeError` or `struct.error` only.
        assert_eq!(report["fuzz"]["other"], serde_json::json!([]), "decode.py failed otherwise on bad input");
        assert!(status.success(), "decode.py exited with {status}; stderr:\n{}", self.stderr());
        report
    }
}

#[test]
fn the_example_decodes_every_message_of_a_live_default_run() {
    if !python_has_zenoh() {
        let why = "eclipse-zenoh not installed (python3 -m pip install 'eclipse-zenoh==1.10.*')";
        skip::skip("the_example_decodes_every_message_of_a_live_default_run", why);
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port());
    let listener = Listener::start(dir.path(), &endpoint);

    // The default run: the embedded scenario, over Zenoh in virtual time, for its 170 s.
    let out = dir.path().join("run");
    let run = common::teleswarm()
        .args(["run", "--observer", &endpoint, "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .output()
        .expect("teleswarm starts");
    let run_stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "teleswarm run failed ({}):\n{run_stderr}", run.status);
    let report = listener.report();
    println!("decode.py: {} {}", &report["counts"], &report["fuzz"]);
    let fuzz = &report["fuzz"];
    assert_eq!(count(fuzz, "accepted") + count(fuzz, "rejected"), 50_000, "{fuzz}");
    assert!(count(fuzz, "rejected") > 10_000, "{fuzz}");

    // The run as `teleswarm run` announced it and wrote it down (issue 14, item 8).
    let endpoints = json(&out.join("endpoints.json"));
    let run_name = endpoints["run"].as_str().unwrap();
    let netem = endpoints["netem"][0].as_str().unwrap();
    assert!(netem.starts_with("tcp/127.0.0.1:"), "{endpoints}");
    assert!(
        run_stderr.contains(&format!("run `{run_name}`")) && run_stderr.contains(&format!("netem listens on {netem}")),
        "teleswarm run says the run's name and netem's endpoint: {run_stderr}"
    );
    assert_eq!(endpoints["observers"], serde_json::json!([endpoint]));
    // One run heard, and its envelopes carry the run id docs/wire.md derives from its name.
    assert_eq!(report["runs"], serde_json::json!([run_name]));
    assert_eq!(report["run_ids"], serde_json::json!([endpoints["run_id"]]), "the envelopes' run id");
    assert_eq!(report["run_id_of_name"][run_name], endpoints["run_id"], "decode.py's run_id(name) is the run's");

    let summary = json(&out.join("summary.json"));
    let netem_report = json(&out.join("netem.json"));
    let windows = &netem_report["windows"];
    let counts = &report["counts"];
    let peers: Vec<String> =
        std::iter::once("operator".to_string()).chain((1..=5).map(|i| format!("uav{i}"))).collect();

    // Every message of the run was heard, and decoded (`errors` is empty, checked in `report`).
    // Virtual time: nothing on tx or rx; the envelopes travel inside the Grants and the Dones.
    assert_eq!((count(counts, "tx"), count(counts, "rx"), count(counts, "start"), count(counts, "end")), (0, 0, 0, 1));
    // Netem's progress: rising, and last at the end plus one physics step (every instant stepped).
    let passed: Vec<u64> = report["passed_ns"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect();
    assert!(passed.len() >= 2 && passed.windows(2).all(|w| w[0] < w[1]), "clock/passed: {passed:?}");
    let s = teleswarm_config::default_scenario();
    let step_ns = 1_000_000_000 / u64::from(s.time.physics_rate_hz());
    assert_eq!(passed.last().copied(), Some(s.end_time().as_nanos() + step_ns), "the last clock/passed");
    for p in &peers {
        let peer_report = json(&out.join("logs").join(format!("{p}.json")));
        assert_eq!(report["obs_per_peer"][p], peer_report["observed"], "{p}: every observation sample published");
        // The peer's own counts: every physics step it took, every envelope it sent and was handed.
        let steps = count(&report["granted_ns"], p) / 1_000_000 + count(&report["grants_per_peer"], p);
        assert_eq!(steps, count(&peer_report, "ticks"), "{p}: the physics steps its Grants granted");
        let carried_sent: u64 = report["sent"]
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, _)| k.starts_with(&format!("{p}->")))
            .map(|(_, v)| v.as_u64().unwrap())
            .sum();
        assert_eq!(carried_sent + count(&report["queried_sent"], p), count(&peer_report, "sent"), "{p}: sent");
        let handed = |by: &str| -> u64 {
            report[by]
                .as_object()
                .unwrap()
                .iter()
                .filter(|(k, _)| k.ends_with(&format!("->{p}")))
                .map(|(_, v)| v.as_u64().unwrap())
                .sum()
        };
        assert_eq!(handed("delivered") + handed("queried_delivered"), count(&peer_report, "received"), "{p}: received");
    }
    assert_eq!(total(&report["grants_per_peer"]), count(windows, "grants"), "every Grant");
    assert_eq!(total(&report["dones_per_peer"]), count(windows, "grants"), "a Done per Grant");
    let delivered = total(&report["delivered"]) + total(&report["queried_delivered"]);
    assert_eq!(delivered, count(windows, "deliveries"), "every delivery, carried or named");
    let sent = total(&report["sent"]) + total(&report["queried_sent"]);
    assert_eq!(sent, count(windows, "sent"), "every envelope sent, carried or sent as a query");

    // What an observer can see of the negotiation: the reports' bytes; prepares, commits and
    // votes only by name (they travel as queries, docs/wire.md "Queries").
    let bodies = &report["bodies"];
    for body in ["UavState", "MasterCommand", "LeaderFeedback", "TopologyReport"] {
        assert!(count(bodies, body) > 0, "no {body} decoded: {bodies}");
    }
    for body in ["TopologyPrepare", "TopologyVote", "TopologyCommit"] {
        assert_eq!(count(bodies, body), 0, "{body} bytes on a key an observer hears: {bodies}");
    }
    assert!(total(&report["queried_delivered"]) > 0 && total(&report["queried_sent"]) > 0);
    assert!(count(&report, "z_deserialize_checked") > 0, "zenoh.ext.z_deserialize read some envelopes");

    // summary.json's links count the queried messages too (issue 14, item 11): per link, delivered
    // = the envelopes carried in the receiver's Grants + those the Grants name.
    let links = summary["links"].as_object().unwrap();
    let mut link_sent = 0;
    for (link, stats) in links {
        let decoded = count(&report["delivered"], link) + count(&report["queried_delivered"], link);
        assert_eq!(decoded, count(stats, "delivered"), "{link}: delivered");
        assert!(count(&report["sent"], link) <= count(stats, "sent"), "{link}: sent");
        link_sent += count(stats, "sent");
    }
    assert_eq!(link_sent, sent, "the links' sent add up to every envelope sent");

    // docs/summary.md's formula of leader_velocity_tracking_corr, applied by decode.py to the
    // leader's samples on the wire, gives summary.json's figure.
    assert!(count(&report, "leader_samples") > 1, "the leader's samples with a commanded velocity");
    let (py, rs) = (&report["leader_velocity_tracking_corr"], &summary["leader_velocity_tracking_corr"]);
    assert!(
        (py.as_f64().unwrap() - rs.as_f64().unwrap()).abs() <= 1e-12,
        "tracking corr: decode.py {py}, summary {rs}"
    );

    // Ground truth on the wire = the trace on disk, at the instants both have.
    for uav in &peers[1..] {
        let trace = trace_rows(&out.join("trace").join(format!("{uav}.csv")), ["x", "y", "z"]);
        let (last_row_t, _) = *trace.last().expect("trace rows");
        assert_eq!(last_row_t, 170_000_000_000, "{uav}'s trace ends at duration_s");
        let last = &report["last_obs"][uav.as_str()];
        assert_eq!(last["t_ns"].as_u64(), Some(last_row_t), "{uav}: the last decoded obs is the trace's last row");
        assert_matches_trace(&format!("{uav} (last obs)"), last, &trace);
        let aligned = &report["last_obs_aligned"][uav.as_str()];
        assert_matches_trace(&format!("{uav} (last obs on the 50 Hz grid)"), aligned, &trace);
    }
    let trace = trace_rows(&out.join("trace").join("operator.csv"), ["qm_x", "qm_y", "qm_z"]);
    assert_matches_trace("operator (last obs)", &report["last_obs"]["operator"], &trace);

    // The energy block read by Python is the ledger the summary reports (from the same last sample).
    for p in &peers {
        let py = &report["last_obs"][p.as_str()]["energy"];
        let rs = &summary["energy"]["peers"][p.as_str()];
        for (py_key, rs_key) in
            [("tx_joules", "tx_j"), ("rx_joules", "rx_j"), ("tx_bits", "tx_bits"), ("rx_bits", "rx_bits")]
        {
            assert_eq!(py[py_key], rs[rs_key], "{p}: {py_key} decoded by Python vs summary.json {rs_key}");
        }
        let links = py["links"].as_object().unwrap();
        let sum: u64 =
            links.iter().filter(|(k, _)| k.starts_with("tx:")).map(|(_, v)| v["bits"].as_u64().unwrap()).sum();
        assert_eq!(Some(sum), py["tx_bits"].as_u64(), "{p}: the links add up to the total");
        assert!(sum > 0, "{p} sent nothing: {py}");
    }
}
