//! Fluid state and the fused stream-collide kernels.
//!
//! Layout: structure of arrays, `f[q * stride + j * nx + i]`, the stride a little more than
//! `nx * ny` (`padded_stride`). What a step leaves is the *post-collision* state,
//! weight-shifted (`g = f* - w`). The default kernel streams in place
//! in one array (the AA pattern, [`super::inplace`]); the two-grid kernel here pulls each fluid
//! node's populations from its neighbours in one array (or, across a wall, reflects its own:
//! [`super::boundary`]), collides with Guo forcing and writes the other, then swaps them.
//! Interpolated (Bouzidi) walls ([`super::bouzidi`]) are work done before each row's update
//! (in place, by the row's task for its own links, `InPlaceStep::row`) or before the step
//! (two grids, `Fluid::interpolate_walls`): each interpolated link's incoming population is
//! written where the kernel loads the half-way one, so the kernels themselves only know
//! half-way bounce-back. Both compute the same
//! numbers to the last bit; whatever the scheme,
//! [`Fluid::populations`], [`Fluid::moments`] and [`Fluid::total_mass`] see the last
//! collision's populations. Cell-free runs ([`Fluid::advance`]) fuse up to [`FUSED_STEPS`]
//! (or two) in-place steps in one sweep over the rows (temporal blocking), so that each row
//! comes in from memory once per fused group, with the same bits. Rows are independent, so they run
//! in parallel with rayon; each row writes only its own nodes and every reduction sums
//! per-row results in row order, so the results do not depend on the number of threads.

use super::bouzidi;
use super::collision::Collision;
use super::inplace;
pub use super::node::{
    BodyForce, FieldForce, NoVelocity, RowTask, UniformForce, VelocityField, VelocitySink,
};
use super::node::{RowWriter, field_node, update_node};
use super::plan::{RowPlan, StreamPlan};
use super::precision::Storage;
use super::real::{LANES, Lanes, Scalar, map_lanes};
use super::simd::{Simd, dispatch};
use super::stencil::{CX, CY, OPP, Q, W, map_q};
use crate::numeric::wrap_index;
use rayon::prelude::*;

/// Macroscopic fields in lattice units, row-major, zero on solid nodes.
#[derive(Clone, Debug)]
pub struct Moments {
    /// Density deviation `rho - 1`.
    pub drho: Vec<f64>,
    /// Force-corrected velocity.
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
}

impl Moments {
    pub fn zeros(n: usize) -> Self {
        Moments {
            drho: vec![0.0; n],
            ux: vec![0.0; n],
            uy: vec![0.0; n],
        }
    }
}

/// How a [`Fluid`] streams its populations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Streaming {
    /// One array, the AA pattern ([`super::inplace`]): two transfers of nine populations per
    /// node and step instead of three, half the memory. The default.
    InPlace,
    /// Two arrays, pull from one and write the other.
    TwoGrid,
}

/// Where the in-place kernel's array keeps the last collision's populations `g*_q(x)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Layout {
    /// After an even step (and at the start): in slot q' of x. The next step is odd.
    Swapped,
    /// After an odd step: in slot q of x + c_q, or slot q' of x where x + c_q is a wall.
    Pushed,
}

impl Layout {
    /// The layout `steps` in-place steps later: each step swaps the two.
    fn after(self, steps: usize) -> Layout {
        match (self, steps % 2) {
            (l, 0) => l,
            (Layout::Swapped, _) => Layout::Pushed,
            (Layout::Pushed, _) => Layout::Swapped,
        }
    }
}

/// The populations of a lattice and the plan that streams them.
pub struct Fluid<T: Storage> {
    plan: StreamPlan,
    /// Nodes in the box, `nx * ny`.
    n: usize,
    /// Distance between two directions' arrays in the storage ([`padded_stride`]): `n` and a
    /// little more, so that the nine arrays do not start at the same offset in a page.
    stride: usize,
    /// The populations: for two-grid streaming the last collision's, `q * stride + idx`; in
    /// place, the one array in the arrangement `layout` says.
    src: Vec<T>,
    /// Two-grid streaming's second array; empty in place.
    dst: Vec<T>,
    /// `Some` when streaming in place.
    layout: Option<Layout>,
    /// The instruction set the kernels run ([`Simd::active`] unless set).
    simd: Simd,
    /// The interpolated (Bouzidi) wall links, those whose fraction is not 1/2; empty for
    /// half-way bounce-back.
    links: WallLinks<T>,
    /// How many steps [`Fluid::advance`] fuses, if set ([`Fluid::set_fused_steps`]).
    fused_steps: Option<usize>,
}

/// The interpolated wall links ([`Fluid::interpolate_walls`]), in row order. Link k: fluid
/// node x pulls direction q across a wall that cuts the link along `p = q'` at the fraction
/// `delta[k]` of its length. Where the three populations it needs are kept depends on the
/// storage layout, so their indices are listed once per layout.
#[derive(Clone, Debug)]
struct WallLinks<T> {
    delta: Vec<f64>,
    /// Per layout (two grids, in place swapped, in place pushed; [`layout_slot`]), per link:
    /// the storage indices of `f*_p(x)`, `f*_q(x)` and `f*_p(x - c_p)`, the last `None` where
    /// `x - c_p` is solid.
    at: [Vec<(usize, usize, Option<usize>)>; 3],
    /// Per row, the range of its links.
    rows: Vec<std::ops::Range<usize>>,
    /// In place: per link, `f*_q(x)` of the last collision, saved by the row's task after the
    /// step (its slot belongs to the node `x + c_q` during the next step, which may overwrite
    /// it before row x is done; `Fluid::step_in_place`).
    kept: Vec<T>,
    /// Whether `kept` matches the storage; cleared by everything that rewrites the state
    /// other than an in-place step.
    kept_fresh: bool,
    /// Scratch: one value per link.
    values: Vec<f64>,
}

impl<T> Default for WallLinks<T> {
    fn default() -> Self {
        WallLinks {
            delta: Vec::new(),
            at: Default::default(),
            rows: Vec::new(),
            kept: Vec::new(),
            kept_fresh: false,
            values: Vec::new(),
        }
    }
}

/// The index of `layout` in [`WallLinks::at`].
fn layout_slot(layout: Option<Layout>) -> usize {
    match layout {
        None => 0,
        Some(Layout::Swapped) => 1,
        Some(Layout::Pushed) => 2,
    }
}

/// A zeroed population buffer of `len` values, backed by transparent huge pages where the
/// system allows them.
///
/// A step streams nine (in place) or eighteen (two grids) arrays far apart in memory; with
/// 4 KiB pages each crosses a page every 512 f64 values, and the TLB misses and page-bounded
/// hardware prefetch cost memory bandwidth on large lattices. On Linux the buffer is marked
/// `MADV_HUGEPAGE` before its first touch (a hint: where THP is off it does nothing), unless
/// `RBCFLOW_NO_HUGEPAGES` is set (for A/B timing). The values are the same either way.
pub(super) fn populations_buffer<T: Storage>(len: usize) -> Vec<T> {
    let v = vec![T::default(); len];
    #[cfg(target_os = "linux")]
    if std::env::var_os("RBCFLOW_NO_HUGEPAGES").is_none() {
        const HUGE: usize = 2 << 20;
        let bytes = len * std::mem::size_of::<T>();
        let start = v.as_ptr() as usize;
        // The 2 MiB-aligned interior: only whole huge pages can be backed by one.
        let (lo, hi) = (start.next_multiple_of(HUGE), (start + bytes) / HUGE * HUGE);
        if hi > lo {
            // SAFETY: [lo, hi) lies inside `v`'s allocation; the advice changes no contents.
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
            }
        }
    }
    v
}

/// The storage distance between two directions' arrays for `n` nodes of `bytes` each.
///
/// With a plain `q * n` layout and `n` a multiple of 512 (every power-of-two box, and
/// 560 x 160), the nine arrays start at the same offset within a 4 KiB page. A node then
/// touches nine (eighteen, counting the stores) lines that map to the same L1 set, more than
/// its ways, and loads alias the stores of other directions at 4 KiB distances. Padding each
/// array to a multiple of the page plus seven cache lines spreads the nine starts over the
/// page (9 x 448 B < 4 KiB).
pub(super) fn padded_stride(n: usize, bytes: usize) -> usize {
    const PAGE: usize = 4096;
    const SHIFT: usize = 7 * 64;
    let page = PAGE / bytes;
    n.div_ceil(page) * page + SHIFT / bytes
}

