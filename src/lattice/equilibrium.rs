//! Second-order Maxwell-Boltzmann equilibrium, in the weight-shifted form used for storage.
//!
//! Populations are stored as `g_i = f_i - w_i` (the deviation from the rest state at unit
//! density). This keeps the stored numbers small, so f32 storage resolves the low-Mach velocity
//! signal; the arithmetic itself is always f64.

use super::stencil::{CX, CY, Q, W};

/// Shifted equilibrium `f_i^eq - w_i` for density `1 + drho` and velocity `(ux, uy)`.
#[inline(always)]
pub fn shifted(drho: f64, ux: f64, uy: f64) -> [f64; Q] {
    let rho = 1.0 + drho;
    let usq = 1.5 * (ux * ux + uy * uy);
    let mut eq = [0.0; Q];
    for q in 0..Q {
        let cu = CX[q] as f64 * ux + CY[q] as f64 * uy;
        eq[q] = W[q] * (drho + rho * (3.0 * cu + 4.5 * cu * cu - usq));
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
