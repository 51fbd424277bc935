//! Collision operators: BGK (single relaxation time) and TRT (two relaxation times).
//!
//! Both act on weight-shifted populations (see [`super::equilibrium`]) and include the Guo
//! source. They are small `Copy` structs implementing [`Collision`]; the streaming kernel is
//! generic over them, so the choice is made once per step, never per node.

use super::equilibrium;
use super::forcing::GuoSource;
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
    fn collide(&self, g: &mut [f64; Q], drho: f64, ux: f64, uy: f64, src: &GuoSource);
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
    fn collide(&self, g: &mut [f64; Q], drho: f64, ux: f64, uy: f64, src: &GuoSource) {
        let eq = equilibrium::shifted(drho, ux, uy);
        let w = self.omega;
        let fs = 1.0 - 0.5 * w;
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
    fn collide(&self, g: &mut [f64; Q], drho: f64, ux: f64, uy: f64, src: &GuoSource) {
        let eq = equilibrium::shifted(drho, ux, uy);
        let (wp, wm) = (self.omega_plus, self.omega_minus);
        let (sp, sm) = (1.0 - 0.5 * wp, 1.0 - 0.5 * wm);
        g[0] += -wp * (g[0] - eq[0]) + sp * src.even[0];
        for &q in &HALF {
            let o = OPP[q];
            let np = 0.5 * ((g[q] + g[o]) - (eq[q] + eq[o]));
            let nm = 0.5 * ((g[q] - g[o]) - (eq[q] - eq[o]));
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
