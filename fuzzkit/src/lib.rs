//! teleswarm-fuzzkit: what the property-test fuzz suites share (a dev-dependency only).
//!
//! - [`bytes`]: mutations of a valid encoding (bit flips, overwrites, insertions, cuts,
//!   truncation, splices from another valid input, edits of a little-endian length field), as a
//!   proptest strategy and the function that applies them.
//! - [`lines`]: line-level edits of a text file (a line dropped or repeated).
//! - [`messages`]: strategies for valid envelopes (every body) and observations (every kind,
//!   with energy ledgers), the inputs the wire suites mutate.
//! - [`no_panic`]: runs a decoder, turning a panic into a failure that shows the input.
//!
//! docs/fuzzing.md lists the suites that use these and the cargo-fuzz targets beside them.

pub mod bytes;
pub mod lines;
pub mod messages;

use std::panic::{AssertUnwindSafe, catch_unwind};

/// Runs `decode` on `input`; a panic fails the calling property with `what` and the input shown
/// as text (lossily) and as hex, so that a failure can be replayed by hand.
pub fn no_panic<T>(what: &str, input: &[u8], decode: impl FnOnce() -> T) -> T {
    catch_unwind(AssertUnwindSafe(decode)).unwrap_or_else(|_| {
        let hex: String = input.iter().map(|b| format!("{b:02x}")).collect();
        panic!("{what} panicked on {:?} (hex {hex})", String::from_utf8_lossy(input))
    })
}
