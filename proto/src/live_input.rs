//! Live operator input (docs/wire.md, "Live operator input"): the stylus target a device sends on
//! `input/operator`, and the force to feel the operator sends back on `feedback/operator`.
//!
//! Both are one fixed layout of 41 bytes, little-endian:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 1 | version, [`LIVE_VERSION`] |
//! | 1 | 8 | sequence number, u64, increasing per sender |
//! | 9 | 8 | the sender's timestamp, u64, ns since the UNIX epoch |
//! | 17 | 24 | x, y, z: f64 each |
//!
//! On `input/operator` x y z is the stylus target q_m in metres, on `feedback/operator` the force
//! f_m in newtons; both in the stylus frame of the scenario's `operator.script` (relative to the
//! workspace centre; x forward, y left, z up), as the trace's `qm_*` and `fm_*` columns.

use serde::{Deserialize, Serialize};

/// The first byte of every live sample.
pub const LIVE_VERSION: u8 = 1;
/// The length of every live sample, bytes.
pub const LIVE_SAMPLE_LEN: usize = 41;

/// One live sample: a stylus target (m) or a force to feel (N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveSample {
    pub seq: u64,
    pub sent_unix_ns: u64,
    pub xyz: [f64; 3],
}

/// Why a live sample was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// Not [`LIVE_SAMPLE_LEN`] bytes.
    Length,
    /// The first byte is not [`LIVE_VERSION`].
    Version,
    /// x, y or z is NaN or infinite.
    NonFinite,
    /// Outside the box `operator.workspace_half_m` (checked by the operator, which knows it).
    OutOfRange,
    /// Its sequence number is not above the last one taken: a repeat or a sample overtaken.
    Stale,
}

impl LiveSample {
    pub fn encode(&self) -> [u8; LIVE_SAMPLE_LEN] {
        let mut b = [0u8; LIVE_SAMPLE_LEN];
        b[0] = LIVE_VERSION;
        b[1..9].copy_from_slice(&self.seq.to_le_bytes());
        b[9..17].copy_from_slice(&self.sent_unix_ns.to_le_bytes());
        for (i, v) in self.xyz.iter().enumerate() {
            b[17 + 8 * i..25 + 8 * i].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// The sample in `bytes`: the length first, then the version, then finite coordinates.
    pub fn decode(bytes: &[u8]) -> Result<LiveSample, Refusal> {
        if bytes.len() != LIVE_SAMPLE_LEN {
            return Err(Refusal::Length);
        }
        if bytes[0] != LIVE_VERSION {
            return Err(Refusal::Version);
        }
        let u64_at = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().expect("8 bytes"));
        let xyz = [0, 1, 2].map(|i| f64::from_bits(u64_at(17 + 8 * i)));
        if xyz.iter().any(|v| !v.is_finite()) {
            return Err(Refusal::NonFinite);
        }
        Ok(LiveSample { seq: u64_at(1), sent_unix_ns: u64_at(9), xyz })
    }
}

/// What became of the live samples a peer was handed (the operator's report and `summary.json`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LiveTally {
    /// Samples taken as the target.
    pub accepted: u64,
    /// Valid samples that a later one replaced before the step that would have used them: more
    /// than one per physics step (a sender faster than the physics rate).
    pub superseded: u64,
    pub refused_length: u64,
    pub refused_version: u64,
    pub refused_non_finite: u64,
    pub refused_out_of_range: u64,
    pub refused_stale: u64,
    /// Times the input went silent for longer than `operator.live.timeout_s` (a sender slower
    /// than the timeout, or gone).
    pub losses: u64,
}

impl LiveTally {
    pub fn refuse(&mut self, why: Refusal) {
        let n = match why {
            Refusal::Length => &mut self.refused_length,
            Refusal::Version => &mut self.refused_version,
            Refusal::NonFinite => &mut self.refused_non_finite,
            Refusal::OutOfRange => &mut self.refused_out_of_range,
            Refusal::Stale => &mut self.refused_stale,
        };
        *n += 1;
    }

    /// Every refused sample, whatever the cause.
    pub fn refused(&self) -> u64 {
        self.refused_length
            + self.refused_version
            + self.refused_non_finite
            + self.refused_out_of_range
            + self.refused_stale
    }
}

/// A peer that a live device steers (wall time only). The runner hands it every payload that
/// arrived on `input/operator`, undecoded, before the step it is to be used at, and publishes
/// what it returns on `feedback/operator`; the peer itself decodes, checks and times out, so that
/// all of that stays deterministic and testable without Zenoh.
pub trait LiveInput {
    /// A payload from `input/operator`; used at the next step.
    fn offer_input(&mut self, payload: &[u8]);
    /// The feedback sample to publish after the step at the last tick, when one is due.
    fn feedback_due(&mut self, now_unix_ns: u64) -> Option<[u8; LIVE_SAMPLE_LEN]>;
    /// The samples so far.
    fn tally(&self) -> LiveTally;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> LiveSample {
        LiveSample { seq: 7, sent_unix_ns: 1_700_000_000_000_000_000, xyz: [0.01, -0.02, 0.005] }
    }

    #[test]
    fn round_trips_and_pins_the_layout() {
        let b = sample().encode();
        assert_eq!(LiveSample::decode(&b), Ok(sample()));
        assert_eq!(b[0], 1);
        assert_eq!(&b[1..9], &7u64.to_le_bytes());
        assert_eq!(&b[33..41], &0.005f64.to_le_bytes());
        // docs/wire.md's example, byte for byte.
        let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
        let page = "01 0700000000000000 00002a36fe9c9717 7b14ae47e17a843f 7b14ae47e17a94bf 7b14ae47e17a743f";
        assert_eq!(hex, page.replace(' ', ""));
    }

    #[test]
    fn refuses_bad_length_version_and_non_finite() {
        let b = sample().encode();
        assert_eq!(LiveSample::decode(&b[..40]), Err(Refusal::Length));
        assert_eq!(LiveSample::decode(&[b.as_slice(), &[0]].concat()), Err(Refusal::Length));
        assert_eq!(LiveSample::decode(&[]), Err(Refusal::Length));
        let mut v = b;
        v[0] = 2;
        assert_eq!(LiveSample::decode(&v), Err(Refusal::Version));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let s = LiveSample { xyz: [0.0, bad, 0.0], ..sample() };
            assert_eq!(LiveSample::decode(&s.encode()), Err(Refusal::NonFinite));
        }
    }
}
