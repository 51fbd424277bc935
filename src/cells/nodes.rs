//! The per-step node kinematics of the cells: the explicit move of the membrane nodes and
//! their bounding box, each compiled for the widest instruction set the CPU runs.

use crate::lattice::simd::{Simd, dispatch};

/// Scale the interpolated velocities `vel` by `vel_scale` (to m/s) and move the nodes `pos`
/// by explicit Euler over `dt_s`, compiled for the widest instruction set this CPU runs
/// ([`Simd::active`]; every level gives the same bits).
pub(super) fn move_nodes(pos: &mut [[f64; 2]], vel: &mut [[f64; 2]], vel_scale: f64, dt_s: f64) {
    move_nodes_simd(Simd::active(), pos, vel, vel_scale, dt_s)
}

dispatch!(
    /// [`move_nodes`] compiled for the instruction set `simd`.
    fn move_nodes_simd<>(pos: &mut [[f64; 2]], vel: &mut [[f64; 2]], vel_scale: f64, dt_s: f64)
        => move_nodes_body
);

#[inline(always)]
fn move_nodes_body(pos: &mut [[f64; 2]], vel: &mut [[f64; 2]], vel_scale: f64, dt_s: f64) {
    for (p, v) in pos.iter_mut().zip(vel.iter_mut()) {
        v[0] *= vel_scale;
        v[1] *= vel_scale;
        p[0] += dt_s * v[0];
        p[1] += dt_s * v[1];
    }
}

/// Axis-aligned bounding box (x unwrapped) of a node set, compiled for the widest
/// instruction set this CPU runs ([`Simd::active`]; every level gives the same bits).
pub(super) fn bbox(pos: &[[f64; 2]]) -> [f64; 4] {
    bbox_simd(Simd::active(), pos)
}

dispatch!(
    /// [`bbox`] compiled for the instruction set `simd`.
    fn bbox_simd<>(pos: &[[f64; 2]]) -> [f64; 4] => bbox_body
);

#[inline(always)]
fn bbox_body(pos: &[[f64; 2]]) -> [f64; 4] {
    // Eight running boxes over interleaved nodes, then their box: eight independent min and
    // max chains instead of one. `min` and `max` return the other argument for a NaN and are
    // exact otherwise, so any grouping gives the same extremes, except that a zero extreme
    // may come out with the other sign: then the box is taken node by node, as it always was.
    const K: usize = 8;
    let empty = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut part = [empty; K];
    let mut runs = pos.chunks_exact(K);
    for run in &mut runs {
        for (b, p) in part.iter_mut().zip(run) {
            *b = [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ];
        }
    }
    let mut b = empty;
    for q in part
        .iter()
        .chain(std::iter::once(&bbox_serial(runs.remainder())))
    {
        b = [
            b[0].min(q[0]),
            b[1].min(q[1]),
            b[2].max(q[2]),
            b[3].max(q[3]),
        ];
    }
    if b.contains(&0.0) {
        return bbox_serial(pos);
    }
    b
}

/// [`bbox`] node by node.
#[inline(always)]
pub(super) fn bbox_serial(pos: &[[f64; 2]]) -> [f64; 4] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in pos {
        b[0] = b[0].min(p[0]);
        b[1] = b[1].min(p[1]);
        b[2] = b[2].max(p[0]);
        b[3] = b[3].max(p[1]);
    }
    b
}
