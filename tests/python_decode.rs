//! A reader in another language, with nothing but docs/wire.md: `tests/python/decode_live.py`
//! listens to a live Zenoh run with the `eclipse-zenoh` package and decodes the observation
//! samples and the envelopes with Python's `struct`. Its last positions must be the run's trace.
//!
//! Skipped (with a message in `cargo test`'s output) when `python3 -c "import zenoh"` fails; CI
//! installs the package and sets `TELESWARM_REQUIRE_ALL_TESTS`, which makes the skip a failure
//! (`tests/common/skip.rs`).

mod common;
use common::{Reaped, free_loopback_port, skip};

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn python_has_zenoh() -> bool {
    Command::new("python3")
        .args(["-c", "import zenoh"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// `3.020000000` -> 3_020_000_000: the trace's time column is exact decimal seconds.
fn parse_t_ns(s: &str) -> u64 {
    let (secs, frac) = s.split_once('.').unwrap_or((s, "0"));
    let frac = format!("{frac:0<9}");
    secs.parse::<u64>().unwrap() * 1_000_000_000 + frac[..9].parse::<u64>().unwrap()
}

/// The trace rows of one UAV: (t_ns, position).
fn trace_positions(path: &Path) -> Vec<(u64, [f64; 3])> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (ct, cx, cy, cz) = (col("t_s"), col("x"), col("y"), col("z"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let v = |c: usize| f[c].parse::<f64>().unwrap();
            (parse_t_ns(f[ct]), [v(cx), v(cy), v(cz)])
        })
        .collect()
}

fn position(v: &serde_json::Value) -> [f64; 3] {
    let a = v["position_m"].as_array().unwrap_or_else(|| panic!("no position in {v}"));
    assert_eq!(a.len(), 3, "{v}");
    [a[0].as_f64().unwrap(), a[1].as_f64().unwrap(), a[2].as_f64().unwrap()]
}

fn assert_matches_trace(what: &str, obs: &serde_json::Value, trace: &[(u64, [f64; 3])]) {
    let t = obs["t_ns"].as_u64().unwrap();
    let row = trace.iter().find(|(tt, _)| *tt == t).unwrap_or_else(|| panic!("{what}: no trace row at t = {t} ns"));
    let p = position(obs);
    for k in 0..3 {
        assert!((p[k] - row.1[k]).abs() <= 1e-9, "{what} at t = {t} ns: decoded {p:?}, trace {:?}", row.1);
    }
}

#[test]
fn python_decodes_a_live_run_with_only_the_wire_doc() {
    if !python_has_zenoh() {
        let why = "eclipse-zenoh not installed (python3 -m pip install 'eclipse-zenoh==1.10.*')";
        skip::skip("python_decodes_a_live_run_with_only_the_wire_doc", why);
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/decode_live.py");
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port());
    let py_err = dir.path().join("decode_live.stderr");
    let mut python = Reaped(
        Command::new("python3")
            .args([script, "--listen", &endpoint, "--run-prefix", "teleswarm/*", "--seconds", "600"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&py_err).unwrap())
            .spawn()
            .expect("python3 starts"),
    );
    let stdout = python.0.stdout.take().unwrap();
    let (lines_tx, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if lines_tx.send(line.unwrap_or_default()).is_err() {
                break;
            }
        }
    });
    let py_stderr = || std::fs::read_to_string(&py_err).unwrap_or_default();
    let ready = lines.recv_timeout(Duration::from_secs(60));
    assert_eq!(ready.as_deref().ok(), Some("ready"), "decode_live.py did not get ready; stderr:\n{}", py_stderr());

    let out = dir.path().join("run");
    let run_log = dir.path().join("run.log");
    let mut run = Reaped(
        common::teleswarm()
            .args(["run", "--transport", "zenoh", "--clock", "virtual", "--observer", &endpoint])
            .args(["--set", "duration_s=3", "--set", "metrics.final_hover_s=1", "--out"])
            .arg(&out)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&run_log).unwrap())
            .stderr(std::fs::File::create(dir.path().join("run.stderr")).unwrap())
            .spawn()
            .expect("teleswarm starts"),
    );
    let deadline = Instant::now() + Duration::from_secs(600);
    let status = loop {
        if let Some(s) = run.0.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "the zenoh run did not end within 10 minutes");
        std::thread::sleep(Duration::from_millis(50));
    };
    let run_stderr = std::fs::read_to_string(dir.path().join("run.stderr")).unwrap_or_default();
    assert!(status.success(), "teleswarm run failed ({status}):\n{run_stderr}");

    let line = lines
        .recv_timeout(Duration::from_secs(60))
        .unwrap_or_else(|e| panic!("no report from decode_live.py ({e}); stderr:\n{}", py_stderr()));
    let py_status = {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(s) = python.0.try_wait().unwrap() {
                break s;
            }
            assert!(Instant::now() < deadline, "decode_live.py did not exit after its report");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    println!("decode_live.py: {line}");
    let report: serde_json::Value =
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}\nstderr:\n{}", py_stderr()));
    assert_eq!(report["errors"], serde_json::json!([]), "decode errors");
    assert!(py_status.success(), "decode_live.py exited with {py_status}; stderr:\n{}", py_stderr());
    assert_eq!(report["runs"].as_array().unwrap().len(), 1, "one run heard: {}", report["runs"]);
    assert_eq!(report["run_ids"].as_array().unwrap().len(), 1, "one run id: {}", report["run_ids"]);
    assert_eq!(report["counts"]["end"], 1, "clock/end heard once");

    let uavs: Vec<String> = (1..=5).map(|i| format!("uav{i}")).collect();
    for peer in uavs.iter().map(String::as_str).chain(["operator"]) {
        let n = report["obs_per_peer"][peer].as_u64().unwrap_or(0);
        assert!(n > 0, "no observation sample of {peer} decoded");
    }
    // Virtual time: the envelopes travel inside the clock messages, and the observers' copies of
    // them are what Python decoded.
    assert!(report["counts"]["tx"] == 0 && report["counts"]["done"].as_u64() > Some(0), "{}", report["counts"]);
    for uav in &uavs {
        let n = report["delivered_per_dst"][uav].as_u64().unwrap_or(0);
        assert!(n > 0, "no envelope carried to {uav} in a Grant decoded");
        let n = report["tx_per_src"][uav].as_u64().unwrap_or(0);
        assert!(n > 0, "no envelope from {uav} decoded");
        let kept = report["envelopes"][uav].as_array().unwrap();
        assert!(!kept.is_empty(), "no envelope of {uav} reported");
        for e in kept {
            assert_eq!(e["src"], uav.as_str(), "{e}");
            assert!(e["seq"].is_u64() && e["sent_at_ns"].is_u64(), "{e}");
            if e["body"] == "UavState" {
                assert!(position(e).iter().all(|x| x.is_finite()), "{e}");
            }
        }
    }

    // Ground truth on the wire = the trace on disk, at the instants both have.
    for uav in &uavs {
        let trace = trace_positions(&out.join("trace").join(format!("{uav}.csv")));
        let (last_row_t, _) = *trace.last().expect("trace rows");
        assert_eq!(last_row_t, 3_000_000_000, "{uav}'s trace ends at t = 3 s");
        let last = &report["last_obs"][uav.as_str()];
        assert_eq!(last["t_ns"].as_u64(), Some(last_row_t), "{uav}: the last decoded obs is the trace's last row");
        assert_matches_trace(&format!("{uav} (last obs)"), last, &trace);
        let aligned = &report["last_obs_aligned"][uav.as_str()];
        assert_eq!(aligned["t_ns"].as_u64().unwrap() % 20_000_000, 0);
        assert_matches_trace(&format!("{uav} (last obs on the 50 Hz grid)"), aligned, &trace);
    }

    // The energy block read by Python is the ledger the summary reports (from the same last sample).
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for peer in uavs.iter().map(String::as_str).chain(["operator"]) {
        let py = &report["last_obs"][peer]["energy"];
        let rs = &summary["energy"]["peers"][peer];
        for (py_key, rs_key) in
            [("tx_joules", "tx_j"), ("rx_joules", "rx_j"), ("tx_bits", "tx_bits"), ("rx_bits", "rx_bits")]
        {
            assert_eq!(py[py_key], rs[rs_key], "{peer}: {py_key} decoded by Python vs summary.json {rs_key}");
        }
        assert!(py["tx_bits"].as_u64().unwrap() > 0, "{peer} sent nothing: {py}");
        let links = py["links"].as_object().unwrap();
        let sum: u64 =
            links.iter().filter(|(k, _)| k.starts_with("tx:")).map(|(_, v)| v["bits"].as_u64().unwrap()).sum();
        assert_eq!(Some(sum), py["tx_bits"].as_u64(), "{peer}: the links add up to the total");
    }
}
