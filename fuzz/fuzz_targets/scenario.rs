//! The scenario loader on any text: no panic; a refusal names the file; an accepted scenario
//! loads again, identical, from its own resolved TOML (what every peer process of a run reads).
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use teleswarm_config::load_str;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    match load_str(text, "fuzz.toml", Path::new(".")) {
        Err(e) => assert!(e.to_string().starts_with("fuzz.toml"), "{e}"),
        Ok(s) => assert_eq!(load_str(&s.to_toml(), "resolved.toml", Path::new(".")).as_ref(), Ok(&s)),
    }
});
