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
//! slot q at `x + c_q` belongs to node x), so rows run in parallel without races, and within a
//! bulk run the nine slots are nine disjoint `&mut` slices the compiler can vectorise. Each
//! node computes exactly what the two-grid kernel computes, in the same order, so the results
//! are identical to the last bit (see the tests in `fluid.rs`). Interpolated (Bouzidi)
//! bounce-back needs the previous step's populations of a second node, so it keeps the
//! two-grid kernel.

use super::node::{BodyForce, RowWriter, VelocitySink, field_node, update_node};
use super::plan::RowPlan;
use super::precision::Storage;
use super::real::Scalar;
use super::simd::dispatch;
use super::stencil::{CX, CY, OPP, Q};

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

/// `[$l0..$l8]` are the slices the nine populations are loaded from, `[$s0..$s8]` those the
/// nine post-collision populations are stored to (both orders indexed by direction). The
/// slices must be separate `&mut` bindings of equal length, so that the vectoriser knows they
/// do not alias.
macro_rules! inplace_loop {
    ([$l0:ident, $l1:ident, $l2:ident, $l3:ident, $l4:ident, $l5:ident, $l6:ident, $l7:ident,
      $l8:ident] -> [$s0:ident, $s1:ident, $s2:ident, $s3:ident, $s4:ident, $s5:ident,
      $s6:ident, $s7:ident, $s8:ident], $len:expr, |$k:ident, $g:ident| $body:block) => {
        for $k in 0..$len {
            #[allow(unused_mut)]
            let mut $g = [
                $l0[$k].to_calc(),
                $l1[$k].to_calc(),
                $l2[$k].to_calc(),
                $l3[$k].to_calc(),
                $l4[$k].to_calc(),
                $l5[$k].to_calc(),
                $l6[$k].to_calc(),
                $l7[$k].to_calc(),
                $l8[$k].to_calc(),
            ];
            $body
            $s0[$k] = T::from_calc($g[0]);
            $s1[$k] = T::from_calc($g[1]);
            $s2[$k] = T::from_calc($g[2]);
            $s3[$k] = T::from_calc($g[3]);
            $s4[$k] = T::from_calc($g[4]);
            $s5[$k] = T::from_calc($g[5]);
            $s6[$k] = T::from_calc($g[6]);
            $s7[$k] = T::from_calc($g[7]);
            $s8[$k] = T::from_calc($g[8]);
        }
    };
}

/// Both step kinds of one bulk run with `$body` as the per-node work: the even step loads slot
/// q and stores to slot q', the odd step the other way round (its slices are already shifted
/// by `c_q`).
macro_rules! both_parities {
    ($odd:expr, $a:ident, $len:expr, |$k:ident, $g:ident| $body:block) => {
        let len = $len;
        let [a0, a1, a2, a3, a4, a5, a6, a7, a8] = $a;
        let (a0, a1, a2, a3, a4) = (
            &mut a0[..len],
            &mut a1[..len],
            &mut a2[..len],
            &mut a3[..len],
            &mut a4[..len],
        );
        let (a5, a6, a7, a8) = (&mut a5[..len], &mut a6[..len], &mut a7[..len], &mut a8[..len]);
        if $odd {
            inplace_loop!([a0, a3, a4, a1, a2, a7, a8, a5, a6] -> [a0, a1, a2, a3, a4, a5, a6, a7, a8],
                len, |$k, $g| $body);
        } else {
            inplace_loop!([a0, a1, a2, a3, a4, a5, a6, a7, a8] -> [a0, a3, a4, a1, a2, a7, a8, a5, a6],
                len, |$k, $g| $body);
        }
    };
}

/// A bulk run under a uniform force, keeping no velocity (the cell-free step).
#[inline(always)]
fn uniform_run<T: Storage, C: super::Collision>(
    a: [&mut [T]; Q],
    odd: bool,
    coll: &C,
    fx: f64,
    fy: f64,
) {
    let (fx, fy) = (T::Calc::of(fx), T::Calc::of(fy));
    let len = a[0].len();
    both_parities!(odd, a, len, |k, g| {
        update_node(&mut g, coll, fx, fy);
    });
}

/// A bulk run under a uniform force plus a per-node field, writing each node's velocity (the
/// immersed-boundary step).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn field_run<T: Storage, C: super::Collision>(
    a: [&mut [T]; Q],
    odd: bool,
    coll: &C,
    g0: (f64, f64),
    fxs: &[f64],
    fys: &[f64],
    vx: &mut [f64],
    vy: &mut [f64],
) {
    let len = a[0].len();
    let (fxs, fys, vx, vy) = (&fxs[..len], &fys[..len], &mut vx[..len], &mut vy[..len]);
    both_parities!(odd, a, len, |k, g| {
        (vx[k], vy[k]) = field_node::<T, C>(&mut g, coll, g0, fxs[k], fys[k]);
    });
}