/// Run `f(j, row)` for every row of `plan` in parallel, in chunks of at least an eighth of a
/// thread's share of rows (scheduling stays cheap next to a row's work).
fn for_each_row(plan: &StreamPlan, f: impl Fn(usize, &RowPlan) + Sync) {
    let min_rows = (plan.ny / (8 * rayon::current_num_threads().max(1))).max(1);
    plan.rows
        .par_iter()
        .enumerate()
        .with_min_len(min_rows)
        .for_each(|(j, row)| f(j, row));
}

/// Stream and collide one bulk run: node k pulls direction q from `s[q][k]` and writes its
/// post-collision populations to `d[q][k]`. No wall links and no wrap-around, so every access
/// is unit-stride. `wanted`: whether the sink wants this run's velocities (where not, a
/// uniform force takes the plain path, as in a cell-free step).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn stream_run<T: Storage, C: Collision, F: BodyForce, V: VelocitySink>(
    s: &[&[T]; Q],
    d: [&mut [T]; Q],
    len: usize,
    start: usize,
    coll: &C,
    force: &F,
    vel: &V,
    wanted: bool,
) {
    for q in 0..Q {
        assert!(s[q].len() == len && d[q].len() == len);
    }
    if let (Some((fx, fy)), true) = (force.uniform(), V::DISCARDS || !wanted) {
        let [s0, s1, s2, s3, s4, s5, s6, s7, s8] = *s;
        let [d0, d1, d2, d3, d4, d5, d6, d7, d8] = d;
        uniform_run(
            [s0, s1, s2, s3, s4, s5, s6, s7, s8],
            d0,
            d1,
            d2,
            d3,
            d4,
            d5,
            d6,
            d7,
            d8,
            coll,
            fx,
            fy,
        );
        return;
    }
    // SAFETY: nodes start..start + len are this run's, written by this task alone.
    if let (Some(f), Some((vx, vy))) = (force.field(), unsafe { vel.run_slices(start, len) }) {
        let [d0, d1, d2, d3, d4, d5, d6, d7, d8] = d;
        let at = start - f.base;
        field_run(
            *s,
            [d0, d1, d2, d3, d4, d5, d6, d7, d8],
            coll,
            (f.uniform.fx, f.uniform.fy),
            &f.fx[at..at + len],
            &f.fy[at..at + len],
            vx,
            vy,
        );
        return;
    }
    // Packs of LANES nodes; the arithmetic is element-wise, so the compiler vectorises it.
    // Each direction is loaded and stored as one LANES-wide array (one bounds check, one
    // contiguous access) rather than lane by lane.
    let packed = len / LANES * LANES;
    for k0 in (0..packed).step_by(LANES) {
        let mut g: [Lanes; Q] = map_q(|q| {
            let v: &[T; LANES] = s[q][k0..k0 + LANES].try_into().unwrap();
            Lanes(map_lanes(|l| v[l].to_f64()))
        });
        let f: [(f64, f64); LANES] = map_lanes(|l| force.at(start + k0 + l));
        let fx = Lanes(map_lanes(|l| f[l].0));
        let fy = Lanes(map_lanes(|l| f[l].1));
        let (ux, uy) = update_node(&mut g, coll, fx, fy);
        vel.put_lanes(start + k0, &ux.0, &uy.0);
        for q in 0..Q {
            let out: &mut [T; LANES] = (&mut d[q][k0..k0 + LANES]).try_into().unwrap();
            *out = map_lanes(|l| T::from_f64(g[q].0[l]));
        }
    }
    for k in packed..len {
        let mut g: [f64; Q] = map_q(|q| s[q][k].to_f64());
        let (fx, fy) = force.at(start + k);
        let (ux, uy) = update_node(&mut g, coll, fx, fy);
        vel.put(start + k, ux, uy);
        for q in 0..Q {
            d[q][k] = T::from_f64(g[q]);
        }
    }
}

/// The per-node loop of [`uniform_run`] and [`field_run_9`]: slice the nine sources and the
/// nine destinations (separate `&mut` parameters of the caller, so they cannot alias) to the
/// run, then for each node `k` load `g`, run `body`, and store `g`. A macro, not a function,
/// so that each caller keeps its slices as its own parameters (what lets LLVM vectorise).
macro_rules! node_loop {
    ($s:ident, [$d0:ident, $d1:ident, $d2:ident, $d3:ident, $d4:ident, $d5:ident, $d6:ident,
     $d7:ident, $d8:ident], |$k:ident, $g:ident| $body:block) => {
        let len = $d0.len();
        let [s0, s1, s2, s3, s4, s5, s6, s7, s8] = $s;
        let (s0, s1, s2, s3, s4) = (&s0[..len], &s1[..len], &s2[..len], &s3[..len], &s4[..len]);
        let (s5, s6, s7, s8) = (&s5[..len], &s6[..len], &s7[..len], &s8[..len]);
        let ($d1, $d2, $d3, $d4) = (
            &mut $d1[..len],
            &mut $d2[..len],
            &mut $d3[..len],
            &mut $d4[..len],
        );
        let ($d5, $d6, $d7, $d8) = (
            &mut $d5[..len],
            &mut $d6[..len],
            &mut $d7[..len],
            &mut $d8[..len],
        );
        for $k in 0..len {
            #[allow(unused_mut)]
            let mut $g = [
                s0[$k].to_calc(),
                s1[$k].to_calc(),
                s2[$k].to_calc(),
                s3[$k].to_calc(),
                s4[$k].to_calc(),
                s5[$k].to_calc(),
                s6[$k].to_calc(),
                s7[$k].to_calc(),
                s8[$k].to_calc(),
            ];
            $body
            $d0[$k] = T::from_calc($g[0]);
            $d1[$k] = T::from_calc($g[1]);
            $d2[$k] = T::from_calc($g[2]);
            $d3[$k] = T::from_calc($g[3]);
            $d4[$k] = T::from_calc($g[4]);
            $d5[$k] = T::from_calc($g[5]);
            $d6[$k] = T::from_calc($g[6]);
            $d7[$k] = T::from_calc($g[7]);
            $d8[$k] = T::from_calc($g[8]);
        }
    };
}

/// A bulk run under a uniform force, keeping no velocity: one node per iteration in plain
/// scalar code, which the compiler's loop vectoriser turns into packed code. The nine
/// destinations are separate `&mut` parameters so that the compiler knows they do not alias
/// (an array of slices carries no such guarantee, and the vectoriser would give up).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn uniform_run<T: Storage, C: Collision>(
    s: [&[T]; Q],
    d0: &mut [T],
    d1: &mut [T],
    d2: &mut [T],
    d3: &mut [T],
    d4: &mut [T],
    d5: &mut [T],
    d6: &mut [T],
    d7: &mut [T],
    d8: &mut [T],
    coll: &C,
    fx: f64,
    fy: f64,
) {
    let (fx, fy) = (T::Calc::of(fx), T::Calc::of(fy));
    node_loop!(s, [d0, d1, d2, d3, d4, d5, d6, d7, d8], |k, g| {
        update_node(&mut g, coll, fx, fy);
    });
}

