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
//!
//! The submodules: `storage` (the population buffers and where each layout keeps a node's
//! populations), `walls` (the interpolated wall links), `two_grid` (the two-grid kernel),
//! `in_place_step` (the in-place step and its row tasks), `fused` (fused in-place steps, temporal
//! blocking) and `moments` (the macroscopic fields and the total mass).

mod fused;
mod in_place_step;
mod moments;
mod storage;
mod two_grid;
mod walls;

#[cfg(test)]
mod tests;

use super::collision::Collision;
use super::node::RowWriter;
pub use super::node::{
    BodyForce, FieldForce, NoVelocity, RowTask, UniformForce, VelocityField, VelocitySink,
};
use super::plan::{RowPlan, StreamPlan};
use super::precision::Storage;
use super::simd::Simd;
use super::stencil::{CX, CY, OPP, Q, W};
pub use fused::{CACHED_BYTES, FUSED_STEPS};
pub use moments::Moments;
use rayon::prelude::*;
use storage::Layout;
pub(super) use storage::{padded_stride, populations_buffer};
use two_grid::{RowArgs, TwoGridRow};
use walls::WallLinks;

/// How a [`Fluid`] streams its populations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Streaming {
    /// One array, the AA pattern ([`super::inplace`]): two transfers of nine populations per
    /// node and step instead of three, half the memory. The default.
    InPlace,
    /// Two arrays, pull from one and write the other.
    TwoGrid,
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
}
