//! Property tests over the scenario loader and `--set` parsing: mutations of the embedded default
//! scenario (bytes overwritten, inserted or cut; lines dropped or repeated; values swapped for
//! hostile ones) and arbitrary override strings never panic. A refusal is one message that names
//! the file; an accepted scenario loads again, identical, from its own resolved TOML.

use proptest::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str, load_str_with};

const FILE: &str = "fuzz.toml";

/// Loads `text` with `overrides`; fails the property on a panic, on an error that does not name
/// the file, or on an accepted scenario that does not survive its own round trip.
fn load_checked(text: &str, overrides: &[String]) {
    let out = catch_unwind(AssertUnwindSafe(|| load_str_with(text, FILE, Path::new("."), overrides)))
        .unwrap_or_else(|_| panic!("the loader panicked on overrides {overrides:?} and text:\n{text}"));
    match out {
        Err(e) => assert!(e.to_string().contains(FILE), "an error that names no file: {e}"),
        Ok(s) => {
            let again = load_str(&s.to_toml(), FILE, Path::new(".")).expect("a resolved scenario loads again");
            assert_eq!(again, s, "the resolved scenario changed on reload");
        }
    }
}

#[derive(Debug, Clone)]
enum Edit {
    Overwrite(usize, u8),
    Insert(usize, u8),
    Cut(usize, usize),
    DropLine(usize),
    RepeatLine(usize),
    /// Replace the value of a `key = value` line with a hostile value.
    Value(usize, usize),
}

const HOSTILE: [&str; 12] =
    ["-1", "0", "1e300", "-1e300", "nan", "inf", "\"\"", "[]", "{}", "true", "9223372036854775807", "1e-300"];

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(
        prop_oneof![
            (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Overwrite(i, b)),
            (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Insert(i, b)),
            (any::<usize>(), 1usize..40).prop_map(|(i, n)| Edit::Cut(i, n)),
            any::<usize>().prop_map(Edit::DropLine),
            any::<usize>().prop_map(Edit::RepeatLine),
            (any::<usize>(), 0..HOSTILE.len()).prop_map(|(i, v)| Edit::Value(i, v)),
        ],
        1..4,
    )
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for e in edits {
        let n = bytes.len().max(1);
        match *e {
            Edit::Overwrite(i, b) if !bytes.is_empty() => bytes[i % n] = b,
            Edit::Insert(i, b) => bytes.insert(i % (bytes.len() + 1), b),
            Edit::Cut(i, k) if !bytes.is_empty() => {
                let at = i % n;
                bytes.drain(at..(at + k).min(bytes.len()));
            }
            Edit::DropLine(i) | Edit::RepeatLine(i) | Edit::Value(i, _) => {
                let s = String::from_utf8_lossy(&bytes).into_owned();
                let mut lines: Vec<String> = s.lines().map(str::to_string).collect();
                if lines.is_empty() {
                    continue;
                }
                let k = i % lines.len();
                match *e {
                    Edit::DropLine(_) => drop(lines.remove(k)),
                    Edit::RepeatLine(_) => lines.insert(k, lines[k].clone()),
                    Edit::Value(_, v) => {
                        if let Some((key, _)) = lines[k].split_once('=') {
                            lines[k] = format!("{key}= {}", HOSTILE[v]);
                        }
                    }
                    _ => unreachable!(),
                }
                bytes = (lines.join("\n") + "\n").into_bytes();
            }
            _ => {}
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn mutated_default_scenarios_never_panic(e in edits()) {
        load_checked(&apply(DEFAULT_SCENARIO_TOML, &e), &[]);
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