/// A bulk run under a uniform force plus a per-node field, writing each node's velocity:
/// the immersed-boundary step. Plain scalar code per node, vectorised by the compiler like
/// [`uniform_run`]; every slice is its own parameter, so none may alias another.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn field_run<T: Storage, C: Collision>(
    s: [&[T]; Q],
    d: [&mut [T]; Q],
    coll: &C,
    g0: (f64, f64),
    fxs: &[f64],
    fys: &[f64],
    vx: &mut [f64],
    vy: &mut [f64],
) {
    let [d0, d1, d2, d3, d4, d5, d6, d7, d8] = d;
    field_run_9(
        s, d0, d1, d2, d3, d4, d5, d6, d7, d8, coll, g0, fxs, fys, vx, vy,
    );
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn field_run_9<T: Storage, C: Collision>(
    s: [&[T]; Q],
    d0: &mut [T],
    d1: &mut [T],
    d2: &mut [T],
    d3: &mut [T],
    d4: &mut [T],
    d5: &mut [T],
    d6: &mut [T],
    d7: &mut [T],
    d8: &mut [T],
    coll: &C,
    g0: (f64, f64),
    fxs: &[f64],
    fys: &[f64],
    vx: &mut [f64],
    vy: &mut [f64],
) {
    let len = d0.len();
    let (fxs, fys, vx, vy) = (&fxs[..len], &fys[..len], &mut vx[..len], &mut vy[..len]);
    node_loop!(s, [d0, d1, d2, d3, d4, d5, d6, d7, d8], |k, g| {
        (vx[k], vy[k]) = field_node::<T::Calc, C>(&mut g, coll, g0, fxs[k], fys[k]);
    });
}

/// What one row's update needs besides the operators.
#[derive(Clone, Copy)]
struct RowArgs<'a, T> {
    j: usize,
    nx: usize,
    /// Distance between two directions' arrays ([`padded_stride`]).
    stride: usize,
    src: &'a [T],
    out: RowWriter<T>,
}

/// Stream and collide the fluid nodes of row `j`: bulk runs with fixed offsets, then the
/// wall-adjacent and seam nodes with their link masks.
#[inline(always)]
fn stream_row<T: Storage, C: Collision, F: BodyForce, V: VelocitySink>(
    row: &RowPlan,
    a: &RowArgs<'_, T>,
    coll: &C,
    force: &F,
    vel: &V,
) {
    let RowArgs {
        j,
        nx,
        stride,
        src,
        out,
        ..
    } = *a;
    let row_base = j * nx;
    let wanted = vel.wants_row(j);
    for run in &row.bulk {
        let start = row_base + run.start as usize;
        let len = (run.end - run.start) as usize;
        // Source slices: direction q at node idx pulls from idx - c_q.
        let s: [&[T]; Q] = std::array::from_fn(|q| {
            let off = CY[q] as isize * nx as isize + CX[q] as isize;
            let at = ((q * stride + start) as isize - off) as usize;
            &src[at..at + len]
        });
        // SAFETY: the nodes start..start + len belong to row j alone, so these
        // nine destination ranges are disjoint from every other task's, and they
        // lie inside the Q * stride buffer, which `src` does not alias.
        let d: [&mut [T]; Q] = std::array::from_fn(|q| unsafe {
            std::slice::from_raw_parts_mut(out.ptr().add(q * stride + start), len)
        });
        stream_run(&s, d, len, start, coll, force, vel, wanted);
    }
    for e in &row.edge {
        let i = e.i as usize;
        let idx = row_base + i;
        // The pull source of direction q, x - c_q (wrapped in x).
        let source = |q: usize| {
            let si = wrap_index(i as i64 - CX[q] as i64, nx);
            let sj = j as isize - CY[q] as isize;
            sj as usize * nx + si
        };
        let mut g = [0.0f64; Q];
        for q in 0..Q {
            g[q] = if e.walls & (1 << q) != 0 {
                // Half-way bounce-back (or the interpolated value left in the same slot by
                // `Fluid::interpolate_walls`).
                src[OPP[q] * stride + idx].to_f64()
            } else {
                src[q * stride + source(q)].to_f64()
            };
        }
        let (fx, fy) = force.at(idx);
        let (ux, uy) = update_node(&mut g, coll, fx, fy);
        vel.put(idx, ux, uy);
        for (q, &gq) in g.iter().enumerate() {
            // SAFETY: as above.
            unsafe { out.ptr().add(q * stride + idx).write(T::from_f64(gq)) };
        }
    }
}

dispatch!(
    /// [`stream_row`] compiled for the instruction set `simd`: the same operations in the same
    /// order, on wider registers.
    fn stream_row_simd<T: Storage, C: Collision, F: BodyForce, V: VelocitySink>(
        row: &RowPlan, a: &RowArgs<'_, T>, coll: &C, force: &F, vel: &V
    ) => stream_row
);

/// How many in-place steps [`Fluid::advance`] fuses at most, unless `RBCFLOW_FUSED_STEPS`
/// says otherwise: [`FUSED_STEPS`] for a lattice whose populations exceed
/// [`CACHED_BYTES`], two below that.
pub const FUSED_STEPS: usize = 4;

/// Population bytes up to which a lattice counts as cache-resident (a laptop's last-level
/// cache). There the rows come from the caches whatever the order, and fusing four steps
/// measured slower than two (`box_560x160` in f32: about 1000 MLUPS against 1100-1150, and
/// 1060-1135 unfused), while from memory it is the faster (`channel_2048`).
pub const CACHED_BYTES: usize = 16 << 20;

/// The contiguous blocks of rows that [`Fluid::fused_steps_in_place`] tiles for `levels`
/// steps: a few per thread, so that a block with more fluid than the others does not hold
/// the pass up, and at least `max(8, 2 levels)` rows each (fewer blocks where the box has
/// too few rows), so that the boundaries' rows, updated out of order, are few.
fn row_blocks(ny: usize, threads: usize, levels: usize) -> Vec<std::ops::Range<usize>> {
    let count = (4 * threads.max(1)).min(ny / (2 * levels).max(8)).max(1);
    (0..count)
        .map(|b| b * ny / count..(b + 1) * ny / count)
        .collect()
}

/// The most steps [`Fluid::advance`] fuses for populations of `bytes` unless the fluid says
/// otherwise: `RBCFLOW_FUSED_STEPS` where set, else [`FUSED_STEPS`] or two ([`CACHED_BYTES`]).
fn default_fused_depth(bytes: usize) -> usize {
    static SET: std::sync::OnceLock<Option<usize>> = std::sync::OnceLock::new();
    let set = SET.get_or_init(|| {
        std::env::var("RBCFLOW_FUSED_STEPS")
            .ok()
            .and_then(|v| v.parse().ok())
            .filter(|&k| k >= 1)
    });
    set.unwrap_or(if bytes > CACHED_BYTES { FUSED_STEPS } else { 2 })
}

/// One row's in-place kernel call, run on the force that row reads ([`BodyForce::with_row`]).
struct InPlaceRow<'a, T, C, V> {
    simd: Simd,
    row: &'a RowPlan,
    args: &'a inplace::RowArgs<T>,
    coll: &'a C,
    vel: &'a V,
}

impl<T: Storage, C: Collision, V: VelocitySink> RowTask for InPlaceRow<'_, T, C, V> {
    type Out = ();
    #[inline(always)]
    fn run<F: BodyForce>(self, force: &F) {
        inplace::row_simd(self.simd, self.row, self.args, self.coll, force, self.vel)
    }
}

/// One row's two-grid kernel call, run on the force that row reads.
struct TwoGridRow<'a, 'b, T, C, V> {
    simd: Simd,
    row: &'a RowPlan,
    args: &'a RowArgs<'b, T>,
    coll: &'a C,
    vel: &'a V,
}

impl<T: Storage, C: Collision, V: VelocitySink> RowTask for TwoGridRow<'_, '_, T, C, V> {
    type Out = ();
    #[inline(always)]
    fn run<F: BodyForce>(self, force: &F) {
        stream_row_simd(self.simd, self.row, self.args, self.coll, force, self.vel)
    }
}

/// One in-place step's work on a row ([`InPlaceStep::row`]), shared by the row tasks of a
/// pass: the storage, and the interpolated links' places in the layouts before (`now`)
/// and after (`next`) the step.
#[derive(Clone, Copy)]
struct InPlaceStep<'a, T> {
    nx: usize,
    stride: usize,
    simd: Simd,
    odd: bool,
    a: RowWriter<T>,
    kept: RowWriter<T>,
    now: &'a [(usize, usize, Option<usize>)],
    next: &'a [(usize, usize, Option<usize>)],
    delta: &'a [f64],
    /// Per row, the range of its interpolated links.
    links: &'a [std::ops::Range<usize>],
}

/// The row tasks of consecutive in-place steps from the layout `start`: the kinds alternate,
/// and each step finds its links in the layouts before and after it.
struct InPlaceSteps<'a, T> {
    start: Layout,
    at: &'a [Vec<(usize, usize, Option<usize>)>; 3],
    /// Step 0's.
    first: InPlaceStep<'a, T>,
}

