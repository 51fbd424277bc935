//! The 1D kernels `phi(r)` and their weights: the support nodes and weights of one coordinate
//! ([`Weights1D`]), and of a point on a grid, x wrapped or not.

use crate::geometry::Grid;
use crate::numeric;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A 1D immersed-boundary kernel `phi(r)`, `r` in lattice spacings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Kernel {
    /// The paper's eq. 6: `(1 + cos(pi r / 2)) / 4` for `abs(r) <= 2`. Non-zero first moment.
    Cosine,
    /// Peskin's 4-point kernel (zero first moment, sum of squares 3/8).
    Peskin4,
    /// Roma, Peskin & Berger's 3-point kernel (zero first moment, sum of squares 1/2).
    Roma3,
    /// The 2-point hat `1 - abs(r)` (bilinear interpolation).
    Linear2,
}

impl Default for Kernel {
    /// The paper's cosine kernel.
    fn default() -> Self {
        Kernel::Cosine
    }
}

impl Kernel {
    /// The name used in case files and reports: "cosine", "peskin4", "roma3", "linear2".
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Cosine => "cosine",
            Kernel::Peskin4 => "peskin4",
            Kernel::Roma3 => "roma3",
            Kernel::Linear2 => "linear2",
        }
    }

    /// The kernel called `s` (as [`Kernel::name`] writes it, ASCII case ignored).
    pub fn from_name(s: &str) -> Option<Kernel> {
        Kernel::all()
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(s.trim()))
    }

    /// Number of lattice nodes per dimension the kernel touches: 4, 4, 3, 2.
    pub fn support(self) -> usize {
        match self {
            Kernel::Cosine | Kernel::Peskin4 => 4,
            Kernel::Roma3 => 3,
            Kernel::Linear2 => 2,
        }
    }

    /// The 1D kernel `phi(r)`, `r` in lattice spacings; zero outside the support.
    #[inline]
    pub fn phi(self, r: f64) -> f64 {
        let a = r.abs();
        match self {
            Kernel::Cosine => {
                if a <= 2.0 {
                    0.25 * (1.0 + (0.5 * PI * a).cos())
                } else {
                    0.0
                }
            }
            Kernel::Peskin4 => {
                if a <= 1.0 {
                    (3.0 - 2.0 * a + (1.0 + 4.0 * a - 4.0 * a * a).max(0.0).sqrt()) * 0.125
                } else if a <= 2.0 {
                    (5.0 - 2.0 * a - (-7.0 + 12.0 * a - 4.0 * a * a).max(0.0).sqrt()) * 0.125
                } else {
                    0.0
                }
            }
            Kernel::Roma3 => {
                if a <= 0.5 {
                    (1.0 + (1.0 - 3.0 * a * a).max(0.0).sqrt()) / 3.0
                } else if a <= 1.5 {
                    let b = 1.0 - a;
                    (5.0 - 3.0 * a - (1.0 - 3.0 * b * b).max(0.0).sqrt()) / 6.0
                } else {
                    0.0
                }
            }
            Kernel::Linear2 => {
                if a <= 1.0 {
                    1.0 - a
                } else {
                    0.0
                }
            }
        }
    }

    /// All kernels, the paper's first.
    pub fn all() -> [Kernel; 4] {
        [
            Kernel::Cosine,
            Kernel::Peskin4,
            Kernel::Roma3,
            Kernel::Linear2,
        ]
    }
}

/// The 1D weights of one coordinate: first node index (may be negative or >= n before wrapping)
/// and up to 4 weights. Node `first + m` has weight `w[m]` for `m < len`; `w[len..]` are zero.
#[derive(Clone, Copy, Debug)]
pub struct Weights1D {
    pub first: i64,
    pub w: [f64; 4],
    pub len: usize,
}

/// Positions further than this many spacings from node 0 are treated as if they were this
/// far: only a membrane that has blown apart gets there (the next stability check stops the
/// run), and it keeps the node indices, and sums of them, far from `i64` overflow.
pub(super) const MAX_R_LATTICE: f64 = 1.0e15;

