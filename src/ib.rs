//! Immersed-boundary coupling: spreading membrane forces onto the lattice and interpolating
//! lattice velocities back onto the membrane (Wang, Rongin & Xing, Sci. Rep. 2016, eqs. 4-8).
//!
//! # Kernel
//!
//! Both operations use the same tensor-product kernel
//! `D(X - x) = delta(X1 - x1) delta(X2 - x2)` with `delta(z) = phi(z / dx) / dx`, where `phi(r)`
//! is a 1D kernel of the distance `r` measured in lattice spacings:
//!
//! | [`Kernel`] | `phi(r)` | support | sum | first moment | sum of squares |
//! |---|---|---|---|---|---|
//! | [`Kernel::Cosine`] (paper, eq. 6, the default) | `(1 + cos(pi r / 2)) / 4`, `abs(r) <= 2` | 4 | 1 | not zero, up to 0.0211 dx | 3/8 |
//! | [`Kernel::Peskin4`] | Peskin's 4-point kernel | 4 | 1 | 0 | 3/8 |
//! | [`Kernel::Roma3`] | Roma, Peskin & Berger 3-point kernel | 3 | 1 | 0 | 1/2 |
//! | [`Kernel::Linear2`] | `1 - abs(r)`, `abs(r) <= 1` | 2 | 1 | 0 | 1/2 to 1 |
//!
//! The sums are over the nodes of the support, for any position of the point. The cosine
//! kernel's discrete first moment `m1(r) = sum_k (k - r) phi(r - k)` is
//! `1/2 - r - (cos(pi r / 2) - sin(pi r / 2)) / 2` for a fractional position `r` in `[0, 1)`:
//! it vanishes at `r = 0`, `1/2` and `1` but reaches `-0.02109 dx` at `r = 0.213` and
//! `+0.02109 dx` at `r = 0.787` (it is periodic in `r` with period one spacing). So the
//! cosine kernel interpolates constants exactly but a linear velocity field only to within
//! `|grad u| * 0.0211 dx` per axis, and the spread force has its centroid shifted by up to
//! `0.0211 dx` from the membrane node (the total force is still exact). The other three kernels
//! reproduce linear fields exactly (to round-off).
//!
//! # Support nodes
//!
//! Along each axis the point's position is written in lattice units relative to node 0's centre,
//! `r = (X - x_0) / dx`. For an even support `s` the nodes are `floor(r) - s/2 + 1 ..= floor(r) +
//! s/2` (two on each side for the 4-point kernels, the bracketing pair for the linear one); for
//! Roma 3 they are the nearest node `floor(r + 1/2)` and its two neighbours. These are exactly
//! the nodes the kernel can cover, so the weights sum to 1 wherever the point is.
//!
//! # Units
//!
//! A membrane node at `X` carrying a force `F` (N/m, i.e. per unit depth of the 2D problem)
//! adds the force density `F phi(rx) phi(ry) / dx^2` (N/m^3) to every lattice node of its
//! support ([`spread`], eq. 4), so that `sum_nodes f dx^2 = sum_points F`. Interpolation
//! ([`interpolate`], eq. 7) is `U(X) = sum u(x) phi(rx) phi(ry)`: the `dx^2` of the quadrature
//! cancels the `1 / dx^2` of the delta function, and `u` may be in any consistent units (SI or
//! lattice), which `U` then shares. With the same kernel the two operators are adjoint:
//! `sum_nodes u . f dx^2 = sum_points U . F`.
//!
//! # Boundaries
//!
//! * x is periodic: node indices are wrapped with `rem_euclid(nx)`, so points may lie anywhere
//!   in x, including left of the origin or beyond `origin + nx dx` (cells that cross the seam).
//! * y is not periodic: support nodes with `j` outside `[0, ny)` do not exist and are skipped.
//!   Near the y edges the kernel is therefore truncated: part of a spread force is lost and the
//!   interpolation weights sum to less than 1 (nothing is renormalised). In practice those edges
//!   are walls, and contact forces keep cells more than two spacings away from them.
//!
//! Both functions loop over the points in order (serial, deterministic), compute the 1D weights
//! once per point and per axis, and allocate nothing.