impl<'a, T: Copy> InPlaceSteps<'a, T> {
    /// The `m`-th step's task (from 0).
    fn level(&self, m: usize) -> InPlaceStep<'a, T> {
        let from = self.start.after(m);
        InPlaceStep {
            odd: from == Layout::Swapped,
            now: &self.at[layout_slot(Some(from))],
            next: &self.at[layout_slot(Some(from.after(1)))],
            ..self.first
        }
    }
}

impl<T: Storage> InPlaceStep<'_, T> {
    /// Update row j: its interpolated links' incoming populations, the kernel, then the
    /// links' new `f*_q(x)` saved ([`Fluid::step_in_place`]).
    #[inline]
    fn row<C: Collision, F: BodyForce, V: VelocitySink>(
        &self,
        j: usize,
        row: &RowPlan,
        coll: &C,
        force: &F,
        vel: &V,
    ) {
        let mine = self.links.get(j).cloned().unwrap_or(0..0);
        let (p, kept) = (self.a.ptr(), self.kept.ptr());
        for k in mine.clone() {
            let (own_p, _, behind) = self.now[k];
            // SAFETY: these slots are node x's alone in this step (`Fluid::step_in_place`'s
            // doc), x is in row j, and link k is row j's; the indices lie in the Q * stride
            // array.
            unsafe {
                let own_q = kept.add(k).read().to_f64();
                let behind = behind.map(|b| p.add(b).read().to_f64());
                let v =
                    bouzidi::incoming(self.delta[k], p.add(own_p).read().to_f64(), own_q, behind);
                p.add(own_p).write(T::from_f64(v));
            }
        }
        let args = inplace::RowArgs {
            j,
            nx: self.nx,
            stride: self.stride,
            a: self.a,
            odd: self.odd,
        };
        force.with_row(
            j,
            InPlaceRow {
                simd: self.simd,
                row,
                args: &args,
                coll,
                vel,
            },
        );
        for k in mine {
            // SAFETY: node x has stored its new f*_q there in this row's update, and no
            // other node touches that slot for the rest of the step; entry k is row j's.
            unsafe { kept.add(k).write(p.add(self.next[k].1).read()) };
        }
    }
}

impl<T: Storage> Fluid<T> {
    /// A fluid at rest with unit density on every fluid node, streamed in place.
    pub fn at_rest(plan: StreamPlan) -> Self {
        Self::with_streaming(plan, Streaming::InPlace)
    }

    /// A fluid at rest, streamed as asked.
    pub fn with_streaming(plan: StreamPlan, streaming: Streaming) -> Self {
        let n = plan.nx * plan.ny;
        let stride = padded_stride(n, std::mem::size_of::<T>());
        let two = streaming == Streaming::TwoGrid;
        Fluid {
            plan,
            n,
            stride,
            src: populations_buffer(Q * stride),
            dst: if two {
                populations_buffer(Q * stride)
            } else {
                Vec::new()
            },
            layout: (!two).then_some(Layout::Swapped),
            simd: Simd::active(),
            links: WallLinks::default(),
            fused_steps: None,
        }
    }

    /// Fuse at most `k` steps in [`Fluid::advance`] (1: none), or, with `None`, the default
    /// (`RBCFLOW_FUSED_STEPS`, else by the lattice's size). The results are the same either
    /// way; this is for timing.
    pub fn set_fused_steps(&mut self, k: Option<usize>) {
        self.fused_steps = k.map(|k| k.max(1));
    }

    /// Switch the streaming scheme, keeping the state.
    pub fn set_streaming(&mut self, streaming: Streaming) {
        if streaming == self.streaming() {
            return;
        }
        let pops = self.canonical();
        match streaming {
            Streaming::TwoGrid => {
                self.dst = populations_buffer(Q * self.stride);
                self.layout = None;
            }
            Streaming::InPlace => {
                self.dst = Vec::new();
                self.layout = Some(Layout::Swapped);
            }
        }
        // Slots the new layout leaves unwritten (the padding, solid nodes) must be zero.
        self.src.fill(T::default());
        self.put_canonical(&pops);
    }

    /// Run the lattice kernels compiled for `simd`, or the best level below it that the CPU
    /// has. Every level computes the same bits; this is for tests and timing. The IB kernels
    /// keep [`Simd::active`] (their `*_simd` forms take a level, for tests).
    pub fn set_simd(&mut self, simd: Simd) {
        self.simd = simd.min(Simd::detected());
    }

    pub fn streaming(&self) -> Streaming {
        if self.layout.is_some() {
            Streaming::InPlace
        } else {
            Streaming::TwoGrid
        }
    }

    /// The last collision's population `g*_q` at node `(i, j)`, whose wall-link mask is
    /// `walls`, wherever the streaming scheme keeps it.
    #[inline(always)]
    fn post(&self, q: usize, i: usize, j: usize, walls: u16) -> T {
        self.src[self.post_index(q, i, j, walls)]
    }

    /// Where [`Fluid::post`] finds `g*_q` at node `(i, j)` in `src`.
    #[inline(always)]
    fn post_index(&self, q: usize, i: usize, j: usize, walls: u16) -> usize {
        self.post_index_in(self.layout, q, i, j, walls)
    }

    /// [`Fluid::post_index`] for the storage layout `layout`.
    #[inline(always)]
    fn post_index_in(
        &self,
        layout: Option<Layout>,
        q: usize,
        i: usize,
        j: usize,
        walls: u16,
    ) -> usize {
        let (nx, n) = (self.plan.nx, self.stride);
        let idx = j * nx + i;
        match layout {
            None => q * n + idx,
            Some(Layout::Swapped) => OPP[q] * n + idx,
            Some(Layout::Pushed) => {
                if walls & (1 << OPP[q]) != 0 {
                    OPP[q] * n + idx
                } else {
                    let si = wrap_index(i as i64 + CX[q] as i64, nx);
                    let sj = (j as isize + CY[q] as isize) as usize;
                    q * n + sj * nx + si
                }
            }
        }
    }

    /// Interpolated walls, before a two-grid step (the in-place step does the same row by
    /// row, [`Fluid::step_in_place`]): for each link ([`WallLinks`]) the population that
    /// must arrive along q ([`bouzidi::incoming`], from the last collision's `f*_p(x)`,
    /// `f*_q(x)` and `f*_p(x - c_p)`) is written where `f*_p(x)` is kept, which is where
    /// either kernel loads its half-way value. Node x alone reads that slot in the step
    /// (`x + c_p` is solid), and the step overwrites it. All values are computed before any
    /// is written, so links that read each other's slots (a gap one node wide) see the last
    /// collision's values.
    fn interpolate_walls(&mut self) {
        let links = &mut self.links;
        if links.delta.is_empty() {
            return;
        }
        let at = &links.at[layout_slot(self.layout)];
        let src = &mut self.src;
        // In parallel (each value is a function of the last collision's state alone, so the
        // thread count changes nothing), which also keeps the pool's threads awake for the
        // step that follows; a serial pass let them fall asleep.
        let read: &[T] = src;
        let min_len = 256;
        at.par_iter()
            .zip(&links.delta)
            .with_min_len(min_len)
            .map(|(&(own_p, own_q, behind), &d)| {
                let behind = behind.map(|b| read[b].to_f64());
                bouzidi::incoming(d, read[own_p].to_f64(), read[own_q].to_f64(), behind)
            })
            .collect_into_vec(&mut links.values);
        for (&(own_p, _, _), &v) in at.iter().zip(&links.values) {
            src[own_p] = T::from_f64(v);
        }
    }

    /// Visit every fluid node of row `j` as `(i, walls)`: bulk runs, then edge nodes.
    fn visit_row(&self, j: usize, mut f: impl FnMut(usize, u16)) {
        let row = &self.plan.rows[j];
        for run in &row.bulk {
            (run.start as usize..run.end as usize).for_each(|i| f(i, 0));
        }
        for e in &row.edge {
            f(e.i as usize, e.walls);
        }
    }

    /// The last collision's populations, `q * n + idx`, zero on solid nodes.
    fn canonical(&self) -> Vec<T> {
        let n = self.n;
        let mut out = vec![T::default(); Q * n];
        for j in 0..self.plan.ny {
            self.visit_row(j, |i, walls| {
                let idx = j * self.plan.nx + i;
                for q in 0..Q {
                    out[q * n + idx] = self.post(q, i, j, walls);
                }
            });
        }
        out
    }

