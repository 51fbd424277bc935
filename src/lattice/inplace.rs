//! In-place streaming: Bailey's AA pattern on one population array.
//!
//! A two-grid kernel reads one array and writes another, and every written cache line is
//! first read into the cache (write-allocate): three transfers of nine populations per node.
//! The AA pattern keeps one array and alternates two kinds of step, so each node moves its nine
//! populations in and out once: two transfers.
//!
//! With `A[q][x]` the slot of direction q at node x, `q'` the opposite of q, and `f*` the
//! post-collision populations:
//! - **even step** (the storage is *streamed*: `A[q][x]` holds what arrives at x along q):
//!   node x reads `A[q][x]`, collides, and writes `f*_q` to `A[q'][x]`. Purely local.
//! - **odd step** (the storage is *swapped*: `A[q'][x]` holds `f*_q(x)`): node x gathers
//!   `f_q = f*_q(x - c_q)` from `A[q'][x - c_q]`, collides, and scatters `f*_q` to
//!   `A[q][x + c_q]`, where the next even step finds it.
//!
//! Half-way bounce-back falls out of the same slots: when `x - c_q` is a wall, the odd step
//! reads `f*_{q'}(x)` from `A[q][x]`, where the even step left it; when `x + c_q` is a wall it
//! writes `f*_q` to `A[q'][x]`, where the next even step reads it as the reflected population.
//!
//! Every slot is read and then written by exactly one node in either step (in the odd step,
//! slot q at `x + c_q` belongs to node x), so rows run in parallel without races, and a step
//! can start on a row as soon as the step before has done that row and its two neighbours
//! (how `Fluid::advance` fuses steps). Within a run
//! of nodes that share a wall mask (a bulk run, or a wall run of a straight wall) and lie off
//! the periodic seam, the slots are nine disjoint `&mut` slices the compiler can vectorise;
//! only the seam nodes, which wrap in x, go node by node. Each
//! node computes exactly what the two-grid kernel computes, in the same order, so the results
//! are identical to the last bit (see the tests in `fluid/tests.rs` and `fluid/fused.rs`). Interpolated (Bouzidi) walls
//! need nothing here: before each row, the fluid writes the row's interpolated links'
//! incoming populations into the slots this kernel loads as half-way values
//! (`Fluid::step_in_place`).

use super::node::{BodyForce, RowWriter, VelocitySink, field_node, update_node};
use super::plan::RowPlan;
use super::precision::Storage;
use super::real::Scalar;
use super::simd::dispatch;
use super::stencil::{CX, CY, OPP, Q};
use crate::numeric::wrap_index;

/// What one row's in-place update needs besides the operators.
#[derive(Clone, Copy)]
pub(super) struct RowArgs<T> {
    pub j: usize,
    pub nx: usize,
    /// Distance between two directions' arrays (`fluid::padded_stride`).
    pub stride: usize,
    pub a: RowWriter<T>,
    /// An odd step (gather from neighbours, scatter to neighbours); else an even (local) one.
    pub odd: bool,
}

/// The arithmetic a run computes in: [`Native`] (the storage's, f32 for f32 runs) for bulk
/// runs, [`Wide`] (f64) for wall runs, as the per-node edge code always has.
trait Arith<T: Storage> {
    type R: Scalar;
    fn load(t: T) -> Self::R;
    fn store(r: Self::R) -> T;
}

struct Native;
impl<T: Storage> Arith<T> for Native {
    type R = T::Calc;
    #[inline(always)]
    fn load(t: T) -> T::Calc {
        t.to_calc()
    }
    #[inline(always)]
    fn store(r: T::Calc) -> T {
        T::from_calc(r)
    }
}

struct Wide;
impl<T: Storage> Arith<T> for Wide {
    type R = f64;
    #[inline(always)]
    fn load(t: T) -> f64 {
        t.to_f64()
    }
    #[inline(always)]
    fn store(r: f64) -> T {
        T::from_f64(r)
    }
}

/// The per-node loop of a run: node k loads direction q from `r[q][k]`, runs `$body` on the
/// nine values `$g`, and stores direction q to `r[q'][k]`. `$r` is an array of nine separate
/// `&mut` slices of equal length, destructured into nine bindings so that the vectoriser
/// knows they do not alias.
macro_rules! run_loop {
    ($r:expr, $a:ty, |$k:ident, $g:ident| $body:block) => {
        let [r0, r1, r2, r3, r4, r5, r6, r7, r8] = $r;
        let len = r0.len();
        let (r1, r2, r3, r4) = (&mut r1[..len], &mut r2[..len], &mut r3[..len], &mut r4[..len]);
        let (r5, r6, r7, r8) = (&mut r5[..len], &mut r6[..len], &mut r7[..len], &mut r8[..len]);
        for $k in 0..len {
            #[allow(unused_mut)]
            let mut $g = [
                <$a>::load(r0[$k]),
                <$a>::load(r1[$k]),
                <$a>::load(r2[$k]),
                <$a>::load(r3[$k]),
                <$a>::load(r4[$k]),
                <$a>::load(r5[$k]),
                <$a>::load(r6[$k]),
                <$a>::load(r7[$k]),
                <$a>::load(r8[$k]),
            ];
            $body
            // Direction q goes to r[q'] (OPP = [0, 3, 4, 1, 2, 7, 8, 5, 6]).
            r0[$k] = <$a>::store($g[0]);
            r3[$k] = <$a>::store($g[1]);
            r4[$k] = <$a>::store($g[2]);
            r1[$k] = <$a>::store($g[3]);
            r2[$k] = <$a>::store($g[4]);
            r7[$k] = <$a>::store($g[5]);
            r8[$k] = <$a>::store($g[6]);
            r5[$k] = <$a>::store($g[7]);
            r6[$k] = <$a>::store($g[8]);
        }
    };
}