use crate::geometry::Grid;
use crate::lattice::simd::{Simd, dispatch};
use crate::lattice::{BodyForce, FieldForce, RowTask, UniformForce};
use crate::numeric;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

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
const MAX_R_LATTICE: f64 = 1.0e15;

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
fn cosine_weights(first: i64, sn: f64, cs: f64) -> Weights1D {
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
fn wrapped_cols(first: i64, len: usize, nx: usize) -> [usize; 4] {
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
fn axis_weights(kernel: Kernel, grid: &Grid, p: [f64; 2]) -> (Weights1D, Weights1D) {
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
fn point_weights(kernel: Kernel, grid: &Grid, p: [f64; 2]) -> (Weights1D, [usize; 4], Weights1D) {
    let (wx, wy) = axis_weights(kernel, grid, p);
    let cols = wrapped_cols(wx.first, wx.len, grid.nx);
    (wx, cols, wy)
}

/// Add the force densities (N/m^3) of point forces `forces` (N/m) at `points` (m) to `fx`, `fy`
/// (length `nx * ny`, row-major `j * nx + i`). Support nodes beyond the y edges are skipped.
pub fn spread(
    kernel: Kernel,
    grid: &Grid,
    points: &[[f64; 2]],
    forces: &[[f64; 2]],
    fx: &mut [f64],
    fy: &mut [f64],
) {
    let (nx, ny) = (grid.nx, grid.ny);
    assert_eq!(points.len(), forces.len(), "one force per point");
    assert_eq!(fx.len(), nx * ny, "fx must have nx * ny entries");
    assert_eq!(fy.len(), nx * ny, "fy must have nx * ny entries");
    let inv_area = 1.0 / (grid.dx_m * grid.dx_m);
    for (p, f) in points.iter().zip(forces) {
        let (wx, cols, wy) = point_weights(kernel, grid, *p);
        let (gx, gy) = (f[0] * inv_area, f[1] * inv_area);
        for (n, &wyn) in wy.w[..wy.len].iter().enumerate() {
            let j = wy.first + n as i64;
            if j < 0 || j >= ny as i64 {
                continue;
            }
            let row = j as usize * nx;
            let (ax, ay) = (gx * wyn, gy * wyn);
            for (&wxm, &i) in wx.w[..wx.len].iter().zip(&cols) {
                let k = row + i;
                fx[k] += ax * wxm;
                fy[k] += ay * wxm;
            }
        }
    }
}

/// Overwrite `out` with velocities interpolated from `ux`, `uy` (any consistent units; length
/// `nx * ny`, row-major) at `points` (m). Support nodes beyond the y edges are skipped.
pub fn interpolate(
    kernel: Kernel,
    grid: &Grid,
    ux: &[f64],
    uy: &[f64],
    points: &[[f64; 2]],
    out: &mut [[f64; 2]],
) {
    let (nx, ny) = (grid.nx, grid.ny);
    assert_eq!(points.len(), out.len(), "one output per point");
    assert_eq!(ux.len(), nx * ny, "ux must have nx * ny entries");
    assert_eq!(uy.len(), nx * ny, "uy must have nx * ny entries");
    for (p, o) in points.iter().zip(out.iter_mut()) {
        let (wx, cols, wy) = point_weights(kernel, grid, *p);
        let (mut sx, mut sy) = (0.0, 0.0);
        for (n, &wyn) in wy.w[..wy.len].iter().enumerate() {
            let j = wy.first + n as i64;
            if j < 0 || j >= ny as i64 {
                continue;
            }
            let row = j as usize * nx;
            let (mut rx, mut ry) = (0.0, 0.0);
            for (&wxm, &i) in wx.w[..wx.len].iter().zip(&cols) {
                let k = row + i;
                rx += ux[k] * wxm;
                ry += uy[k] * wxm;
            }
            sx += rx * wyn;
            sy += ry * wyn;
        }
        *o = [sx, sy];
    }
}

/// One point's kernel support on a grid: the weights of columns `col .. col + len` (unwrapped,
/// as the point's x is) and of rows `row .. row + len`; `wx[len..]` and `wy[len..]` are zero.
/// Computed once per point and step, then used by both spreading ([`Patch::spread`]) and
/// interpolation ([`interpolate_stencils`]). Kept to 80 bytes: a step writes one per membrane
/// node before the lattice update and reads it back after, by when the lattice has pushed it
/// out of the caches, so its size is memory traffic.
#[derive(Clone, Copy, Debug)]
pub struct Stencil {
    pub wx: [f64; 4],
    pub wy: [f64; 4],
    /// First column, unwrapped.
    pub col: i64,
    /// First row, clamped into `[-4, ny]`: which rows fall inside the box is unchanged (the
    /// support is at most 4 rows), and a far-flung node's row fits.
    pub row: i32,
    /// Nodes per axis (the kernel's support).
    pub len: u8,
}

const _: () = assert!(std::mem::size_of::<Stencil>() == 80);

impl Stencil {
    pub fn new(kernel: Kernel, grid: &Grid, p: [f64; 2]) -> Stencil {
        let (wx, wy) = axis_weights(kernel, grid, p);
        Stencil::from_weights(grid, &wx, &wy)
    }

    #[inline(always)]
    fn from_weights(grid: &Grid, wx: &Weights1D, wy: &Weights1D) -> Stencil {
        debug_assert_eq!(wx.len, wy.len);
        Stencil {
            wx: wx.w,
            wy: wy.w,
            col: wx.first,
            row: wy.first.clamp(-4, grid.ny as i64) as i32,
            len: wx.len as u8,
        }
    }

    /// The support's columns, wrapped into `[0, nx)` (the rest zero).
    #[inline(always)]
    pub fn cols(&self, nx: usize) -> [usize; 4] {
        wrapped_cols(self.col, self.len as usize, nx)
    }
}

/// Overwrite `out` with the kernel stencils of `points`, compiled for the widest instruction
/// set this CPU runs ([`Simd::active`]; every level gives the same bits).
pub fn stencils(kernel: Kernel, grid: &Grid, points: &[[f64; 2]], out: &mut Vec<Stencil>) {
    stencils_simd(Simd::active(), kernel, grid, points, out)
}

dispatch!(
    /// [`stencils`] compiled for the instruction set `simd`.
    pub(crate) fn stencils_simd<>(
        kernel: Kernel, grid: &Grid, points: &[[f64; 2]], out: &mut Vec<Stencil>
    ) => stencils_body
);

#[inline(always)]
fn stencils_body(kernel: Kernel, grid: &Grid, points: &[[f64; 2]], out: &mut Vec<Stencil>) {
    out.clear();
    if kernel == Kernel::Cosine {
        cosine_stencils(grid, points, out);
    } else {
        out.extend(points.iter().map(|p| Stencil::new(kernel, grid, *p)));
    }
}

/// [`stencils`] for the cosine kernel, the same numbers as [`Stencil::new`], computed in
/// blocks: the lattice coordinates, their floors and the sin_cos polynomials of a block run as
/// unit-stride loops over arrays (which the compiler vectorises), and only the assembly of each
/// stencil is per point.
#[inline(always)]
fn cosine_stencils(grid: &Grid, points: &[[f64; 2]], out: &mut Vec<Stencil>) {
    const B: usize = 64;
    let dx = grid.dx_m;
    let x0 = grid.origin_m.0 + 0.5 * dx;
    let y0 = grid.origin_m.1 + 0.5 * dx;
    for block in points.chunks(B) {
        let n = block.len();
        // r, floor(r), then (sin, cos) of the fraction, per axis.
        let mut r = [[0.0f64; B]; 2];
        let mut fl = [[0.0f64; B]; 2];
        let mut sn = [[0.0f64; B]; 2];
        let mut cs = [[0.0f64; B]; 2];
        for a in 0..2 {
            let o = if a == 0 { x0 } else { y0 };
            for (rk, p) in r[a][..n].iter_mut().zip(block) {
                *rk = ((p[a] - o) / dx).clamp(-MAX_R_LATTICE, MAX_R_LATTICE);
            }
            for (f, &rk) in fl[a][..n].iter_mut().zip(&r[a][..n]) {
                *f = numeric::floor(rk);
            }
            for (((s, c), &rk), &f) in sn[a][..n]
                .iter_mut()
                .zip(&mut cs[a][..n])
                .zip(&r[a][..n])
                .zip(&fl[a][..n])
            {
                (*s, *c) = numeric::sin_cos_half_pi(rk - f);
            }
        }
        for k in 0..n {
            let w1 = |a: usize| cosine_weights(fl[a][k] as i64 - 1, sn[a][k], cs[a][k]);
            out.push(Stencil::from_weights(grid, &w1(0), &w1(1)));
        }
    }
}

/// [`interpolate`] from precomputed stencils, compiled for the widest instruction set this CPU
/// runs ([`Simd::active`]; every level gives the same bits).
pub fn interpolate_stencils(
    grid: &Grid,
    ux: &[f64],
    uy: &[f64],
    stencils: &[Stencil],
    out: &mut [[f64; 2]],
) {
    interpolate_stencils_simd(Simd::active(), grid, ux, uy, stencils, out)
}

dispatch!(
    /// [`interpolate_stencils`] compiled for the instruction set `simd`.
    pub(crate) fn interpolate_stencils_simd<>(
        grid: &Grid, ux: &[f64], uy: &[f64], stencils: &[Stencil], out: &mut [[f64; 2]]
    ) => interpolate_stencils_body
);

#[inline(always)]
fn interpolate_stencils_body(
    grid: &Grid,
    ux: &[f64],
    uy: &[f64],
    stencils: &[Stencil],
    out: &mut [[f64; 2]],
) {
    let (nx, ny) = (grid.nx, grid.ny);
    assert_eq!(stencils.len(), out.len(), "one output per point");
    assert_eq!(ux.len(), nx * ny, "ux must have nx * ny entries");
    assert_eq!(uy.len(), nx * ny, "uy must have nx * ny entries");
    for (st, o) in stencils.iter().zip(out.iter_mut()) {
        let (mut sx, mut sy) = (0.0, 0.0);
        let len = st.len as usize;
        let i0 = numeric::wrap_index(st.col, nx);
        // A full 4 x 4 support inside the rows and not wrapping in x (nearly every node):
        // fixed-length loops over contiguous runs, the same sums in the same order.
        if len == 4 && st.row >= 0 && st.row as usize + 4 <= ny && i0 + 4 <= nx {
            let j0 = st.row as usize;
            for n in 0..4 {
                let at = (j0 + n) * nx + i0;
                let (row, rowy) = (&ux[at..at + 4], &uy[at..at + 4]);
                let (mut rx, mut ry) = (0.0, 0.0);
                for m in 0..4 {
                    rx += row[m] * st.wx[m];
                    ry += rowy[m] * st.wx[m];
                }
                sx += rx * st.wy[n];
                sy += ry * st.wy[n];
            }
            *o = [sx, sy];
            continue;
        }
        let cols = st.cols(nx);
        for (n, &wyn) in st.wy[..len].iter().enumerate() {
            let j = st.row as i64 + n as i64;
            if j < 0 || j >= ny as i64 {
                continue;
            }
            let row = &ux[j as usize * nx..(j as usize + 1) * nx];
            let rowy = &uy[j as usize * nx..(j as usize + 1) * nx];
            let (mut rx, mut ry) = (0.0, 0.0);
            for (&wxm, &i) in st.wx[..len].iter().zip(&cols) {
                rx += row[i] * wxm;
                ry += rowy[i] * wxm;
            }
            sx += rx * wyn;
            sy += ry * wyn;
        }
        *o = [sx, sy];
    }
}

/// The force density one cell spreads, on the smallest rectangle of rows and (unwrapped)
/// columns that holds its nodes' supports. Built per cell, independently (so cells can be
/// spread in parallel), then summed onto each lattice row in a fixed cell order by
/// [`PatchForce`] (or onto a lattice-sized field by [`add_patches`], to the same bits), which
/// makes the result independent of the number of threads.
#[derive(Clone, Debug, Default)]
pub struct Patch {
    /// First (unwrapped) column and first row; rows are clipped to the grid.
    pub i0: i64,
    pub j0: usize,
    pub width: usize,
    pub height: usize,
    /// Force density `[x, y]`, row-major over the patch, `(j - j0) * width + (i - i0)`. The
    /// two components sit side by side: a node's update is one two-wide add, and nodes
    /// that update the same entry one after the other meet at the same address.
    pub f: Vec<[f64; 2]>,
}

impl Patch {
    /// Rows `j0 .. j0 + height` as a range.
    pub fn rows(&self) -> std::ops::Range<usize> {
        self.j0..self.j0 + self.height
    }

    /// Replace the patch with the spread of point forces `forces` (N/m, times `scale`) at the
    /// points whose stencils are `stencils`: the same sums as [`spread`], per cell, compiled for
    /// the widest instruction set this CPU runs ([`Simd::active`]; every level gives the same
    /// bits).
    pub fn spread(&mut self, grid: &Grid, stencils: &[Stencil], forces: &[[f64; 2]], scale: f64) {
        spread_patch_simd(Simd::active(), self, grid, stencils, forces, scale)
    }
}

dispatch!(
    /// [`Patch::spread`] compiled for the instruction set `simd`.
    pub(crate) fn spread_patch_simd<>(
        patch: &mut Patch, grid: &Grid, stencils: &[Stencil], forces: &[[f64; 2]], scale: f64
    ) => spread_patch
);

#[inline(always)]
fn spread_patch(p: &mut Patch, grid: &Grid, stencils: &[Stencil], forces: &[[f64; 2]], scale: f64) {
    assert_eq!(stencils.len(), forces.len(), "one force per point");
    let ny = grid.ny as i64;
    let (mut i_lo, mut i_hi, mut j_lo, mut j_hi) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
    for st in stencils {
        let (len, row) = (st.len as i64, st.row as i64);
        i_lo = i_lo.min(st.col);
        i_hi = i_hi.max(st.col + len);
        j_lo = j_lo.min(row.max(0));
        j_hi = j_hi.max((row + len).min(ny));
    }
    if stencils.is_empty() || j_hi <= j_lo {
        p.width = 0;
        p.height = 0;
        return;
    }
    // Supports spanning more columns than the box (a cell wider than the box, or one
    // whose nodes have flown apart since the last stability check) are folded onto the
    // box's nx columns: the patch never holds more than nx * ny entries, however far
    // apart the nodes are.
    let nx = grid.nx as i64;
    let folded = i_hi - i_lo > nx;
    p.i0 = if folded { 0 } else { i_lo };
    p.j0 = j_lo as usize;
    p.width = if folded { nx } else { i_hi - i_lo } as usize;
    p.height = (j_hi - j_lo) as usize;
    let len = p.width * p.height;
    p.f.clear();
    p.f.resize(len, [0.0; 2]);
    let inv_area = scale / (grid.dx_m * grid.dx_m);
    for (st, f) in stencils.iter().zip(forces) {
        let (gx, gy) = (f[0] * inv_area, f[1] * inv_area);
        let len = st.len as usize;
        let col0 = (st.col - p.i0) as usize;
        let cols = if folded { st.cols(grid.nx) } else { [0; 4] };
        for (n, &wyn) in st.wy[..len].iter().enumerate() {
            let j = st.row as i64 + n as i64;
            if j < 0 || j >= ny {
                continue;
            }
            let row = (j as usize - p.j0) * p.width;
            let (ax, ay) = (gx * wyn, gy * wyn);
            if folded {
                for (&wxm, &i) in st.wx[..len].iter().zip(&cols) {
                    add_pair(&mut p.f[row + i], ax, ay, wxm);
                }
                continue;
            }
            let at = row + col0;
            if len == 4 {
                // Fixed length, so the four updates unroll without bounds checks.
                let pf = &mut p.f[at..at + 4];
                for (e, &w) in pf.iter_mut().zip(&st.wx) {
                    add_pair(e, ax, ay, w);
                }
                continue;
            }
            let pf = &mut p.f[at..at + len];
            for (e, &w) in pf.iter_mut().zip(&st.wx) {
                add_pair(e, ax, ay, w);
            }
        }
    }
}

/// Set `fx`, `fy` (row-major, `nx * ny`) to the sum of the patches `patch(o)` of `owners` (for
/// example the cells that hold them), added in the order given.
/// Rows run in parallel; each row is written by one task and sums the patches in order, so the
/// result does not depend on the number of threads. `dirty` (one flag per row) says which
/// rows hold anything from the previous call: only those, and the rows the patches cover, are
/// touched, so the cost follows the cells, not the lattice.
///
/// The time step does not use this: its lattice pass reads the patches row by row through
/// [`PatchForce`], which gives each row these same sums. It is the reference form, for tests
/// and for whoever wants the field.
pub fn add_patches<T: Sync>(
    grid: &Grid,
    owners: &[T],
    patch: impl Fn(&T) -> &Patch + Sync,
    fx: &mut [f64],
    fy: &mut [f64],
    dirty: &mut [bool],
) {
    use rayon::prelude::*;
    let (nx, ny) = (grid.nx, grid.ny);
    assert_eq!(fx.len(), nx * ny, "fx must have nx * ny entries");
    assert_eq!(fy.len(), nx * ny, "fy must have nx * ny entries");
    assert_eq!(dirty.len(), ny, "one dirty flag per row");
    fx.par_chunks_mut(nx)
        .zip(fy.par_chunks_mut(nx))
        .zip(dirty.par_iter_mut())
        .enumerate()
        .with_min_len(8)
        .for_each(|(j, ((rx, ry), d))| {
            if *d {
                rx.fill(0.0);
                ry.fill(0.0);
            }
            *d = add_row(j, owners.iter().map(&patch), rx, ry);
        });
}

/// Add row `j` of every patch in `patches`, in order, onto `rx`, `ry` (one lattice row);
/// whether any patch covers the row.
#[inline]
fn add_row<'p>(
    j: usize,
    patches: impl Iterator<Item = &'p Patch>,
    rx: &mut [f64],
    ry: &mut [f64],
) -> bool {
    let nx = rx.len();
    let mut any = false;
    for p in patches.filter(|p| p.rows().contains(&j)) {
        any = true;
        let at = (j - p.j0) * p.width;
        let src = &p.f[at..at + p.width];
        // The patch's row runs from column i0 (wrapped) to the box's end, then on from
        // column 0: two contiguous runs, one add per entry either way.
        let i = p.i0.rem_euclid(nx as i64) as usize;
        let first = (nx - i).min(p.width);
        let rest = p.width - first;
        add_to(&mut rx[i..i + first], &mut ry[i..i + first], &src[..first]);
        add_to(&mut rx[..rest], &mut ry[..rest], &src[first..]);
    }
    any
}

/// Flag the rows that any of `patches` covers (`rows`: one flag per lattice row).
pub fn covered_rows<'p>(patches: impl IntoIterator<Item = &'p Patch>, rows: &mut [bool]) {
    rows.fill(false);
    for p in patches {
        rows[p.rows()].fill(true);
    }
}

/// The lattice force of a step with cells: the uniform drive plus the sum of the cells'
/// patches, which is never stored as a field over the lattice. The lattice pass asks for it
/// row by row ([`BodyForce::with_row`]): a row no patch covers reads the uniform force alone,
/// and any other is summed from the patches, in their order, into a one-row buffer of the
/// worker thread (in its L1 cache, where a lattice-sized field would come back from memory),
/// just before the row is updated. These are [`add_patches`]' sums, to the bit.
pub struct PatchForce<'a> {
    pub uniform: UniformForce,
    /// The patches, in the order their forces are added (the cells' order).
    pub patches: &'a [&'a Patch],
    /// Which rows a patch covers ([`covered_rows`] of `patches`).
    pub rows: &'a [bool],
    pub nx: usize,
    /// Where to put the nanoseconds that assembling each row takes, if they are timed (one
    /// slot per row, written by the row's task: no two threads add to one counter): the
    /// immersed boundary's share of the lattice pass. Rows that `rows` does not flag are
    /// left as they were.
    pub clock: Option<&'a [AtomicU64]>,
}