    /// Lay `pops` (`q * n + idx`, the last collision's) into the storage.
    fn put_canonical(&mut self, pops: &[T]) {
        let (n, stride) = (self.n, self.stride);
        // Two-grid storage keeps g*_q in slot q; in-place (swapped) storage in slot q'.
        let in_place = self.layout.is_some();
        for q in 0..Q {
            let slot = if in_place { OPP[q] } else { q };
            self.src[slot * stride..slot * stride + n].copy_from_slice(&pops[q * n..(q + 1) * n]);
        }
        if in_place {
            self.layout = Some(Layout::Swapped);
        }
        self.links.kept_fresh = false;
    }

    /// Set one node's state to the equilibrium of `(1 + drho, ux, uy)` under force `(fx, fy)`,
    /// so that [`Fluid::moments`] returns exactly these values there.
    pub fn set_node(&mut self, idx: usize, drho: f64, ux: f64, uy: f64, fx: f64, fy: f64) {
        if self.layout == Some(Layout::Pushed) {
            let pops = self.canonical();
            self.put_canonical(&pops);
        }
        // Two-grid storage keeps g*_q in slot q; in-place (swapped) storage in slot q'.
        let slot = |q: usize| if self.layout.is_some() { OPP[q] } else { q };
        let rho = 1.0 + drho;
        let eq = super::equilibrium::shifted(drho, ux - 0.5 * fx / rho, uy - 0.5 * fy / rho);
        // Post-collision momentum is rho u + F/2; the shift above put it at rho u - F/2.
        for q in 0..Q {
            let cf = CX[q] as f64 * fx + CY[q] as f64 * fy;
            self.src[slot(q) * self.stride + idx] = T::from_f64(eq[q] + 3.0 * W[q] * cf);
        }
        self.links.kept_fresh = false;
    }

    /// Use interpolated (Bouzidi) bounce-back with these wall fractions, one array per edge
    /// node of the plan, row by row ([`super::bouzidi::link_fractions`]), with either
    /// streaming scheme. Links with fraction 1/2 stay half-way.
    pub fn set_link_fractions(&mut self, fractions: Vec<Vec<[f64; Q]>>) {
        assert_eq!(fractions.len(), self.plan.rows.len(), "one list per row");
        let nx = self.plan.nx;
        let mut links = WallLinks::default();
        for (j, (f, r)) in fractions.iter().zip(&self.plan.rows).enumerate() {
            assert_eq!(f.len(), r.edge.len(), "one entry per edge node");
            let first = links.delta.len();
            for (e, d) in r.edge.iter().zip(f) {
                let (i, walls) = (e.i as usize, e.walls);
                for q in (1..Q).filter(|&q| walls & (1 << q) != 0 && d[q] != 0.5) {
                    let p = OPP[q];
                    links.delta.push(d[q]);
                    let layouts = [None, Some(Layout::Swapped), Some(Layout::Pushed)];
                    for (at, layout) in links.at.iter_mut().zip(layouts) {
                        // x - c_p, fluid where bit p is clear; its own bit q is clear, as x
                        // is fluid.
                        let behind = (walls & (1 << p) == 0).then(|| {
                            let bi = wrap_index(i as i64 - CX[p] as i64, nx);
                            let bj = (j as isize - CY[p] as isize) as usize;
                            self.post_index_in(layout, p, bi, bj, 0)
                        });
                        at.push((
                            self.post_index_in(layout, p, i, j, walls),
                            self.post_index_in(layout, q, i, j, walls),
                            behind,
                        ));
                    }
                }
            }
            links.rows.push(first..links.delta.len());
        }
        links.kept = vec![T::default(); links.delta.len()];
        self.links = links;
    }

    pub fn plan(&self) -> &StreamPlan {
        &self.plan
    }

    /// The last collision's (weight-shifted) populations, `q * n + idx`, zero on solid
    /// nodes: the same numbers whichever streaming scheme runs.
    pub fn populations(&self) -> Vec<T> {
        match self.layout {
            None => (0..Q)
                .flat_map(|q| &self.src[q * self.stride..q * self.stride + self.n])
                .copied()
                .collect(),
            Some(_) => self.canonical(),
        }
    }

    /// Replace the stored populations (from a checkpoint; same layout as
    /// [`Fluid::populations`]).
    pub fn restore(&mut self, populations: &[T]) -> Result<(), String> {
        if populations.len() != Q * self.n {
            return Err(format!(
                "the checkpoint has {} populations, this lattice {}",
                populations.len(),
                Q * self.n
            ));
        }
        self.put_canonical(populations);
        Ok(())
    }

    /// Bytes held by the population arrays.
    pub fn bytes(&self) -> usize {
        (self.src.len() + self.dst.len()) * std::mem::size_of::<T>()
    }

    /// Advance one time step.
    pub fn step<C: Collision, F: BodyForce>(&mut self, coll: &C, force: &F) {
        self.step_with(coll, force, &NoVelocity);
    }

    /// Advance one time step and hand each fluid node's force-corrected velocity (the one
    /// its collision used) to `vel`.
    pub fn step_with<C: Collision, F: BodyForce, V: VelocitySink>(
        &mut self,
        coll: &C,
        force: &F,
        vel: &V,
    ) {
        if self.layout.is_some() {
            self.step_in_place(coll, force, vel);
            return;
        }
        self.interpolate_walls();
        self.links.kept_fresh = false;
        let (nx, stride, simd) = (self.plan.nx, self.stride, self.simd);
        let src: &[T] = &self.src;
        let out = RowWriter(self.dst.as_mut_ptr());
        for_each_row(&self.plan, |j, row| {
            let args = RowArgs {
                j,
                nx,
                stride,
                src,
                out,
            };
            let task = TwoGridRow {
                simd,
                row,
                args: &args,
                coll,
                vel,
            };
            force.with_row(j, task);
        });
        std::mem::swap(&mut self.src, &mut self.dst);
    }

    /// One AA-pattern step ([`super::inplace`]): odd (gather and scatter) or even (local).
    ///
    /// With interpolated walls, each row's task first does [`Fluid::interpolate_walls`]'s work
    /// for its own links, in the same parallel pass (a separate pass would cost a second
    /// wake-up of the thread pool every step). That is safe row by row because of where
    /// the inputs live: `f*_p(x)` (the half-way slot written) and `f*_p(x - c_p)` are slots
    /// that only node x touches in either kind of step, but `f*_q(x)` sits in a slot of node
    /// `x + c_q`, which another row's task may already have overwritten. So each row's task
    /// also saves its links' new `f*_q(x)` after updating the row, and the next step reads the
    /// saved copy (`WallLinks::kept`, rebuilt from the storage when stale).
    fn step_in_place<C: Collision, F: BodyForce, V: VelocitySink>(
        &mut self,
        coll: &C,
        force: &F,
        vel: &V,
    ) {
        let start = self.prepare_in_place();
        let (plan, steps) = self.in_place_steps(start);
        let step = steps.level(0);
        for_each_row(plan, |j, row| step.row(j, row, coll, force, vel));
        self.links.kept_fresh = !self.links.delta.is_empty();
        self.layout = Some(start.after(1));
    }

    /// The layout an in-place step starts from, with the interpolated links' saved
    /// `f*_q(x)` (`WallLinks::kept`) rebuilt from the storage where stale.
    fn prepare_in_place(&mut self) -> Layout {
        let layout = self.layout.expect("in-place storage");
        if !self.links.delta.is_empty() && !self.links.kept_fresh {
            let at = &self.links.at[layout_slot(Some(layout))];
            for (k, &(_, own_q, _)) in self.links.kept.iter_mut().zip(at) {
                *k = self.src[own_q];
            }
        }
        layout
    }

