//! The command line: exit statuses and messages a user sees.

use std::process::Command;

fn teleswarm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teleswarm"))
}

#[test]
fn check_passes_on_the_default_scenario() {
    let out = teleswarm().arg("check").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("(22.1)") && text.contains("(22.2)") && text.contains("paper (45)"));
    assert!(text.contains("conservative") && text.contains("uav5") && text.contains("all conditions hold"));
}

#[test]
fn check_fails_when_a_condition_fails_unless_expected() {
    let out = teleswarm().args(["check", "--set", "gains.beta=0.5"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stdout));
    assert!(String::from_utf8_lossy(&out.stdout).contains("FAIL"));
    let out = teleswarm()
        .args(["check", "--set", "gains.beta=0.5", "--set", "stability.expect_unstable=true"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
}

#[test]
fn a_bad_scenario_gets_one_message_and_nothing_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, teleswarm_config::DEFAULT_SCENARIO_TOML.replacen("k_s = 1.0", "k_s = -1.0", 1)).unwrap();
    let out_dir = tmp.path().join("out");
    let out = teleswarm().arg("run").arg(&bad).arg("--out").arg(&out_dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "one message: {err}");
    assert!(err.contains("bad.toml") && err.contains("gains.k_s") && err.contains("> 0"), "{err}");
    assert!(!out_dir.exists(), "nothing is written for a bad scenario");
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1, "no staging directory left behind");
}

#[test]
fn an_unknown_override_key_is_named() {
    let out = teleswarm().args(["check", "--set", "gains.k_x=1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--set gains.k_x=1") && err.contains("gains.k_x") && err.contains("unknown field"), "{err}");
}
