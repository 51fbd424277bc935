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
