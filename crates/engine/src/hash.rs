//! A small multiplicative hasher for integer keys (edge keys, vertex ids, coordinate bits).
//!
//! std's SipHash protects against adversarial keys, which we do not have; for the
//! millions of edge look-ups of refinement, noding and validation it is several times
//! slower. Iteration order of these maps is never used for output, so results stay
//! deterministic.

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

/// A small multiplicative hasher for integer keys (vertex pairs, coordinate bits). The std
/// SipHash is DoS-resistant but several times slower, which matters at millions of edges.
#[derive(Default, Clone, Copy)]
pub struct FastHasher {
    hash: u64,
}

impl FastHasher {
    const K: u64 = 0x9e37_79b9_7f4a_7c15;

    #[inline]
    fn add(&mut self, word: u64) {
        self.hash = (self.hash.rotate_left(5) ^ word).wrapping_mul(Self::K);
    }
}

impl Hasher for FastHasher {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.add(u64::from_le_bytes(word));
        }
    }

    #[inline]
    fn write_u32(&mut self, v: u32) {
        self.add(u64::from(v));
    }

    #[inline]
    fn write_u64(&mut self, v: u64) {
        self.add(v);
    }

    #[inline]
    fn write_usize(&mut self, v: usize) {
        self.add(v as u64);
    }

    /// The multiply only carries low key bits upwards, and the table picks buckets from the
    /// low bits: keys such as the bits of integral coordinates differ only in their high bits,
    /// so finish with a full avalanche (the MurmurHash3 finaliser).
    #[inline]
    fn finish(&self) -> u64 {
        let mut h = self.hash;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^ (h >> 33)
    }
}

pub type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<FastHasher>>;

pub fn fast_map_with_capacity<K, V>(capacity: usize) -> FastMap<K, V> {
    FastMap::with_capacity_and_hasher(capacity, Default::default())
}

pub type FastSet<K> = HashSet<K, BuildHasherDefault<FastHasher>>;

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn hasher_spreads_integral_coordinates() {
        use std::hash::{BuildHasher, BuildHasherDefault};
        let build = BuildHasherDefault::<FastHasher>::default();
        let mut low_bits = std::collections::HashSet::new();
        for x in 0..64 {
            for y in 0..64 {
                let key = ((x as f64).to_bits(), (y as f64).to_bits());
                low_bits.insert(build.hash_one(key) & 0xfff);
            }
        }
        assert!(
            low_bits.len() > 2000,
            "only {} buckets of 4096",
            low_bits.len()
        );
    }
}
