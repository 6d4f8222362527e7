//! One validation (issue 12, item 4): every key of the resolved default scenario, each given a
//! few hostile values. Whenever what `run` builds before its first step refuses the scenario
//! (every peer, netem's relay, the in-process driver, the metrics recorder, and the resolved
//! scenario.toml the Zenoh peers reload), `check`'s validation (loading + `check::preflight`)
//! must refuse it first, naming the file and a key of the scenario. No simulation is run.

use std::collections::BTreeSet;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use teleswarm::InProcessDriver;
use teleswarm::metrics::MetricsRecorder;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, Scenario, default_scenario, load_str, load_str_with};

const FILE: &str = "walk.toml";

/// One override: a `--set` key and the TOML text of its value.
struct Case {
    key: String,
    value: String,
}

/// The hostile values of one leaf: negative, zero, huge, tiny, NaN where numeric; empty and
/// unknown where a string; the wrong type everywhere.
fn hostile(v: &toml::Value) -> Vec<String> {
    let v: &[&str] = match v {
        toml::Value::Float(_) => &["-1.0", "0.0", "1e300", "-1e300", "1e-300", "1e7", "nan", "\"x\""],
        toml::Value::Integer(_) => &["-1", "0", "9223372036854775807", "4294967296", "65536", "1.5", "\"x\""],
        toml::Value::String(_) => &["\"\"", "\"x\"", "1"],
        toml::Value::Boolean(_) => &["\"x\"", "1"],
        toml::Value::Array(_) => &["[]", "\"x\""],
        _ => &["\"x\""],
    };
    v.iter().map(|s| s.to_string()).collect()
}

/// Every leaf path of `v` as `--set` keys with their hostile values. An array of numbers inside
/// an array (`formation.template_m[2]`) is set whole, with one element replaced at a time.
fn walk(v: &toml::Value, path: &str, out: &mut Vec<Case>) {
    let push = |out: &mut Vec<Case>, key: &str, value: String| out.push(Case { key: key.to_string(), value });
    match v {
        toml::Value::Table(t) => {
            for (k, child) in t {
                walk(child, &if path.is_empty() { k.clone() } else { format!("{path}.{k}") }, out);
            }
        }
        toml::Value::Array(a) => {
            for h in hostile(v) {
                push(out, path, h);
            }
            for (i, child) in a.iter().enumerate() {
                match child {
                    toml::Value::Array(inner) => {
                        for (k, x) in inner.iter().enumerate() {
                            for h in hostile(x) {
                                let mut parts: Vec<String> = inner.iter().map(|e| e.to_string()).collect();
                                parts[k] = h;
                                push(out, &format!("{path}[{i}]"), format!("[{}]", parts.join(", ")));
                            }
                        }
                    }
                    _ => walk(child, &format!("{path}[{i}]"), out),
                }
            }
        }
        leaf => {
            for h in hostile(leaf) {
                push(out, path, h);
            }
        }
    }
}

/// What `run` builds before its first step; the first refusal (or panic), if any.
fn run_would_refuse(s: &Scenario) -> Option<String> {
    let built = catch_unwind(AssertUnwindSafe(|| -> Result<(), String> {
        // The in-process driver builds the operator, every UAV and the relay, as the Zenoh
        // peers do in their processes (OperatorPeer::new, AgentPeer::new, Relay::new).
        InProcessDriver::new(s).map_err(|e| format!("inproc driver: {e:#}"))?;
        MetricsRecorder::new(s).map_err(|e| format!("metrics: {e}"))?;
        // The Zenoh peers load the resolved scenario.toml the supervisor writes.
        let resolved = s.to_toml();
        load_str(&resolved, "scenario.toml", Path::new(".")).map_err(|e| format!("resolved: {e}"))?;
        Ok(())
    }));
    match built {
        Ok(Ok(())) => None,
        Ok(Err(e)) => Some(e),
        Err(_) => Some("panicked".into()),
    }
}

/// `check`'s verdict: `Err(message)` when it refuses (the message must name the file and a key).
fn check_refuses(overrides: &[String]) -> Result<Scenario, teleswarm_config::ConfigError> {
    let s = load_str_with(DEFAULT_SCENARIO_TOML, FILE, Path::new("."), overrides)?;
    teleswarm::check::preflight(&s, FILE)?;
    Ok(s)
}

/// The top-level and second-level tables of the default scenario, for "names a key of it".
fn known_roots() -> BTreeSet<String> {
    let v: toml::Value = toml::from_str(&default_scenario().to_toml()).unwrap();
    v.as_table().unwrap().keys().cloned().collect()
}

#[test]
fn whatever_run_would_refuse_check_refuses_first_with_the_file_and_key() {
    let resolved: toml::Value = toml::from_str(&default_scenario().to_toml()).unwrap();
    let mut cases = Vec::new();
    walk(&resolved, "", &mut cases);
    let keys: BTreeSet<&str> = cases.iter().map(|c| c.key.as_str()).collect();
    let roots = known_roots();
    let (mut by_config, mut by_preflight, mut accepted) = (0, 0, 0);
    let mut gaps = Vec::new();
    for c in &cases {
        let overrides = vec![format!("{}={}", c.key, c.value)];
        match check_refuses(&overrides) {
            Err(e) => {
                // Refused: the message names the file and a key of the scenario (or the override).
                assert!(e.file.starts_with(FILE), "{}={}: {e}", c.key, c.value);
                let root = e.key.split(['.', '[']).next().unwrap_or("");
                assert!(
                    e.key.is_empty() && e.file.contains("--set") || roots.contains(root),
                    "{}={}: the refusal names no key of the scenario: {e}",
                    c.key,
                    c.value
                );
                let plain = load_str_with(DEFAULT_SCENARIO_TOML, FILE, Path::new("."), &overrides);
                if plain.is_ok() { by_preflight += 1 } else { by_config += 1 }
            }
            Ok(s) => {
                accepted += 1;
                if let Some(why) = run_would_refuse(&s) {
                    gaps.push(format!("{}={}: check accepts, run refuses: {why}", c.key, c.value));
                }
            }
        }
    }
    eprintln!(
        "{} keys, {} cases: {by_config} refused by config validation, {by_preflight} by check's preflight, {accepted} accepted",
        keys.len(),
        cases.len()
    );
    assert!(gaps.is_empty(), "{} gaps:\n{}", gaps.len(), gaps.join("\n"));
    // The walk must stay a walk: the default scenario has a few hundred leaves.
    assert!(keys.len() > 150 && cases.len() > 1000, "{} keys, {} cases", keys.len(), cases.len());
    assert!(by_preflight > 0, "some refusals only a dry build of the peers can find");
}
