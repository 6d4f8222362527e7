//! Counter-based random streams: the random numbers of event k are a pure function of
//! (seed, k), whatever the order in which events are queried or how many there are.
//!
//! One ChaCha8 key per seed, and ChaCha's 64-bit stream (nonce) number set to the event index:
//! every index gets its own independent keystream, so a link's delay in hold interval k, or the
//! fate of its message with sequence number k, never depends on what was asked before.
//!
//! The keystream is rand_chacha's `ChaCha8Rng` (key from `seed_from_u64(seed)`, stream `index`,
//! word 0), word for word: an event uses a word or two, and the library computes four 64-byte
//! blocks at each refill and copies a 256-byte buffer to re-point a generator, so [`StreamRng`]
//! computes one block at a time instead. The tests below hold it to the library.

use rand::SeedableRng;
use rand::rand_core::{Infallible, TryRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Debug)]
pub struct CounterStreams {
    /// The ChaCha key: the seed `ChaCha8Rng::seed_from_u64` expands, as little-endian words.
    key: [u32; 8],
}

impl CounterStreams {
    /// `seed` is normally `teleswarm_proto::stream_seed(scenario_seed, label)`.
    pub fn new(seed: u64) -> Self {
        let bytes = ChaCha8Rng::seed_from_u64(seed).get_seed();
        let key = std::array::from_fn(|i| u32::from_le_bytes(bytes[4 * i..4 * i + 4].try_into().expect("4 bytes")));
        CounterStreams { key }
    }

    /// A generator positioned at the start of stream `index`.
    pub fn at(&self, index: u64) -> StreamRng {
        StreamRng { key: self.key, stream: index, block: 0, words: [0; 16], next: 16 }
    }
}

/// One ChaCha8 keystream from its first word: the words of block 0, then block 1, and so on,
/// each `u64` two consecutive words (the first the low half), as `ChaCha8Rng` gives them.
#[derive(Clone, Debug)]
pub struct StreamRng {
    key: [u32; 8],
    stream: u64,
    /// The block that the next refill computes.
    block: u64,
    words: [u32; 16],
    /// The next word of `words` to hand out; 16: none left.
    next: usize,
}

/// "expand 32-byte k".
const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// A row of the 4x4 state (the portable block function's).
type Row = [u32; 4];

#[inline(always)]
fn add(a: Row, b: Row) -> Row {
    std::array::from_fn(|i| a[i].wrapping_add(b[i]))
}

#[inline(always)]
fn xor_rotate(a: Row, b: Row, bits: u32) -> Row {
    std::array::from_fn(|i| (a[i] ^ b[i]).rotate_left(bits))
}

/// The row's words moved `n` lanes to the left.
#[inline(always)]
fn lanes<const N: usize>(a: Row) -> Row {
    std::array::from_fn(|i| a[(i + N) % 4])
}

/// Four quarter-rounds at once, one per column of (a, b, c, d).
#[inline(always)]
fn columns(a: &mut Row, b: &mut Row, c: &mut Row, d: &mut Row) {
    *a = add(*a, *b);
    *d = xor_rotate(*d, *a, 16);
    *c = add(*c, *d);
    *b = xor_rotate(*b, *c, 12);
    *a = add(*a, *b);
    *d = xor_rotate(*d, *a, 8);
    *c = add(*c, *d);
    *b = xor_rotate(*b, *c, 7);
}

/// The ChaCha block function with 8 rounds: words 0-3 the constants, 4-11 the key, 12-13 the
/// block counter and 14-15 the stream, all little-endian halves (Bernstein's layout). Each double
/// round is a column round, then a diagonal round: the columns again once rows b, c and d are
/// turned one, two and three lanes, so that (0, 5, 10, 15), (1, 6, 11, 12), ... share a column.
fn chacha8_block(key: &[u32; 8], block: u64, stream: u64) -> [u32; 16] {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    // SAFETY: the function needs SSE2, and this build enables it for every function (the cfg).
    return unsafe { sse2::chacha8_block(key, block, stream) };
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    return chacha8_block_portable(key, block, stream);
}

