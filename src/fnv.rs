//! FNV-1a, 64 bits: the one hash behind the checkpoint's checksum, the case digest and the
//! source digest. `build.rs` includes this file as its own module (`#[path]`), so the build
//! script and the crate cannot drift apart; keep it free of `crate::` paths.

/// FNV-1a, 64 bits.
#[derive(Clone, Copy, Debug)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    pub fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    pub fn finish(self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::Fnv64;

    fn hash(s: &str) -> u64 {
        let mut h = Fnv64::default();
        h.bytes(s.as_bytes());
        h.finish()
    }

    /// The published FNV-1a 64 test vectors: the digests in summaries and checkpoints are
    /// the standard hash, reproducible by any FNV implementation.
    #[test]
    fn matches_the_published_vectors() {
        assert_eq!(hash(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(hash("a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(hash("foobar"), 0x8594_4171_f739_67e8);
    }
}
