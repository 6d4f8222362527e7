//! Parsing: text -> TOML value (non-finite check) -> typed scenario (path-aware errors) -> validation.

use crate::{ConfigError, DelayProcess, Scenario, validate};
use std::path::{Path, PathBuf};

/// The embedded default: byte-identical to `config/scenarios/paper.toml`.
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../scenarios/paper.toml");
pub const DEFAULT_SCENARIO_LABEL: &str = "<embedded default: config/scenarios/paper.toml>";

/// The embedded default scenario, validated.
pub fn default_scenario() -> Scenario {
    load_str(DEFAULT_SCENARIO_TOML, DEFAULT_SCENARIO_LABEL, Path::new("."))
        .expect("the embedded default scenario is valid (a test checks it)")
}

pub fn load_file(path: &Path) -> Result<Scenario, ConfigError> {
    let label = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: label.clone(),
        key: String::new(),
        problem: format!("cannot read the scenario: {e}"),
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    load_str(&text, &label, &base)
}

/// Parses and validates scenario text; `base_dir` resolves relative trace files, which are
/// made absolute so that the resolved scenario stays valid wherever it is written.
pub fn load_str(text: &str, file: &str, base_dir: &Path) -> Result<Scenario, ConfigError> {
    let err = |key: String, problem: String| ConfigError { file: file.to_string(), key, problem };
    let value: toml::Table = text.parse().map_err(|e: toml::de::Error| err(String::new(), one_line(&e.to_string())))?;
    if let Some(key) = first_non_finite(&toml::Value::Table(value.clone()), String::new()) {
        return Err(err(key, "numbers must be finite (nan and inf are not allowed)".into()));
    }
    let mut scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(value)).map_err(|e| {
        let key = e.path().to_string();
        let key = if key == "." { String::new() } else { key };
        err(key, one_line(&e.into_inner().to_string()))
    })?;
    resolve_paths(&mut scenario, base_dir);
    validate::validate(&scenario).map_err(|(key, problem)| err(key, problem))?;
    Ok(scenario)
}

fn one_line(s: &str) -> String {
    s.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

fn first_non_finite(v: &toml::Value, path: String) -> Option<String> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Some(path),
        toml::Value::Table(t) => t
            .iter()
            .find_map(|(k, v)| first_non_finite(v, if path.is_empty() { k.clone() } else { format!("{path}.{k}") })),
        toml::Value::Array(a) => a.iter().enumerate().find_map(|(i, v)| first_non_finite(v, format!("{path}[{i}]"))),
        _ => None,
    }
}

fn resolve_paths(s: &mut Scenario, base: &Path) {
    let net = &mut s.network;
    let processes = [&mut net.master_to_leader.delay, &mut net.leader_to_master.delay, &mut net.uav_to_uav.delay]
        .into_iter()
        .chain(net.links.iter_mut().map(|l| &mut l.delay));
    for p in processes {
        if let DelayProcess::Trace { file, .. } = p {
            if file.is_relative() {
                let joined = base.join(&*file);
                *file = std::fs::canonicalize(&joined).unwrap_or(joined);
            }
        }
    }
}
