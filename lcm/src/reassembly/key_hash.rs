//! A fast keyed hasher for the reassembler's `(source, seqno)` maps.
//!
//! std's SipHash was the largest bookkeeping cost per reassembled message (several lookups per
//! fragment). The keys are short and the maps small and bounded (`max_partials`,
//! `RECENT_COMPLETED`), so a multiply-rotate hash with a per-reassembler random seed is enough:
//! the seed keeps collisions unpredictable to a sender, and even a fully colliding map stays
//! bounded in size.

use std::collections::hash_map::RandomState;
use std::hash::{BuildHasher, Hasher};

const K: u64 = 0x9E37_79B9_7F4A_7C15;

/// Builds [`KeyHasher`]s seeded once per map.
#[derive(Debug, Clone)]
pub(super) struct KeyHashBuilder {
    seed: u64,
}

impl Default for KeyHashBuilder {
    fn default() -> Self {
        // RandomState is std's per-process random key; one hash of nothing draws a u64 from it.
        Self {
            seed: RandomState::new().hash_one(()),
        }
    }
}

impl BuildHasher for KeyHashBuilder {
    type Hasher = KeyHasher;
    fn build_hasher(&self) -> KeyHasher {
        KeyHasher(self.seed)
    }
}

#[derive(Debug)]
pub(super) struct KeyHasher(u64);

impl KeyHasher {
    fn mix(&mut self, v: u64) {
        self.0 = (self.0 ^ v).wrapping_mul(K).rotate_left(29);
    }
}

impl Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let mut w = [0u8; 8];
            w.copy_from_slice(c);
            self.mix(u64::from_le_bytes(w));
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut w = [0u8; 8];
            w[..rest.len()].copy_from_slice(rest);
            self.mix(u64::from_le_bytes(w) ^ ((rest.len() as u64) << 56));
        }
    }
    fn write_u8(&mut self, v: u8) {
        self.mix(u64::from(v));
    }
    fn write_u16(&mut self, v: u16) {
        self.mix(u64::from(v));
    }
    fn write_u32(&mut self, v: u32) {
        self.mix(u64::from(v));
    }
    fn write_u64(&mut self, v: u64) {
        self.mix(v);
    }
    fn write_usize(&mut self, v: usize) {
        self.mix(v as u64);
    }
    fn finish(&self) -> u64 {
        // murmur3's fmix64: spreads every input bit over the high bits hashbrown uses.
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        h ^= h >> 33;
        h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
        h ^ (h >> 33)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;
    use std::net::SocketAddr;

    #[test]
    fn distinct_keys_spread() {
        let b = KeyHashBuilder::default();
        let mut seen = HashSet::new();
        for port in 0..64u16 {
            for seqno in 0..64u32 {
                let key: (SocketAddr, u32) = (([127, 0, 0, 1], port).into(), seqno);
                seen.insert(b.hash_one(key));
            }
        }
        assert_eq!(seen.len(), 64 * 64);
        // Seeds differ between builders, so hashes do too.
        let key: (SocketAddr, u32) = (([10, 0, 0, 1], 7).into(), 1);
        assert_ne!(
            KeyHashBuilder::default().hash_one(key),
            KeyHashBuilder::default().hash_one(key)
        );
    }
}
