//! Byte-level mutations of a valid input.

use proptest::prelude::*;

/// One edit of a byte string. Offsets are taken modulo the current length (so any `usize` is a
/// valid offset and shrinking stays meaningful); an edit that needs a byte is skipped on an
/// empty input.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// Flip bit `bit % 8` of the byte at the offset.
    FlipBit(usize, u8),
    /// Replace the byte at the offset.
    Overwrite(usize, u8),
    /// Insert a byte before the offset (or at the end).
    Insert(usize, u8),
    /// Remove up to `len` bytes from the offset.
    Cut(usize, usize),
    /// Keep only the bytes before the offset.
    Truncate(usize),
    /// Copy up to `len` bytes of the donor (another valid input), starting at `from`, over the
    /// input at `to`, growing it if needed: a field of one message lands inside another.
    Splice { from: usize, len: usize, to: usize },
    /// Add `delta` (wrapping) to the little-endian integer of `width` bytes (1, 2, 4 or 8) at the
    /// offset: a count or length field read as one more, one less, or far off.
    AddLe { at: usize, width: usize, delta: i64 },
}

/// A few mutations in a row, of every kind.
pub fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(mutation(), 1..4)
}

/// One mutation of any kind.
pub fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::FlipBit(i, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Overwrite(i, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Insert(i, b)),
        (any::<usize>(), 1usize..40).prop_map(|(i, n)| Mutation::Cut(i, n)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 1usize..40, any::<usize>()).prop_map(|(from, len, to)| Mutation::Splice { from, len, to }),
        (any::<usize>(), prop::sample::select(vec![1usize, 2, 4, 8]), length_delta())
            .prop_map(|(at, width, delta)| Mutation::AddLe { at, width, delta }),
    ]
}

/// Deltas for a count or length field: off by one, by a little, or by a lot.
pub fn length_delta() -> impl Strategy<Value = i64> {
    prop_oneof![Just(1i64), Just(-1), -8i64..=8, any::<i64>()]
}

/// Applies `mutations` to `bytes` in order; `donor` is what [`Mutation::Splice`] copies from.
pub fn apply(mut bytes: Vec<u8>, mutations: &[Mutation], donor: &[u8]) -> Vec<u8> {
    for m in mutations {
        let n = bytes.len();
        match *m {
            Mutation::FlipBit(i, bit) if n > 0 => bytes[i % n] ^= 1 << (bit % 8),
            Mutation::Overwrite(i, b) if n > 0 => bytes[i % n] = b,
            Mutation::Insert(i, b) => bytes.insert(i % (n + 1), b),
            Mutation::Cut(i, k) if n > 0 => {
                let at = i % n;
                bytes.drain(at..(at + k).min(n));
            }
            Mutation::Truncate(i) => bytes.truncate(i % (n + 1)),
            Mutation::Splice { from, len, to } if !donor.is_empty() => {
                let from = from % donor.len();
                let chunk = &donor[from..(from + len).min(donor.len())];
                let to = to % (n + 1);
                bytes.resize(bytes.len().max(to + chunk.len()), 0);
                bytes[to..to + chunk.len()].copy_from_slice(chunk);
            }
            Mutation::AddLe { at, width, delta } if n > 0 => add_le(&mut bytes, at % n, width, delta),
            _ => {}
        }
    }
    bytes
}

/// Adds `delta` (wrapping) to the little-endian integer of `width` bytes at `at`; the integer is
/// cut short at the end of the input (the bytes past it are taken as absent, not as zero).
pub fn add_le(bytes: &mut [u8], at: usize, width: usize, delta: i64) {
    let end = (at + width.min(8)).min(bytes.len());
    let field = &mut bytes[at..end];
    let mut raw = [0u8; 8];
    raw[..field.len()].copy_from_slice(field);
    let sum = u64::from_le_bytes(raw).wrapping_add(delta as u64);
    let len = field.len();
    field.copy_from_slice(&sum.to_le_bytes()[..len]);
}

/// Reads the little-endian integer of `width` bytes at `at` (the suites check what an
/// [`add_le`] of a length field did).
pub fn read_le(bytes: &[u8], at: usize, width: usize) -> u64 {
    let mut raw = [0u8; 8];
    raw[..width].copy_from_slice(&bytes[at..at + width]);
    u64::from_le_bytes(raw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_mutation_does_what_it_says() {
        let base = vec![0x10u8, 0x20, 0x30, 0x40];
        let one = |m: Mutation| apply(base.clone(), &[m], &[0xaa, 0xbb, 0xcc]);
        assert_eq!(one(Mutation::FlipBit(5, 9)), [0x10, 0x22, 0x30, 0x40]);
        assert_eq!(one(Mutation::Overwrite(2, 7)), [0x10, 0x20, 7, 0x40]);
        assert_eq!(one(Mutation::Insert(4, 7)), [0x10, 0x20, 0x30, 0x40, 7]);
        assert_eq!(one(Mutation::Cut(3, 9)), [0x10, 0x20, 0x30]);
        assert_eq!(one(Mutation::Truncate(1)), [0x10]);
        assert_eq!(one(Mutation::Splice { from: 1, len: 5, to: 3 }), [0x10, 0x20, 0x30, 0xbb, 0xcc]);
        assert_eq!(one(Mutation::AddLe { at: 0, width: 2, delta: -0x11 }), [0xff, 0x1f, 0x30, 0x40]);
        assert_eq!(one(Mutation::AddLe { at: 3, width: 4, delta: 1 }), [0x10, 0x20, 0x30, 0x41]);
        assert_eq!(read_le(&[1, 2, 3], 1, 2), 0x0302);
        assert!(apply(vec![], &[Mutation::FlipBit(0, 0), Mutation::Cut(0, 1)], &[]).is_empty());
    }
}
