//! The in-place (AA pattern) step: the row tasks that run `crate::lattice::inplace`'s
//! kernel, each with its row's interpolated wall links before and after, and the step itself.

use super::storage::Layout;
use super::walls::{WallLinks, layout_slot};
use super::{Fluid, for_each_row};
use crate::lattice::bouzidi;
use crate::lattice::collision::Collision;
use crate::lattice::inplace;
use crate::lattice::node::{BodyForce, RowTask, RowWriter, VelocitySink};
use crate::lattice::plan::{RowPlan, StreamPlan};
use crate::lattice::precision::Storage;
use crate::lattice::simd::Simd;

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

/// One in-place step's work on a row ([`InPlaceStep::row`]), shared by the row tasks of a
/// pass: the storage, and the interpolated links' places in the layouts before (`now`)
/// and after (`next`) the step.
#[derive(Clone, Copy)]
pub(super) struct InPlaceStep<'a, T> {
    nx: usize,
    stride: usize,
    simd: Simd,
    odd: bool,
    a: RowWriter<T>,
    kept: RowWriter<T>,
    now: &'a [(usize, usize, Option<usize>)],
    next: &'a [(usize, usize, Option<usize>)],
    delta: &'a [f64],
    /// Per link, the moving wall's shift ([`WallLinks::shift`]).
    shift: &'a [f64],
    /// Per row, the range of its interpolated links.
    links: &'a [std::ops::Range<usize>],
}

/// The row tasks of consecutive in-place steps from the layout `start`: the kinds alternate,
/// and each step finds its links in the layouts before and after it.
pub(super) struct InPlaceSteps<'a, T> {
    start: Layout,
    at: &'a [Vec<(usize, usize, Option<usize>)>; 3],
    /// Step 0's.
    first: InPlaceStep<'a, T>,
}

impl<'a, T: Copy> InPlaceSteps<'a, T> {
    /// The `m`-th step's task (from 0).
    pub(super) fn level(&self, m: usize) -> InPlaceStep<'a, T> {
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
    pub(super) fn row<C: Collision, F: BodyForce, V: VelocitySink>(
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
                    bouzidi::incoming(self.delta[k], p.add(own_p).read().to_f64(), own_q, behind)
                        + self.shift[k];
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
    /// One AA-pattern step ([`crate::lattice::inplace`]): odd (gather and scatter) or even (local).
    ///
    /// With interpolated walls, each row's task first does [`Fluid::interpolate_walls`]'s work
    /// for its own links, in the same parallel pass (a separate pass would cost a second
    /// wake-up of the thread pool every step). That is safe row by row because of where
    /// the inputs live: `f*_p(x)` (the half-way slot written) and `f*_p(x - c_p)` are slots
    /// that only node x touches in either kind of step, but `f*_q(x)` sits in a slot of node
    /// `x + c_q`, which another row's task may already have overwritten. So each row's task
    /// also saves its links' new `f*_q(x)` after updating the row, and the next step reads the
    /// saved copy (`WallLinks::kept`, rebuilt from the storage when stale).
    pub(super) fn step_in_place<C: Collision, F: BodyForce, V: VelocitySink>(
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
    pub(super) fn prepare_in_place(&mut self) -> Layout {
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
    pub(super) fn in_place_steps(&mut self, start: Layout) -> (&StreamPlan, InPlaceSteps<'_, T>) {
        let a = RowWriter(self.src.as_mut_ptr());
        let kept = RowWriter(self.links.kept.as_mut_ptr());
        let WallLinks {
            delta,
            shift,
            at,
            rows,
            ..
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
                shift,
                links: rows,
            },
        };
        (&self.plan, steps)
    }
}