/// Any other force and sink: node by node in f64, as the two-grid kernel's general path.
#[inline(always)]
// k indexes nine slices through a permutation, which an iterator cannot say.
#[allow(clippy::needless_range_loop)]
fn general_run<T: Storage, C: super::Collision, F: BodyForce, V: VelocitySink>(
    a: [&mut [T]; Q],
    odd: bool,
    start: usize,
    coll: &C,
    force: &F,
    vel: &V,
) {
    let len = a[0].len();
    for k in 0..len {
        // Load slot q (even) or q' (odd) into direction q; store the other way round.
        let load = |q: usize| if odd { OPP[q] } else { q };
        let mut g: [f64; Q] = std::array::from_fn(|q| a[load(q)][k].to_f64());
        let (fx, fy) = force.at(start + k);
        let (ux, uy) = update_node(&mut g, coll, fx, fy);
        vel.put(start + k, ux, uy);
        for q in 0..Q {
            let store = if odd { q } else { OPP[q] };
            a[store][k] = T::from_f64(g[q]);
        }
    }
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
        stride: n,
        a,
        odd,
    } = *args;
    let row_base = j * nx;
    let (quiet, wanted) = (force.row_uniform(j), vel.wants_row(j));
    for run in &row.bulk {
        let start = row_base + run.start as usize;
        let len = (run.end - run.start) as usize;
        // Slot q of node x lives at x (even) or x + c_q (odd). Bulk nodes have all eight
        // neighbours fluid and lie off the periodic seam, so x + c_q needs no wrap.
        // SAFETY: each of these positions belongs to one node of this run (module docs), so
        // the nine ranges are disjoint from each other and from every other task's.
        let s: [&mut [T]; Q] = std::array::from_fn(|q| unsafe {
            let off = if odd {
                CY[q] as isize * nx as isize + CX[q] as isize
            } else {
                0
            };
            let at = ((q * n + start) as isize + off) as usize;
            std::slice::from_raw_parts_mut(a.ptr().add(at), len)
        });
        // A row under a uniform force whose velocities nobody wants (every row of a cell-free
        // step; the rows no cell reaches in an immersed-boundary step) takes the plain path.
        if let (Some((fx, fy)), false) = (quiet, wanted) {
            uniform_run(s, odd, coll, fx, fy);
            continue;
        }
        // SAFETY: nodes start..start + len are this run's, written by this task alone.
        if let (Some((gx, gy, fxs, fys)), Some((vx, vy))) =
            (force.field(), unsafe { vel.run_slices(start, len) })
        {
            let (f, fy) = (&fxs[start..start + len], &fys[start..start + len]);
            field_run(s, odd, coll, (gx, gy), f, fy, vx, vy);
            continue;
        }
        general_run(s, odd, start, coll, force, vel);
    }
    for e in &row.edge {
        let i = e.i as usize;
        let idx = row_base + i;
        // Node x + d (wrapped in x); only called for links whose far end is fluid.
        let shifted = |dx: i32, dy: i32| {
            let si = (i as isize + dx as isize).rem_euclid(nx as isize);
            let sj = j as isize + dy as isize;
            sj as usize * nx + si as usize
        };
        let p = a.ptr();
        let mut g = [0.0f64; Q];
        // SAFETY: every slot touched here belongs to this node (module docs) and lies in the
        // Q * stride array; no other task touches it during this step.
        unsafe {
            for q in 0..Q {
                let at = if !odd {
                    q * n + idx
                } else if e.walls & (1 << q) != 0 {
                    // x - c_q is a wall: the reflected f*_{q'}(x), left in slot q.
                    q * n + idx
                } else {
                    OPP[q] * n + shifted(-CX[q], -CY[q])
                };
                g[q] = p.add(at).read().to_f64();
            }
        }
        let (fx, fy) = force.at(idx);
        let (ux, uy) = update_node(&mut g, coll, fx, fy);
        if wanted {
            vel.put(idx, ux, uy);
        }
        // SAFETY: as above.
        unsafe {
            for (q, &gq) in g.iter().enumerate() {
                let at = if !odd || e.walls & (1 << OPP[q]) != 0 {
                    // Even step, or x + c_q is a wall: keep it here, in slot q'.
                    OPP[q] * n + idx
                } else {
                    q * n + shifted(CX[q], CY[q])
                };
                p.add(at).write(T::from_f64(gq));
            }
        }
    }
}

dispatch!(
    /// [`row`] compiled for the instruction set `simd`, like the two-grid kernel's.
    pub(super) fn row_simd<T: Storage, C: super::Collision, F: BodyForce, V: VelocitySink>(
        plan: &RowPlan, args: &RowArgs<T>, coll: &C, force: &F, vel: &V
    ) => row
);
