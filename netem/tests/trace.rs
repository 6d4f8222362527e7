//! Recorded delay traces: the file's values at the file's times, held, repeated, bounded.

use std::io::Write;
use std::path::PathBuf;
use teleswarm_config::{DelayProcess, DelayTrace, load_delay_trace};
use teleswarm_netem::{DelayModel, NetemError};
use teleswarm_proto::SimTime;

fn trace_file(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let path = dir.path().join(name);
    std::fs::File::create(&path).unwrap().write_all(text.as_bytes()).unwrap();
    path
}

const FILE: &str = "t_s,delay_s\n0.0,0.10\n0.5,0.25\n1.0,0.05\n1.5,0.30\n";

fn model(file: PathBuf, repeat: bool, bound_s: f64) -> Result<DelayModel, NetemError> {
    DelayModel::new(&DelayProcess::Trace { file, repeat }, bound_s, 0)
}

/// The delay in force at t_s, in seconds rounded to the microsecond (the file's values are exact there).
fn at(m: &DelayModel, t_s: f64) -> f64 {
    (m.delay_at(SimTime::from_secs_f64(t_s)).as_nanos() / 1000) as f64 / 1e6
}

#[test]
fn replay_gives_the_files_values_at_the_files_times() {
    let dir = tempfile::tempdir().unwrap();
    let path = trace_file(&dir, "d.csv", FILE);
    let m = model(path.clone(), false, 0.3).unwrap();
    assert_eq!(m.hold(), None);
    let file = load_delay_trace(&path).unwrap();
    for (&t, &d) in file.times_s.iter().zip(&file.delays_s) {
        assert_eq!(m.delay_at(SimTime::from_secs_f64(t)), SimTime::from_secs_f64(d), "at t = {t}");
        // Piecewise constant: the value holds until one nanosecond before the next sample.
        let t_ns = SimTime::from_secs_f64(t).as_nanos();
        assert_eq!(m.delay_at(SimTime::from_nanos(t_ns + 499_999_999)), SimTime::from_secs_f64(d));
    }
    assert_eq!(at(&m, 0.25), 0.10);
    assert_eq!(at(&m, 1.2), 0.05);
    // Without repeat, the last value holds for ever.
    assert_eq!(at(&m, 1.99), 0.30);
    assert_eq!(at(&m, 100.0), 0.30);
}

#[test]
fn a_repeating_trace_loops_over_its_span() {
    let dir = tempfile::tempdir().unwrap();
    let m = model(trace_file(&dir, "d.csv", FILE), true, 0.3).unwrap();
    // The last sample holds as long as the spacing before it (0.5 s): the span is [0, 2) s.
    assert_eq!(at(&m, 1.999_999_999), 0.30);
    for cycle in 1..4 {
        let c = 2.0 * cycle as f64;
        assert_eq!([at(&m, c), at(&m, c + 0.5), at(&m, c + 1.0), at(&m, c + 1.5)], [0.10, 0.25, 0.05, 0.30]);
        assert_eq!(at(&m, c + 0.49), 0.10);
    }
    // A trace that starts late: the first value holds before it, and the loop is [1, 3) s.
    let late = model(trace_file(&dir, "late.csv", "t_s,delay_s\n1.0,0.2\n2.0,0.4\n"), true, 0.4).unwrap();
    assert_eq!(
        [at(&late, 0.0), at(&late, 1.0), at(&late, 2.0), at(&late, 3.0), at(&late, 4.0)],
        [0.2, 0.2, 0.4, 0.2, 0.4]
    );
}

#[test]
fn a_trace_stays_within_its_bound_and_a_trace_above_it_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = trace_file(&dir, "d.csv", FILE);
    let m = model(path.clone(), true, 0.3).unwrap();
    assert!((0..100_000u64).all(|k| m.delay_at(SimTime::from_nanos(k * 123_457)) <= m.bound()));
    let e = model(path, true, 0.29).unwrap_err();
    assert!(e.to_string().contains("exceeds delay_bound_s"), "{e}");
    // A file that cannot be read or parsed is an error naming the file.
    let bad = trace_file(&dir, "bad.csv", "t_s,delay_s\n0.0,0.1\n0.0,0.2\n");
    let e = model(bad, false, 1.0).unwrap_err();
    assert!(matches!(&e, NetemError::Trace(m) if m.contains("bad.csv")), "{e}");
    assert!(matches!(model(dir.path().join("missing.csv"), false, 1.0), Err(NetemError::Trace(_))));
}

#[test]
fn an_in_memory_trace_replays_the_same_way() {
    let t = DelayTrace { times_s: vec![0.0, 0.01], delays_s: vec![0.002, 0.004] };
    let m = DelayModel::from_trace(&t, true, 0.004).unwrap();
    let got: Vec<u64> = (0..6).map(|k| m.delay_at(SimTime::from_millis(5 * k)).as_nanos() / 1_000_000).collect();
    assert_eq!(got, [2, 2, 4, 4, 2, 2]);
    assert!(DelayModel::from_trace(&t, true, 0.003).is_err());
}
