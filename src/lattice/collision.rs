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

    /// Whether the two rates are always equal (BGK): the kernel then uses
    /// [`relax_forced_single`], which needs no even/odd split of the populations.
    const SINGLE_RATE: bool = false;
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
    // With even = (g_q + g_o)/2 and odd = (g_q - g_o)/2 for a direction q and its opposite o,
    // the textbook update is
    //   de = -w+ (even - w (base + 4.5 rho cu^2)) + s+ w (9 cu cf - 3 u.F)
    //   dd = -w- (odd - 3 w rho cu) + s- 3 w cf
    // with base = drho - 1.5 rho u^2 and s± = 1 - w±/2. Collected by what they multiply:
    //   de = w (A + cu (B cu + C cf)) - (w+/2)(g_q + g_o),
    //   dd = w (D cu + E cf) - (w-/2)(g_q - g_o),
    // with A..E from [`PairTerms`].
    let t = PairTerms::new(drho, ux, uy, fx, fy, omega_plus, omega_minus);
    let wp = R::splat(omega_plus);
    let (hwp, hwm) = (R::splat(0.5 * omega_plus), R::splat(0.5 * omega_minus));
    // Rest population: even only; its equilibrium and source give w0 A.
    g[0] = (-wp).mul_add(g[0], R::splat(W[0]).mul_add(t.a, g[0]));
    for &q in &HALF {
        let o = OPP[q];
        let (even, odd) = t.pair(q, ux, uy, fx, fy);
        let de = (-hwp).mul_add(g[q] + g[o], even);
        let dd = (-hwm).mul_add(g[q] - g[o], odd);
        g[q] += de + dd;
        g[o] += de - dd;
    }
}

/// [`relax_forced`] for equal rates (BGK): with `omega+ = omega- = omega` the even/odd split of
/// the populations cancels, and each direction pair is
///   g*_q = (1 - omega) g_q + w (A + cu (B cu + C cf)) + w (D cu + E cf),
///   g*_o = (1 - omega) g_o + w (A + cu (B cu + C cf)) - w (D cu + E cf),
/// with A..E from `PairTerms`: a third fewer operations. Equal to the textbook form to
/// round-off (see the tests).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn relax_forced_single<R: Real>(
    g: &mut [R; Q],
    drho: R,
    ux: R,
    uy: R,
    fx: R,
    fy: R,
    omega: f64,
) {
    let t = PairTerms::new(drho, ux, uy, fx, fy, omega, omega);
    let keep = R::splat(1.0 - omega);
    g[0] = keep.mul_add(g[0], R::splat(W[0]) * t.a);
    for &q in &HALF {
        let o = OPP[q];
        let (even, odd) = t.pair(q, ux, uy, fx, fy);
        g[q] = keep.mul_add(g[q], even + odd);
        g[o] = keep.mul_add(g[o], even - odd);
    }
}

/// The equilibrium-plus-source parts shared by both relaxations, built once per node: with
/// `A = w+ base - 3 s+ u.F`, `B = 4.5 w+ rho`, `C = 9 s+`, `D = 3 w- rho`, `E = 3 s-`
/// (`base = drho - 1.5 rho u^2`, `s± = 1 - w±/2`), the pair of direction q and its opposite
/// gets the even part `w (A + cu (B cu + C cf))` and the odd part `w (D cu + E cf)`. The five
/// products are scaled once per weight class (axis 1/9, diagonal 1/36).
struct PairTerms<R> {
    a: R,
    axis: [R; 5],
    diag: [R; 5],
}

impl<R: Real> PairTerms<R> {
    #[inline(always)]
    fn new(drho: R, ux: R, uy: R, fx: R, fy: R, omega_plus: f64, omega_minus: f64) -> Self {
        let rho = R::splat(1.0) + drho;
        let usq = R::splat(1.5) * (ux * ux + uy * uy);
        let uf = ux * fx + uy * fy;
        let base = drho - rho * usq;
        let a = R::splat(omega_plus) * base - R::splat(3.0 * (1.0 - 0.5 * omega_plus)) * uf;
        let b = R::splat(4.5 * omega_plus) * rho;
        let d = R::splat(3.0 * omega_minus) * rho;
        let c = 9.0 * (1.0 - 0.5 * omega_plus);
        let e = 3.0 * (1.0 - 0.5 * omega_minus);
        let class = |w: f64| {
            [
                R::splat(w) * a,
                R::splat(w) * b,
                R::splat(w * c),
                R::splat(w) * d,
                R::splat(w * e),
            ]
        };
        PairTerms {
            a,
            axis: class(W[1]),
            diag: class(W[5]),
        }
    }

    /// `(even, odd)` for the pair of direction `q` (one of [`HALF`]).
    #[inline(always)]
    fn pair(&self, q: usize, ux: R, uy: R, fx: R, fy: R) -> (R, R) {
        let [wa, wb, wc, wd, we] = if q < 5 { self.axis } else { self.diag };
        let cu = c_dot(q, ux, uy);
        let cf = c_dot(q, fx, fy);
        (
            cu.mul_add(wb.mul_add(cu, wc * cf), wa),
            wd.mul_add(cu, we * cf),
        )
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
    const SINGLE_RATE: bool = true;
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
                    if c == 1 {
                        let mut s = g0;
                        relax_forced_single(&mut s, drho, ux, uy, fx, fy, wp);
                        for q in 0..Q {
                            assert!((a[q] - s[q]).abs() < 1e-16, "bgk single, tau {tau} q {q}");
                        }
                    }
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

    /// The f32 bulk arithmetic of f32 runs computes the same collision to f32 round-off.
    #[test]
    fn f32_arithmetic_tracks_f64() {
        let (wp, wm) = Trt::new(0.8, 3.0 / 16.0).rates();
        let g0: [f64; Q] = std::array::from_fn(|q| 0.01 * (q as f64 + 0.3).sin());
        let (drho, ux, uy, fx, fy) = (0.004, 0.03, -0.02, 1e-5, -3e-6);
        let mut a = g0;
        relax_forced(&mut a, drho, ux, uy, fx, fy, wp, wm);
        let mut b: [f32; Q] = std::array::from_fn(|q| g0[q] as f32);
        let c = |v: f64| v as f32;
        relax_forced(&mut b, c(drho), c(ux), c(uy), c(fx), c(fy), wp, wm);
        for q in 0..Q {
            assert!(
                (a[q] - b[q] as f64).abs() < 1e-8,
                "q {q}: {} {}",
                a[q],
                b[q]
            );
            assert!(
                (a[q] - g0[q]).abs() > 1e-5,
                "q {q}: the collision must change g"
            );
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
