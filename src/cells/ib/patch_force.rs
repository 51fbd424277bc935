//! [`PatchForce`]: the lattice force of a step with cells, each row summed from the patches
//! into a per-thread buffer just before the lattice pass updates it.

use super::patch::{Patch, add_row_with_runs};
use crate::lattice::{BodyForce, FieldForce, RowTask, UniformForce};
use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// The lattice force of a step with cells: the uniform drive plus the sum of the cells'
/// patches, which is never stored as a field over the lattice. The lattice pass asks for it
/// row by row ([`BodyForce::with_row`]): a row no patch covers reads the uniform force alone,
/// and any other is summed from the patches, in their order, into a one-row buffer of the
/// worker thread (in its L1 cache, where a lattice-sized field would come back from memory),
/// just before the row is updated. These are [`add_patches`]' sums, to the bit.
///
/// [`add_patches`]: super::add_patches
pub struct PatchForce<'a> {
    pub uniform: UniformForce,
    /// The patches, in the order their forces are added (the cells' order).
    pub patches: &'a [&'a Patch],
    /// Which rows a patch covers ([`covered_rows`] of `patches`).
    ///
    /// [`covered_rows`]: super::covered_rows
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
            // The buffer is zero outside the columns its last row covered (`cols`, kept from
            // then): only those are cleared, not the whole row. A new buffer, or one of
            // another width, is cleared whole.
            if rx.len() == self.nx && ry.len() == self.nx {
                for c in cols.iter() {
                    rx[c.clone()].fill(0.0);
                    ry[c.clone()].fill(0.0);
                }
            } else {
                for r in [&mut *rx, &mut *ry] {
                    r.clear();
                    r.resize(self.nx, 0.0);
                }
            }
            cols.clear();
            add_row_with_runs(j, self.patches, rx, ry, cols);
            merge_runs(cols);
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

/// The column runs of a row that its patches cover ([`add_row_with_runs`]: each patch is the
/// rectangle its cell's kernel stencils cover), made sorted and disjoint in place: where the
/// row's force has a field and the interpolation reads velocities.
fn merge_runs(out: &mut Vec<std::ops::Range<usize>>) {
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