    /// The plan, and the row tasks of in-place steps from the layout `start`
    /// ([`InPlaceSteps::level`]).
    fn in_place_steps(&mut self, start: Layout) -> (&StreamPlan, InPlaceSteps<'_, T>) {
        let a = RowWriter(self.src.as_mut_ptr());
        let kept = RowWriter(self.links.kept.as_mut_ptr());
        let WallLinks {
            delta, at, rows, ..
        } = &self.links;
        let steps = InPlaceSteps {
            start,
            at,
            first: InPlaceStep {
                nx: self.plan.nx,
                stride: self.stride,
                simd: self.simd,
                odd: start == Layout::Swapped,
                a,
                kept,
                now: &at[layout_slot(Some(start))],
                next: &at[layout_slot(Some(start.after(1)))],
                delta,
                links: rows,
            },
        };
        (&self.plan, steps)
    }

    /// How many steps [`Fluid::advance`] fuses at most in the current thread pool:
    /// [`Fluid::set_fused_steps`]'s, else `RBCFLOW_FUSED_STEPS`, else by the lattice's size;
    /// 1 (none) on two grids, and where the lattice has too few rows to give every thread a
    /// block (`row_blocks`), as single steps keep them all busy.
    pub fn fused_depth(&self) -> usize {
        self.fused_plan().0
    }

    /// [`Fluid::fused_depth`] and, where it is more than 1, the row blocks its groups tile.
    fn fused_plan(&self) -> (usize, Vec<std::ops::Range<usize>>) {
        if self.layout.is_none() {
            return (1, Vec::new());
        }
        let most = self
            .fused_steps
            .unwrap_or_else(|| default_fused_depth(self.bytes()));
        let threads = rayon::current_num_threads();
        let blocks = if most > 1 {
            row_blocks(self.plan.ny, threads, most)
        } else {
            Vec::new()
        };
        if blocks.len() < threads {
            return (1, Vec::new());
        }
        (most, blocks)
    }

    /// Advance `n` time steps under a force that does not change between them, handing no
    /// velocities out (the cell-free step). In place, groups of up to
    /// [`Fluid::fused_depth`] steps run fused (temporal blocking,
    /// `Fluid::fused_steps_in_place`), the last group taking what is left; the populations
    /// are the same to the last bit as `n` calls of [`Fluid::step`].
    pub fn advance<C: Collision, F: BodyForce>(&mut self, coll: &C, force: &F, n: u64) {
        let (most, blocks) = self.fused_plan();
        let mut left = n;
        while left > 0 {
            let k = left.min(most as u64);
            if k > 1 {
                self.fused_steps_in_place(coll, force, k as usize, &blocks);
            } else {
                self.step(coll, force);
            }
            left -= k;
        }
    }

    /// `levels` AA-pattern steps in one sweep over the rows (temporal blocking): step m + 1
    /// of row j runs as soon as step m has updated rows j - 1, j and j + 1, while they are
    /// still in the cache, so each row comes in from memory once per `levels` steps.
    ///
    /// That order is enough: in either kind of step node x touches only slots of its own row
    /// and the rows next to it (the odd step's slot q at `x + c_q`), and only its own slots,
    /// and the nodes that own a slot of row j's in the step before or after lie in rows
    /// j - 1 ..= j + 1. So step m + 1 of row j must follow step m of rows j - 1 ..= j + 1, and
    /// nothing else is ordered. Interpolated walls keep their per-row work: each row's task
    /// does it for its own links before and after its update ([`Fluid::step_in_place`]),
    /// and their inputs (the half-way slot, `f*_p(x - c_p)` and the saved `f*_q(x)`) are the
    /// step's own by then. Rows never wrap in y.
    ///
    /// In parallel, the rows are cut into contiguous blocks of at least `2 (levels - 1)` rows
    /// and the steps tiled in two passes. The first pass sweeps each block from its bottom
    /// row up, running step m on the rows at least m rows inside the block (a trapezoid
    /// shrinking by one row at each end per step); the second fills, at each boundary
    /// between blocks, the inverted trapezoid left over (step m on the m rows either side),
    /// step by step. The box's own bottom and top are boundaries with nothing beyond.
    /// Every node computes what a single step computes, so neither the blocks nor the thread
    /// count change a bit.
    fn fused_steps_in_place<C: Collision, F: BodyForce>(
        &mut self,
        coll: &C,
        force: &F,
        levels: usize,
        blocks: &[std::ops::Range<usize>],
    ) {
        let ny = self.plan.ny;
        // The tiling's premise, checked once per group: contiguous blocks from row 0 to the
        // top, each long enough that the inverted trapezoids of its two ends do not meet.
        assert!(
            blocks.first().is_some_and(|b| b.start == 0)
                && blocks.last().is_some_and(|b| b.end == ny)
                && blocks.windows(2).all(|w| w[0].end == w[1].start)
                && blocks.iter().all(|b| b.len() >= 2 * (levels - 1)),
            "row blocks {blocks:?} do not tile {ny} rows for {levels} fused steps"
        );
        let start = self.prepare_in_place();
        let (plan, steps) = self.in_place_steps(start);
        let steps: Vec<InPlaceStep<'_, T>> = (0..levels).map(|m| steps.level(m)).collect();
        let rows = &plan.rows;
        let vel = &NoVelocity;
        let update = |m: usize, j: usize| steps[m].row(j, &rows[j], coll, force, vel);
        // Step m of a block's first pass covers its rows a + m ..= b - 1 - m, except at the
        // box's bottom and top, where no inverted trapezoid is filled in.
        let inner = |b: &std::ops::Range<usize>, m: usize| {
            let lo = if b.start == 0 { 0 } else { b.start + m };
            let hi = if b.end == ny { ny } else { b.end - m };
            lo..hi
        };
        blocks.par_iter().with_max_len(1).for_each(|b| {
            // Row sweep t: step m updates row t - m, one row behind step m - 1.
            for t in b.start..b.end + levels {
                for m in (0..levels).filter(|&m| t >= m) {
                    if inner(b, m).contains(&(t - m)) {
                        update(m, t - m);
                    }
                }
            }
        });
        // The boundary at each block's start (none at the box's bottom): step m on rows
        // start - m .. start + m.
        blocks[1..].par_iter().with_max_len(1).for_each(|b| {
            for m in 1..levels {
                for j in b.start - m..b.start + m {
                    update(m, j);
                }
            }
        });
        self.links.kept_fresh = !self.links.delta.is_empty();
        self.layout = Some(start.after(levels));
    }

    /// Density deviation and force-corrected velocity of the current state.
    ///
    /// The stored post-collision momentum is `rho u + F/2` (BGK and TRT alike), so
    /// `u = (sum_q c_q g*_q - F/2) / rho`.
    pub fn moments<F: BodyForce>(&self, force: &F, out: &mut Moments) {
        let nx = self.plan.nx;
        out.drho
            .par_chunks_mut(nx)
            .zip(out.ux.par_chunks_mut(nx))
            .zip(out.uy.par_chunks_mut(nx))
            .enumerate()
            .for_each(|(j, ((dr, ux), uy))| {
                dr.fill(0.0);
                ux.fill(0.0);
                uy.fill(0.0);
                let task = MomentsRow {
                    fluid: self,
                    j,
                    out: (dr, ux, uy),
                };
                force.with_row(j, task);
            });
    }

    /// Total mass, `sum over fluid nodes of rho`, summed row by row in a fixed order.
    pub fn total_mass(&self) -> f64 {
        let per_row: Vec<f64> = (0..self.plan.ny)
            .into_par_iter()
            .map(|j| {
                let mut sum = 0.0;
                self.visit_row(j, |i, walls| {
                    sum += 1.0
                        + (0..Q)
                            .map(|q| self.post(q, i, j, walls).to_f64())
                            .sum::<f64>();
                });
                sum
            })
            .collect();
        per_row.iter().sum()
    }
}

/// One row of [`Fluid::moments`], run on the force that row reads.
struct MomentsRow<'a, T: Storage> {
    fluid: &'a Fluid<T>,
    j: usize,
    /// The row's density deviation and velocity.
    out: (&'a mut [f64], &'a mut [f64], &'a mut [f64]),
}

impl<T: Storage> RowTask for MomentsRow<'_, T> {
    type Out = ();
    fn run<F: BodyForce>(self, force: &F) {
        let MomentsRow { fluid, j, out } = self;
        let (dr, ux, uy) = out;
        let nx = fluid.plan.nx;
        fluid.visit_row(j, |i, walls| {
            let idx = j * nx + i;
            let (mut d, mut jx, mut jy) = (0.0, 0.0, 0.0);
            for q in 0..Q {
                let gq = fluid.post(q, i, j, walls).to_f64();
                d += gq;
                jx += CX[q] as f64 * gq;
                jy += CY[q] as f64 * gq;
            }
            let (fx, fy) = force.at(idx);
            let rho = 1.0 + d;
            dr[i] = d;
            ux[i] = (jx - 0.5 * fx) / rho;
            uy[i] = (jy - 0.5 * fy) / rho;
        });
    }
}

