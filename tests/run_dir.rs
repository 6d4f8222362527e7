//! Run directories never lose data: an existing `--out` is refused unless `--force` (and even
//! then only an earlier run's directory is replaced), and a run name must be one path component.

use std::path::Path;
use std::process::Output;

mod common;

/// `teleswarm ARGS` in `dir`, a short in-process run when ARGS start with `run`.
fn teleswarm(dir: &Path, args: &[&str]) -> Output {
    common::teleswarm().current_dir(dir).args(args).output().unwrap()
}

fn short_run(dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["run", "--transport", "inproc", "--set", "duration_s=25"];
    args.extend(extra);
    teleswarm(dir, &args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The entries of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn an_existing_non_empty_out_is_refused_and_left_as_it_was() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), "years of work").unwrap();
    let o = short_run(tmp.path(), &["--out", "out"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one message, and no run announced: {err}");
    assert!(err.contains("--out out") && err.contains("not empty") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(out.join("thesis.tex")).unwrap(), "years of work");
    assert_eq!(entries(tmp.path()), ["out"], "no staging left");
    // Even --force does not delete what is not a run.
    let o = short_run(tmp.path(), &["--out", "out", "--force"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("not a run directory"), "{err}");
    assert_eq!(entries(&out), ["thesis.tex"]);
    assert_eq!(entries(tmp.path()), ["out"]);
}

#[test]
fn an_empty_out_is_used_and_force_replaces_an_earlier_run() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir(tmp.path().join("out")).unwrap();
    let o = short_run(tmp.path(), &["--out", "out", "--seed", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = |dir: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap()
    };
    assert_eq!(summary(tmp.path())["seed"], 1);
    // A second run into it: refused, the first run's results stay.
    let o = short_run(tmp.path(), &["--out", "out", "--seed", "2"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(summary(tmp.path())["seed"], 1);
    // With --force: replaced, and nothing of the old one is left beside it.
    let o = short_run(tmp.path(), &["--out", "out", "--seed", "2", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(tmp.path())["seed"], 2);
    assert_eq!(entries(tmp.path()), ["out"]);
}

#[test]
fn force_is_documented_in_the_help() {
    let help = String::from_utf8_lossy(&teleswarm(Path::new("."), &["run", "--help"]).stdout).into_owned();
    assert!(help.contains("--force") && help.contains("refused unless --force"), "{help}");
}

#[test]
fn run_names_that_are_not_one_path_component_are_refused_by_check_and_run() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir(tmp.path().join("runs")).unwrap();
    std::fs::write(tmp.path().join("runs/earlier"), "an earlier run").unwrap();
    for name in ["", "../../x", "/abs", "a/b", "..", ".hidden", "a\\\\b"] {
        let set = format!("name=\"{name}\"");
        for cmd in [vec!["check", "--set", &set], vec!["run", "--transport", "inproc", "--set", &set]] {
            let o = teleswarm(tmp.path(), &cmd);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{cmd:?}: {err}");
            assert_eq!(err.trim().lines().count(), 1, "{cmd:?}: one message: {err}");
            assert!(err.contains("name") && err.contains("one path component"), "{cmd:?}: {err}");
        }
    }
    assert_eq!(entries(tmp.path()), ["runs"], "nothing was written outside runs/");
    assert_eq!(entries(&tmp.path().join("runs")), ["earlier"], "nothing was written or deleted in runs/");
    // A plain name is fine.
    let o = teleswarm(tmp.path(), &["check", "--set", "name=\"paper-2\""]);
    assert!(o.status.success(), "{}", stderr(&o));
}
