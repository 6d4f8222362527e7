//! Live operator input (`operator.input = "zenoh"`, docs/wire.md "Live operator input"): a
//! Python publisher, `tests/python/steer.py` with the `eclipse-zenoh` package, steers the leader
//! of a short wall-time run, then stops publishing.
//!
//! One run serves both live tests: 1-4 s the target is 30 mm forward, 4-7 s 20 mm right and
//! 10 mm up, then nothing until the end at 10 s. Skipped (with a message) without Python's zenoh,
//! which CI installs (`.ci/run`), where the skip is a failure.

mod common;
use common::{Reaped, free_loopback_port, python_has_zenoh, skip};

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

const STEER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/steer.py");
/// k_n of the default scenario (gains.k_n, 1/s): r_s = k_n q_m (ERRATA eq. 14).
const K_N: f64 = 10.0;
/// operator.hand.stiffness_n_m of the default scenario.
const HAND_STIFFNESS_N_M: f64 = 250.0;
/// operator.live.timeout_s and failsafe.command_timeout_s of the default scenario.
const INPUT_TIMEOUT_S: f64 = 0.25;
const COMMAND_TIMEOUT_S: f64 = 1.0;
const PHASES: [(f64, f64, [f64; 3]); 2] = [(1.0, 4.0, [0.03, 0.0, 0.0]), (4.0, 7.0, [0.0, -0.02, 0.01])];
const DURATION_S: f64 = 10.0;

struct SteeredRun {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    python: Value,
}

/// The one steered run, or None (and a skip) without Python's zenoh.
fn steered_run(test: &str) -> Option<&'static SteeredRun> {
    static RUN: OnceLock<Option<SteeredRun>> = OnceLock::new();
    let run = RUN.get_or_init(|| python_has_zenoh().then(start_steered_run)).as_ref();
    if run.is_none() {
        skip::skip(test, "eclipse-zenoh not installed (python3 -m pip install 'eclipse-zenoh==1.10.*')");
    }
    run
}

fn start_steered_run() -> SteeredRun {
    let tmp = tempfile::tempdir().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port());
    let phases: Vec<String> = PHASES.iter().map(|(a, b, p)| format!("{a}:{b}:{},{},{}", p[0], p[1], p[2])).collect();
    let stderr = tmp.path().join("steer.stderr");
    let mut py = Command::new("python3");
    py.args([STEER, "--listen", &endpoint, "--rate-hz", "50", "--seconds", "600"]);
    for p in &phases {
        py.args(["--phase", p]);
    }
    let mut child =
        Reaped(py.stdout(Stdio::piped()).stderr(std::fs::File::create(&stderr).unwrap()).spawn().expect("python3"));
    let mut lines = BufReader::new(child.0.stdout.take().unwrap()).lines();
    let ready = lines.next().map(|l| l.unwrap_or_default());
    assert_eq!(ready.as_deref(), Some("ready"), "{}", std::fs::read_to_string(&stderr).unwrap_or_default());

    let dir = tmp.path().join("run");
    let out = common::teleswarm()
        .args(["run", "--clock", "wall", "--observer", &endpoint, "--out"])
        .arg(&dir)
        .args(["--set", "operator.input=\"zenoh\"", "--set", &format!("duration_s={DURATION_S}")])
        .args(["--set", "metrics.final_hover_s=1"])
        .stdin(Stdio::null())
        .output()
        .expect("teleswarm starts");
    assert!(out.status.success(), "teleswarm run failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let line = lines.next().expect("steer.py's report").unwrap();
    let python: Value = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line}"));
    let _ = child.0.wait_timeout_or_kill(Duration::from_secs(30));
    SteeredRun { _tmp: tmp, dir, python }
}

trait WaitOrKill {
    fn wait_timeout_or_kill(&mut self, d: Duration) -> std::io::Result<()>;
}

