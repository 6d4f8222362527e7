//! A fast hash for the links' map, keyed by (source, destination): the relay looks a link up for
//! every envelope sent and delivered, and a B-tree of a million links (a 1,000-UAV swarm) was a
//! tenth of a large run. The keys are our own peer ids, never an adversary's, so a multiply-rotate
//! hash (as Firefox's and rustc's) is enough.

use std::hash::{BuildHasherDefault, Hasher};

/// Multiply-rotate hashing of the integers a `(PeerId, PeerId)` is made of.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PairHasher(u64);

const K: u64 = 0x517c_c1b7_2722_0a95;

impl Hasher for PairHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }

    fn write_u8(&mut self, i: u8) {
        self.write_u64(i as u64);
    }

    fn write_u16(&mut self, i: u16) {
        self.write_u64(i as u64);
    }

    fn write_u32(&mut self, i: u32) {
        self.write_u64(i as u64);
    }

    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(K);
    }

    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }

    fn write_isize(&mut self, i: isize) {
        self.write_u64(i as u64);
    }
}

/// The map's hasher factory.
pub(crate) type PairHash = BuildHasherDefault<PairHasher>;

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;
    use std::hash::BuildHasher;
    use teleswarm_proto::PeerId;

    #[test]
    fn distinct_links_of_a_large_swarm_hash_apart() {
        let ids: Vec<PeerId> = std::iter::once(PeerId::Operator).chain((1..=300).map(PeerId::Uav)).collect();
        let h = PairHash::default();
        let hashes: HashSet<u64> =
            ids.iter().flat_map(|&a| ids.iter().map(move |&b| (a, b))).map(|p| h.hash_one(p)).collect();
        assert_eq!(hashes.len(), ids.len() * ids.len());
    }
}