/// [`chacha8_block`] in plain integer operations (the compiler leaves most of it scalar).
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), allow(dead_code))]
fn chacha8_block_portable(key: &[u32; 8], block: u64, stream: u64) -> [u32; 16] {
    let k0: Row = [key[0], key[1], key[2], key[3]];
    let k1: Row = [key[4], key[5], key[6], key[7]];
    let counter: Row = [block as u32, (block >> 32) as u32, stream as u32, (stream >> 32) as u32];
    let (mut a, mut b, mut c, mut d) = (SIGMA, k0, k1, counter);
    for _ in 0..4 {
        columns(&mut a, &mut b, &mut c, &mut d);
        let (mut b1, mut c1, mut d1) = (lanes::<1>(b), lanes::<2>(c), lanes::<3>(d));
        columns(&mut a, &mut b1, &mut c1, &mut d1);
        (b, c, d) = (lanes::<3>(b1), lanes::<2>(c1), lanes::<1>(d1));
    }
    let rows = [add(a, SIGMA), add(b, k0), add(c, k1), add(d, counter)];
    std::array::from_fn(|i| rows[i / 4][i % 4])
}

/// [`chacha8_block`] with one 128-bit register per row (SSE2, which every x86_64 has): a block
/// in about 200 instructions where the portable one takes about 600.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod sse2 {
    use super::SIGMA;
    use std::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_cvtsi128_si32, _mm_or_si128, _mm_set_epi32, _mm_shuffle_epi32, _mm_shufflehi_epi16,
        _mm_shufflelo_epi16, _mm_slli_epi32, _mm_srli_epi32, _mm_xor_si128,
    };

    #[target_feature(enable = "sse2")]
    fn row(w: [u32; 4]) -> __m128i {
        _mm_set_epi32(w[3] as i32, w[2] as i32, w[1] as i32, w[0] as i32)
    }

    #[target_feature(enable = "sse2")]
    fn words(x: __m128i) -> [u32; 4] {
        [
            _mm_cvtsi128_si32(x) as u32,
            _mm_cvtsi128_si32(_mm_shuffle_epi32::<0b01_01_01_01>(x)) as u32,
            _mm_cvtsi128_si32(_mm_shuffle_epi32::<0b10_10_10_10>(x)) as u32,
            _mm_cvtsi128_si32(_mm_shuffle_epi32::<0b11_11_11_11>(x)) as u32,
        ]
    }

    /// Every word rotated left by L bits (R = 32 - L).
    #[target_feature(enable = "sse2")]
    fn rotate<const L: i32, const R: i32>(x: __m128i) -> __m128i {
        _mm_or_si128(_mm_slli_epi32::<L>(x), _mm_srli_epi32::<R>(x))
    }

    /// By 16: the two halves of every word swapped.
    #[target_feature(enable = "sse2")]
    fn rotate16(x: __m128i) -> __m128i {
        _mm_shufflehi_epi16::<0b10_11_00_01>(_mm_shufflelo_epi16::<0b10_11_00_01>(x))
    }

    #[target_feature(enable = "sse2")]
    fn columns(a: &mut __m128i, b: &mut __m128i, c: &mut __m128i, d: &mut __m128i) {
        *a = _mm_add_epi32(*a, *b);
        *d = rotate16(_mm_xor_si128(*d, *a));
        *c = _mm_add_epi32(*c, *d);
        *b = rotate::<12, 20>(_mm_xor_si128(*b, *c));
        *a = _mm_add_epi32(*a, *b);
        *d = rotate::<8, 24>(_mm_xor_si128(*d, *a));
        *c = _mm_add_epi32(*c, *d);
        *b = rotate::<7, 25>(_mm_xor_si128(*b, *c));
    }

    #[target_feature(enable = "sse2")]
    pub(super) fn chacha8_block(key: &[u32; 8], block: u64, stream: u64) -> [u32; 16] {
        let input = [
            row(SIGMA),
            row([key[0], key[1], key[2], key[3]]),
            row([key[4], key[5], key[6], key[7]]),
            row([block as u32, (block >> 32) as u32, stream as u32, (stream >> 32) as u32]),
        ];
        let [mut a, mut b, mut c, mut d] = input;
        for _ in 0..4 {
            columns(&mut a, &mut b, &mut c, &mut d);
            // Lane i of b, c, d moved to lanes i - 1, i - 2, i - 3: the diagonals become columns.
            b = _mm_shuffle_epi32::<0b00_11_10_01>(b);
            c = _mm_shuffle_epi32::<0b01_00_11_10>(c);
            d = _mm_shuffle_epi32::<0b10_01_00_11>(d);
            columns(&mut a, &mut b, &mut c, &mut d);
            b = _mm_shuffle_epi32::<0b10_01_00_11>(b);
            c = _mm_shuffle_epi32::<0b01_00_11_10>(c);
            d = _mm_shuffle_epi32::<0b00_11_10_01>(d);
        }
        let rows = [a, b, c, d].into_iter().zip(input).map(|(x, i)| words(_mm_add_epi32(x, i)));
        let mut out = [0u32; 16];
        for (k, w) in rows.enumerate() {
            out[4 * k..4 * k + 4].copy_from_slice(&w);
        }
        out
    }
}