impl WaitOrKill for std::process::Child {
    fn wait_timeout_or_kill(&mut self, d: Duration) -> std::io::Result<()> {
        let deadline = std::time::Instant::now() + d;
        while self.try_wait()?.is_none() {
            if std::time::Instant::now() > deadline {
                return self.kill();
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(())
    }
}

/// A trace: its header's columns by name, and its rows.
struct Trace {
    cols: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Trace {
    fn read(path: &Path) -> Trace {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut lines = text.lines();
        let cols = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines.map(|l| l.split(',').map(|f| f.parse().unwrap()).collect()).collect();
        Trace { cols, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.cols.iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"))
    }

    /// The mean of three columns over rows with t in [from, to].
    fn mean(&self, names: [&str; 3], from: f64, to: f64) -> [f64; 3] {
        let (t, c) = (self.col("t_s"), names.map(|n| self.col(n)));
        let rows: Vec<&Vec<f64>> = self.rows.iter().filter(|r| r[t] >= from && r[t] <= to).collect();
        assert!(!rows.is_empty(), "no rows in [{from}, {to}]");
        c.map(|i| rows.iter().map(|r| r[i]).sum::<f64>() / rows.len() as f64)
    }

    /// The largest |column| over rows with t in [from, to], of any of three columns.
    fn max_abs(&self, names: [&str; 3], from: f64, to: f64) -> f64 {
        let (t, c) = (self.col("t_s"), names.map(|n| self.col(n)));
        self.rows.iter().filter(|r| r[t] >= from && r[t] <= to).flat_map(|r| c.map(|i| r[i].abs())).fold(0.0, f64::max)
    }
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The leader's velocity follows the published stylus: its commanded r_s is k_n times the
/// operator's q_m (the sign and the gain of the mapping), the stylus sits on the published target
/// (off it only by what the force to feel pushes against the hand's spring), and the leader flies
/// at r_s. Bad samples are refused and counted, and the force to feel comes back at its rate.
#[test]
fn a_python_publisher_steers_the_leader() {
    let Some(run) = steered_run("a_python_publisher_steers_the_leader") else { return };
    let (op, leader) = (Trace::read(&run.dir.join("trace/operator.csv")), Trace::read(&run.dir.join("trace/uav1.csv")));
    for (_, to, target) in PHASES {
        // The last second of each phase: the leader's time constant is (m + alpha_s)/(k_s + beta)
        // = 0.45 s (config/scenarios/paper.toml), so after 2 s its transient is below 2 %.
        let (a, b) = (to - 1.0, to - 0.05);
        let q = op.mean(["qm_x", "qm_y", "qm_z"], a, b);
        let f_m = op.max_abs(["fm_x", "fm_y", "fm_z"], a, b);
        let r_s = leader.mean(["rref_x", "rref_y", "rref_z"], a, b);
        let v = leader.mean(["vx", "vy", "vz"], a, b);
        let r_max = target.iter().map(|x| (K_N * x).abs()).fold(0.0, f64::max);
        for k in 0..3 {
            // The stylus on the target: the hand's spring against f_m, plus 0.5 mm for the
            // device's own dynamics (friction, gravity compensation).
            assert!(
                (q[k] - target[k]).abs() <= f_m / HAND_STIFFNESS_N_M + 5e-4,
                "[{a}, {b}] s axis {k}: stylus {q:?} m, target {target:?} m, |f_m| <= {f_m} N"
            );
            // The mapping, with the sign: r_s = k_n q_m. The command is q_m of up to one command
            // period (33 ms) plus the link's delay earlier; q_m moves less than 0.5 mm/s here.
            assert!((r_s[k] - K_N * q[k]).abs() <= 2e-3, "[{a}, {b}] s axis {k}: r_s {r_s:?}, k_n q_m {q:?}");
            // The leader at r_s: it is also pulled by the formation's consensus terms (eq. 24),
            // which are not zero in a run too short for the formation to gather (the run's final
            // formation error is about 1 m); they are allowed a quarter of the commanded speed.
            assert!(
                (v[k] - r_s[k]).abs() <= 0.25 * r_max,
                "[{a}, {b}] s axis {k}: leader velocity {v:?} m/s, r_s {r_s:?} m/s"
            );
            if target[k] != 0.0 {
                assert_eq!(v[k].signum(), target[k].signum(), "axis {k}: the leader goes the stylus's way");
            }
        }
    }
    let report = json(&run.dir.join("logs/operator.json"));
    let live = &report["live_input"];
    let py = &run.python;
    for cause in ["version", "length", "out_of_range", "non_finite"] {
        assert_eq!(live[format!("refused_{cause}")], py["bad_sent"][cause], "{cause}: {live}");
    }
    assert_eq!(live["refused_stale"], 0, "{live}");
    let summary = json(&run.dir.join("summary.json"));
    assert_eq!(&summary["wall_clock"]["live_input"], live, "summary.json has the operator's tally");
    // Every valid sample sent was handed to the operator (loopback loses nothing), taken or
    // superseded by a newer one at the same step.
    let handed = live["accepted"].as_u64().unwrap() + live["superseded"].as_u64().unwrap();
    assert_eq!(Some(handed), py["sent"].as_u64(), "{live} {py}");
    // The force to feel: at operator.live.feedback_rate_hz = 100 from 0 to 10 s, 1001 samples;
    // the last is f_m at 10 s, as the trace has it.
    let heard = py["feedback"].as_u64().unwrap();
    assert!((951..=1001).contains(&heard), "feedback samples heard: {py}");
    assert_eq!(py["feedback_seq_increasing"], true);
    assert_eq!(py["feedback_errors"], serde_json::json!([]));
    let last = op.rows.last().unwrap();
    assert_eq!(last[op.col("t_s")], DURATION_S);
    for (k, name) in ["fm_x", "fm_y", "fm_z"].iter().enumerate() {
        let got = py["feedback_last"][k].as_f64().unwrap();
        assert!((got - last[op.col(name)]).abs() <= 1e-12, "{name}: heard {got}, trace {}", last[op.col(name)]);
    }
}

/// When the publisher stops, the input is lost after operator.live.timeout_s: events.csv says
/// so, the target goes home within the command timeout, and the leader holds still.
#[test]
fn when_the_publisher_stops_the_leader_holds_still() {
    let Some(run) = steered_run("when_the_publisher_stops_the_leader_holds_still") else { return };
    let events = std::fs::read_to_string(run.dir.join("events.csv")).unwrap();
    let at = |kind: &str| -> Vec<f64> {
        events
            .lines()
            .filter(|l| l.contains(&format!(",operator,{kind},")))
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect()
    };
    let (live, lost) = (at("input_live"), at("input_lost"));
    assert_eq!(live.len(), 1, "{events}");
    assert_eq!(lost.len(), 1, "{events}");
    assert!((PHASES[0].0..PHASES[0].0 + 0.5).contains(&live[0]), "input_live at {} s", live[0]);
    let stopped = run.python["stopped_at_s"].as_f64().unwrap();
    // The last sample went out at most one period (20 ms) before `stopped`; the loss is the first
    // step more than the timeout after it was handed (the 0.5 s allow a loaded host's lag).
    assert!(
        lost[0] >= stopped - 0.02 + INPUT_TIMEOUT_S && lost[0] <= stopped + INPUT_TIMEOUT_S + 0.5,
        "input_lost at {} s, publisher stopped at {stopped} s",
        lost[0]
    );
    assert_eq!(json(&run.dir.join("logs/operator.json"))["live_input"]["losses"], 1);
    let (op, leader) = (Trace::read(&run.dir.join("trace/operator.csv")), Trace::read(&run.dir.join("trace/uav1.csv")));
    // Home within the command timeout of the stop: q_m under 1 mm, so r_s under 0.01 m/s.
    let home = stopped + COMMAND_TIMEOUT_S;
    assert!(home < DURATION_S - 1.0);
    let q = op.max_abs(["qm_x", "qm_y", "qm_z"], home, DURATION_S);
    assert!(q < 1e-3, "stylus {q} m from home after {home} s");
    assert_eq!(op.max_abs(["ref_x", "ref_y", "ref_z"], lost[0], DURATION_S), 0.0, "the target is home");
    let r_s = leader.max_abs(["rref_x", "rref_y", "rref_z"], home + 0.2, DURATION_S);
    assert!(r_s < 0.01, "the leader's command after the loss: {r_s} m/s");
    // The leader still: 2 s after `home` its 0.3 m/s have decayed by e^(-2/0.45) to 4 mm/s; what
    // is left is the formation's pull (as in the steering test, a quarter of 0.3 m/s at most).
    let v = leader.max_abs(["vx", "vy", "vz"], DURATION_S - 0.5, DURATION_S);
    assert!(v < 0.05, "the leader moves at {v} m/s at the end");
    // Before the stop, it was moving.
    assert!(leader.max_abs(["vx", "vy", "vz"], stopped - 1.0, stopped) > 0.15);
}

/// In virtual time a live input is refused before anything starts, saying why and what is
/// allowed; nothing is written.
#[test]
fn virtual_time_refuses_a_live_input() {
    let tmp = tempfile::tempdir().unwrap();
    for transport in ["zenoh", "inproc"] {
        let dir = tmp.path().join(transport);
        let out = common::teleswarm()
            .args(["run", "--transport", transport, "--set", "operator.input=\"zenoh\"", "--out"])
            .arg(&dir)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{transport}: {err}");
        assert!(
            err.contains("operator.input = \"zenoh\" needs `--clock wall`")
                && err.contains("operator.input = \"script\""),
            "{transport}: {err}"
        );
        assert!(!dir.exists(), "{transport}: a refused run writes nothing");
    }
}
