//! Fixed-rate instants on the physics grid.
//!
//! The k-th instant of a `rate_hz` schedule is the first physics tick at or after
//! k / rate_hz seconds, computed in integers so that, e.g., 30 Hz on a 1 ms grid
//! is exact and drift-free (ticks at 0, 34, 67, 100 ms, ...).

use crate::SimTime;

#[derive(Clone, Debug)]
pub struct RateSchedule {
    rate_hz: u64,
    step_ns: u64,
    next_index: u64,
}

impl RateSchedule {
    /// `rate_hz` >= 1 and `step` > 0 (validated by the scenario loader).
    pub fn new(rate_hz: u32, step: SimTime) -> Self {
        assert!(rate_hz >= 1 && step.as_nanos() > 0, "rate and step must be positive");
        RateSchedule { rate_hz: rate_hz as u64, step_ns: step.as_nanos(), next_index: 0 }
    }

    fn instant(&self, k: u64) -> u64 {
        let exact = (k as u128 * SimTime::NANOS_PER_SEC as u128).div_ceil(self.rate_hz as u128) as u64;
        exact.div_ceil(self.step_ns) * self.step_ns
    }

    /// True when `now` (a physics tick) is at or past the next instant; advances the schedule.
    /// Call once per tick, with increasing `now`.
    pub fn fire(&mut self, now: SimTime) -> bool {
        if now.as_nanos() >= self.instant(self.next_index) {
            // Skip instants that fall on the same tick (rate above the physics rate).
            while self.instant(self.next_index) <= now.as_nanos() {
                self.next_index += 1;
            }
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirty_hertz_on_a_millisecond_grid() {
        let mut s = RateSchedule::new(30, SimTime::from_millis(1));
        let fired: Vec<u64> =
            (0..=1000).map(SimTime::from_millis).filter(|&t| s.fire(t)).map(|t| t.as_nanos() / 1_000_000).collect();
        assert_eq!(fired.len(), 31); // 0 ms .. 1000 ms inclusive
        assert_eq!(&fired[..4], &[0, 34, 67, 100]);
    }

    #[test]
    fn two_hundred_hertz_every_fifth_tick() {
        let mut s = RateSchedule::new(200, SimTime::from_millis(1));
        let n = (0..1000).map(SimTime::from_millis).filter(|&t| s.fire(t)).count();
        assert_eq!(n, 200);
    }
}