#[cfg(test)]
mod tests {
    use super::padded_stride;
    use super::{Fluid, StreamPlan, Streaming, UniformForce};
    use crate::lattice::{Storage, Trt};

    /// A 12 x 10 channel (walls at rows 0 and 9) with a slit one node wide: node (5, 4) has
    /// walls both above and below, so each of its two vertical links reads the slot the other
    /// writes (fractions 0.7 and 0.85, where the rule reads it). With `bouzidi`, every walled link gets a fraction other than 1/2, those of the
    /// seam nodes (whose `x - c_p` wraps in x) too. The state is perturbed at random.
    fn slit<T: Storage>(streaming: Streaming, bouzidi: bool) -> (Fluid<T>, Vec<Vec<[f64; 9]>>) {
        let (nx, ny) = (12, 10);
        let solid: Vec<bool> = (0..nx * ny)
            .map(|k| {
                let (i, j) = (k % nx, k / nx);
                j == 0 || j == ny - 1 || (i == 5 && (j == 3 || j == 5))
            })
            .collect();
        let plan = StreamPlan::new(&solid, nx, ny);
        let mut seed = 0.1234f64;
        let mut next = || {
            seed = (seed * 9301.0 + 0.49297).fract();
            seed
        };
        let mut fractions = random_fractions(&plan, &mut next);
        // In the slit both links use f*_q(x), the other link's half-way slot (delta > 1/2).
        let k = plan.rows[4].edge.iter().position(|e| e.i == 5).unwrap();
        (fractions[4][k][2], fractions[4][k][4]) = (0.7, 0.85);
        // Pull directions 2 (N) and 4 (S) both come from walls at the slit.
        assert!(
            plan.rows[4]
                .edge
                .iter()
                .any(|e| e.i == 5 && e.walls & 0b10100 == 0b10100)
        );
        let f = random_fluid(
            plan,
            &solid,
            streaming,
            bouzidi.then(|| fractions.clone()),
            next,
        );
        (f, fractions)
    }

    /// A fraction in (0.05, 0.95) for every walled link of `plan`, 1/2 elsewhere.
    fn random_fractions(plan: &StreamPlan, mut next: impl FnMut() -> f64) -> Vec<Vec<[f64; 9]>> {
        plan.rows
            .iter()
            .map(|r| {
                r.edge
                    .iter()
                    .map(|e| {
                        std::array::from_fn(|q| {
                            if q > 0 && e.walls & (1 << q) != 0 {
                                0.05 + 0.9 * next()
                            } else {
                                0.5
                            }
                        })
                    })
                    .collect()
            })
            .collect()
    }

    /// A fluid on `plan` (`solid` its mask) with a random state, and Bouzidi walls where
    /// `fractions` are given.
    fn random_fluid<T: Storage>(
        plan: StreamPlan,
        solid: &[bool],
        streaming: Streaming,
        fractions: Option<Vec<Vec<[f64; 9]>>>,
        mut next: impl FnMut() -> f64,
    ) -> Fluid<T> {
        let mut f = Fluid::<T>::with_streaming(plan, streaming);
        if let Some(fractions) = fractions {
            f.set_link_fractions(fractions);
        }
        for k in (0..solid.len()).filter(|&k| !solid[k]) {
            let (a, b, c) = (next(), next(), next());
            f.set_node(
                k,
                1e-3 * (a - 0.5),
                1e-2 * (b - 0.5),
                1e-2 * (c - 0.5),
                1e-5,
                0.0,
            );
        }
        f
    }

    /// The bits of the last collision's populations.
    fn bits<T: Storage>(f: &Fluid<T>) -> Vec<u64> {
        f.populations()
            .iter()
            .map(|x| x.to_f64().to_bits())
            .collect()
    }

    fn advance<T: Storage>(f: &mut Fluid<T>, steps: usize) {
        for _ in 0..steps {
            f.step(
                &Trt::new(0.8, 3.0 / 16.0),
                &UniformForce { fx: 1e-5, fy: 0.0 },
            );
        }
    }

    /// In place and on two grids, Bouzidi walls give the same populations to the last bit
    /// after odd and even step counts, in both precisions, on the seam and in the slit, and
    /// they differ from half-way walls.
    #[test]
    fn bouzidi_on_the_seam_and_in_a_one_node_slit_is_the_same_in_place_and_on_two_grids() {
        fn run<T: Storage>(streaming: Streaming, bouzidi: bool, steps: usize) -> Vec<u64> {
            let (mut f, _) = slit::<T>(streaming, bouzidi);
            advance(&mut f, steps);
            bits(&f)
        }
        for steps in [1, 2, 5, 12] {
            let a = run::<f64>(Streaming::InPlace, true, steps);
            assert_eq!(
                a,
                run::<f64>(Streaming::TwoGrid, true, steps),
                "f64, {steps} steps"
            );
            assert_ne!(a, run::<f64>(Streaming::InPlace, false, steps));
            let a = run::<f32>(Streaming::InPlace, true, steps);
            assert_eq!(
                a,
                run::<f32>(Streaming::TwoGrid, true, steps),
                "f32, {steps} steps"
            );
        }
    }

    /// The pass before a step, checked on its own against the rule applied to the canonical
    /// populations (`q * n + idx`, neighbours found with `rem_euclid`, not the layouts'
    /// index tables): on two grids and in both in-place layouts, each interpolated link's
    /// half-way slot holds `incoming(delta, f*_p(x), f*_q(x), f*_p(x - c_p))` afterwards.
    #[test]
    fn the_wall_pass_writes_the_rule_applied_to_the_last_collision() {
        use super::{CX, CY, OPP, Q, bouzidi};
        for (streaming, steps) in [
            (Streaming::TwoGrid, 3),
            (Streaming::InPlace, 2),
            (Streaming::InPlace, 3),
        ] {
            let (mut f, fractions) = slit::<f64>(streaming, true);
            advance(&mut f, steps);
            let (nx, n) = (f.plan.nx, f.n);
            let pops = f.populations();
            f.interpolate_walls();
            let mut checked = 0;
            for (j, (row, fr)) in f.plan.rows.iter().zip(&fractions).enumerate() {
                for (e, d) in row.edge.iter().zip(fr) {
                    let (i, x) = (e.i as usize, j * nx + e.i as usize);
                    for q in (1..Q).filter(|&q| e.walls & (1 << q) != 0) {
                        let p = OPP[q];
                        let behind = (e.walls & (1 << p) == 0).then(|| {
                            let bi = (i as i64 - CX[p] as i64).rem_euclid(nx as i64) as usize;
                            let bj = (j as i64 - CY[p] as i64) as usize;
                            pops[p * n + bj * nx + bi]
                        });
                        let want =
                            bouzidi::incoming(d[q], pops[p * n + x], pops[q * n + x], behind);
                        let got = f.src[f.post_index(p, i, j, e.walls)];
                        assert_eq!(
                            want.to_bits(),
                            got.to_bits(),
                            "{streaming:?} {steps}: ({i}, {j}) q {q}"
                        );
                        checked += 1;
                    }
                }
            }
            assert!(checked > 40, "{checked}");
        }
    }

    #[test]
    fn the_nine_arrays_start_at_different_places_in_a_page() {
        for bytes in [4, 8] {
            for n in [1, 511, 512, 560 * 160, 2048 * 2048, 12345] {
                let stride = padded_stride(n, bytes);
                assert!(stride >= n);
                let mut starts: Vec<usize> = (0..9).map(|q| q * stride * bytes % 4096).collect();
                starts.sort();
                // At least a cache line apart, so no two map to the same L1 set.
                for w in starts.windows(2) {
                    assert!(w[1] - w[0] >= 64, "n {n}, {bytes} B: {starts:?}");
                }
            }
        }
    }

