//! One end's inbox of the wave channel: the newest wave heard (by send time), and the wave-energy
//! reservoir that keeps the channel passive under time-varying delays (docs/scenario.md, "The
//! wave-variable channel").
//!
//! With a constant delay every wave sample is used for exactly as long as it was sent for, and
//! the channel stores, never creates, energy. With delays redrawn every 10 ms and the newest
//! sample kept, a sample can be used for longer than its sender held it (the next ones are late,
//! or overtaken and dropped): plain wave variables then put out more energy than was put in
//! (Niemeyer and Slotine's passivity argument assumes a constant delay). The reservoir credits
//! every distinct sample that arrives, overtaken ones included, with the energy its sender put in,
//! |w|^2 / 2 x the sender's period, and charges every use of the held wave |w|^2 / 2 x the
//! receiver's period; when the credit is short the wave used is scaled down so that it exactly
//! empties the reservoir. So the energy put out never exceeds the energy that arrived, which
//! never exceeds the energy sent: each direction, and so the channel, is passive for any delay,
//! loss or reordering. (The same accounting as time-domain passivity control, Hannaford and Ryu,
//! IEEE Trans. Robot. Autom. 18(1), 2002, done in the wave domain on each direction.)

use crate::SimTime;
use crate::wave::{Vec3, wave_power};
use std::collections::BTreeSet;

/// At most this many recent sequence numbers are remembered as credited; an arrival older than
/// all of them (when the set is full) is used for nothing and credited nothing. At 200 Hz and
/// 0.8 s of delay about 160 samples are in flight.
pub const CREDITED_WINDOW: usize = 1024;

/// The energy books of one direction, J (of the channel's power u^2/2).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WaveEnergy {
    /// Energy of the distinct samples that arrived, |w|^2 / 2 x the sender's period each.
    pub credited_j: f64,
    /// Energy of the waves used, |w_used|^2 / 2 x the receiver's period each.
    pub used_j: f64,
    /// Uses at which the reservoir was short and the wave was scaled down.
    pub scaled_uses: u64,
}

#[derive(Clone, Debug)]
pub struct WaveReceiver {
    /// The sender's sample period, s: a sample carries |w|^2 / 2 x this.
    sender_period_s: f64,
    /// Whether the reservoir limits the waves used (`operator.wave.energy_reservoir`).
    limit: bool,
    newest: Option<(SimTime, u64)>,
    held: Vec3,
    /// Energy credited and not yet used, J (>= 0).
    reservoir_j: f64,
    credited: BTreeSet<u64>,
    books: WaveEnergy,
}

impl WaveReceiver {
    /// A receiver of samples sent every `sender_period_s` seconds (> 0); `limit` turns the
    /// reservoir's limit on (the books are kept either way).
    pub fn new(sender_period_s: f64, limit: bool) -> Self {
        assert!(sender_period_s > 0.0, "the sender's period must be > 0");
        WaveReceiver {
            sender_period_s,
            limit,
            newest: None,
            held: [0.0; 3],
            reservoir_j: 0.0,
            credited: BTreeSet::new(),
            books: WaveEnergy::default(),
        }
    }

    /// A sample `w` sent at `sent_at` as the sender's message `seq` arrived. A finite sample is
    /// credited once per `seq`; it becomes the held wave if it is newer by (send time, seq) than
    /// every one held so far. Returns whether it did.
    pub fn offer(&mut self, sent_at: SimTime, seq: u64, w: Vec3) -> bool {
        if !w.iter().all(|x| x.is_finite()) {
            return false;
        }
        let too_old = self.credited.len() >= CREDITED_WINDOW && self.credited.first().is_some_and(|&s| seq < s);
        if !too_old && self.credited.insert(seq) {
            let e = wave_power(&w) * self.sender_period_s;
            self.reservoir_j += e;
            self.books.credited_j += e;
            while self.credited.len() > CREDITED_WINDOW {
                self.credited.pop_first();
            }
        }
        if self.newest.is_some_and(|n| (sent_at, seq) <= n) {
            return false;
        }
        self.newest = Some((sent_at, seq));
        self.held = w;
        true
    }

    /// The wave to use for the next `dt` seconds: the held one, scaled down (direction kept)
    /// when the reservoir holds less than its energy |w|^2 / 2 x dt, so that it empties the
    /// reservoir exactly; unscaled when the limit is off.
    pub fn take(&mut self, dt: f64) -> Vec3 {
        let demand = wave_power(&self.held) * dt;
        let w = if !self.limit || demand <= self.reservoir_j {
            self.reservoir_j -= demand;
            self.held
        } else {
            let scale = (self.reservoir_j.max(0.0) / demand).sqrt();
            self.reservoir_j = 0.0;
            self.books.scaled_uses += 1;
            self.held.map(|x| x * scale)
        };
        self.books.used_j += wave_power(&w) * dt;
        w
    }

    /// Send time of the held wave; None before the first.
    pub fn newest_sent_at(&self) -> Option<SimTime> {
        self.newest.map(|(t, _)| t)
    }

    /// The wave held (before any scaling).
    pub fn held(&self) -> Vec3 {
        self.held
    }

    /// Energy credited and not yet used, J. Negative only with the limit off (more used than came).
    pub fn reservoir_j(&self) -> f64 {
        self.reservoir_j
    }

    pub fn energy(&self) -> WaveEnergy {
        self.books
    }

