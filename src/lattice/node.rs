//! What one node's update needs and gives, shared by both stream-collide kernels
//! ([`super::fluid`], two-grid, and [`super::inplace`], AA pattern): the body force it feels
//! ([`BodyForce`]), where its velocity goes ([`VelocitySink`]), and (crate-internal) the
//! collision of one node or one pack of nodes, `update_node` and `field_node`.

use super::collision::{Collision, relax_forced, relax_forced_single};
use super::forcing;
use super::real::{LANES, Real, Scalar};
use super::stencil::{CX, CY, Q};

/// Body force density on the lattice (lattice units), looked up per node.
pub trait BodyForce: Sync {
    fn at(&self, idx: usize) -> (f64, f64);
    /// Run `task` on the force as row `j`'s update reads it. Most forces are the same object
    /// for every row; one that keeps its field elsewhere (the immersed boundary's per-cell
    /// patches, `crate::cells::ib::PatchForce`) assembles row `j`'s share first, so the kernels
    /// call this once per row and read only what `task` is given.
    #[inline(always)]
    fn with_row<K: RowTask>(&self, _j: usize, task: K) -> K::Out
    where
        Self: Sized,
    {
        task.run(self)
    }
    /// The force, if it is the same at every node.
    #[inline(always)]
    fn uniform(&self) -> Option<(f64, f64)> {
        None
    }
    /// The force as a uniform part and per-node fields, if it is that ([`FieldForce`]).
    #[inline(always)]
    fn field(&self) -> Option<FieldForce<'_>> {
        None
    }
    /// The force, if it is the same at every node of row `j`.
    #[inline(always)]
    fn row_uniform(&self, _j: usize) -> Option<(f64, f64)> {
        self.uniform()
    }
}

/// The work of one row, given the force that row reads ([`BodyForce::with_row`]).
pub trait RowTask {
    type Out;
    fn run<F: BodyForce>(self, force: &F) -> Self::Out;
}

/// The same force everywhere: the driving pressure gradient.
#[derive(Clone, Copy, Debug)]
pub struct UniformForce {
    pub fx: f64,
    pub fy: f64,
}

impl BodyForce for UniformForce {
    #[inline(always)]
    fn at(&self, _idx: usize) -> (f64, f64) {
        (self.fx, self.fy)
    }
    #[inline(always)]
    fn uniform(&self) -> Option<(f64, f64)> {
        Some((self.fx, self.fy))
    }
}

/// A uniform force plus a per-node field (the immersed-boundary force, for example).
#[derive(Clone, Copy, Debug)]
pub struct FieldForce<'a> {
    pub uniform: UniformForce,
    /// The field of nodes `base ..`: node `idx` has `fx[idx - base]` (`base` is 0 for a
    /// field over the whole lattice, the row's first node for one row's).
    pub fx: &'a [f64],
    pub fy: &'a [f64],
    pub base: usize,
    /// One flag per row, false where the field is zero along the whole row (the rows no cell
    /// reaches), so the row feels the uniform force alone; `None`: any row may hold a field.
    pub rows: Option<&'a [bool]>,
    /// For a one-row field: the runs of its entries (sorted, disjoint ranges of `fx` indices)
    /// outside which the field is zero and no node's velocity is wanted, so a kernel may update
    /// those nodes under the uniform force alone and write no velocity for them (the same
    /// bits: the field path adds the zero); `None`: the field may be anywhere.
    pub cols: Option<&'a [std::ops::Range<usize>]>,
}

impl BodyForce for FieldForce<'_> {
    #[inline(always)]
    fn field(&self) -> Option<FieldForce<'_>> {
        Some(*self)
    }
    #[inline(always)]
    fn at(&self, idx: usize) -> (f64, f64) {
        (
            self.uniform.fx + self.fx[idx - self.base],
            self.uniform.fy + self.fy[idx - self.base],
        )
    }
    #[inline(always)]
    fn row_uniform(&self, j: usize) -> Option<(f64, f64)> {
        match self.rows {
            Some(rows) if !rows[j] => Some((self.uniform.fx, self.uniform.fy)),
            _ => None,
        }
    }
}

/// Where the kernel puts the force-corrected velocity it computes for each fluid node.
///
/// The immersed boundary interpolates from this field; a cell-free scene uses
/// [`NoVelocity`] and pays nothing.
pub trait VelocitySink: Sync {
    /// True for a sink that keeps nothing ([`NoVelocity`]).
    const DISCARDS: bool = false;
    /// Whether any velocity of row `j` is wanted; where not, the kernel need not call
    /// [`Self::put`] for the row's nodes.
    #[inline(always)]
    fn wants_row(&self, _j: usize) -> bool {
        !Self::DISCARDS
    }
    fn put(&self, idx: usize, ux: f64, uy: f64);
    /// The destination fields for nodes `start .. start + len`, if the sink is two fields
    /// ([`VelocityField`]).
    ///
    /// # Safety
    /// The caller must be the only one writing these nodes while the slices live (the kernel
    /// calls it for a run of its own row).
    #[inline(always)]
    // A raw-pointer sink shared by row tasks: the exclusivity is the caller's contract.
    #[allow(clippy::mut_from_ref)]
    unsafe fn run_slices(&self, _start: usize, _len: usize) -> Option<(&mut [f64], &mut [f64])> {
        None
    }
    /// Nodes `idx .. idx + LANES` at once.
    #[inline(always)]
    fn put_lanes(&self, idx: usize, ux: &[f64; LANES], uy: &[f64; LANES]) {
        for l in 0..LANES {
            self.put(idx + l, ux[l], uy[l]);
        }
    }
}

