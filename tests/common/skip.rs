//! Skipping a test that cannot run on this machine, where it shows.
//!
//! The test runner captures what a test prints with `println!` and `eprintln!` and shows it only
//! when the test fails, so a skip reported that way is invisible: `cargo test` says "ok" whether
//! the test ran or not. A skip is therefore written to the process's standard error with
//! `std::io::Write` on `std::io::stderr()`, which the runner's capture does not intercept (it
//! redirects the print macros only): the `SKIPPED ...` line appears in `cargo test`'s output, next
//! to the test's "ok".
//!
//! With `TELESWARM_REQUIRE_ALL_TESTS` set (to anything but empty or `0`), as `.ci/run` sets it, a
//! skip is a failure instead: CI must not pass a test that did not run.

use std::io::Write;

/// The variable that turns every skip into a failure.
pub const REQUIRE_ALL_TESTS: &str = "TELESWARM_REQUIRE_ALL_TESTS";

/// Whether skips are failures (the variable is set, and neither empty nor `0`).
pub fn required() -> bool {
    std::env::var_os(REQUIRE_ALL_TESTS).is_some_and(|v| !v.is_empty() && v != "0")
}

/// Reports that `test` cannot run (`why`) and returns, so that the test can return; panics
/// instead when [`required`].
pub fn skip(test: &str, why: &str) {
    if required() {
        panic!("{test} cannot run here: {why} ({REQUIRE_ALL_TESTS} is set: a skip is a failure)");
    }
    let _ = writeln!(std::io::stderr(), "SKIPPED {test}: {why} (with {REQUIRE_ALL_TESTS}=1 this fails)");
}
