//! The force density one cell spreads ([`Patch`]), and the sum of the patches over the lattice,
//! row by row in a fixed order ([`add_patches`], [`covered_rows`]).

use super::stencil::Stencil;
use crate::geometry::Grid;
use crate::lattice::simd::{Simd, dispatch};

/// The force density one cell spreads, on the smallest rectangle of rows and (unwrapped)
/// columns that holds its nodes' supports. Built per cell, independently (so cells can be
/// spread in parallel), then summed onto each lattice row in a fixed cell order by
/// [`PatchForce`] (or onto a lattice-sized field by [`add_patches`], to the same bits), which
/// makes the result independent of the number of threads.
///
/// [`PatchForce`]: super::PatchForce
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
    ///
    /// [`spread`]: super::spread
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
    let width = p.width;
    for (st, f) in stencils.iter().zip(forces) {
        let (gx, gy) = (f[0] * inv_area, f[1] * inv_area);
        let len = st.len as usize;
        let col0 = (st.col - p.i0) as usize;
        // A full 4 x 4 support inside the rows (nearly every node, unless folded): the same
        // updates in the same order, over one slice holding its four rows, with no per-row
        // checks.
        if !folded && len == 4 && st.row >= 0 && st.row as i64 + 4 <= ny {
            let at = (st.row as usize - p.j0) * width + col0;
            let pf = &mut p.f[at..at + 3 * width + 4];
            for (n, &wyn) in st.wy.iter().enumerate() {
                let (ax, ay) = (gx * wyn, gy * wyn);
                let row = &mut pf[n * width..n * width + 4];
                for (e, &w) in row.iter_mut().zip(&st.wx) {
                    add_pair(e, ax, ay, w);
                }
            }
            continue;
        }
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
///
/// [`PatchForce`]: super::PatchForce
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
            let patches: Vec<&Patch> = owners.iter().map(&patch).collect();
            *d = add_row(j, &patches, rx, ry);
        });
}

/// Add row `j` of every patch in `patches`, in order, onto `rx`, `ry` (one lattice row);
/// whether any patch covers the row. Compiled for the widest instruction set this CPU runs
/// ([`Simd::active`]; every level gives the same bits).
#[inline]
pub(super) fn add_row(j: usize, patches: &[&Patch], rx: &mut [f64], ry: &mut [f64]) -> bool {
    add_row_simd(Simd::active(), j, patches, rx, ry)
}

dispatch!(
    /// [`add_row`] compiled for the instruction set `simd`.
    fn add_row_simd<>(j: usize, patches: &[&Patch], rx: &mut [f64], ry: &mut [f64]) -> bool
        => add_row_body
);

#[inline(always)]
fn add_row_body(j: usize, patches: &[&Patch], rx: &mut [f64], ry: &mut [f64]) -> bool {
    add_row_runs(j, patches, rx, ry, None)
}

/// [`add_row`], and the column runs it adds to (one or two per patch that covers the row,
/// in the patches' order) pushed onto `runs`.
#[inline]
pub(super) fn add_row_with_runs(
    j: usize,
    patches: &[&Patch],
    rx: &mut [f64],
    ry: &mut [f64],
    runs: &mut Vec<std::ops::Range<usize>>,
) -> bool {
    add_row_with_runs_simd(Simd::active(), j, patches, rx, ry, runs)
}

dispatch!(
    /// [`add_row_with_runs`] compiled for the instruction set `simd`.
    fn add_row_with_runs_simd<>(
        j: usize,
        patches: &[&Patch],
        rx: &mut [f64],
        ry: &mut [f64],
        runs: &mut Vec<std::ops::Range<usize>>
    ) -> bool => add_row_with_runs_body
);

#[inline(always)]
fn add_row_with_runs_body(
    j: usize,
    patches: &[&Patch],
    rx: &mut [f64],
    ry: &mut [f64],
    runs: &mut Vec<std::ops::Range<usize>>,
) -> bool {
    add_row_runs(j, patches, rx, ry, Some(runs))
}

#[inline(always)]
fn add_row_runs(
    j: usize,
    patches: &[&Patch],
    rx: &mut [f64],
    ry: &mut [f64],
    mut runs: Option<&mut Vec<std::ops::Range<usize>>>,
) -> bool {
    let nx = rx.len();
    let mut any = false;
    for p in patches.iter().filter(|p| p.rows().contains(&j)) {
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
        if let Some(runs) = runs.as_deref_mut() {
            runs.push(i..i + first);
            if rest > 0 {
                runs.push(0..rest);
            }
        }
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

/// `dx[k] += src[k][0]` and `dy[k] += src[k][1]`.
#[inline(always)]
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
