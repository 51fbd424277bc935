//! The wall links that need more than half-way bounce-back: interpolated (Bouzidi) links and
//! links on a moving wall. Their fractions, their moving-wall shifts, the storage indices of
//! the populations each needs in every layout, and the pass that writes their incoming
//! populations before a two-grid step.

use super::Fluid;
use super::storage::Layout;
use crate::lattice::bouzidi;
use crate::lattice::precision::Storage;
use crate::lattice::stencil::{CX, CY, OPP, Q};
use crate::numeric::wrap_index;
use rayon::prelude::*;

/// The interpolated wall links ([`Fluid::interpolate_walls`]), in row order. Link k: fluid
/// node x pulls direction q across a wall that cuts the link along `p = q'` at the fraction
/// `delta[k]` of its length. Where the three populations it needs are kept depends on the
/// storage layout, so their indices are listed once per layout.
#[derive(Clone, Debug)]
pub(super) struct WallLinks<T> {
    pub(super) delta: Vec<f64>,
    /// Per link, what the wall's motion adds to the incoming population
    /// ([`bouzidi::moving_wall_shift`]); 0 on a wall at rest.
    pub(super) shift: Vec<f64>,
    /// Per layout (two grids, in place swapped, in place pushed; [`layout_slot`]), per link:
    /// the storage indices of `f*_p(x)`, `f*_q(x)` and `f*_p(x - c_p)`, the last `None` where
    /// `x - c_p` is solid.
    pub(super) at: [Vec<(usize, usize, Option<usize>)>; 3],
    /// Per row, the range of its links.
    pub(super) rows: Vec<std::ops::Range<usize>>,
    /// In place: per link, `f*_q(x)` of the last collision, saved by the row's task after the
    /// step (its slot belongs to the node `x + c_q` during the next step, which may overwrite
    /// it before row x is done; `Fluid::step_in_place`).
    pub(super) kept: Vec<T>,
    /// Whether `kept` matches the storage; cleared by everything that rewrites the state
    /// other than an in-place step.
    pub(super) kept_fresh: bool,
    /// Scratch: one value per link.
    values: Vec<f64>,
}

impl<T> Default for WallLinks<T> {
    fn default() -> Self {
        WallLinks {
            delta: Vec::new(),
            shift: Vec::new(),
            at: Default::default(),
            rows: Vec::new(),
            kept: Vec::new(),
            kept_fresh: false,
            values: Vec::new(),
        }
    }
}

/// The index of `layout` in [`WallLinks::at`].
pub(super) fn layout_slot(layout: Option<Layout>) -> usize {
    match layout {
        None => 0,
        Some(Layout::Swapped) => 1,
        Some(Layout::Pushed) => 2,
    }
}

impl<T: Storage> Fluid<T> {
    /// Interpolated walls, before a two-grid step (the in-place step does the same row by
    /// row, [`Fluid::step_in_place`]): for each link ([`WallLinks`]) the population that
    /// must arrive along q ([`bouzidi::incoming`], from the last collision's `f*_p(x)`,
    /// `f*_q(x)` and `f*_p(x - c_p)`) is written where `f*_p(x)` is kept, which is where
    /// either kernel loads its half-way value. Node x alone reads that slot in the step
    /// (`x + c_p` is solid), and the step overwrites it. All values are computed before any
    /// is written, so links that read each other's slots (a gap one node wide) see the last
    /// collision's values.
    pub(super) fn interpolate_walls(&mut self) {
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
            .zip(&links.shift)
            .with_min_len(min_len)
            .map(|((&(own_p, own_q, behind), &d), &shift)| {
                let behind = behind.map(|b| read[b].to_f64());
                bouzidi::incoming(d, read[own_p].to_f64(), read[own_q].to_f64(), behind) + shift
            })
            .collect_into_vec(&mut links.values);
        for (&(own_p, _, _), &v) in at.iter().zip(&links.values) {
            src[own_p] = T::from_f64(v);
        }
    }

    /// Use interpolated (Bouzidi) bounce-back with these wall fractions, one array per edge
    /// node of the plan, row by row ([`crate::lattice::bouzidi::link_fractions`]), with either
    /// streaming scheme. Links with fraction 1/2 stay half-way.
    pub fn set_link_fractions(&mut self, fractions: Vec<Vec<[f64; Q]>>) {
        self.set_wall_links(Some(fractions), None);
    }

    /// The wall links: interpolated where `fractions` (as [`Fluid::set_link_fractions`]) says
    /// the wall does not lie half-way, and moving where `velocities` (lattice units, one array
    /// per edge node, [`crate::lattice::bouzidi::edge_velocities`]) gives a wall velocity.
    /// Without either, every link is half-way at rest, as with no call.
    pub fn set_wall_links(
        &mut self,
        fractions: Option<Vec<Vec<[f64; Q]>>>,
        velocities: Option<Vec<Vec<[[f64; 2]; Q]>>>,
    ) {
        let rows = self.plan.rows.len();
        let nx = self.plan.nx;
        let mut links = WallLinks::default();
        for (j, r) in self.plan.rows.iter().enumerate() {
            let f = fractions.as_ref().map(|f| {
                assert_eq!(f.len(), rows, "one list per row");
                assert_eq!(f[j].len(), r.edge.len(), "one entry per edge node");
                &f[j]
            });
            let v = velocities.as_ref().map(|v| {
                assert_eq!(v.len(), rows, "one list per row");
                assert_eq!(v[j].len(), r.edge.len(), "one entry per edge node");
                &v[j]
            });
            let first = links.delta.len();
            for (k, e) in r.edge.iter().enumerate() {
                let (i, walls) = (e.i as usize, e.walls);
                let d = f.map_or([0.5; Q], |f| f[k]);
                let u = v.map_or([[0.0; 2]; Q], |v| v[k]);
                let moving = |q: usize| u[q] != [0.0, 0.0];
                for q in (1..Q).filter(|&q| walls & (1 << q) != 0 && (d[q] != 0.5 || moving(q))) {
                    let p = OPP[q];
                    links.delta.push(d[q]);
                    links.shift.push(bouzidi::moving_wall_shift(d[q], q, u[q]));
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
}

#[cfg(test)]
mod tests {
    use super::super::Streaming;
    use super::super::tests::{advance, slit};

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
}
