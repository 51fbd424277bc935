//! Collision operators: BGK (single relaxation time) and TRT (two relaxation times).
//!
//! Both act on weight-shifted populations (see [`super::equilibrium`]) and include the Guo
//! source. They are small `Copy` structs implementing [`Collision`]; the streaming kernel is
//! generic over them, so the choice is made once per step, never per node.

use super::equilibrium::{self, c_dot};
use super::forcing::GuoSource;
use super::real::Real;
use super::stencil::{HALF, OPP, Q, W};
use serde::{Deserialize, Serialize};

/// Which collision model a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CollisionKind {
    /// Single relaxation time, `omega = 1 / tau`.
    Bgk,
    /// Two relaxation times with the magic parameter `Lambda = (tau+ - 1/2)(tau- - 1/2)`.
    Trt,
}

impl CollisionKind {
    pub fn name(self) -> &'static str {
        match self {
            CollisionKind::Bgk => "bgk",
            CollisionKind::Trt => "trt",
        }
    }
}

/// A collision operator: relaxes the populations of one node towards equilibrium and adds the
/// forcing, in place.
pub trait Collision: Copy + Send + Sync {
    /// `g`: pre-collision shifted populations; on return, post-collision.
    /// `drho`, `(ux, uy)`: the node's density deviation and force-corrected velocity.
    /// Generic over [`Real`]: one node (`f64`) or a pack of nodes ([`super::real::Lanes`]).
    /// This is the textbook form, term by term: the reference for [`relax_forced`], which
    /// the kernel uses.
    fn collide<R: Real>(&self, g: &mut [R; Q], drho: R, ux: R, uy: R, src: &GuoSource<R>);

    /// The even and odd relaxation rates `(omega_plus, omega_minus)`; BGK has them equal.
    fn rates(&self) -> (f64, f64);
}

/// The same collision as [`Collision::collide`] with the Guo source of force `(fx, fy)`, in the
/// form the kernel uses: each direction and its opposite are relaxed together through their
/// even and odd parts, so the equilibrium and source are built once per pair from shared
/// node constants. About half the arithmetic of the term-by-term form; equal to it to
/// round-off (see the tests).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn relax_forced<R: Real>(
    g: &mut [R; Q],
    drho: R,
    ux: R,
    uy: R,
    fx: R,
    fy: R,
    omega_plus: f64,
    omega_minus: f64,
) {
    let rho = R::splat(1.0) + drho;
    let usq = R::splat(1.5) * (ux * ux + uy * uy);
    let uf3 = R::splat(3.0) * (ux * fx + uy * fy);
    let (wp, wm) = (R::splat(omega_plus), R::splat(omega_minus));
    let sp = R::splat(1.0 - 0.5 * omega_plus);
    let sm = R::splat(1.0 - 0.5 * omega_minus);
    // Node constants shared by every direction.
    let base = drho - rho * usq;
    let rho45 = R::splat(4.5) * rho;
    let rho3 = R::splat(3.0) * rho;
    let half = R::splat(0.5);
    // Rest population: even only.
    let w0 = R::splat(W[0]);
    g[0] += -wp * (g[0] - w0 * base) - sp * w0 * uf3;
    for &q in &HALF {
        let o = OPP[q];
        let w = R::splat(W[q]);
        let cu = c_dot(q, ux, uy);
        let cf = c_dot(q, fx, fy);
        // Even and odd parts of the equilibrium and of the source.
        let eq_even = w * (base + rho45 * cu * cu);
        let eq_odd = w * rho3 * cu;
        let src_even = w * (R::splat(9.0) * cu * cf - uf3);
        let src_odd = w * R::splat(3.0) * cf;
        let even = half * (g[q] + g[o]);
        let odd = half * (g[q] - g[o]);
        let de = -wp * (even - eq_even) + sp * src_even;
        let dd = -wm * (odd - eq_odd) + sm * src_odd;
        g[q] += de + dd;
        g[o] += de - dd;
    }
}

/// BGK: `f* = f - omega (f - f^eq) + (1 - omega/2) S`.
#[derive(Clone, Copy, Debug)]
pub struct Bgk {
    pub omega: f64,
}

impl Bgk {
    pub fn new(tau: f64) -> Self {
        Bgk { omega: 1.0 / tau }
    }
}