impl StreamRng {
    fn word(&mut self) -> u32 {
        if self.next == 16 {
            self.words = chacha8_block(&self.key, self.block, self.stream);
            self.block = self.block.wrapping_add(1);
            self.next = 0;
        }
        self.next += 1;
        self.words[self.next - 1]
    }
}

impl TryRng for StreamRng {
    type Error = Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok(self.word())
    }

    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        let lo = self.word();
        Ok(u64::from(self.word()) << 32 | u64::from(lo))
    }

    /// Little-endian words; the rest of a word a short tail leaves is skipped, as the library does.
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        for chunk in dst.chunks_mut(4) {
            let w = self.word().to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, RngExt};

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

    /// The library's generator at stream `index`, as the streams were drawn before [`StreamRng`].
    fn library(seed: u64, index: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index);
        rng.set_word_pos(0);
        rng
    }

    #[test]
    fn both_block_functions_are_the_same() {
        let s = CounterStreams::new(7);
        for (block, stream) in [(0, 0), (1, 0), (0, 1), (u64::MAX, 3), (1 << 32, u64::MAX), (12_345, 678_910)] {
            assert_eq!(chacha8_block(&s.key, block, stream), chacha8_block_portable(&s.key, block, stream));
        }
    }

    #[test]
    fn the_streams_are_rand_chachas_word_for_word() {
        let indices = [0, 1, 2, 7, 1000, 123_456_789, u32::MAX as u64, u32::MAX as u64 + 1, u64::MAX];
        for seed in (0..40u64).chain([u64::MAX, 0x9e37_79b9_7f4a_7c15]) {
            let s = CounterStreams::new(seed);
            for &index in &indices {
                // 300 words: five of the library's 4-block refills, pairs straddling every block edge.
                let (mut mine, mut theirs) = (s.at(index), library(seed, index));
                for n in 0..100 {
                    assert_eq!(mine.next_u32(), theirs.next_u32(), "seed {seed} stream {index} word {n}");
                    assert_eq!(mine.next_u64(), theirs.next_u64(), "seed {seed} stream {index} pair {n}");
                }
                // Odd offsets, so that a u64 spans two blocks, and byte fills with short tails.
                let (mut mine, mut theirs) = (s.at(index), library(seed, index));
                for n in 0..40 {
                    let (mut a, mut b) = ([0u8; 23], [0u8; 23]);
                    let len = n % 23;
                    mine.fill_bytes(&mut a[..len]);
                    theirs.fill_bytes(&mut b[..len]);
                    assert_eq!(a, b, "seed {seed} stream {index} fill {n}");
                    assert_eq!(mine.next_u64(), theirs.next_u64(), "seed {seed} stream {index} after fill {n}");
                }
                // What the delay and loss models draw: a ranged integer, a float, a normal.
                let (mut mine, mut theirs) = (s.at(index), library(seed, index));
                assert_eq!(mine.random_range(0..=800_000_000u64), theirs.random_range(0..=800_000_000u64));
                assert_eq!(mine.random::<f64>().to_bits(), theirs.random::<f64>().to_bits());
                let normal = rand_distr::Normal::<f64>::new(0.2, 0.05).expect("a normal law");
                use rand_distr::Distribution;
                assert_eq!(normal.sample(&mut mine).to_bits(), normal.sample(&mut theirs).to_bits());
            }
        }
    }
}
