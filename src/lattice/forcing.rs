//! Guo forcing (Guo, Zheng & Shi 2002): the body-force source term and the force-corrected
//! velocity.
//!
//! The source is split into the parts even and odd under `c -> -c`, because TRT relaxes them
//! with different rates. BGK applies `(1 - omega/2)` to their sum.

use super::equilibrium::c_dot;
use super::real::Real;
use super::stencil::{Q, W};

/// The Guo source `S_i = w_i [3 (c_i - u) + 9 (c_i . u) c_i] . F`, split by parity.
#[derive(Clone, Copy, Debug)]
pub struct GuoSource<R = f64> {
    /// `w_i [9 (c_i . u)(c_i . F) - 3 u . F]`, even in `c_i`.
    pub even: [R; Q],
    /// `3 w_i c_i . F`, odd in `c_i`.
    pub odd: [R; Q],
}

/// Source terms for lattice velocity `(ux, uy)` and lattice force density `(fx, fy)`.
#[inline(always)]
pub fn source<R: Real>(ux: R, uy: R, fx: R, fy: R) -> GuoSource<R> {
    let uf = ux * fx + uy * fy;
    // Plain loops over q, not closures: they always unroll and inline.
    let mut even = [R::splat(0.0); Q];
    let mut odd = [R::splat(0.0); Q];
    for q in 0..Q {
        let cu = c_dot(q, ux, uy);
        let cf = c_dot(q, fx, fy);
        even[q] = R::splat(W[q]) * (R::splat(9.0) * cu * cf - R::splat(3.0) * uf);
        odd[q] = R::splat(W[q] * 3.0) * cf;
    }
    GuoSource { even, odd }
}

/// The velocity consistent with Guo forcing: `u = (sum_i f_i c_i + F/2) / rho`.
#[inline(always)]
pub fn velocity<R: Real>(rho: R, jx: R, jy: R, fx: R, fy: R) -> (R, R) {
    let inv = R::splat(1.0) / rho;
    let half = R::splat(0.5);
    ((jx + half * fx) * inv, (jy + half * fy) * inv)
}

#[cfg(test)]
mod tests {
    use super::super::stencil::{CX, CY};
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
