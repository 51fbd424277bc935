//! The two-grid stream-collide kernel: each fluid node pulls its populations from one array
//! and writes its post-collision populations to the other, bulk runs vectorised, wall and
//! seam nodes one by one.

use crate::lattice::collision::Collision;
use crate::lattice::node::{BodyForce, RowTask, RowWriter, VelocitySink, field_node, update_node};
use crate::lattice::plan::RowPlan;
use crate::lattice::precision::Storage;
use crate::lattice::real::{LANES, Lanes, Scalar, map_lanes};
use crate::lattice::simd::{Simd, dispatch};
use crate::lattice::stencil::{CX, CY, OPP, Q, map_q};
use crate::numeric::wrap_index;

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
pub(super) struct RowArgs<'a, T> {
    pub(super) j: usize,
    pub(super) nx: usize,
    /// Distance between two directions' arrays ([`super::storage::padded_stride`]).
    pub(super) stride: usize,
    pub(super) src: &'a [T],
    pub(super) out: RowWriter<T>,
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

/// One row's two-grid kernel call, run on the force that row reads.
pub(super) struct TwoGridRow<'a, 'b, T, C, V> {
    pub(super) simd: Simd,
    pub(super) row: &'a RowPlan,
    pub(super) args: &'a RowArgs<'b, T>,
    pub(super) coll: &'a C,
    pub(super) vel: &'a V,
}

impl<T: Storage, C: Collision, V: VelocitySink> RowTask for TwoGridRow<'_, '_, T, C, V> {
    type Out = ();
    #[inline(always)]
    fn run<F: BodyForce>(self, force: &F) {
        stream_row_simd(self.simd, self.row, self.args, self.coll, force, self.vel)
    }
}