/// Weights for a point at `r` lattice spacings from node 0's centre.
#[inline]
fn weights_lattice(kernel: Kernel, r: f64) -> Weights1D {
    let r = r.clamp(-MAX_R_LATTICE, MAX_R_LATTICE);
    let len = kernel.support();
    let first = match kernel {
        // Nearest node and its two neighbours.
        Kernel::Roma3 => numeric::floor(r + 0.5) as i64 - 1,
        // Floor-based: len / 2 nodes on each side.
        _ => numeric::floor(r) as i64 - (len as i64 / 2 - 1),
    };
    if kernel == Kernel::Cosine {
        // The four distances are 1 + f, f, 1 - f, 2 - f with f = r - floor(r), and
        // cos(pi (d - m) / 2) cycles through cos, sin, -cos, -sin of one angle: one sin_cos
        // call instead of four cos calls, and the weights sum to 1 by construction.
        let (sn, cs) = numeric::sin_cos_half_pi(r - numeric::floor(r));
        return cosine_weights(first, sn, cs);
    }
    // Distance from the first node, in [0, len); phi is even, so the sign of (r - k) is moot.
    let mut w = [0.0; 4];
    let d0 = r - first as f64;
    for (m, wm) in w.iter_mut().enumerate().take(len) {
        *wm = kernel.phi(d0 - m as f64);
    }
    Weights1D { first, w, len }
}

/// The cosine kernel's four weights from `(sin, cos)` of `pi f / 2`, `f` the fraction past the
/// second node (see [`weights_lattice`]).
#[inline(always)]
pub(super) fn cosine_weights(first: i64, sn: f64, cs: f64) -> Weights1D {
    Weights1D {
        first,
        w: [
            0.25 * (1.0 - sn),
            0.25 * (1.0 + cs),
            0.25 * (1.0 + sn),
            0.25 * (1.0 - cs),
        ],
        len: 4,
    }
}

/// Columns `first .. first + len` wrapped into `[0, nx)` (the rest zero).
#[inline(always)]
pub(super) fn wrapped_cols(first: i64, len: usize, nx: usize) -> [usize; 4] {
    let mut cols = [0usize; 4];
    let mut i = numeric::wrap_index(first, nx);
    for c in cols.iter_mut().take(len) {
        *c = i;
        i = if i + 1 == nx { 0 } else { i + 1 };
    }
    cols
}

/// Weights for a position along one axis, given the coordinate of node 0's centre and the
/// spacing (all in metres, or any one length unit).
#[inline]
pub fn weights_1d(kernel: Kernel, pos_m: f64, node0_m: f64, dx_m: f64) -> Weights1D {
    weights_lattice(kernel, (pos_m - node0_m) / dx_m)
}

/// The x and y weights of `p` on `grid`.
#[inline]
pub(super) fn axis_weights(kernel: Kernel, grid: &Grid, p: [f64; 2]) -> (Weights1D, Weights1D) {
    let dx = grid.dx_m;
    let x0 = grid.origin_m.0 + 0.5 * dx;
    let y0 = grid.origin_m.1 + 0.5 * dx;
    (
        weights_1d(kernel, p[0], x0, dx),
        weights_1d(kernel, p[1], y0, dx),
    )
}

