//! A point's kernel support computed once per step ([`Stencil`], [`stencils`], with the cosine
//! kernel in blocks), and interpolation from those stencils ([`interpolate_stencils`]).

use super::kernel::{Kernel, MAX_R_LATTICE, Weights1D, axis_weights, cosine_weights, wrapped_cols};
use crate::geometry::Grid;
use crate::lattice::simd::{Simd, dispatch};
use crate::numeric;

/// One point's kernel support on a grid: the weights of columns `col .. col + len` (unwrapped,
/// as the point's x is) and of rows `row .. row + len`; `wx[len..]` and `wy[len..]` are zero.
/// Computed once per point and step, then used by both spreading ([`Patch::spread`]) and
/// interpolation ([`interpolate_stencils`]). Kept to 80 bytes: a step writes one per membrane
/// node before the lattice update and reads it back after, by when the lattice has pushed it
/// out of the caches, so its size is memory traffic.
///
/// [`Patch::spread`]: super::Patch::spread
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
///
/// [`interpolate`]: super::interpolate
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cells::ib::interpolate;
    use crate::cells::ib::kernel::point_weights;
    use crate::cells::ib::test_support::{Rng, box_len, grid};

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
