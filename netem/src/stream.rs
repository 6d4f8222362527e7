//! Counter-based random streams: the random numbers of event k are a pure function of
//! (seed, k), whatever the order in which events are queried or how many there are.
//!
//! One ChaCha8 key per seed, and ChaCha's 64-bit stream (nonce) number set to the event index:
//! every index gets its own independent keystream, so a link's delay in hold interval k, or the
//! fate of its message with sequence number k, never depends on what was asked before.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Debug)]
pub struct CounterStreams {
    /// Never advanced: only cloned and re-pointed at a stream.
    base: ChaCha8Rng,
}

impl CounterStreams {
    /// `seed` is normally `teleswarm_proto::stream_seed(scenario_seed, label)`.
    pub fn new(seed: u64) -> Self {
        CounterStreams { base: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// A generator positioned at the start of stream `index`.
    pub fn at(&self, index: u64) -> ChaCha8Rng {
        let mut rng = self.base.clone();
        rng.set_stream(index);
        rng.set_word_pos(0);
        rng
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn a_stream_is_a_function_of_seed_and_index() {
        let s = CounterStreams::new(42);
        let first: Vec<u64> = (0..8).map(|k| s.at(k).next_u64()).collect();
        // Query in reverse, and after advancing other streams: same values.
        let mut other = s.at(3);
        for _ in 0..100 {
            other.next_u64();
        }
        let reversed: Vec<u64> = (0..8).rev().map(|k| s.at(k).next_u64()).collect();
        assert_eq!(first, reversed.into_iter().rev().collect::<Vec<_>>());
        // Different indices and different seeds give different streams.
        assert!(first.windows(2).all(|w| w[0] != w[1]));
        assert_ne!(CounterStreams::new(43).at(0).next_u64(), first[0]);
    }
}
