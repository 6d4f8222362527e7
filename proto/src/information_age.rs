//! Information age: how old, at each of a controller's instants, the newest sample it used from
//! each source was.
//!
//! A receiver keeps the newest sample of each source by send time, so the age it steers by is
//! `now - sent_at` of that sample, not the delay of the last delivery: with delays redrawn
//! every hold interval, an arrival that overtakes older ones resets the age, one that is
//! overtaken is dropped. This is what the controller's delayed terms, `q_j(t - T_ij(t))` in the
//! paper's eqs (14), (15) and (18), actually see.

use crate::histogram::DelayHistogram;
use crate::{PeerId, SimTime};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Per source, the ages of the samples a peer's controller used (one per control instant at
/// which it used one).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InformationAge {
    /// Sorted by source; a list, not a map, so that it serialises with its ids as values.
    by_source: Vec<(PeerId, DelayHistogram)>,
}

impl InformationAge {
    /// At a control instant `now`, the controller used the sample of `source` sent at `sent_at`.
    pub fn record(&mut self, source: PeerId, now: SimTime, sent_at: SimTime) {
        let age = now.saturating_sub(sent_at);
        match self.by_source.binary_search_by_key(&source, |(s, _)| *s) {
            Ok(k) => self.by_source[k].1.record(age),
            Err(k) => {
                let mut h = DelayHistogram::default();
                h.record(age);
                self.by_source.insert(k, (source, h));
            }
        }
    }

    /// The ages per source, by source.
    pub fn sources(&self) -> impl Iterator<Item = (PeerId, &DelayHistogram)> {
        self.by_source.iter().map(|(s, h)| (*s, h))
    }

    /// Keyed by source, for lookups.
    pub fn by_source(&self) -> BTreeMap<PeerId, &DelayHistogram> {
        self.sources().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ages_are_kept_per_source_in_source_order() {
        let mut a = InformationAge::default();
        a.record(PeerId::Uav(3), SimTime::from_millis(100), SimTime::from_millis(40));
        a.record(PeerId::Operator, SimTime::from_millis(100), SimTime::from_millis(90));
        a.record(PeerId::Uav(3), SimTime::from_millis(105), SimTime::from_millis(40));
        let sources: Vec<PeerId> = a.sources().map(|(s, _)| s).collect();
        assert_eq!(sources, vec![PeerId::Operator, PeerId::Uav(3)]);
        let uav3 = a.by_source()[&PeerId::Uav(3)];
        assert_eq!(uav3.total(), 2);
        assert_eq!((uav3.min(), uav3.max()), (Some(SimTime::from_millis(60)), Some(SimTime::from_millis(65))));
        assert_eq!(a.by_source()[&PeerId::Operator].mean(), Some(SimTime::from_millis(10)));
    }

    #[test]
    fn it_survives_the_peer_report() {
        let mut a = InformationAge::default();
        a.record(PeerId::Uav(2), SimTime::from_millis(7), SimTime::from_millis(2));
        let back: InformationAge = serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
        assert_eq!(back, a);
    }
}
