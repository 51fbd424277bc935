//! Guo forcing (Guo, Zheng & Shi 2002): the body-force source term and the force-corrected
//! velocity.
//!
//! The source is split into the parts even and odd under `c -> -c`, because TRT relaxes them
//! with different rates. BGK applies `(1 - omega/2)` to their sum.

use super::stencil::{CX, CY, Q, W};

/// The Guo source `S_i = w_i [3 (c_i - u) + 9 (c_i . u) c_i] . F`, split by parity.
#[derive(Clone, Copy, Debug)]
pub struct GuoSource {
    /// `w_i [9 (c_i . u)(c_i . F) - 3 u . F]`, even in `c_i`.
    pub even: [f64; Q],
    /// `3 w_i c_i . F`, odd in `c_i`.
    pub odd: [f64; Q],
}

/// Source terms for lattice velocity `(ux, uy)` and lattice force density `(fx, fy)`.
#[inline(always)]
pub fn source(ux: f64, uy: f64, fx: f64, fy: f64) -> GuoSource {
    let uf = ux * fx + uy * fy;
    let mut even = [0.0; Q];
    let mut odd = [0.0; Q];
    for q in 0..Q {
        let (cx, cy) = (CX[q] as f64, CY[q] as f64);
        let cu = cx * ux + cy * uy;
        let cf = cx * fx + cy * fy;
        even[q] = W[q] * (9.0 * cu * cf - 3.0 * uf);
        odd[q] = W[q] * 3.0 * cf;
    }
    GuoSource { even, odd }
}

/// The velocity consistent with Guo forcing: `u = (sum_i f_i c_i + F/2) / rho`.
#[inline(always)]
pub fn velocity(rho: f64, jx: f64, jy: f64, fx: f64, fy: f64) -> (f64, f64) {
    let inv = 1.0 / rho;
    ((jx + 0.5 * fx) * inv, (jy + 0.5 * fy) * inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn source_moments() {
        let (ux, uy, fx, fy) = (0.02, -0.01, 1e-4, 3e-5);
        let s = source(ux, uy, fx, fy);
        let tot: [f64; Q] = std::array::from_fn(|q| s.even[q] + s.odd[q]);
        let m0: f64 = tot.iter().sum();
        let mx: f64 = (0..Q).map(|q| tot[q] * CX[q] as f64).sum();
        let my: f64 = (0..Q).map(|q| tot[q] * CY[q] as f64).sum();
        // zeroth moment 0, first moment F, second moment (uF + Fu)
        assert!(m0.abs() < 1e-18);
        assert!((mx - fx).abs() < 1e-18 && (my - fy).abs() < 1e-18);
        let mxy: f64 = (0..Q).map(|q| tot[q] * (CX[q] * CY[q]) as f64).sum();
        assert!((mxy - (ux * fy + uy * fx)).abs() < 1e-18);
    }
}
