//! Fixtures the immersed-boundary tests share: a small deterministic generator and a grid.

use crate::geometry::Grid;

/// A small deterministic generator (xorshift64*), uniform in [0, 1).
pub(super) struct Rng(pub(super) u64);
impl Rng {
    pub(super) fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub(super) fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

pub(super) fn grid() -> Grid {
    Grid {
        nx: 24,
        ny: 16,
        dx_m: 0.5e-6,
        origin_m: (-1.0e-6, 2.0e-6),
    }
}

pub(super) fn box_len(g: &Grid) -> f64 {
    g.nx as f64 * g.dx_m
}