/// Discard the velocity.
#[derive(Clone, Copy, Debug)]
pub struct NoVelocity;

impl VelocitySink for NoVelocity {
    const DISCARDS: bool = true;
    #[inline(always)]
    fn put(&self, _idx: usize, _ux: f64, _uy: f64) {}
    #[inline(always)]
    fn put_lanes(&self, _idx: usize, _ux: &[f64; LANES], _uy: &[f64; LANES]) {}
}

/// Write the velocity (lattice units) into two row-major fields.
pub struct VelocityField<'a> {
    ux: RowWriter<f64>,
    uy: RowWriter<f64>,
    len: usize,
    /// The rows whose velocities are wanted (one flag per row); `None`: all.
    rows: Option<&'a [bool]>,
    _borrow: std::marker::PhantomData<&'a mut [f64]>,
}

impl<'a> VelocityField<'a> {
    pub fn new(ux: &'a mut [f64], uy: &'a mut [f64]) -> Self {
        assert_eq!(ux.len(), uy.len());
        VelocityField {
            len: ux.len(),
            ux: RowWriter(ux.as_mut_ptr()),
            uy: RowWriter(uy.as_mut_ptr()),
            rows: None,
            _borrow: std::marker::PhantomData,
        }
    }

    /// Only the rows flagged in `rows` are wanted: a kernel may leave the others' entries as
    /// they were.
    pub fn only_rows(mut self, rows: &'a [bool]) -> Self {
        self.rows = Some(rows);
        self
    }
}

impl VelocitySink for VelocityField<'_> {
    #[inline(always)]
    fn wants_row(&self, j: usize) -> bool {
        self.rows.is_none_or(|rows| rows[j])
    }
    #[inline(always)]
    fn put(&self, idx: usize, ux: f64, uy: f64) {
        assert!(idx < self.len);
        // SAFETY: idx is in bounds, and each node is written by the one task that owns its
        // row; the fields are exclusively borrowed for the sink's lifetime.
        unsafe {
            self.ux.ptr().add(idx).write(ux);
            self.uy.ptr().add(idx).write(uy);
        }
    }
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    unsafe fn run_slices(&self, start: usize, len: usize) -> Option<(&mut [f64], &mut [f64])> {
        assert!(start + len <= self.len);
        // SAFETY: in bounds (checked above); the caller guarantees exclusive access.
        unsafe {
            Some((
                std::slice::from_raw_parts_mut(self.ux.ptr().add(start), len),
                std::slice::from_raw_parts_mut(self.uy.ptr().add(start), len),
            ))
        }
    }
    #[inline(always)]
    fn put_lanes(&self, idx: usize, ux: &[f64; LANES], uy: &[f64; LANES]) {
        assert!(idx + LANES <= self.len);
        // SAFETY: as in `put`, for the LANES nodes from idx, all in bounds.
        unsafe {
            self.ux
                .ptr()
                .add(idx)
                .cast::<[f64; LANES]>()
                .write_unaligned(*ux);
            self.uy
                .ptr()
                .add(idx)
                .cast::<[f64; LANES]>()
                .write_unaligned(*uy);
        }
    }
}

/// Raw pointer shared by row tasks that write disjoint indices.
#[derive(Clone, Copy)]
pub(super) struct RowWriter<T>(pub(super) *mut T);
unsafe impl<T: Send> Send for RowWriter<T> {}
unsafe impl<T: Send> Sync for RowWriter<T> {}

impl<T> RowWriter<T> {
    /// A method, not a field access, so that closures capture the whole (Sync) wrapper.
    pub(super) fn ptr(&self) -> *mut T {
        self.0
    }
}

/// One node of the immersed-boundary step, in the arithmetic `R` (the storage's for bulk
/// nodes): collide under the uniform force `g0` plus this node's field force `(fx, fy)`, and
/// return the velocity in f64.
#[inline(always)]
pub(super) fn field_node<R: Scalar, C: Collision>(
    g: &mut [R; Q],
    coll: &C,
    g0: (f64, f64),
    fx: f64,
    fy: f64,
) -> (f64, f64) {
    let (fx, fy) = (R::of(g0.0 + fx), R::of(g0.1 + fy));
    let (ux, uy) = update_node(g, coll, fx, fy);
    (ux.to_f64(), uy.to_f64())
}

/// One node's (or one pack of nodes') collision: moments, force-corrected velocity, Guo
/// source, relaxation. Returns the velocity.
#[inline(always)]
pub(super) fn update_node<R: Real, C: Collision>(g: &mut [R; Q], coll: &C, fx: R, fy: R) -> (R, R) {
    // Each sum starts from its first term rather than from zero (the same value but for the
    // sign of a zero sum): the additions of zero cost as much as any other. The first terms of
    // jx and jy are directions 1 (east) and 2 (north).
    const _: () = assert!(CX[1] == 1 && CY[1] == 0 && CX[2] == 0 && CY[2] == 1);
    let mut drho = g[0];
    let (mut jx, mut jy) = (g[1], g[2]);
    for q in 1..Q {
        drho += g[q];
        match CX[q] {
            1 if q != 1 => jx += g[q],
            -1 => jx = jx - g[q],
            _ => {}
        }
        match CY[q] {
            1 if q != 2 => jy += g[q],
            -1 => jy = jy - g[q],
            _ => {}
        }
    }
    let (ux, uy) = forcing::velocity(R::splat(1.0) + drho, jx, jy, fx, fy);
    let (wp, wm) = coll.rates();
    if C::SINGLE_RATE {
        relax_forced_single(g, drho, ux, uy, fx, fy, wp);
    } else {
        relax_forced(g, drho, ux, uy, fx, fy, wp, wm);
    }
    (ux, uy)
}
