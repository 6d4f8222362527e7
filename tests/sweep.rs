//! `teleswarm sweep`: the grid, the CSV's rows and columns, determinism, and bad input.

use std::path::Path;
use std::process::Output;

mod common;
use common::teleswarm;

/// Short runs: 3 s simulated with a 1 s final hover (the metrics need hover <= duration).
const SHORT: [&str; 4] = ["--set", "duration_s=3", "--set", "metrics.final_hover_s=1"];

fn sweep(out: &Path, extra: &[&str]) -> Output {
    teleswarm().arg("sweep").args(SHORT).args(extra).arg("--out").arg(out).output().unwrap()
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(!text.contains('"'), "no quoted field expected in this grid: {text}");
    let mut lines = text.lines().map(|l| l.split(',').map(String::from).collect::<Vec<_>>());
    let header = lines.next().unwrap();
    (header, lines.collect())
}

/// The CSV without its last column (`wall_time_s`, the only one that is not deterministic).
fn without_wall_time(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap().lines().map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n").collect()
}

#[test]
fn a_sweep_has_one_row_per_grid_point_and_the_same_csv_whatever_the_workers() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = ["--set", "gains.k_c=0.06,0.08", "--set", "obstacles.field=flux,potential", "--seeds", "2"];
    let a = tmp.path().join("a");
    let out = sweep(&a, &[&grid[..], &["--jobs", "2"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("8 runs in") && stdout.contains("sweep.csv"), "{stdout}");

    let (header, rows) = read_csv(&a.join("sweep.csv"));
    assert_eq!(header[..6], ["run", "seed", "duration_s", "metrics.final_hover_s", "gains.k_c", "obstacles.field"]);
    assert_eq!(header.last().map(String::as_str), Some("wall_time_s"));
    for c in ["formation_rms_error_m", "min_inter_uav_distance_m", "energy.total_j", "trace_sha256", "sim_time_s"] {
        assert!(header.iter().any(|h| h == c), "no column {c}: {header:?}");
    }
    assert!(header.iter().any(|h| h == "final_positions_m.uav1.0"), "arrays flattened with an index");
    assert!(header.iter().any(|h| h.starts_with("energy.peers.uav2.")), "nested objects flattened with dots");
    for c in ["seed", "wall_time_s"] {
        assert_eq!(header.iter().filter(|h| *h == c).count(), 1, "{c} once");
    }
    assert_eq!(rows.len(), 2 * 2 * 2, "the product of the lists times the seeds");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let mut expected = Vec::new();
    for k_c in ["0.06", "0.08"] {
        for field in ["flux", "potential"] {
            for seed in ["1", "2"] {
                expected.push((seed, k_c, field));
            }
        }
    }
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "row {i}");
        assert_eq!(r[0], i.to_string());
        assert_eq!((r[1].as_str(), r[4].as_str(), r[5].as_str()), expected[i], "row {i}");
        assert_eq!(r[col("sim_time_s")], "3.0");
        assert_eq!(r[col("field")], r[5], "the summary's own field label agrees");
        assert_eq!(r[col("trace_sha256")].len(), 64);
    }
    let hashes: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[col("trace_sha256")].as_str()).collect();
    assert_eq!(hashes.len(), rows.len(), "every grid point is a different run");

    // A row is exactly what `teleswarm run` gives for that point.
    let single = tmp.path().join("single");
    let out = teleswarm()
        .args(["run", "--transport", "inproc", "--seed", "2"])
        .args(SHORT)
        .args(["--set", "gains.k_c=0.08", "--set", "obstacles.field=flux", "--out"])
        .arg(&single)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(single.join("summary.json")).unwrap()).unwrap();
    assert_eq!(Some(rows[5][col("trace_sha256")].as_str()), s["trace_sha256"].as_str());
    assert_eq!(rows[5][col("formation_rms_error_m")], s["formation_rms_error_m"].to_string());

    // The same command with one worker: the same bytes but for the wall time.
    let b = tmp.path().join("b");
    let out = sweep(&b, &[&grid[..], &["--jobs", "1"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(without_wall_time(&a.join("sweep.csv")), without_wall_time(&b.join("sweep.csv")));

    // DIR holds the CSV, the grid and the resolved base scenario, and no run directories.
    let mut names: Vec<String> =
        std::fs::read_dir(&a).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["scenario.toml", "sweep.csv", "sweep.json"]);
    let base = teleswarm_config::load_file(&a.join("scenario.toml")).unwrap();
    assert_eq!((base.name.as_str(), base.duration_s, base.seed), ("paper", 170.0, 1));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(meta["runs"], 8);
    assert_eq!(meta["seeds"], serde_json::json!([1, 2]));
    assert_eq!(meta["columns"].as_array().unwrap().len(), header.len());
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 3, "no staging directory left behind: {left:?}");
}

