//! Reading a run directory's `summary.json` as JSON, for the tests that compare an attacked or
//! secured Zenoh run with a clean in-process one.

use serde_json::Value;
use std::path::Path;

/// `dir/summary.json`, parsed.
pub fn summary(dir: &Path) -> Value {
    let path = dir.join("summary.json");
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// The summary without what may differ between a clean in-process run and a Zenoh run of the
/// same scenario: the transport, the wall time and the rejects, and how the conductor cut the
/// run into rounds (`windows`).
pub fn figures(mut s: Value) -> Value {
    let o = s.as_object_mut().unwrap();
    for key in ["transport", "wall_time_s", "rejected"] {
        assert!(o.remove(key).is_some(), "summary.json has no `{key}`");
    }
    without_rounds(&mut s);
    s
}

/// `windows` without its `rounds` and `grants`: in process the peers declare their destinations
/// and the windows are longer than over Zenoh (docs/architecture.md, "Windows"); the physics
/// steps, deliveries and envelopes sent are the same.
pub fn without_rounds(s: &mut Value) {
    if let Some(w) = s.get_mut("windows").and_then(Value::as_object_mut) {
        for key in ["rounds", "grants"] {
            assert!(w.remove(key).is_some(), "summary.json's windows have no `{key}`");
        }
    }
}

/// What `peer` rejected on the key `family` for `cause` (`rejected.peers.<peer>.by_key`).
pub fn count(s: &Value, peer: &str, family: &str, cause: &str) -> u64 {
    s["rejected"]["peers"][peer]["by_key"][family][cause].as_u64().unwrap_or(0)
}