impl BodyForce for PatchForce<'_> {
    /// One node's force, read from its row as [`Self::with_row`] sums it (for code that
    /// reads nodes one at a time; it sums the whole row each call, and the kernels go through
    /// `with_row` instead).
    fn at(&self, idx: usize) -> (f64, f64) {
        /// The force at one node of the row.
        struct Node(usize);
        impl RowTask for Node {
            type Out = (f64, f64);
            fn run<F: BodyForce>(self, force: &F) -> (f64, f64) {
                force.at(self.0)
            }
        }
        self.with_row(idx / self.nx, Node(idx))
    }

    fn with_row<K: RowTask>(&self, j: usize, task: K) -> K::Out {
        if !self.rows[j] {
            return task.run(&self.uniform);
        }
        thread_local! {
            static ROW: RefCell<RowBuffer> = const { RefCell::new((Vec::new(), Vec::new(), Vec::new())) };
        }
        ROW.with(|buf| {
            // A task that asked for a row inside another row's would find the buffer taken:
            // it gets its own.
            let mut mine = buf.try_borrow_mut().ok();
            let mut spare = (Vec::new(), Vec::new(), Vec::new());
            let (rx, ry, cols) = match mine.as_deref_mut() {
                Some(b) => b,
                None => &mut spare,
            };
            let t0 = self.clock.map(|_| Instant::now());
            for r in [&mut *rx, &mut *ry] {
                r.clear();
                r.resize(self.nx, 0.0);
            }
            add_row(j, self.patches.iter().copied(), rx, ry);
            row_columns(j, self.patches.iter().copied(), self.nx, cols);
            if let (Some(clock), Some(t0)) = (self.clock, t0) {
                clock[j].store(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
            }
            task.run(&FieldForce {
                uniform: self.uniform,
                fx: rx,
                fy: ry,
                base: j * self.nx,
                rows: None,
                cols: Some(cols),
            })
        })
    }
}

