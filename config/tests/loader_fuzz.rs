//! Property tests over the scenario loader and `--set` parsing: mutations of the embedded default
//! scenario (teleswarm-fuzzkit's byte mutations and line edits, and values swapped for hostile
//! ones), mutations of valid overrides and arbitrary override strings never panic. A refusal is
//! one message that names the file (and the `--set` it came from, when an override set the key);
//! an accepted scenario loads again, identical, from its own resolved TOML.

use proptest::prelude::*;
use std::path::Path;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str, load_str_with};
use teleswarm_fuzzkit::bytes::{Mutation, apply, mutation, mutations};
use teleswarm_fuzzkit::lines::{LineEdit, apply_line_edit, line_edit};
use teleswarm_fuzzkit::no_panic;

const FILE: &str = "fuzz.toml";

/// Loads `text` with `overrides`; fails the property on a panic, on an error that does not name
/// the file (or not the override that set its key), or on an accepted scenario that does not
/// survive its own round trip.
fn load_checked(text: &str, overrides: &[String]) {
    let input = format!("{overrides:?}\n{text}");
    let out = no_panic("the loader", input.as_bytes(), || load_str_with(text, FILE, Path::new("."), overrides));
    match out {
        Err(e) => {
            assert!(e.to_string().starts_with(FILE) && !e.problem.is_empty(), "an error that names no file: {e}");
            let set_by =
                overrides.iter().find(|o| o.split_once('=').is_some_and(|(k, _)| !k.is_empty() && k.trim() == e.key));
            // Several overrides may name one key (`_` and `_=1`): one of them must be named.
            if set_by.is_some() {
                let named = overrides.iter().any(|o| e.file.contains(&format!("--set {o}")));
                assert!(named, "an error on a key --set set that does not say so: {e}");
            }
        }
        Ok(s) => {
            let again = load_str(&s.to_toml(), FILE, Path::new(".")).expect("a resolved scenario loads again");
            assert_eq!(again, s, "the resolved scenario changed on reload");
        }
    }
}

#[derive(Debug, Clone)]
enum Edit {
    Bytes(Mutation),
    Line(LineEdit),
    /// Replace the value of a `key = value` line with a hostile value.
    Value(usize, usize),
}

const HOSTILE: [&str; 12] =
    ["-1", "0", "1e300", "-1e300", "nan", "inf", "\"\"", "[]", "{}", "true", "9223372036854775807", "1e-300"];

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(
        prop_oneof![
            mutation().prop_map(Edit::Bytes),
            line_edit().prop_map(Edit::Line),
            (any::<usize>(), 0..HOSTILE.len()).prop_map(|(i, v)| Edit::Value(i, v)),
        ],
        1..4,
    )
}

fn apply_edits(text: &str, edits: &[Edit]) -> String {
    let mut text = text.to_string();
    for e in edits {
        text = match e {
            // Splices copy from the default scenario: a table or key lands elsewhere in it.
            Edit::Bytes(m) => String::from_utf8_lossy(&apply(
                text.into_bytes(),
                std::slice::from_ref(m),
                DEFAULT_SCENARIO_TOML.as_bytes(),
            ))
            .into_owned(),
            Edit::Line(l) => apply_line_edit(&text, l),
            Edit::Value(i, v) => {
                let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
                if let Some(line) = (!lines.is_empty()).then(|| i % lines.len()).map(|k| &mut lines[k])
                    && let Some((key, _)) = line.split_once('=')
                {
                    *line = format!("{key}= {}", HOSTILE[*v]);
                }
                lines.iter().map(|l| format!("{l}\n")).collect()
            }
        };
    }
    text
}

/// Overrides the loader accepts on the default scenario: a scalar, a vector, an indexed entry,
/// a string, a nested table.
const VALID_OVERRIDES: [&str; 6] = [
    "gains.k_c=0.3",
    "duration_s=500",
    "uavs[1].initial_position_m=[0.0, 0.0, 0.5]",
    "metrics.final_hover_s=2.0",
    "formation.template_m[2]=[5.0, 0.0, 0.0]",
    "seed=7",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn mutated_default_scenarios_never_panic(e in edits()) {
        load_checked(&apply_edits(DEFAULT_SCENARIO_TOML, &e), &[]);
    }

    #[test]
    fn arbitrary_overrides_never_panic(raw in prop::collection::vec("[a-z_.\\[\\]0-9=, \"{}-]{0,40}", 1..3)) {
        load_checked(DEFAULT_SCENARIO_TOML, &raw);
    }

    /// `KEY=VALUE` with a real key and a hostile value.
    #[test]
    fn hostile_values_for_real_keys_never_panic(
        key in prop::sample::select(vec![
            "duration_s", "seed", "time.physics_step_ms", "gains.k_c", "uavs", "formation.template_m",
            "network.uav_to_uav.delay", "obstacles.list", "operator.script.waypoints", "faults", "radio.mode",
        ]),
        v in 0..HOSTILE.len(),
    ) {
        load_checked(DEFAULT_SCENARIO_TOML, &[format!("{key}={}", HOSTILE[v])]);
    }

    /// A valid override with its bytes mutated (a splice copies from another valid override).
    #[test]
    fn mutated_overrides_never_panic(k in 0..VALID_OVERRIDES.len(), donor in 0..VALID_OVERRIDES.len(), ms in mutations()) {
        let o = apply(VALID_OVERRIDES[k].as_bytes().to_vec(), &ms, VALID_OVERRIDES[donor].as_bytes());
        load_checked(DEFAULT_SCENARIO_TOML, &[String::from_utf8_lossy(&o).into_owned()]);
    }

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,300}") {
        load_checked(&text, &[]);
    }
}

/// Found by `hostile_values_for_real_keys_never_panic`: an integer too large for a real-valued key
/// passed the magnitude limit (it only looked at floats), and the resolved scenario.toml, where
/// the value is a float, was then refused on reload (by every peer process of the run).
#[test]
fn an_integer_beyond_the_limit_for_a_real_key_is_refused_at_once() {
    let e = load_str_with(DEFAULT_SCENARIO_TOML, FILE, Path::new("."), &["gains.k_c=9223372036854775807".into()])
        .expect_err("beyond the 1e9 limit");
    assert_eq!(e.key, "gains.k_c", "{e}");
    assert!(e.problem.contains("at most 1e9"), "{e}");
}

#[test]
fn the_valid_overrides_are_applied() {
    let default = load_str(DEFAULT_SCENARIO_TOML, FILE, Path::new(".")).unwrap();
    for o in VALID_OVERRIDES {
        let s = load_str_with(DEFAULT_SCENARIO_TOML, FILE, Path::new("."), &[o.to_string()])
            .unwrap_or_else(|e| panic!("{o}: {e}"));
        assert_ne!(s, default, "{o} changed nothing");
        load_checked(DEFAULT_SCENARIO_TOML, &[o.to_string()]);
    }
}
