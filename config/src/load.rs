//! Parsing: text -> TOML value (non-finite check) -> typed scenario (path-aware errors) -> validation.

use crate::limits::MAX_MAGNITUDE;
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
    load_file_with(path, &[])
}

/// Like [`load_file`], with `KEY=VALUE` overrides applied before validation (see [`load_str_with`]).
pub fn load_file_with(path: &Path, overrides: &[String]) -> Result<Scenario, ConfigError> {
    let label = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: label.clone(),
        key: String::new(),
        problem: format!("cannot read the scenario: {e}"),
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    load_str_with(&text, &label, &base, overrides)
}

/// Parses and validates scenario text; `base_dir` resolves relative trace files, which are
/// made absolute so that the resolved scenario stays valid wherever it is written.
pub fn load_str(text: &str, file: &str, base_dir: &Path) -> Result<Scenario, ConfigError> {
    load_str_with(text, file, base_dir, &[])
}

/// Parses scenario text with `KEY=VALUE` overrides (`gains.k_c=0.3`, `obstacles.field=potential`,
/// `uavs[2].initial_position_m=[0,0,1]`). VALUE is read as a TOML value, or as a string if it is
/// not one. The overridden scenario is validated like any other.
pub fn load_str_with(text: &str, file: &str, base_dir: &Path, overrides: &[String]) -> Result<Scenario, ConfigError> {
    // An error on a key that an override set names the override, so the user knows where to look.
    let err = |key: String, problem: String| {
        let set_by = overrides.iter().find(|o| {
            let k = o.split_once('=').map_or(o.as_str(), |(k, _)| k.trim());
            !key.is_empty() && (key == k || key.starts_with(&format!("{k}.")) || key.starts_with(&format!("{k}[")))
        });
        let file = match set_by {
            Some(o) => format!("{file} (--set {o})"),
            None => file.to_string(),
        };
        ConfigError { file, key, problem }
    };
    let mut value: toml::Table =
        text.parse().map_err(|e: toml::de::Error| err(String::new(), one_line(&e.to_string())))?;
    for o in overrides {
        apply_override(&mut value, o).map_err(|(key, problem)| ConfigError {
            file: format!("{file} (--set {o})"),
            key,
            problem,
        })?;
    }
    let whole = toml::Value::Table(value.clone());
    if let Some((key, _)) = first_non_finite(&whole, String::new(), |f| f.is_finite()) {
        return Err(err(key, "numbers must be finite (nan and inf are not allowed)".into()));
    }
    let mut scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(value)).map_err(|e| {
        let key = e.path().to_string();
        let key = if key == "." { String::new() } else { key };
        err(key, one_line(&e.into_inner().to_string()))
    })?;
    resolve_paths(&mut scenario, base_dir);
    validate::validate(&scenario).map_err(|(key, problem)| err(key, problem))?;
    // After validation, so that a key with a limit of its own (duration, coordinates) names it.
    // On the resolved scenario, where every real-valued key is a float: an integer given for one
    // (`gains.k_c = 9223372036854775807`) is checked too, and a resolved scenario.toml always loads.
    let resolved = toml::Value::try_from(&scenario).map_err(|e| err(String::new(), one_line(&e.to_string())))?;
    if let Some((key, v)) = first_non_finite(&resolved, String::new(), |f| f.abs() <= MAX_MAGNITUDE) {
        return Err(err(
            key,
            format!("numbers must be at most {MAX_MAGNITUDE:e} in magnitude (got {v:e}; see docs/scenario.md, Limits)"),
        ));
    }
    Ok(scenario)
}

fn one_line(s: &str) -> String {
    s.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

/// The first float that is not `ok`, with its dotted key.
fn first_non_finite(v: &toml::Value, path: String, ok: fn(f64) -> bool) -> Option<(String, f64)> {
    match v {
        toml::Value::Float(f) if !ok(*f) => Some((path, *f)),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            first_non_finite(v, if path.is_empty() { k.clone() } else { format!("{path}.{k}") }, ok)
        }),
        toml::Value::Array(a) => {
            a.iter().enumerate().find_map(|(i, v)| first_non_finite(v, format!("{path}[{i}]"), ok))
        }
        _ => None,
    }
}

fn resolve_paths(s: &mut Scenario, base: &Path) {
    if let Some(dir) = s.security.credentials.as_mut().filter(|d| d.is_relative()) {
        let joined = base.join(&*dir);
        *dir = std::fs::canonicalize(&joined).unwrap_or(joined);
    }
    let net = &mut s.network;
    let processes = [&mut net.master_to_leader.delay, &mut net.leader_to_master.delay, &mut net.uav_to_uav.delay]
        .into_iter()
        .chain(net.links.iter_mut().map(|l| &mut l.delay));
    for p in processes {
        if let DelayProcess::Trace { file, .. } = p
            && file.is_relative()
        {
            let joined = base.join(&*file);
            *file = std::fs::canonicalize(&joined).unwrap_or(joined);
        }
    }
}

fn apply_override(root: &mut toml::Table, assignment: &str) -> Result<(), (String, String)> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| (assignment.to_string(), "an override is KEY=VALUE, e.g. gains.k_c=0.3".to_string()))?;
    let key = key.trim();
    // An empty key (`--set =3`) or an empty part (`gains..k_c`) names nothing in the scenario.
    if key.split('.').any(|part| part.trim().is_empty()) {
        return Err((
            key.to_string(),
            format!("`{assignment}`: KEY must be a dotted scenario key with no empty part, e.g. gains.k_c=0.3"),
        ));
    }
    let new: toml::Value = format!("v = {}", raw.trim())
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.trim().to_string()));
    let mut parts = key.split('.').peekable();
    let mut table = root;
    while let Some(part) = parts.next() {
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => {
                let i = rest.strip_suffix(']').and_then(|i| i.parse::<usize>().ok());
                (n, Some(i.ok_or_else(|| (key.to_string(), format!("`{part}`: an index is written name[N]")))?))
            }
            None => (part, None),
        };
        let last = parts.peek().is_none();
        let missing = || (key.to_string(), format!("`{name}` does not exist in the scenario"));
        match (index, last) {
            (None, true) => {
                table.insert(name.to_string(), new);
                return Ok(());
            }
            (None, false) => {
                table = table
                    .entry(name.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                    .as_table_mut()
                    .ok_or_else(|| (key.to_string(), format!("`{name}` is not a table")))?;
            }
            (Some(i), _) => {
                let arr = table.get_mut(name).and_then(|v| v.as_array_mut()).ok_or_else(missing)?;
                let len = arr.len();
                let slot = arr.get_mut(i).ok_or_else(|| (key.to_string(), format!("`{name}` has {len} entries")))?;
                if last {
                    *slot = new;
                    return Ok(());
                }
                table =
                    slot.as_table_mut().ok_or_else(|| (key.to_string(), format!("`{name}[{i}]` is not a table")))?;
            }
        }
    }
    Ok(())
}

/// The embedded default scenario with `set`'s `KEY=VALUE` overrides, or the error's message: the
/// unit tests' way to load a variant.
#[cfg(test)]
pub(crate) fn default_with(set: &[&str]) -> Result<Scenario, String> {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    load_str_with(crate::DEFAULT_SCENARIO_TOML, "default", Path::new("."), &set).map_err(|e| e.to_string())
}
