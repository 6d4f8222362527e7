//! `--set KEY=VALUE` parsing: any overrides (one per line of the input) applied to the embedded
//! default scenario. No panic; a refusal names the file; an accepted scenario loads again,
//! identical, from its own resolved TOML.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str, load_str_with};

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    let overrides: Vec<String> = text.lines().take(4).map(str::to_string).collect();
    match load_str_with(DEFAULT_SCENARIO_TOML, "fuzz.toml", Path::new("."), &overrides) {
        Err(e) => assert!(e.to_string().starts_with("fuzz.toml"), "{e}"),
        Ok(s) => assert_eq!(load_str(&s.to_toml(), "resolved.toml", Path::new(".")).as_ref(), Ok(&s)),
    }
});