    /// Fused in-place steps leave the populations of single steps to the last bit: two to
    /// eight steps at a time, from either layout, for step counts that leave a remainder,
    /// with Bouzidi and half-way walls (pillars, one on the seam, and a slit one node wide),
    /// in f64 and f32, in pools of one, two, three and eight threads, and in blocks of the
    /// fewest rows allowed and more.
    #[test]
    fn fused_steps_equal_single_steps_bit_for_bit() {
        use super::row_blocks;
        let (nx, ny) = (24, 64);
        let solid: Vec<bool> = (0..nx * ny)
            .map(|k| {
                let (i, j) = ((k % nx) as f64, (k / nx) as f64);
                let near = |x: f64, y: f64, r: f64| {
                    let dx = (i - x).abs().min(nx as f64 - (i - x).abs());
                    dx * dx + (j - y) * (j - y) <= r * r
                };
                j == 0.0
                    || j == (ny - 1) as f64
                    || near(6.0, 10.0, 3.0)
                    || near(17.3, 22.6, 4.2)
                    || near(0.5, 31.0, 2.5)
                    || near(11.0, 47.5, 3.5)
                    || (i == 12.0 && (j == 4.0 || j == 6.0))
            })
            .collect();
        type Blocks = [std::ops::Range<usize>];
        let run = |precision32: bool,
                   bouzidi: bool,
                   (before, steps): (usize, usize),
                   fused: Option<(usize, &Blocks)>|
         -> Vec<u64> {
            fn go<T: Storage>(
                solid: &[bool],
                (nx, ny): (usize, usize),
                bouzidi: bool,
                (before, steps): (usize, usize),
                fused: Option<(usize, &Blocks)>,
            ) -> Vec<u64> {
                let plan = StreamPlan::new(solid, nx, ny);
                let mut seed = 0.4321f64;
                let mut next = move || {
                    seed = (seed * 9301.0 + 0.49297).fract();
                    seed
                };
                let fractions = random_fractions(&plan, &mut next);
                let mut f = random_fluid::<T>(
                    plan,
                    solid,
                    Streaming::InPlace,
                    bouzidi.then_some(fractions),
                    next,
                );
                let coll = Trt::new(0.8, 3.0 / 16.0);
                let force = UniformForce { fx: 1e-5, fy: 0.0 };
                advance(&mut f, before);
                match fused {
                    None => advance(&mut f, steps),
                    Some((levels, blocks)) => {
                        for _ in 0..steps / levels {
                            f.fused_steps_in_place(&coll, &force, levels, blocks);
                        }
                        advance(&mut f, steps % levels);
                    }
                }
                bits(&f)
            }
            if precision32 {
                go::<f32>(&solid, (nx, ny), bouzidi, (before, steps), fused)
            } else {
                go::<f64>(&solid, (nx, ny), bouzidi, (before, steps), fused)
            }
        };
        let mut compared = 0;
        let pools = [1, 2, 3, 8];
        for levels in 2..=8 {
            // Blocks of the fewest rows the tiling allows, and longer ones.
            let least = 2 * (levels - 1);
            let mut tight = Vec::new();
            for (k, len) in [least, least + 1, least, least.max(9)]
                .into_iter()
                .cycle()
                .enumerate()
            {
                let at = tight.last().map_or(0, |b: &std::ops::Range<usize>| b.end);
                if at + len + least > ny || k > 8 {
                    tight.push(at..ny);
                    break;
                }
                tight.push(at..at + len);
            }
            assert!(tight.len() >= 4 && tight.iter().all(|b| b.len() >= least));
            for bouzidi in [true, false] {
                for start in [
                    (0, levels),
                    (1, levels),
                    (0, 2 * levels + 1),
                    (1, 3 * levels - 1),
                ] {
                    let what = format!("{levels} levels, Bouzidi {bouzidi}, {start:?}");
                    for f32 in [false, true] {
                        let want = run(f32, bouzidi, start, None);
                        let got = run(f32, bouzidi, start, Some((levels, &tight)));
                        assert!(want == got, "{what}, f32 {f32}, blocks {tight:?}");
                        for threads in pools {
                            let pool = rayon::ThreadPoolBuilder::new()
                                .num_threads(threads)
                                .build()
                                .unwrap();
                            let got = pool.install(|| {
                                let blocks = row_blocks(ny, threads, levels);
                                assert!(blocks.len() > 1);
                                run(f32, bouzidi, start, Some((levels, &blocks)))
                            });
                            assert!(want == got, "{what}, f32 {f32}, {threads} threads");
                            compared += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(compared, 7 * 2 * 4 * 2 * pools.len());
    }

    /// [`Fluid::advance`] leaves the bits of single steps for every count up to two fused
    /// groups and a remainder: on the slit (one block, one thread), and on a channel with a
    /// pillar large enough for the default of four fused steps, with Bouzidi walls, in f64
    /// and f32, in pools of two and three threads. Without `RBCFLOW_FUSED_STEPS`, the depth
    /// is two on the slit and `FUSED_STEPS` on the channel.
    #[test]
    fn advance_equals_single_steps() {
        use super::{CACHED_BYTES, FUSED_STEPS};
        let coll = Trt::new(0.8, 3.0 / 16.0);
        let force = UniformForce { fx: 1e-5, fy: 0.0 };
        let (nx, ny) = (512, 480);
        let solid: Vec<bool> = (0..nx * ny)
            .map(|k| {
                let (i, j) = ((k % nx) as f64, (k / nx) as f64);
                j == 0.0 || j == (ny - 1) as f64 || (i - 200.0).hypot(j - 170.0) < 40.0
            })
            .collect();
        fn large<T: Storage>(solid: &[bool], (nx, ny): (usize, usize)) -> Fluid<T> {
            let mut seed = 0.77f64;
            let mut next = move || {
                seed = (seed * 9301.0 + 0.49297).fract();
                seed
            };
            let plan = StreamPlan::new(solid, nx, ny);
            let fractions = random_fractions(&plan, &mut next);
            random_fluid::<T>(plan, solid, Streaming::InPlace, Some(fractions), next)
        }
        fn same<T: Storage>(mut one: Fluid<T>, mut all: Fluid<T>, n: usize, depth: usize) {
            let coll = Trt::new(0.8, 3.0 / 16.0);
            let force = UniformForce { fx: 1e-5, fy: 0.0 };
            all.set_fused_steps(Some(depth));
            advance(&mut one, n);
            all.advance(&coll, &force, n as u64);
            assert!(bits(&one) == bits(&all), "{n} steps, depth {depth}");
        }
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        if std::env::var_os("RBCFLOW_FUSED_STEPS").is_none() {
            let slit = slit::<f64>(Streaming::InPlace, true).0;
            assert!(slit.bytes() <= CACHED_BYTES);
            assert_eq!(one_thread.install(|| slit.fused_depth()), 2);
            let big = large::<f64>(&solid, (nx, ny));
            assert!(big.bytes() > CACHED_BYTES && big.fused_depth() == FUSED_STEPS);
        }
        for n in 0..=(2 * FUSED_STEPS + 1) {
            one_thread.install(|| {
                let (a, b) = (
                    slit::<f64>(Streaming::InPlace, true),
                    slit(Streaming::InPlace, true),
                );
                same::<f64>(a.0, b.0, n, 2);
            });
        }
        for threads in [2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                for n in [2, 3, FUSED_STEPS, FUSED_STEPS + 2, 2 * FUSED_STEPS + 1] {
                    same::<f64>(
                        large(&solid, (nx, ny)),
                        large(&solid, (nx, ny)),
                        n,
                        FUSED_STEPS,
                    );
                }
                let n = FUSED_STEPS + 3;
                same::<f32>(
                    large(&solid, (nx, ny)),
                    large(&solid, (nx, ny)),
                    n,
                    FUSED_STEPS,
                );
            });
        }
        // Too few rows for every thread's block: single steps, the same bits.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| {
            assert_eq!(slit::<f64>(Streaming::InPlace, true).0.fused_depth(), 1);
            let (mut one, mut all) = (
                slit::<f64>(Streaming::InPlace, true).0,
                slit::<f64>(Streaming::InPlace, true).0,
            );
            advance(&mut one, 5);
            all.advance(&coll, &force, 5);
            assert!(one.populations() == all.populations());
        });
    }
}