/// A worker's one-row force buffer: the x and y force of the row, and the column runs the
/// patches cover ([`row_columns`]).
type RowBuffer = (Vec<f64>, Vec<f64>, Vec<std::ops::Range<usize>>);

/// The columns of row `j` (of a lattice `nx` wide) that `patches` cover, as sorted, disjoint
/// runs, into `out`: where the row's force has a field and the interpolation reads velocities
/// (each patch is the rectangle its cell's kernel stencils cover).
fn row_columns<'p>(
    j: usize,
    patches: impl Iterator<Item = &'p Patch>,
    nx: usize,
    out: &mut Vec<std::ops::Range<usize>>,
) {
    out.clear();
    for p in patches.filter(|p| p.rows().contains(&j)) {
        let i = p.i0.rem_euclid(nx as i64) as usize;
        let first = (nx - i).min(p.width);
        out.push(i..i + first);
        if p.width > first {
            out.push(0..(p.width - first).min(nx));
        }
    }
    out.sort_unstable_by_key(|r| r.start);
    let mut merged = 0;
    for k in 0..out.len() {
        if merged > 0 && out[k].start <= out[merged - 1].end {
            out[merged - 1].end = out[merged - 1].end.max(out[k].end);
        } else {
            out[merged] = out[k].clone();
            merged += 1;
        }
    }
    out.truncate(merged);
}

/// `dx[k] += src[k][0]` and `dy[k] += src[k][1]`.
#[inline]
fn add_to(dx: &mut [f64], dy: &mut [f64], src: &[[f64; 2]]) {
    for ((x, y), s) in dx.iter_mut().zip(dy.iter_mut()).zip(src) {
        *x += s[0];
        *y += s[1];
    }
}