/// The x and y weights of `p` on `grid`, the x node indices wrapped into `[0, nx)`.
#[inline]
pub(super) fn point_weights(
    kernel: Kernel,
    grid: &Grid,
    p: [f64; 2],
) -> (Weights1D, [usize; 4], Weights1D) {
    let (wx, wy) = axis_weights(kernel, grid, p);
    let cols = wrapped_cols(wx.first, wx.len, grid.nx);
    (wx, cols, wy)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sum, first moment `sum (x_k - X) phi` (in units of dx) and sum of squares of the weights.
    fn moments(kernel: Kernel, r: f64) -> (f64, f64, f64) {
        let w = weights_1d(kernel, r, 0.0, 1.0);
        let (mut s0, mut s1, mut s2) = (0.0, 0.0, 0.0);
        for m in 0..w.len {
            let xk = (w.first + m as i64) as f64;
            s0 += w.w[m];
            s1 += (xk - r) * w.w[m];
            s2 += w.w[m] * w.w[m];
        }
        for m in w.len..4 {
            assert_eq!(w.w[m], 0.0);
        }
        (s0, s1, s2)
    }

    /// Fractional and integer positions, including the exact node and half-way points.
    fn positions() -> Vec<f64> {
        let mut v = Vec::new();
        for base in [-3.0, 0.0, 7.0] {
            for n in 0..=2000 {
                v.push(base + n as f64 / 2000.0);
            }
        }
        v
    }

    #[test]
    fn names_round_trip() {
        for k in Kernel::all() {
            assert_eq!(Kernel::from_name(k.name()), Some(k));
        }
        assert_eq!(Kernel::from_name("Cosine"), Some(Kernel::Cosine));
        assert_eq!(Kernel::from_name("gauss"), None);
        assert_eq!(Kernel::default(), Kernel::Cosine);
        let supports: Vec<usize> = Kernel::all().iter().map(|k| k.support()).collect();
        assert_eq!(supports, vec![4, 4, 3, 2]);
    }

    #[test]
    fn phi_vanishes_outside_support_and_is_continuous() {
        for k in Kernel::all() {
            let half = k.support() as f64 / 2.0;
            assert_eq!(k.phi(half + 1e-9), 0.0);
            assert_eq!(k.phi(-half - 1e-9), 0.0);
            assert!(k.phi(half).abs() < 1e-12, "{}: phi at edge", k.name());
            for n in 0..4000 {
                let r = -half + n as f64 * (2.0 * half) / 4000.0;
                assert!(k.phi(r) >= -1e-15);
                assert!((k.phi(r) - k.phi(-r)).abs() < 1e-15);
                let jump = (k.phi(r + 1e-7) - k.phi(r)).abs();
                assert!(jump < 1e-5, "{}: jump {jump} at {r}", k.name());
            }
        }
    }

    #[test]
    fn weights_pick_the_nearest_nodes() {
        let w = weights_1d(Kernel::Peskin4, 3.25, 0.0, 1.0);
        assert_eq!((w.first, w.len), (2, 4));
        let w = weights_1d(Kernel::Cosine, -0.25, 0.0, 1.0);
        assert_eq!((w.first, w.len), (-2, 4));
        let w = weights_1d(Kernel::Roma3, 3.4, 0.0, 1.0);
        assert_eq!((w.first, w.len), (2, 3));
        let w = weights_1d(Kernel::Roma3, 3.6, 0.0, 1.0);
        assert_eq!((w.first, w.len), (3, 3));
        let w = weights_1d(Kernel::Linear2, 3.6, 0.0, 1.0);
        assert_eq!((w.first, w.len), (3, 2));
        assert!((w.w[0] - 0.4).abs() < 1e-15 && (w.w[1] - 0.6).abs() < 1e-15);
        // Metres and an offset node 0.
        let w = weights_1d(Kernel::Linear2, 2.0e-6 + 1.3e-6, 2.0e-6, 0.5e-6);
        assert_eq!(w.first, 2);
        assert!((w.w[0] - 0.4).abs() < 1e-12);
    }

    #[test]
    fn weight_moments() {
        for k in Kernel::all() {
            let mut max_m1: f64 = 0.0;
            for r in positions() {
                let (s0, s1, s2) = moments(k, r);
                assert!((s0 - 1.0).abs() < 1e-14, "{}: sum {s0} at {r}", k.name());
                max_m1 = max_m1.max(s1.abs());
                match k {
                    Kernel::Peskin4 | Kernel::Cosine => {
                        assert!((s2 - 0.375).abs() < 1e-14, "{}: squares {s2}", k.name())
                    }
                    Kernel::Roma3 => assert!((s2 - 0.5).abs() < 1e-14, "roma3: squares {s2}"),
                    Kernel::Linear2 => assert!((0.5 - 1e-14..=1.0 + 1e-14).contains(&s2)),
                }
                if k == Kernel::Cosine {
                    // The closed form of the cosine kernel's first moment.
                    let f = r - r.floor();
                    let m = f - 0.5 + ((0.5 * PI * f).cos() - (0.5 * PI * f).sin()) / 2.0;
                    assert!((s1 + m).abs() < 1e-14, "cosine m1 {s1} vs {m} at {r}");
                }
            }
            if k == Kernel::Cosine {
                assert!(
                    (0.0210..0.0212).contains(&max_m1),
                    "cosine first moment bound {max_m1}"
                );
            } else {
                assert!(max_m1 < 1e-14, "{}: first moment {max_m1}", k.name());
            }
        }
    }
}