#[test]
fn keep_runs_keeps_every_run_directory_and_first_seed_moves_the_seeds() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("kept");
    let out = sweep(&out_dir, &["--seeds", "2", "--first-seed", "41", "--keep-runs"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (header, rows) = read_csv(&out_dir.join("sweep.csv"));
    assert_eq!(header[..4], ["run", "seed", "duration_s", "metrics.final_hover_s"]);
    let seeds: Vec<&str> = rows.iter().map(|r| r[1].as_str()).collect();
    assert_eq!(seeds, ["41", "42"]);
    let sha = header.iter().position(|h| h == "trace_sha256").unwrap();
    for (i, r) in rows.iter().enumerate() {
        let dir = out_dir.join(format!("runs/{i:04}"));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["trace_sha256"].as_str(), Some(r[sha].as_str()));
        assert_eq!(s["seed"].as_u64(), Some(41 + i as u64));
        assert!(dir.join("trace/uav1.csv").exists());
    }
}

#[test]
fn bad_sweep_input_gets_one_message_and_nothing_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("out");
    for (args, wants) in [
        (&["--set", "gains.k_x=1,2"][..], &["gains.k_x", "unknown field"][..]),
        (&["--set", "gains.k_c=0.08,-1"][..], &["sweep run", "gains.k_c=-1", "> 0", "nothing was run"][..]),
        (&["--set", "gains.k_c="][..], &["--set gains.k_c=", "empty"][..]),
        (&["--set", "gains.k_c=0.1,,0.2"][..], &["value 2", "empty"][..]),
        (&["--set", "gains.k_c=[0.1,0.2"][..], &["`]` missing"][..]),
        (&["--set", "gains.k_c"][..], &["KEY=V1,V2"][..]),
        (&["--seeds", "0"][..], &["--seeds", "at least 1"][..]),
        (&["--set", "seed=1,2"][..], &["--seeds"][..]),
        (&["--set", "gains.k_c=0.1", "--set", "gains.k_c=0.2"][..], &["gains.k_c", "twice"][..]),
        (&["--set", "obstacles.field=flux,magnetic"][..], &["obstacles.field=magnetic", "obstacles.field"][..]),
        (&["--jobs", "0"][..], &["--jobs", "at least 1"][..]),
    ] {
        let out = sweep(&out_dir, args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        // The first line announces the sweep when the grid is valid (only --jobs 0 gets there).
        let message: Vec<&str> = err.trim().lines().filter(|l| !l.starts_with("sweeping ")).collect();
        assert_eq!(message.len(), 1, "{args:?}: one message: {err}");
        for w in wants {
            assert!(message[0].contains(w), "{args:?}: `{err}` lacks `{w}`");
        }
        assert!(!out_dir.exists(), "{args:?}: nothing is written for bad input");
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0, "{args:?}: no staging directory left behind");
    }
    // A non-empty --out is refused before anything runs.
    std::fs::create_dir(&out_dir).unwrap();
    std::fs::write(out_dir.join("keep.txt"), "mine").unwrap();
    let out = sweep(&out_dir, &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not empty"));
    assert_eq!(std::fs::read_to_string(out_dir.join("keep.txt")).unwrap(), "mine");
}
