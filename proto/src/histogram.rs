//! A fixed-bin histogram of durations (a link's delivered delays, the age of the samples a
//! controller used), with exact count, mean, min and max.

use crate::SimTime;
use serde::{Deserialize, Serialize};

/// Width of one histogram bin.
pub const BIN_WIDTH: SimTime = SimTime::from_millis(1);

/// Bin `i` counts delays in [i, i + 1) x [`BIN_WIDTH`]; bins are added as needed, so a link that
/// never carries traffic costs nothing and the last bin holds the largest delay seen.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DelayHistogram {
    counts: Vec<u64>,
    total: u64,
    sum_ns: u128,
    min: Option<SimTime>,
    max: Option<SimTime>,
}

impl DelayHistogram {
    /// Counts one duration.
    pub fn record(&mut self, delay: SimTime) {
        let bin = (delay.as_nanos() / BIN_WIDTH.as_nanos()) as usize;
        if self.counts.len() <= bin {
            self.counts.resize(bin + 1, 0);
        }
        self.counts[bin] += 1;
        self.total += 1;
        self.sum_ns += delay.as_nanos() as u128;
        self.min = Some(self.min.map_or(delay, |m| m.min(delay)));
        self.max = Some(self.max.map_or(delay, |m| m.max(delay)));
    }

    /// How many durations were counted.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// The count of each bin.
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    /// The shortest duration counted.
    pub fn min(&self) -> Option<SimTime> {
        self.min
    }

    /// The longest duration counted.
    pub fn max(&self) -> Option<SimTime> {
        self.max
    }

    /// The exact mean, rounded down to the nanosecond.
    pub fn mean(&self) -> Option<SimTime> {
        (self.total > 0).then(|| SimTime::from_nanos((self.sum_ns / self.total as u128) as u64))
    }

    /// The q-quantile (0 < q <= 1) by nearest rank, at bin resolution: the upper edge of the bin
    /// holding the ceil(q n)-th smallest delay, clamped to [min, max]. It is never below the true
    /// quantile and at most one bin width above it.
    pub fn percentile(&self, q: f64) -> Option<SimTime> {
        let (min, max) = (self.min?, self.max?);
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).clamp(1, self.total);
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let upper = SimTime::from_nanos((i as u64 + 1) * BIN_WIDTH.as_nanos());
                return Some(upper.clamp(min, max));
            }
        }
        Some(max)
    }

    /// The serialisable form: bin width and counts.
    pub fn summary(&self) -> HistogramSummary {
        HistogramSummary { bin_width_s: BIN_WIDTH.as_secs_f64(), counts: self.counts.clone() }
    }
}

/// A histogram as `summary.json` gives it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistogramSummary {
    /// The width of every bin, s.
    pub bin_width_s: f64,
    /// `counts[i]`: delays in [i, i + 1) x bin_width_s; ends at the bin of the largest delay.
    pub counts: Vec<u64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_bound_the_true_quantiles_within_a_bin() {
        let mut h = DelayHistogram::default();
        // 1, 2, ..., 100 ms plus 0.5 ms: 101 values.
        for ms in 1..=100 {
            h.record(SimTime::from_millis(ms));
        }
        h.record(SimTime::from_nanos(500_000));
        assert_eq!(h.total(), 101);
        assert_eq!(h.counts().len(), 101);
        assert_eq!(h.min(), Some(SimTime::from_nanos(500_000)));
        assert_eq!(h.max(), Some(SimTime::from_millis(100)));
        // Sorted: 0.5, 1, 2, ..., 100. Rank ceil(0.5 * 101) = 51 is 50 ms, in bin [50, 51) ms.
        assert_eq!(h.percentile(0.5), Some(SimTime::from_millis(51)));
        // Rank 101 is the max, and the clamp makes it exact.
        assert_eq!(h.percentile(1.0), Some(SimTime::from_millis(100)));
        // Rank 1 is 0.5 ms: upper edge 1 ms.
        assert_eq!(h.percentile(0.0), Some(SimTime::from_millis(1)));
        let mean_ns = (5050 * 1_000_000 + 500_000) / 101;
        assert_eq!(h.mean(), Some(SimTime::from_nanos(mean_ns)));
    }

    #[test]
    fn an_empty_histogram_has_no_statistics() {
        let h = DelayHistogram::default();
        assert_eq!((h.mean(), h.percentile(0.5), h.max()), (None, None, None));
    }
}
