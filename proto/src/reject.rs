//! What a receiver does with bad input from the wire (docs/wire.md, "Bad input"): it drops it
//! and counts it, by the key family it came on and by cause. Nothing from the wire can panic a
//! peer, stop it, or reach its state machine unless it decodes, carries this run's id, and agrees
//! with the key it came on.
//!
//! The counters are atomics so that a Zenoh callback can count without blocking or locking.
//! Checking a payload from the wire (`teleswarm_wire::accept_envelope`) is the wire crate's: this
//! file only names the causes and counts them.

use crate::layout::WireError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// Why a message from the wire was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    /// It does not decode: truncated, bytes left over, an unknown tag, a non-finite float, an
    /// invalid peer id, out-of-order entries; or a non-empty payload on `clock/end`.
    Malformed,
    /// Its first byte is not [`crate::PROTOCOL_VERSION`].
    WrongVersion,
    /// An envelope of another run (its `run_id` is not this run's).
    WrongRun,
    /// It disagrees with the key it came on: an envelope whose source is not the key's, a key
    /// that names no peer (or no link) of the run, an observation of another peer than the key's,
    /// an envelope on `rx/<me>` from `me` itself.
    WrongKey,
    /// Virtual time only: an envelope or a Done stamped with another time than the current tick.
    WrongTime,
    /// At netem: a publication from another session on a key only netem publishes (`rx/*`,
    /// `clock/tick/*`), whatever its payload: a forgery, which access control keeps from its
    /// addressee in an `mtls` run.
    Forged,
}

impl Cause {
    pub const ALL: [Cause; 6] =
        [Cause::Malformed, Cause::WrongVersion, Cause::WrongRun, Cause::WrongKey, Cause::WrongTime, Cause::Forged];

    /// The name used in reports and `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Cause::Malformed => "malformed",
            Cause::WrongVersion => "wrong_version",
            Cause::WrongRun => "wrong_run",
            Cause::WrongKey => "wrong_key",
            Cause::WrongTime => "wrong_time",
            Cause::Forged => "forged",
        }
    }

    /// The cause of a decoding error: the version byte is checked first, everything else is malformed.
    pub fn of(e: &WireError) -> Cause {
        match e {
            WireError::WrongVersion { .. } => Cause::WrongVersion,
            _ => Cause::Malformed,
        }
    }
}

/// The key families a teleswarm peer receives on (liveliness tokens carry no payload and are not
/// counted here).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyFamily {
    Tx,
    Rx,
    Obs,
    Tick,
    Done,
    Start,
    End,
    /// Queries on netem's proxies `net/<src>/<dst>` (netem), and the replies they bring back to
    /// the querier (the coordinator).
    Net,
    /// Queries on a peer's `ctl/<id>/topology` queryable, and their replies to netem.
    Ctl,
    /// Netem's progress in virtual time, at the recorder.
    Passed,
}

impl KeyFamily {
    pub const ALL: [KeyFamily; 10] = [
        KeyFamily::Tx,
        KeyFamily::Rx,
        KeyFamily::Obs,
        KeyFamily::Tick,
        KeyFamily::Done,
        KeyFamily::Start,
        KeyFamily::End,
        KeyFamily::Net,
        KeyFamily::Ctl,
        KeyFamily::Passed,
    ];

    /// The family's keys after `teleswarm/<run>/`, without their peer chunks.
    pub fn name(self) -> &'static str {
        match self {
            KeyFamily::Tx => "tx",
            KeyFamily::Rx => "rx",
            KeyFamily::Obs => "obs",
            KeyFamily::Tick => "clock/tick",
            KeyFamily::Done => "clock/done",
            KeyFamily::Start => "clock/start",
            KeyFamily::End => "clock/end",
            KeyFamily::Net => "net",
            KeyFamily::Ctl => "ctl/topology",
            KeyFamily::Passed => "clock/passed",
        }
    }
}

const CAUSES: usize = Cause::ALL.len();
const FAMILIES: usize = KeyFamily::ALL.len();

/// Reject counters by key family and cause, shared between Zenoh callbacks and the runner.
#[derive(Debug, Default)]
pub struct RejectCounter {
    counts: [[AtomicU64; CAUSES]; FAMILIES],
}

impl RejectCounter {
    pub fn count(&self, family: KeyFamily, cause: Cause) {
        self.counts[family as usize][cause as usize].fetch_add(1, Ordering::Relaxed);
    }

    /// The counts so far.
    pub fn snapshot(&self) -> Rejects {
        let mut r = Rejects::default();
        for family in KeyFamily::ALL {
            for cause in Cause::ALL {
                let n = self.counts[family as usize][cause as usize].load(Ordering::Relaxed);
                r.add_count(family.name(), cause, n);
            }
        }
        r
    }
}

/// A receiver's rejects: the total, each cause over every key, and per key family the non-zero
/// counts by cause (`by_key`). What peers write to their `--report` and `summary.json` shows.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejects {
    pub total: u64,
    pub malformed: u64,
    pub wrong_version: u64,
    pub wrong_run: u64,
    pub wrong_key: u64,
    pub wrong_time: u64,
    #[serde(default)]
    pub forged: u64,
    /// Key family (`tx`, `rx`, `obs`, `clock/tick`, ...) -> cause -> count; only non-zero counts.
    #[serde(default)]
    pub by_key: BTreeMap<String, BTreeMap<String, u64>>,
}

impl Rejects {
    fn add_count(&mut self, family: &str, cause: Cause, n: u64) {
        if n == 0 {
            return;
        }
        self.total += n;
        *match cause {
            Cause::Malformed => &mut self.malformed,
            Cause::WrongVersion => &mut self.wrong_version,
            Cause::WrongRun => &mut self.wrong_run,
            Cause::WrongKey => &mut self.wrong_key,
            Cause::WrongTime => &mut self.wrong_time,
            Cause::Forged => &mut self.forged,
        } += n;
        *self.by_key.entry(family.to_string()).or_default().entry(cause.name().to_string()).or_default() += n;
    }

    /// Adds `other`'s counts to these (for totals over peers).
    pub fn add(&mut self, other: &Rejects) {
        for (family, causes) in &other.by_key {
            for (name, &n) in causes {
                if let Some(cause) = Cause::ALL.into_iter().find(|c| c.name() == name) {
                    self.add_count(family, cause, n);
                }
            }
        }
    }

    /// The count of one cause on one key family.
    pub fn get(&self, family: KeyFamily, cause: Cause) -> u64 {
        self.by_key.get(family.name()).and_then(|c| c.get(cause.name())).copied().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_add_up_by_cause_and_key() {
        let c = RejectCounter::default();
        c.count(KeyFamily::Rx, Cause::WrongRun);
        c.count(KeyFamily::Rx, Cause::WrongRun);
        c.count(KeyFamily::Tick, Cause::Malformed);
        let r = c.snapshot();
        assert_eq!((r.total, r.wrong_run, r.malformed, r.wrong_key), (3, 2, 1, 0));
        assert_eq!(r.get(KeyFamily::Rx, Cause::WrongRun), 2);
        assert_eq!(r.get(KeyFamily::Tick, Cause::Malformed), 1);
        assert_eq!(r.by_key.len(), 2, "only non-zero families: {:?}", r.by_key);
        let mut sum = Rejects::default();
        sum.add(&r);
        sum.add(&r);
        assert_eq!((sum.total, sum.get(KeyFamily::Rx, Cause::WrongRun)), (6, 4));
        let json = serde_json::to_string(&r).unwrap();
        assert_eq!(serde_json::from_str::<Rejects>(&json).unwrap(), r);
    }
}
