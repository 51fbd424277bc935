//! The D2Q9 velocity set: directions, weights and opposites.
//!
//! Ordering: 0 rest, 1..=4 axis directions (E, N, W, S), 5..=8 diagonals (NE, NW, SW, SE).

/// Number of discrete velocities.
pub const Q: usize = 9;

/// x components of the lattice velocities.
pub const CX: [i32; Q] = [0, 1, 0, -1, 0, 1, -1, -1, 1];
/// y components of the lattice velocities.
pub const CY: [i32; Q] = [0, 0, 1, 0, -1, 1, 1, -1, -1];

/// Lattice weights.
pub const W: [f64; Q] = [
    4.0 / 9.0,
    1.0 / 9.0,
    1.0 / 9.0,
    1.0 / 9.0,
    1.0 / 9.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
];

/// Index of the direction opposite to each direction.
pub const OPP: [usize; Q] = [0, 3, 4, 1, 2, 7, 8, 5, 6];

/// Squared lattice speed of sound, c_s^2 = 1/3.
/// `[f(0), ..., f(8)]`, spelled out so that it always inlines (see `real::map_lanes`).
#[inline(always)]
pub fn map_q<T>(mut f: impl FnMut(usize) -> T) -> [T; Q] {
    [f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7), f(8)]
}

pub const CS2: f64 = 1.0 / 3.0;

/// The directions whose opposite has a larger index: one representative of each +/- pair.
pub const HALF: [usize; 4] = [1, 2, 5, 6];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_of_the_weights() {
        let s: f64 = W.iter().sum();
        assert!((s - 1.0).abs() < 1e-15);
        let (mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for q in 0..Q {
            let (cx, cy) = (CX[q] as f64, CY[q] as f64);
            sx += W[q] * cx;
            sy += W[q] * cy;
            sxx += W[q] * cx * cx;
            syy += W[q] * cy * cy;
            sxy += W[q] * cx * cy;
        }
        assert!(sx.abs() < 1e-15 && sy.abs() < 1e-15 && sxy.abs() < 1e-15);
        assert!((sxx - CS2).abs() < 1e-15 && (syy - CS2).abs() < 1e-15);
    }

    #[test]
    fn opposites_are_opposite() {
        for q in 0..Q {
            assert_eq!(CX[OPP[q]], -CX[q]);
            assert_eq!(CY[OPP[q]], -CY[q]);
            assert_eq!(OPP[OPP[q]], q);
        }
        for &q in &HALF {
            assert!(OPP[q] > q);
        }
    }
}