    /// The other end is gone (a lost leader): nothing held, nothing in the reservoir.
    pub fn reset(&mut self) {
        *self = WaveReceiver::new(self.sender_period_s, self.limit);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn ms(t: u64) -> SimTime {
        SimTime::from_millis(t)
    }

    /// Constant delay, aligned rates: each sample is used for exactly its sender's period, so the
    /// reservoir never limits and the waves used are the waves sent, delayed.
    #[test]
    fn a_constant_delay_passes_every_wave_unscaled() {
        let mut r = WaveReceiver::new(0.005, true);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let sent: Vec<Vec3> =
            (0..200).map(|_| [rng.random_range(-2.0..2.0), 0.3, rng.random_range(-1.0..1.0)]).collect();
        for (k, w) in sent.iter().enumerate() {
            assert!(r.offer(ms(5 * k as u64), k as u64, *w));
            for _ in 0..5 {
                let used = r.take(0.001);
                assert!((0..3).all(|i| (used[i] - w[i]).abs() <= 1e-9 * w[i].abs().max(1.0)), "{k}: {used:?} vs {w:?}");
            }
        }
        let e = r.energy();
        assert!((e.used_j - e.credited_j).abs() < 1e-12 * e.credited_j && e.scaled_uses <= 200 / 10, "{e:?}");
    }

    /// A sample held for two of its sender's periods (the next one late) delivers its own energy
    /// and no more: the second period's waves are scaled down to empty the reservoir, then zero.
    #[test]
    fn a_sample_held_too_long_gives_only_the_energy_it_brought() {
        let mut r = WaveReceiver::new(0.010, true);
        r.offer(ms(0), 0, [3.0, 4.0, 0.0]); // |w|^2 / 2 = 12.5 W, 0.125 J over 10 ms
        let used: Vec<Vec3> = (0..20).map(|_| r.take(0.001)).collect();
        assert!(used[..10].iter().all(|w| (w[0] - 3.0).abs() < 1e-12 && (w[1] - 4.0).abs() < 1e-12), "{used:?}");
        assert!(used[11..].iter().all(|w| w.iter().all(|x| x.abs() < 1e-6)), "{used:?}");
        assert!((r.energy().used_j - 0.125).abs() < 1e-12 && r.reservoir_j() == 0.0, "{:?}", r.energy());
        // Without the limit the held wave is used as it is, and the books show the excess.
        let mut plain = WaveReceiver::new(0.010, false);
        plain.offer(ms(0), 0, [3.0, 4.0, 0.0]);
        assert!((0..20).all(|_| plain.take(0.001) == [3.0, 4.0, 0.0]));
        assert!((plain.energy().used_j - 0.25).abs() < 1e-12 && plain.reservoir_j() < -0.12);
    }

    /// Any order of arrivals, duplicates, overtaken and non-finite samples, any pattern of uses:
    /// the energy used never exceeds the energy of the distinct samples that arrived, which never
    /// exceeds the energy sent; and the held wave is the newest by send time.
    #[test]
    fn the_energy_used_never_exceeds_the_energy_sent() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        for case in 0..50 {
            let period = rng.random_range(0.001..0.05);
            let mut r = WaveReceiver::new(period, true);
            let n = 400;
            let sent: Vec<Vec3> =
                (0..n).map(|_| [rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), 0.0]).collect();
            let energy_sent: f64 = sent.iter().map(|w| wave_power(w) * period).sum();
            let mut arrivals: Vec<usize> = (0..n).filter(|_| rng.random_bool(0.8)).collect();
            let dups: Vec<usize> = arrivals.iter().copied().filter(|_| rng.random_bool(0.2)).collect();
            arrivals.extend(dups);
            // Reorder: each arrival displaced by a random amount.
            let mut keyed: Vec<(f64, usize)> =
                arrivals.iter().map(|&k| (k as f64 + rng.random_range(0.0..30.0), k)).collect();
            keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut newest: Option<usize> = None;
            for (_, k) in keyed {
                r.offer(SimTime::from_secs_f64(k as f64 * period), k as u64, sent[k]);
                newest = newest.max(Some(k));
                if rng.random_bool(0.05) {
                    r.offer(ms(1), 10_000 + k as u64, [f64::NAN, 0.0, 0.0]);
                }
                assert_eq!(r.held(), sent[newest.unwrap()], "case {case}");
                for _ in 0..rng.random_range(0..6) {
                    r.take(rng.random_range(0.0..2.0 * period));
                    let e = r.energy();
                    assert!(e.used_j <= e.credited_j * (1.0 + 1e-12) + 1e-15, "case {case}: {e:?}");
                    assert!(r.reservoir_j() >= 0.0);
                }
            }
            let e = r.energy();
            assert!(e.credited_j <= energy_sent * (1.0 + 1e-12), "case {case}: {e:?} vs sent {energy_sent}");
            assert!(e.scaled_uses > 0, "case {case}: the reservoir never limited");
        }
    }

    #[test]
    fn a_reset_forgets_the_wave_and_the_energy() {
        let mut r = WaveReceiver::new(0.005, true);
        r.offer(ms(10), 4, [1.0, 0.0, 0.0]);
        r.reset();
        assert_eq!((r.held(), r.reservoir_j(), r.newest_sent_at()), ([0.0; 3], 0.0, None));
        assert!(r.offer(ms(5), 1, [0.5, 0.0, 0.0]), "after a reset an older send time is newest again");
    }
}