/// `f += [ax * w, ay * w]`.
#[inline(always)]
fn add_pair(f: &mut [f64; 2], ax: f64, ay: f64, w: f64) {
    *f = [f[0] + ax * w, f[1] + ay * w];
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (xorshift64*), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, a: f64, b: f64) -> f64 {
            a + (b - a) * self.next()
        }
    }

    fn grid() -> Grid {
        Grid {
            nx: 24,
            ny: 16,
            dx_m: 0.5e-6,
            origin_m: (-1.0e-6, 2.0e-6),
        }
    }

    fn box_len(g: &Grid) -> f64 {
        g.nx as f64 * g.dx_m
    }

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

    #[test]
    fn spreading_conserves_force() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        // Points well inside in y, anywhere in x including across the seam and outside the box.
        let mut points = vec![
            [x_lo - 0.3 * g.dx_m, y_lo + 5.2 * g.dx_m],
            [x_lo + 0.1 * g.dx_m, y_lo + 6.7 * g.dx_m],
            [x_lo + l - 0.2 * g.dx_m, y_lo + 8.0 * g.dx_m],
            [x_lo + l + 1.4 * g.dx_m, y_lo + 9.5 * g.dx_m],
            [x_lo - 2.0 * l + 0.7 * g.dx_m, y_lo + 3.0 * g.dx_m],
        ];
        for _ in 0..200 {
            points.push([
                rng.range(x_lo - l, x_lo + 2.0 * l),
                rng.range(y_lo + 2.0 * g.dx_m, y_lo + (g.ny as f64 - 2.0) * g.dx_m),
            ]);
        }
        let forces: Vec<[f64; 2]> = points
            .iter()
            .map(|_| [rng.range(-1e-6, 1e-6), rng.range(-1e-6, 1e-6)])
            .collect();
        for k in Kernel::all() {
            let mut fx = vec![0.0; g.nodes()];
            let mut fy = vec![0.0; g.nodes()];
            spread(k, &g, &points, &forces, &mut fx, &mut fy);
            let area = g.dx_m * g.dx_m;
            let tx: f64 = fx.iter().sum::<f64>() * area;
            let ty: f64 = fy.iter().sum::<f64>() * area;
            let ex: f64 = forces.iter().map(|f| f[0]).sum();
            let ey: f64 = forces.iter().map(|f| f[1]).sum();
            let scale: f64 = forces.iter().map(|f| f[0].abs() + f[1].abs()).sum();
            assert!(
                (tx - ex).abs() < 1e-12 * scale,
                "{}: fx {tx} vs {ex}",
                k.name()
            );
            assert!(
                (ty - ey).abs() < 1e-12 * scale,
                "{}: fy {ty} vs {ey}",
                k.name()
            );
            // Each point on its own, near the seam.
            for (p, f) in points.iter().zip(&forces).take(5) {
                let mut fx = vec![0.0; g.nodes()];
                let mut fy = vec![0.0; g.nodes()];
                spread(k, &g, &[*p], &[*f], &mut fx, &mut fy);
                let tx: f64 = fx.iter().sum::<f64>() * area;
                let ty: f64 = fy.iter().sum::<f64>() * area;
                assert!((tx - f[0]).abs() < 1e-12 * f[0].abs());
                assert!((ty - f[1]).abs() < 1e-12 * f[1].abs());
            }
        }
    }

    #[test]
    fn spreading_adds_to_existing_field() {
        let g = grid();
        let p = [[0.0, g.origin_m.1 + 5.0 * g.dx_m]];
        let f = [[1.0, -2.0]];
        let mut fx = vec![1.0; g.nodes()];
        let mut fy = vec![0.0; g.nodes()];
        spread(Kernel::Peskin4, &g, &p, &f, &mut fx, &mut fy);
        let tx: f64 = fx.iter().map(|v| v - 1.0).sum::<f64>() * g.dx_m * g.dx_m;
        assert!((tx - 1.0).abs() < 1e-12);
    }

    #[test]
    fn interpolation_reproduces_constant_and_linear_fields() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let mut rng = Rng(12345);
        let (a, b, c) = (0.3, 2.0e5, -7.0e4);
        let mut ux = vec![0.0; g.nodes()];
        let mut uy = vec![0.0; g.nodes()];
        for j in 0..g.ny {
            for i in 0..g.nx {
                let (x, y) = (g.x_m(i), g.y_m(j));
                ux[j * g.nx + i] = a + b * x + c * y;
                uy[j * g.nx + i] = -a;
            }
        }
        let y_in = (y_lo + 2.0 * g.dx_m, y_lo + (g.ny as f64 - 2.0) * g.dx_m);
        // Constant: anywhere in x (across the seam too), away from the y edges.
        let const_pts: Vec<[f64; 2]> = (0..300)
            .map(|_| {
                [
                    rng.range(x_lo - l, x_lo + 2.0 * l),
                    rng.range(y_in.0, y_in.1),
                ]
            })
            .collect();
        // Linear: the support must not wrap, so keep away from the x seam too.
        let lin_pts: Vec<[f64; 2]> = (0..300)
            .map(|_| {
                [
                    rng.range(x_lo + 2.0 * g.dx_m, x_lo + l - 2.0 * g.dx_m),
                    rng.range(y_in.0, y_in.1),
                ]
            })
            .collect();
        let mut out = vec![[0.0; 2]; 300];
        for k in Kernel::all() {
            interpolate(k, &g, &ux, &uy, &const_pts, &mut out);
            for o in &out {
                assert!((o[1] + a).abs() < 1e-14, "{}: constant {}", k.name(), o[1]);
            }
            interpolate(k, &g, &ux, &uy, &lin_pts, &mut out);
            for (p, o) in lin_pts.iter().zip(&out) {
                let exact = a + b * p[0] + c * p[1];
                let err = (o[0] - exact).abs();
                let x0 = g.origin_m.0 + 0.5 * g.dx_m;
                let y0 = g.origin_m.1 + 0.5 * g.dx_m;
                let m1 = |pos: f64, node0: f64| {
                    let w = weights_1d(k, pos, node0, g.dx_m);
                    (0..w.len)
                        .map(|m| (node0 + (w.first + m as i64) as f64 * g.dx_m - pos) * w.w[m])
                        .sum::<f64>()
                };
                let (m1x, m1y) = (m1(p[0], x0), m1(p[1], y0));
                let scale = a.abs() + (b * p[0]).abs() + (c * p[1]).abs();
                if k == Kernel::Cosine {
                    let bound = b.abs() * m1x.abs() + c.abs() * m1y.abs();
                    assert!(err <= bound + 1e-12 * scale, "cosine: {err} > {bound}");
                    // The error is exactly the first-moment term.
                    assert!((o[0] - exact - (b * m1x + c * m1y)).abs() < 1e-12 * scale);
                    assert!(bound <= 0.0212 * g.dx_m * (b.abs() + c.abs()));
                } else {
                    assert!(err < 1e-12 * scale, "{}: linear error {err}", k.name());
                }
            }
        }
    }

    #[test]
    fn spread_and_interpolate_are_adjoint() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let h = g.ny as f64 * g.dx_m;
        let mut rng = Rng(777);
        let ux: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        let uy: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        // Anywhere, including across the seam and within the truncated y edges.
        let points: Vec<[f64; 2]> = (0..150)
            .map(|_| {
                [
                    rng.range(x_lo - l, x_lo + 2.0 * l),
                    rng.range(y_lo - g.dx_m, y_lo + h + g.dx_m),
                ]
            })
            .collect();
        let forces: Vec<[f64; 2]> = (0..150)
            .map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)])
            .collect();
        for k in Kernel::all() {
            let mut fx = vec![0.0; g.nodes()];
            let mut fy = vec![0.0; g.nodes()];
            spread(k, &g, &points, &forces, &mut fx, &mut fy);
            let mut out = vec![[0.0; 2]; points.len()];
            interpolate(k, &g, &ux, &uy, &points, &mut out);
            let area = g.dx_m * g.dx_m;
            let lhs: f64 = (0..g.nodes())
                .map(|n| (ux[n] * fx[n] + uy[n] * fy[n]) * area)
                .sum();
            let rhs: f64 = out
                .iter()
                .zip(&forces)
                .map(|(u, f)| u[0] * f[0] + u[1] * f[1])
                .sum();
            let scale: f64 = out
                .iter()
                .zip(&forces)
                .map(|(u, f)| (u[0] * f[0]).abs() + (u[1] * f[1]).abs())
                .sum();
            assert!(
                (lhs - rhs).abs() < 1e-12 * scale,
                "{}: {lhs} vs {rhs}",
                k.name()
            );
        }
    }

    #[test]
    fn y_edges_truncate_the_kernel() {
        let g = grid();
        // A point on the lowest node's centre: with 4-point support one row (j = -1) is cut.
        let p = [[0.0, g.origin_m.1 + 0.5 * g.dx_m]];
        let mut fx = vec![0.0; g.nodes()];
        let mut fy = vec![0.0; g.nodes()];
        spread(Kernel::Peskin4, &g, &p, &[[1.0, 0.0]], &mut fx, &mut fy);
        let tx: f64 = fx.iter().sum::<f64>() * g.dx_m * g.dx_m;
        let lost = Kernel::Peskin4.phi(1.0) + Kernel::Peskin4.phi(2.0);
        assert!((tx - (1.0 - lost)).abs() < 1e-12);
        // Far outside in y: nothing touched, interpolation gives zero.
        let far = [[0.0, g.origin_m.1 - 10.0 * g.dx_m]];
        let mut fx = vec![0.0; g.nodes()];
        spread(Kernel::Cosine, &g, &far, &[[1.0, 1.0]], &mut fx, &mut fy);
        assert!(fx.iter().all(|&v| v == 0.0));
        let ones = vec![1.0; g.nodes()];
        let mut out = [[9.0; 2]];
        interpolate(Kernel::Cosine, &g, &ones, &ones, &far, &mut out);
        assert_eq!(out, [[0.0, 0.0]]);
    }

    #[test]
    fn positions_outside_the_box_wrap() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let y = y_lo + 7.3 * g.dx_m;
        let mut rng = Rng(4242);
        let ux: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        let uy: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        // (point outside the box, the same point shifted by whole box lengths into it)
        let pairs = [
            (x_lo - 0.3 * g.dx_m, x_lo - 0.3 * g.dx_m + l),
            (x_lo - 1e-3 * g.dx_m, x_lo - 1e-3 * g.dx_m + l),
            (x_lo + l + 0.6 * g.dx_m, x_lo + 0.6 * g.dx_m),
            (x_lo + l + 2.2 * g.dx_m, x_lo + 2.2 * g.dx_m),
            (x_lo + 3.0 * l + 5.1 * g.dx_m, x_lo + 5.1 * g.dx_m),
        ];
        for k in Kernel::all() {
            for &(outside, inside) in &pairs {
                let mut f_out = (vec![0.0; g.nodes()], vec![0.0; g.nodes()]);
                let mut f_in = (vec![0.0; g.nodes()], vec![0.0; g.nodes()]);
                let force = [[0.7, -0.4]];
                spread(k, &g, &[[outside, y]], &force, &mut f_out.0, &mut f_out.1);
                spread(k, &g, &[[inside, y]], &force, &mut f_in.0, &mut f_in.1);
                let peak = f_in.0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let mut touched = 0;
                for n in 0..g.nodes() {
                    assert_eq!(
                        f_out.0[n] != 0.0,
                        f_in.0[n] != 0.0,
                        "{}: node {n}",
                        k.name()
                    );
                    assert!((f_out.0[n] - f_in.0[n]).abs() < 1e-9 * peak);
                    assert!((f_out.1[n] - f_in.1[n]).abs() < 1e-9 * peak);
                    touched += (f_in.0[n] != 0.0) as usize;
                }
                assert!(touched > 0);
                let mut u_out = [[0.0; 2]];
                let mut u_in = [[0.0; 2]];
                interpolate(k, &g, &ux, &uy, &[[outside, y]], &mut u_out);
                interpolate(k, &g, &ux, &uy, &[[inside, y]], &mut u_in);
                assert!((u_out[0][0] - u_in[0][0]).abs() < 1e-9);
                assert!((u_out[0][1] - u_in[0][1]).abs() < 1e-9);
            }
        }
    }

    /// Spreading cell by cell onto patches and adding the patches row by row gives the point
    /// form's sums to the bit: for one set alone (so the orders agree), and for all the sets at
    /// once against the point forms of each set added in set order. Points past both x ends
    /// (a patch across the seam), past the y edges, far flung, and a set spanning more than
    /// the box (a folded patch), for every kernel, on grids of 16 and 18 rows, in pools of 1, 2
    /// and 3 threads; a second call zeroes what the first wrote, and the dirty flags are the
    /// rows the patches cover.
    #[test]
    fn patches_equal_the_point_spread_bit_for_bit() {
        for g in [grid(), Grid { ny: 18, ..grid() }] {
            for threads in [1, 2, 3] {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("a thread pool")
                    .install(|| check_patches(&g));
            }
        }
    }

    fn patch_of(g: &Grid, st: &[Stencil], forces: &[[f64; 2]]) -> Patch {
        let mut p = Patch::default();
        p.spread(g, st, forces, 1.0);
        p
    }

    /// `a` and `b`, two (x, y) fields, hold the same bits.
    fn assert_same_bits(a: (&[f64], &[f64]), b: (&[f64], &[f64]), what: &str) {
        assert!(a.0.len() == b.0.len() && a.1.len() == b.1.len() && a.0.len() == a.1.len());
        for i in 0..a.0.len() {
            assert_eq!(
                (a.0[i].to_bits(), a.1[i].to_bits()),
                (b.0[i].to_bits(), b.1[i].to_bits()),
                "{what}: node {i}"
            );
        }
    }

    fn check_patches(g: &Grid) {
        let g = *g;
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let h = g.ny as f64 * g.dx_m;
        let mut rng = Rng(4242);
        let around = |rng: &mut Rng, x: f64, y: f64, n: usize| -> Vec<[f64; 2]> {
            (0..n)
                .map(|_| {
                    [
                        x + rng.range(-3.0, 3.0) * g.dx_m,
                        y + rng.range(-3.0, 3.0) * g.dx_m,
                    ]
                })
                .collect()
        };
        let sets = [
            around(&mut rng, x_lo + 0.4 * l, y_lo + 0.5 * h, 40),
            around(&mut rng, x_lo + 0.2 * g.dx_m, y_lo + 0.5 * h, 40), // across the seam
            around(&mut rng, x_lo + l, y_lo + 0.3 * g.dx_m, 40),       // seam and y edge
            around(&mut rng, x_lo + 0.7 * l, y_lo + h - 0.3 * g.dx_m, 40), // the top edge
            // Far-flung: a node a billion box lengths on, and one far above the box.
            vec![
                [x_lo + 0.5 * l, y_lo + 0.5 * h],
                [x_lo + 1e9 * l, y_lo + 0.5 * h],
                [x_lo + 0.5 * l, y_lo + 1e6 * h],
            ],
            (0..60)
                .map(|_| {
                    [
                        rng.range(x_lo - l, x_lo + 2.0 * l),
                        rng.range(y_lo, y_lo + h),
                    ]
                })
                .collect(), // folded: wider than the box
        ];
        for k in Kernel::all() {
            let (mut bare_rows, mut nested_runs) = (0, 0);
            // Point-form spreads of each set alone, summed over the sets in order: the order of
            // sums `add_patches` promises.
            let n = g.nodes();
            let (mut rx, mut ry) = (vec![0.0; n], vec![0.0; n]);
            let mut all_st = Vec::new();
            let mut all_f = Vec::new();
            for pts in &sets {
                let forces: Vec<[f64; 2]> = pts
                    .iter()
                    .map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)])
                    .collect();
                let (mut ax, mut ay) = (vec![0.0; n], vec![0.0; n]);
                spread(k, &g, pts, &forces, &mut ax, &mut ay);
                let mut st = Vec::new();
                stencils(k, &g, pts, &mut st);
                let patch = patch_of(&g, &st, &forces);
                // Start from a field the previous call left dirty everywhere.
                let (mut bx, mut by) = (vec![7.0; n], vec![7.0; n]);
                let mut dirty = vec![true; g.ny];
                add_patches(&g, &[&patch], |p| *p, &mut bx, &mut by, &mut dirty);
                assert_same_bits((&ax, &ay), (&bx, &by), k.name());
                let one = std::slice::from_ref(&patch);
                let (bare, nested) =
                    check_patch_force(&g, one, &bx, &by, &dirty, &format!("{}, one set", k.name()));
                bare_rows += bare;
                nested_runs += nested as usize;
                // An empty call clears the rows the last one wrote, and flags none.
                add_patches(&g, &[] as &[&Patch], |p| *p, &mut bx, &mut by, &mut dirty);
                assert!(bx.iter().chain(&by).all(|&v| v == 0.0) && !dirty.contains(&true));
                for i in 0..n {
                    rx[i] += ax[i];
                    ry[i] += ay[i];
                }
                all_st.push(st);
                all_f.push(forces);
            }
            // All the sets at once, overlapping one another.
            let all: Vec<Patch> = all_st
                .iter()
                .zip(&all_f)
                .map(|(st, f)| patch_of(&g, st, f))
                .collect();
            let (mut bx, mut by) = (vec![0.0; n], vec![0.0; n]);
            let mut dirty = vec![false; g.ny];
            add_patches(&g, &all, |p| p, &mut bx, &mut by, &mut dirty);
            assert_same_bits((&rx, &ry), (&bx, &by), &format!("{}, all sets", k.name()));
            let (bare, nested) = check_patch_force(&g, &all, &bx, &by, &dirty, k.name());
            bare_rows += bare;
            nested_runs += nested as usize;
            assert!(
                bare_rows > 0 && nested_runs > 0,
                "{}: rows without patches and nested rows were both checked",
                k.name()
            );
            for (j, &d) in dirty.iter().enumerate() {
                let row = j * g.nx..(j + 1) * g.nx;
                let any = all.iter().any(|p| p.rows().contains(&j));
                assert_eq!(d, any, "row {j}");
                if !any {
                    assert!(bx[row.clone()].iter().chain(&by[row]).all(|&v| v == 0.0));
                }
            }
        }
    }

    /// The force one row's task reads ([`BodyForce::with_row`]): every node's `at`.
    struct ReadRow<'a> {
        j: usize,
        nx: usize,
        /// Ask this force for this other row from inside the task (whose buffer is then
        /// taken), and append what it reads.
        nested: Option<(&'a PatchForce<'a>, usize)>,
    }

    impl RowTask for ReadRow<'_> {
        type Out = Vec<(f64, f64)>;
        fn run<F: BodyForce>(self, force: &F) -> Self::Out {
            let inner = self.nested.map(|(outer, j)| {
                let task = ReadRow {
                    j,
                    nx: self.nx,
                    nested: None,
                };
                outer.with_row(j, task)
            });
            let row = self.j * self.nx..(self.j + 1) * self.nx;
            let mut out: Vec<(f64, f64)> = match force.field() {
                // The kernels' way in: slices from the field's first node, `base`.
                Some(f) => row
                    .clone()
                    .map(|idx| {
                        let k = idx - f.base;
                        (f.uniform.fx + f.fx[k], f.uniform.fy + f.fy[k])
                    })
                    .collect(),
                None => row.clone().map(|idx| force.at(idx)).collect(),
            };
            for (idx, v) in row.zip(&out) {
                let a = force.at(idx);
                assert_eq!(
                    (a.0.to_bits(), a.1.to_bits()),
                    (v.0.to_bits(), v.1.to_bits())
                );
            }
            // A row with a field is not uniform, and one without is.
            assert_eq!(force.row_uniform(self.j).is_some(), force.field().is_none());
            out.extend(inner.into_iter().flatten());
            out
        }
    }

    /// [`PatchForce`] gives every row, and every node through `at`, the uniform force plus
    /// `add_patches`' field `(fx, fy)` (whose covered rows are `covered`), to the bit; rows no
    /// patch covers read the uniform force itself.
    /// Returns how many rows no patch covers, and whether the nested case ran (it needs two
    /// adjacent covered rows).
    fn check_patch_force(
        g: &Grid,
        patches: &[Patch],
        fx: &[f64],
        fy: &[f64],
        covered: &[bool],
        what: &str,
    ) -> (usize, bool) {
        let uniform = UniformForce {
            fx: 3.7e-7,
            fy: 0.0,
        };
        let refs: Vec<&Patch> = patches.iter().collect();
        let mut rows = vec![true; g.ny];
        covered_rows(refs.iter().copied(), &mut rows);
        assert_eq!(rows, covered, "{what}: covered rows");
        let clock: Vec<AtomicU64> = (0..g.ny).map(|_| AtomicU64::new(0)).collect();
        let force = PatchForce {
            uniform,
            patches: &refs,
            rows: &rows,
            nx: g.nx,
            clock: Some(&clock),
        };
        let expect = |j: usize| -> Vec<(u64, u64)> {
            (0..g.nx)
                .map(|i| {
                    let idx = j * g.nx + i;
                    let v = (uniform.fx + fx[idx], uniform.fy + fy[idx]);
                    (v.0.to_bits(), v.1.to_bits())
                })
                .collect()
        };
        let bits = |v: &[(f64, f64)]| -> Vec<(u64, u64)> {
            v.iter().map(|p| (p.0.to_bits(), p.1.to_bits())).collect()
        };
        for j in 0..g.ny {
            let task = ReadRow {
                j,
                nx: g.nx,
                nested: None,
            };
            assert_eq!(bits(&force.with_row(j, task)), expect(j), "{what}: row {j}");
            let direct: Vec<_> = (0..g.nx).map(|i| force.at(j * g.nx + i)).collect();
            assert_eq!(bits(&direct), expect(j), "{what}: at() in row {j}");
        }
        // The column runs a covered row hands the kernels are exactly the columns its patches
        // cover, sorted and apart, and the field is zero outside them.
        struct Cols;
        impl RowTask for Cols {
            type Out = Option<Vec<std::ops::Range<usize>>>;
            fn run<F: BodyForce>(self, force: &F) -> Self::Out {
                force.field().and_then(|f| f.cols.map(|c| c.to_vec()))
            }
        }
        for j in (0..g.ny).filter(|&j| rows[j]) {
            let runs = force
                .with_row(j, Cols)
                .expect("a covered row gives its columns");
            assert!(
                runs.windows(2).all(|w| w[0].end < w[1].start)
                    && runs.iter().all(|r| r.start < r.end),
                "{what}: row {j}: {runs:?}"
            );
            let mut want = vec![false; g.nx];
            for p in patches.iter().filter(|p| p.rows().contains(&j)) {
                for k in 0..p.width {
                    want[(p.i0 + k as i64).rem_euclid(g.nx as i64) as usize] = true;
                }
            }
            let got: Vec<bool> = (0..g.nx)
                .map(|i| runs.iter().any(|r| r.contains(&i)))
                .collect();
            assert_eq!(got, want, "{what}: row {j}'s column runs");
            for i in (0..g.nx).filter(|&i| !got[i]) {
                let idx = j * g.nx + i;
                assert!(
                    fx[idx] == 0.0 && fy[idx] == 0.0,
                    "{what}: field outside the runs"
                );
            }
        }
        // A row asked for inside another row's task gets a buffer of its own.
        let bare = rows.iter().filter(|&&r| !r).count();
        let Some(a) = (0..g.ny - 1).find(|&j| rows[j] && rows[j + 1]) else {
            return (bare, false);
        };
        let b = a + 1;
        let task = ReadRow {
            j: a,
            nx: g.nx,
            nested: Some((&force, b)),
        };
        let mut both = expect(a);
        both.extend(expect(b));
        assert_eq!(bits(&force.with_row(a, task)), both, "{what}: nested rows");
        // Only the covered rows are timed (each summing takes well over a nanosecond, but a
        // coarse clock may read zero for one row: the test asks for time on some row only).
        let t: Vec<u64> = clock.iter().map(|c| c.load(Ordering::Relaxed)).collect();
        for (j, &tj) in t.iter().enumerate() {
            assert!(
                rows[j] || tj == 0,
                "{what}: row {j}, which no patch covers, timed"
            );
        }
        assert!(
            !rows.contains(&true) || t.iter().any(|&tj| tj > 0),
            "{what}: the covered rows are timed"
        );
        (bare, true)
    }

    /// Every instruction-set level this CPU runs computes the generic build's stencils,
    /// patches and interpolated velocities, bit for bit, for every kernel.
    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let h = g.ny as f64 * g.dx_m;
        let mut rng = Rng(4242);
        // More than one block of 64 each: one set across the seam and the y edges, wider than
        // the box (folded when spread), and one inside the box (not folded).
        let mut points = |x0: f64, x1: f64, y0: f64, y1: f64| -> Vec<[f64; 2]> {
            (0..150)
                .map(|_| [rng.range(x0, x1), rng.range(y0, y1)])
                .collect()
        };
        let folded = points(
            x_lo - 0.2 * l,
            x_lo + 0.9 * l,
            y_lo - 2.0 * g.dx_m,
            y_lo + h + 2.0 * g.dx_m,
        );
        let inside = points(
            x_lo + 0.1 * l,
            x_lo + 0.6 * l,
            y_lo + 2.0 * g.dx_m,
            y_lo + h - 3.0 * g.dx_m,
        );
        let forces: Vec<[f64; 2]> = (0..150)
            .map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)])
            .collect();
        let ux: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        let uy: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        let run = |simd: Simd, k: Kernel, pts: &[[f64; 2]]| {
            let mut st = Vec::new();
            stencils_simd(simd, k, &g, pts, &mut st);
            let mut patch = Patch::default();
            spread_patch_simd(simd, &mut patch, &g, &st, &forces, 0.7);
            let mut vel = vec![[0.0; 2]; pts.len()];
            interpolate_stencils_simd(simd, &g, &ux, &uy, &st, &mut vel);
            let bits = |v: &[[f64; 2]]| -> Vec<u64> {
                v.iter()
                    .flat_map(|e| [e[0].to_bits(), e[1].to_bits()])
                    .collect()
            };
            let weights: Vec<u64> = st
                .iter()
                .flat_map(|s| s.wx.iter().chain(&s.wy).map(|w| w.to_bits()))
                .collect();
            let support: Vec<(i64, i32, u8)> = st.iter().map(|s| (s.col, s.row, s.len)).collect();
            let shape = (patch.i0, patch.j0, patch.width, patch.height);
            (shape, weights, support, bits(&patch.f), bits(&vel))
        };
        let levels = [Simd::Avx2, Simd::Avx512];
        for k in Kernel::all() {
            for (pts, wide) in [(&folded, true), (&inside, false)] {
                let generic = run(Simd::Generic, k, pts);
                assert_eq!(generic.0.2 == g.nx, wide, "folded patches span the box");
                for &simd in levels.iter().filter(|&&s| s <= Simd::detected()) {
                    assert!(run(simd, k, pts) == generic, "{} {}", k.name(), simd.name());
                }
            }
        }
    }

    #[test]
    fn block_stencils_and_fast_interpolation_equal_the_point_forms_bit_for_bit() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let h = g.ny as f64 * g.dx_m;
        let mut rng = Rng(777);
        // More than one block of 64, past both x ends and both y edges, and far away.
        let mut pts: Vec<[f64; 2]> = (0..150)
            .map(|_| {
                [
                    rng.range(x_lo - 0.5 * l, x_lo + 1.5 * l),
                    rng.range(y_lo - 3.0 * g.dx_m, y_lo + h + 3.0 * g.dx_m),
                ]
            })
            .collect();
        pts.push([x_lo + 7.0 * g.dx_m, y_lo + 5.5 * g.dx_m]); // on a node centre in x
        pts.push([x_lo + 1e9 * l, y_lo + 0.5 * h]);
        let ux: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        let uy: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        for k in Kernel::all() {
            let mut st = Vec::new();
            stencils(k, &g, &pts, &mut st);
            for (s, p) in st.iter().zip(&pts) {
                // Against the point form's weights, columns and rows.
                let (wx, cols, wy) = point_weights(k, &g, *p);
                assert_eq!(
                    (s.col, s.len as usize, s.cols(g.nx)),
                    (wx.first, wx.len, cols),
                    "{} {p:?}",
                    k.name()
                );
                assert_eq!(s.len as usize, wy.len);
                assert_eq!(s.row as i64, wy.first.clamp(-4, g.ny as i64));
                for m in 0..4 {
                    assert_eq!(s.wx[m].to_bits(), wx.w[m].to_bits(), "{} x {p:?}", k.name());
                    assert_eq!(s.wy[m].to_bits(), wy.w[m].to_bits(), "{} y {p:?}", k.name());
                }
            }
            let (mut a, mut b) = (vec![[0.0; 2]; pts.len()], vec![[0.0; 2]; pts.len()]);
            interpolate(k, &g, &ux, &uy, &pts, &mut a);
            interpolate_stencils(&g, &ux, &uy, &st, &mut b);
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(
                    (x[0].to_bits(), x[1].to_bits()),
                    (y[0].to_bits(), y[1].to_bits())
                );
            }
        }
    }
}
