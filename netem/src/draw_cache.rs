//! The draws of a link's held random delay process, one per hold interval, shared by the
//! lookahead's arrival queries ([`crate::DelayModel::earliest_delivery`]) and the delays of the
//! messages the link carries ([`crate::DelayModel::delay_at_cached`]), and the arrival function's
//! last answer. A draw is a function of its interval alone, so what the cache holds changes no value.

use teleswarm_proto::SimTime;

/// The draws of a held random process, by hold interval, and the last answer of
/// [`crate::DelayModel::earliest_delivery`].
#[derive(Clone, Debug, Default)]
pub struct DrawCache {
    draws: std::collections::VecDeque<(u64, SimTime)>,
    last: Option<Answer>,
}

/// One answer of [`crate::DelayModel::earliest_delivery`] (nanoseconds): `best` is the least of `until`
/// and arr(`from`), the earliest delivery of a message sent at or after `from`; `sent_at` is the
/// send instant that achieves it when it is below `until`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Answer {
    pub(crate) from: u64,
    pub(crate) h: u64,
    pub(crate) until: u64,
    pub(crate) best: u64,
    pub(crate) sent_at: Option<u64>,
}

impl DrawCache {
    /// The answer for (`from`, `h`, `until`) when the last one decides it. arr is non-decreasing,
    /// so for `from` in [last from, last sent_at] arr(`from`) is the last arr: it is no less than
    /// arr(last from) and the send at `sent_at` is still allowed. And when nothing arrived before
    /// the last `until`, nothing sent later arrives before it either.
    pub(crate) fn recall(&self, from: u64, h: u64, until: u64) -> Option<u64> {
        let a = self.last.filter(|a| a.h == h && from >= a.from)?;
        match a.sent_at {
            Some(t) if from <= t => Some(a.best.min(until)),
            None if until <= a.until => Some(until),
            _ => None,
        }
    }

    pub(crate) fn remember(&mut self, answer: Answer) {
        self.last = Some(answer);
    }

    /// Intervals are asked in increasing order from a start that only moves forward (an interval
    /// asked again after it was forgotten is drawn again, to the same value).
    pub(crate) fn forget_before(&mut self, k: u64) {
        while self.draws.front().is_some_and(|&(i, _)| i < k) {
            self.draws.pop_front();
        }
    }

    pub(crate) fn draw(&mut self, k: u64, value: impl FnOnce() -> SimTime) -> SimTime {
        // The usual cases first, without a search: the intervals held are consecutive (a hold of
        // at least a step), so interval k sits k - first places in; or k is past them all.
        let place = self.draws.front().map_or(usize::MAX, |&(first, _)| k.wrapping_sub(first) as usize);
        if let Some(&(i, d)) = self.draws.get(place)
            && i == k
        {
            return d;
        }
        if self.draws.back().is_none_or(|&(last, _)| last < k) {
            let d = value();
            self.draws.push_back((k, d));
            return d;
        }
        match self.draws.binary_search_by_key(&k, |&(i, _)| i) {
            Ok(i) => self.draws[i].1,
            Err(i) => {
                let d = value();
                self.draws.insert(i, (k, d));
                d
            }
        }
    }
}
