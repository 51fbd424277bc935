//! Collision operators: BGK (single relaxation time) and TRT (two relaxation times).
//!
//! Both act on weight-shifted populations (see [`super::equilibrium`]) and include the Guo
//! source. They are small `Copy` structs implementing [`Collision`]; the streaming kernel is
//! generic over them, so the choice is made once per step, never per node.

use super::equilibrium;
use super::forcing::GuoSource;
use super::real::Real;
use super::stencil::{HALF, OPP, Q};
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
    fn collide<R: Real>(&self, g: &mut [R; Q], drho: R, ux: R, uy: R, src: &GuoSource<R>);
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
}

#[cfg(test)]
mod tests {
    use super::super::forcing;
    use super::*;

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