/// A run under a uniform force, keeping no velocity (the cell-free step).
#[inline(always)]
fn uniform_run<T: Storage, A: Arith<T>, C: super::Collision>(
    r: [&mut [T]; Q],
    coll: &C,
    fx: f64,
    fy: f64,
) {
    let (fx, fy) = (A::R::of(fx), A::R::of(fy));
    run_loop!(r, A, |k, g| {
        update_node(&mut g, coll, fx, fy);
    });
}

/// A run under a uniform force plus a per-node field, writing each node's velocity (the
/// immersed-boundary step).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn field_run<T: Storage, A: Arith<T>, C: super::Collision>(
    r: [&mut [T]; Q],
    coll: &C,
    g0: (f64, f64),
    fxs: &[f64],
    fys: &[f64],
    vx: &mut [f64],
    vy: &mut [f64],
) {
    let len = r[0].len();
    let (fxs, fys, vx, vy) = (&fxs[..len], &fys[..len], &mut vx[..len], &mut vy[..len]);
    run_loop!(r, A, |k, g| {
        (vx[k], vy[k]) = field_node::<A::R, C>(&mut g, coll, g0, fxs[k], fys[k]);
    });
}

/// Any other force and sink: node by node in f64, as the two-grid kernel's general path.
#[inline(always)]
fn general_run<T: Storage, C: super::Collision, F: BodyForce, V: VelocitySink>(
    r: [&mut [T]; Q],
    start: usize,
    coll: &C,
    force: &F,
    vel: &V,
) {
    for k in 0..r[0].len() {
        let mut g: [f64; Q] = std::array::from_fn(|q| r[q][k].to_f64());
        let (fx, fy) = force.at(start + k);
        let (ux, uy) = update_node(&mut g, coll, fx, fy);
        vel.put(start + k, ux, uy);
        for q in 0..Q {
            r[OPP[q]][k] = T::from_f64(g[q]);
        }
    }
}

/// Where node x loads direction q from, for wall mask `walls`: `(slot, true)` for the slot at
/// `x - c_q`, `(slot, false)` for the slot at x itself.
///
/// Direction q is loaded from slot q at x in an even step, or in an odd step where `x - c_q`
/// is a wall (the reflected `f*_{q'}(x)`); else from slot q' at `x - c_q`. In every case the
/// node's direction q' is stored back to the same place (the module docs' slot rules, case by
/// case), so this one rule places both the loads and the stores: q loads from
/// `load_slot(q)` and stores to `load_slot(q')`.
#[inline(always)]
fn load_slot(q: usize, walls: u16, odd: bool) -> (usize, bool) {
    if odd && walls & (1 << q) == 0 {
        (OPP[q], true)
    } else {
        (q, false)
    }
}

