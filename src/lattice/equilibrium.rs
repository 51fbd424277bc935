//! Second-order Maxwell-Boltzmann equilibrium, in the weight-shifted form used for storage.
//!
//! Populations are stored as `g_i = f_i - w_i` (the deviation from the rest state at unit
//! density). This keeps the stored numbers small, so f32 storage resolves the low-Mach velocity
//! signal (see [`super::precision`] for what the arithmetic runs in).

use super::real::Real;
use super::stencil::{CX, CY, Q, W};

/// `c_q . u` without multiplying by the lattice velocity components (they are -1, 0 or 1), so
/// that the scalar and the lane code compute the same thing in the same order.
#[inline(always)]
pub fn c_dot<R: Real>(q: usize, x: R, y: R) -> R {
    let signed = |c: i32, v: R| if c > 0 { v } else { -v };
    // A zero component adds nothing: skip the addition (0 + y is y but for the sign of a zero).
    match (CX[q], CY[q]) {
        (0, 0) => R::splat(0.0),
        (cx, 0) => signed(cx, x),
        (0, cy) => signed(cy, y),
        (cx, cy) => {
            let a = signed(cx, x);
            if cy > 0 { a + y } else { a - y }
        }
    }
}

/// Shifted equilibrium `f_i^eq - w_i` for density `1 + drho` and velocity `(ux, uy)`.
#[inline(always)]
pub fn shifted<R: Real>(drho: R, ux: R, uy: R) -> [R; Q] {
    let rho = R::splat(1.0) + drho;
    let usq = R::splat(1.5) * (ux * ux + uy * uy);
    // A plain loop over q, not a closure: it always unrolls and inlines.
    let mut eq = [R::splat(0.0); Q];
    for (q, e) in eq.iter_mut().enumerate() {
        let cu = c_dot(q, ux, uy);
        *e = R::splat(W[q]) * (drho + rho * (R::splat(3.0) * cu + R::splat(4.5) * cu * cu - usq));
    }
    eq
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equilibrium_has_the_right_moments() {
        let (drho, ux, uy) = (0.01, 0.03, -0.02);
        let eq = shifted(drho, ux, uy);
        let rho = 1.0 + drho;
        let m0: f64 = eq.iter().sum();
        let mx: f64 = (0..Q).map(|q| eq[q] * CX[q] as f64).sum();
        let my: f64 = (0..Q).map(|q| eq[q] * CY[q] as f64).sum();
        assert!((m0 - drho).abs() < 1e-15);
        assert!((mx - rho * ux).abs() < 1e-15);
        assert!((my - rho * uy).abs() < 1e-15);
    }
}