impl Collision for Bgk {
    #[inline(always)]
    fn collide<R: Real>(&self, g: &mut [R; Q], drho: R, ux: R, uy: R, src: &GuoSource<R>) {
        let eq = equilibrium::shifted(drho, ux, uy);
        let w = R::splat(self.omega);
        let fs = R::splat(1.0 - 0.5 * self.omega);
        for q in 0..Q {
            g[q] += -w * (g[q] - eq[q]) + fs * (src.even[q] + src.odd[q]);
        }
    }
    fn rates(&self) -> (f64, f64) {
        (self.omega, self.omega)
    }
}

/// TRT: even parts relax with `omega+ = 1/tau`, odd parts with `omega-`, chosen so that
/// `(1/omega+ - 1/2)(1/omega- - 1/2) = Lambda`.
#[derive(Clone, Copy, Debug)]
pub struct Trt {
    pub omega_plus: f64,
    pub omega_minus: f64,
}

impl Trt {
    pub fn new(tau: f64, magic: f64) -> Self {
        let tau_minus = 0.5 + magic / (tau - 0.5);
        Trt {
            omega_plus: 1.0 / tau,
            omega_minus: 1.0 / tau_minus,
        }
    }
}

impl Collision for Trt {
    #[inline(always)]
    fn collide<R: Real>(&self, g: &mut [R; Q], drho: R, ux: R, uy: R, src: &GuoSource<R>) {
        let eq = equilibrium::shifted(drho, ux, uy);
        let (wp, wm) = (R::splat(self.omega_plus), R::splat(self.omega_minus));
        let sp = R::splat(1.0 - 0.5 * self.omega_plus);
        let sm = R::splat(1.0 - 0.5 * self.omega_minus);
        let half = R::splat(0.5);
        g[0] += -wp * (g[0] - eq[0]) + sp * src.even[0];
        for &q in &HALF {
            let o = OPP[q];
            let np = half * ((g[q] + g[o]) - (eq[q] + eq[o]));
            let nm = half * ((g[q] - g[o]) - (eq[q] - eq[o]));
            let even = sp * src.even[q];
            let odd = sm * src.odd[q];
            g[q] += -wp * np - wm * nm + even + odd;
            g[o] += -wp * np + wm * nm + even - odd;
        }
    }
    fn rates(&self) -> (f64, f64) {
        (self.omega_plus, self.omega_minus)
    }
}

#[cfg(test)]
mod tests {
    use super::super::forcing;
    use super::*;

    #[test]
    fn paired_form_equals_the_textbook_form() {
        for (tau, magic) in [
            (0.51, 0.25),
            (0.8, 3.0 / 16.0),
            (1.0, 3.0 / 16.0),
            (3.7, 0.1),
        ] {
            let trt = Trt::new(tau, magic);
            let bgk = Bgk::new(tau);
            for k in 0..20 {
                let x = k as f64;
                let g0: [f64; Q] = std::array::from_fn(|q| 0.01 * (q as f64 + 0.3 * x).sin());
                let (drho, ux, uy) = (0.004 * (x * 0.7).cos(), 0.03 * (x * 1.3).sin(), -0.02);
                let (fx, fy) = (1e-5 * (1.0 + x), -3e-6 * x);
                let src = forcing::source(ux, uy, fx, fy);
                for (c, (wp, wm)) in [(0, trt.rates()), (1, bgk.rates())] {
                    let (mut a, mut b) = (g0, g0);
                    if c == 0 {
                        trt.collide(&mut a, drho, ux, uy, &src);
                    } else {
                        bgk.collide(&mut a, drho, ux, uy, &src);
                    }
                    relax_forced(&mut b, drho, ux, uy, fx, fy, wp, wm);
                    for q in 0..Q {
                        assert!(
                            (a[q] - b[q]).abs() < 1e-16,
                            "tau {tau} q {q}: {} {}",
                            a[q],
                            b[q]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn trt_with_equal_rates_is_bgk() {
        let tau = 0.83;
        // Lambda = (tau - 1/2)^2 gives tau- = tau.
        let trt = Trt::new(tau, (tau - 0.5) * (tau - 0.5));
        let bgk = Bgk::new(tau);
        let mut a: [f64; Q] = std::array::from_fn(|q| 0.01 * (q as f64).sin());
        let mut b = a;
        let src = forcing::source(0.01, 0.02, 1e-5, -2e-5);
        trt.collide(&mut a, 0.003, 0.01, 0.02, &src);
        bgk.collide(&mut b, 0.003, 0.01, 0.02, &src);
        for q in 0..Q {
            assert!((a[q] - b[q]).abs() < 1e-15, "q={q}");
        }
    }
}