/// Collide (and, in odd steps, stream) the run of nodes `start .. start + len`, whose wall
/// masks are all `walls` and none of which is on the periodic seam, in the arithmetic `A`.
///
/// By [`load_slot`], a run is nine regions, one per direction, each loaded by one direction
/// and stored by its opposite; bulk runs are the case `walls = 0`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run<T: Storage, A: Arith<T>, C: super::Collision, F: BodyForce, V: VelocitySink>(
    args: &RowArgs<T>,
    start: usize,
    len: usize,
    walls: u16,
    quiet_unwanted: Option<(f64, f64)>,
    coll: &C,
    force: &F,
    vel: &V,
) {
    let RowArgs {
        nx, stride, a, odd, ..
    } = *args;
    // SAFETY: each region holds the slots one direction of this run's nodes loads, and its
    // opposite stores (above): they belong to these nodes alone (module docs), so the nine
    // ranges are disjoint from each other and from every other task's in the same step; a
    // task running another step at the same time (fused steps) is rows away, which
    // `Fluid::fused_steps_in_place`'s tiling ensures. Off the seam, x - c_q
    // needs no wrap and stays in the Q * stride array. Two regions of the same slot are
    // slot q at x and at x + c_q (q walled, q' not); they are one row apart, or, for q
    // along x, the run is one node long (`plan::WallRun`), so they never overlap.
    let r: [&mut [T]; Q] = std::array::from_fn(|q| unsafe {
        let (slot, shifted) = load_slot(q, walls, odd);
        let off = if shifted {
            -(CY[q] as isize * nx as isize + CX[q] as isize)
        } else {
            0
        };
        let at = ((slot * stride + start) as isize + off) as usize;
        std::slice::from_raw_parts_mut(a.ptr().add(at), len)
    });
    // A row under a uniform force whose velocities nobody wants (every row of a cell-free
    // step; the rows no cell reaches in an immersed-boundary step) takes the plain path.
    if let Some((fx, fy)) = quiet_unwanted {
        uniform_run::<T, A, C>(r, coll, fx, fy);
        return;
    }
    // SAFETY: nodes start..start + len are this run's, written by this task alone.
    if let (Some(f), Some((vx, vy))) = (force.field(), unsafe { vel.run_slices(start, len) }) {
        let at = start - f.base;
        let g0 = (f.uniform.fx, f.uniform.fy);
        let (fx, fy) = (&f.fx[at..at + len], &f.fy[at..at + len]);
        let Some(cols) = f.cols else {
            field_run::<T, A, C>(r, coll, g0, fx, fy, vx, vy);
            return;
        };
        // Only the columns the field covers take the field path: the rest of the run feels
        // the uniform force alone, and nobody reads its velocity.
        let mut r = r;
        let mut from = 0;
        for c in cols {
            let (a, b) = (c.start.max(at) - at, c.end.min(at + len).saturating_sub(at));
            if a >= b {
                continue;
            }
            if a > from {
                let seg = r.each_mut().map(|s| &mut s[from..a]);
                uniform_run::<T, A, C>(seg, coll, g0.0, g0.1);
            }
            let seg = r.each_mut().map(|s| &mut s[a..b]);
            field_run::<T, A, C>(
                seg,
                coll,
                g0,
                &fx[a..b],
                &fy[a..b],
                &mut vx[a..b],
                &mut vy[a..b],
            );
            from = b;
        }
        if from < len {
            let seg = r.each_mut().map(|s| &mut s[from..len]);
            uniform_run::<T, A, C>(seg, coll, g0.0, g0.1);
        }
        return;
    }
    general_run(r, start, coll, force, vel);
}

/// Collide (and, in odd steps, stream) the fluid nodes of row `j` in place.
#[inline(always)]
pub(super) fn row<T: Storage, C: super::Collision, F: BodyForce, V: VelocitySink>(
    row: &RowPlan,
    args: &RowArgs<T>,
    coll: &C,
    force: &F,
    vel: &V,
) {
    let RowArgs {
        j,
        nx,
        stride,
        a,
        odd,
    } = *args;
    let row_base = j * nx;
    let wanted = vel.wants_row(j);
    let quiet_unwanted = force.row_uniform(j).filter(|_| !wanted);
    for b in &row.bulk {
        let (start, len) = (row_base + b.start as usize, (b.end - b.start) as usize);
        run::<T, Native, C, F, V>(args, start, len, 0, quiet_unwanted, coll, force, vel);
    }
    for w in &row.walled {
        let (start, len) = (row_base + w.cols.start as usize, w.cols.len());
        run::<T, Wide, C, F, V>(args, start, len, w.walls, quiet_unwanted, coll, force, vel);
    }
    for e in &row.seam {
        let i = e.i as usize;
        let idx = row_base + i;
        // The storage index of `load_slot(q)`, wrapped in x; only shifted for links whose far
        // end is fluid.
        let at: [usize; Q] = std::array::from_fn(|q| {
            let (slot, shifted) = load_slot(q, e.walls, odd);
            let node = if shifted {
                let si = wrap_index(i as i64 - CX[q] as i64, nx);
                let sj = j as isize - CY[q] as isize;
                sj as usize * nx + si
            } else {
                idx
            };
            slot * stride + node
        });
        let p = a.ptr();
        // SAFETY: every slot touched here belongs to this node (module docs) and lies in the
        // Q * stride array; no other task touches it during this step.
        let mut g: [f64; Q] = std::array::from_fn(|q| unsafe { p.add(at[q]).read().to_f64() });
        let (fx, fy) = force.at(idx);
        let (ux, uy) = update_node(&mut g, coll, fx, fy);
        if wanted {
            vel.put(idx, ux, uy);
        }
        for (q, &gq) in g.iter().enumerate() {
            // SAFETY: as above.
            unsafe { p.add(at[OPP[q]]).write(T::from_f64(gq)) };
        }
    }
}

dispatch!(
    /// [`row`] compiled for the instruction set `simd`, like the two-grid kernel's.
    pub(super) fn row_simd<T: Storage, C: super::Collision, F: BodyForce, V: VelocitySink>(
        plan: &RowPlan, args: &RowArgs<T>, coll: &C, force: &F, vel: &V
    ) => row
);
