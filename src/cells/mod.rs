//! Red blood cells in a run: placement from files of cells, per-cell state with unwrapped
//! positions, contact forces, and the per-cell observables (branch passages, transit, shape).
//!
//! Membrane mechanics live in [`crate::cells::membrane`], the fluid coupling in [`crate::cells::ib`]; this
//! module owns what is specific to many cells in a box: where they start, how they push each
//! other and the walls apart, and what is recorded about each.
//!
//! Contact (the repulsion between membranes and from the walls) lives in [`crate::cells::contact`].
//!
//! # Placement
//!
//! A file of cells starts at `first_x_m` on the line `y = y_m` and steps by `gap_m` in +x,
//! wrapping periodically. A candidate position whose cell would come within `r_c` of a wall or
//! of an already placed cell is first tried at vertical offsets of 0.5, 1, ..., 5 um (up, then
//! down), then moved forward in x by `dx / 2`, until it fits (one box length at most, else the
//! case is refused). Files whose cells fit on their line (8, 16 and 44 cells of the paper's
//! cases) are therefore exactly the paper's files wherever the inlet has room; 80 cells need
//! the offsets. The scan is deterministic; the optional seeded perturbation
//! (`cells.perturb`) then shifts every cell by a uniform random offset of at most
//! `max_shift_m` in x and y. Files are placed in order.

mod cell;
pub mod contact;
pub mod ib;
pub mod membrane;
mod nodes;
mod placement;
mod spec;
pub mod stiffness;
mod timing;

pub use cell::{Branch, Cell, CellState, ShapeCache};
use nodes::{bbox, move_nodes};
pub use placement::{Lcg, Packed, WidenedGap, pack};
pub use spec::{CellFile, CellsSpec, Orientation, PerturbSpec, ReferencePartition, SuspensionSpec};
pub use timing::IbPhases;
use timing::timed;

pub use crate::cells::contact::ContactSpec;
use crate::cells::contact::{Contact, ContactScratch, MembraneSamples, boxes_within, wrap_dx};
use crate::geometry::WallDistance;
use ib::Kernel;

/// Where the branch decision is taken.
#[derive(Clone, Copy, Debug)]
pub struct BranchStation {
    pub x_m: f64,
    pub split_y_m: f64,
}

/// All cells of a run, with what they need to interact.
#[derive(Clone, Debug)]
pub struct CellSystem {
    /// The cells. Whoever moves their nodes other than through
    /// [`CellSystem::interpolate_and_move`] calls [`CellSystem::positions_changed`] first
    /// ([`crate::sim::Simulation::cells_mut`] does), or contact reads the nodes of before.
    pub cells: Vec<Cell>,
    pub kernel: Kernel,
    /// The contact model and the wall distances. Private: the distances' near-wall flags are
    /// built for the contact range (`WallDistance::set_near`), and must not outlive a change
    /// of it.
    contact: ContactSpec,
    wall: WallDistance,
    pub box_length_m: f64,
    pub x0_m: f64,
    pub station: BranchStation,
    /// The cells placed away from their spot on their file's line, `first_x_m + k gap_m` on
    /// `y_m` (docs/model.md, "Placement"): the cell and how far it is from there `(along x, along
    /// y)` in m, x the shortest way round the periodic box.
    pub placement_moves_m: Vec<(usize, [f64; 2])>,
    /// The files whose gap was widened (`widen_gap`): the file, the gap asked for and the
    /// gap used (m).
    pub widened_gaps: Vec<WidenedGap>,
    /// Whether every cell's `stencils` match its current positions.
    stencils_fresh: bool,
    /// Every cell's bounding box and the points where contact samples its membrane
    /// ([`crate::cells::contact::sample_membrane`]), for contact (scratch, reused every step).
    boxes: Vec<[f64; 4]>,
    samples: Vec<MembraneSamples>,
    /// Whether `boxes` and `samples` match the cells' positions: the move writes them, in
    /// parallel, so that the next spread needs no serial pass.
    snapshot_fresh: bool,
    /// Whether the per-cell phases of the step are timed ([`CellSystem::time_phases`]).
    timing: bool,
}

impl CellSystem {
    /// Place the cells of `spec` in `geometry`. Errors name the file, the cell and the
    /// problem; nothing is partially built.
    pub fn node_count(&self) -> usize {
        self.cells.iter().map(|c| c.pos.len()).sum()
    }

    /// Sum of the cells' target areas (m^2).
    pub fn cell_area_m2(&self) -> f64 {
        self.cells.iter().map(|c| c.params.area_eq_m2).sum()
    }

    /// Forget what was derived from the positions (the stencils, the contact snapshot): to be
    /// called before the cells' positions are changed other than by
    /// [`CellSystem::interpolate_and_move`].
    pub fn positions_changed(&mut self) {
        self.stencils_fresh = false;
        self.snapshot_fresh = false;
    }

    /// Sample every cell's membrane and take its bounding box for [`Contact`] (nothing if
    /// contact is off, or if the last move already did).
    fn snapshot_for_contact(&mut self) {
        let fresh = std::mem::replace(&mut self.snapshot_fresh, false);
        if !self.contact.enabled {
            return;
        }
        if fresh {
            // Left by the move; positions changed since then without `positions_changed` would
            // make contact read stale points.
            debug_assert!(self.cells.iter().zip(&self.samples).all(|(c, s)| {
                let mut again = MembraneSamples::default();
                again.fill(&c.pos, c.params.l0_m);
                again == *s
            }));
            return;
        }
        for (c, (s, b)) in self.cells.iter().zip(snapshot_slots(
            self.cells.len(),
            &mut self.samples,
            &mut self.boxes,
        )) {
            s.fill(&c.pos, c.params.l0_m);
            *b = bbox(&c.pos);
        }
    }

    /// Steps 1 and 2 of a time step, in one pass over the cells: the membrane forces (eqs.
    /// 9-12) plus the contact forces into each cell's `force`, then the spread of those forces,
    /// scaled by `scale` (N/m^3 -> lattice), onto each cell's patch; `rows` (one flag per
    /// lattice row) then flags the rows the patches cover. The lattice pass reads the patches
    /// ([`CellSystem::patches`]) through [`ib::PatchForce`].
    ///
    /// A cell's forces depend only on positions: its own, and for contact the other cells',
    /// read from a copy taken before the pass. Each cell sums what it receives in a fixed
    /// order and spreads onto its own patch, and the patches are summed onto each lattice row
    /// in cell order, so running cells in parallel changes nothing in the result.
    pub fn forces_and_spread(
        &mut self,
        grid: &crate::geometry::Grid,
        scale: f64,
        rows: &mut [bool],
    ) {
        let parallel = self.node_count() >= PARALLEL_NODES;
        self.snapshot_for_contact();
        let contact = self.contact.enabled.then(|| {
            Contact::new(
                self.contact,
                &self.wall,
                self.box_length_m,
                &self.boxes,
                &self.samples,
            )
        });
        let (kernel, on) = (self.kernel, self.timing);
        for_each_cell(&mut self.cells, parallel, |ci, c| {
            // One scratch per worker thread, not per cell: it stays in L1 from one cell to the
            // next, where 80 cells' own scratch would come in from memory every step.
            thread_local! {
                static SCRATCH: std::cell::RefCell<Scratch> = Default::default();
            }
            let IbPhases {
                membrane: t_membrane,
                contact: t_contact,
                stencils: t_stencils,
                spread: t_spread,
                ..
            } = &mut c.phases;
            SCRATCH.with(|s| {
                let (scratch, extra, near) = &mut *s.borrow_mut();
                timed(on, t_membrane, || {
                    membrane::forces_with(&c.params, &c.pos, &mut c.force, scratch)
                });
                if let Some(contact) = &contact {
                    timed(on, t_contact, || {
                        contact.gather(ci, c.pos.len(), extra, near);
                        for (f, e) in c.force.iter_mut().zip(extra.iter()) {
                            f[0] += e[0];
                            f[1] += e[1];
                        }
                    });
                }
            });
            timed(on, t_stencils, || {
                ib::stencils(kernel, grid, &c.pos, &mut c.stencils)
            });
            timed(on, t_spread, || {
                c.patch.spread(grid, &c.stencils, &c.force, scale)
            });
        });
        self.stencils_fresh = true;
        ib::covered_rows(self.cells.iter().map(|c| &c.patch), rows);
    }

    /// The cells' patches, in cell order: the force field of the last
    /// [`CellSystem::forces_and_spread`], for [`ib::PatchForce`].
    pub fn patches(&self) -> Vec<&ib::Patch> {
        self.cells.iter().map(|c| &c.patch).collect()
    }

    /// Start timing the phases of the step (`on`), from zero, or stop.
    pub fn time_phases(&mut self, on: bool) {
        self.timing = on;
        for c in &mut self.cells {
            c.phases = IbPhases::default();
        }
    }

    /// The per-cell phases' seconds since [`CellSystem::time_phases`] switched timing on, each
    /// summed over the cells (on several threads, the threads' times added up).
    /// `add_patches` runs inside the lattice pass and is zero here: the benchmark, which times
    /// the rows of that pass, fills it in ([`crate::study::bench::time_ib_phases`]).
    pub fn phases(&self) -> IbPhases {
        (self.cells.iter()).fold(IbPhases::default(), |p, c| p.plus(&c.phases))
    }

    /// Interpolate node velocities from `ux`, `uy` (lattice units, times `vel_scale` gives
    /// m/s), move every node by explicit Euler over `dt_s` (eq. 8), and record the branch
    /// passages and transits of the step that ends at time `t_s`, their times interpolated
    /// linearly within it. With contact on, each cell also writes its new nodes and box into
    /// the snapshot the next [`CellSystem::forces_and_spread`] reads, which then makes no copy.
    pub fn interpolate_and_move(
        &mut self,
        grid: &crate::geometry::Grid,
        ux: &[f64],
        uy: &[f64],
        vel_scale: f64,
        dt_s: f64,
        t_s: f64,
    ) {
        let kernel = self.kernel;
        let l = self.box_length_m;
        let station = self.station;
        let parallel = self.node_count() >= PARALLEL_NODES;
        let fresh = self.stencils_fresh;
        self.stencils_fresh = false;
        let on = self.timing;
        // Each cell also samples its new nodes and takes its box for the next step's contact,
        // while they are in its core's cache: the snapshot costs no serial pass.
        let snapshot = self
            .contact
            .enabled
            .then(|| snapshot_slots(self.cells.len(), &mut self.samples, &mut self.boxes));
        self.snapshot_fresh = snapshot.is_some();
        let slots: Vec<_> = match snapshot {
            Some(v) => v.into_iter().map(Some).collect(),
            None => self.cells.iter().map(|_| None).collect(),
        };
        for_each_cell_with(&mut self.cells, slots, parallel, |_, c, slot| {
            let t0 = on.then(std::time::Instant::now);
            if !fresh {
                ib::stencils(kernel, grid, &c.pos, &mut c.stencils);
            }
            ib::interpolate_stencils(grid, ux, uy, &c.stencils, &mut c.vel);
            move_nodes(&mut c.pos, &mut c.vel, vel_scale, dt_s);
            if let Some((samples, b)) = slot {
                samples.fill(&c.pos, c.params.l0_m);
                *b = bbox(&c.pos);
            }
            let before = c.centroid_m;
            let cen = c.centroid();
            c.centroid_m = cen;
            // The time within this step at which the centroid, moving in a straight line
            // from `before` to `cen`, reached x = `at`: passage and transit times are not
            // rounded up to the step's end (which would be an O(dt) error in every speed).
            let crossed_at = |at: f64| {
                let dx = cen[0] - before[0];
                let frac = if dx > 0.0 {
                    ((at - before[0]) / dx).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                t_s - dt_s * (1.0 - frac)
            };
            let k = sys_crossings(cen[0], station.x_m, l);
            // A centroid crosses the station at most once per step in any flow the lattice
            // can carry (more is a box length per step). Only a membrane that has blown up
            // since the last stability check jumps further, and the next check stops the
            // run: record one passage for the jump, not one per box length, so that a
            // runaway position cannot fill the memory with passages.
            if c.crossings < k {
                let t = if k == c.crossings + 1 {
                    crossed_at(station.x_m + (k - 1) as f64 * l)
                } else {
                    t_s
                };
                let branch = if cen[1] > station.split_y_m {
                    Branch::Upper
                } else {
                    Branch::Lower
                };
                c.crossings = k;
                c.passages_s.push(t);
                c.passage_branches.push(branch);
                c.first_branch.get_or_insert(branch);
            }
            if c.transit_s.is_none() && cen[0] - c.start_centroid[0] >= l {
                c.transit_s = Some(crossed_at(c.start_centroid[0] + l));
            }
            if let Some(t0) = t0 {
                c.phases.interpolate_move += t0.elapsed().as_secs_f64();
            }
        });
    }

    /// Update the shape observables (deformation, area drift, stretch); run when observers
    /// are due.
    pub fn observe_shapes(&mut self) {
        for c in &mut self.cells {
            c.max_stretch = c.max_stretch.max(c.stretch().0);
            let (len, thick) = membrane::length_thickness(&c.pos);
            if thick > 0.0 {
                c.max_deformation = c.max_deformation.max(len / thick);
            }
            c.area_drift_max_rel = c.area_drift_max_rel.max(c.area_drift_rel().abs());
        }
    }

    /// Whether every cell has made its first passage through the branch station.
    pub fn all_passed(&self) -> bool {
        self.cells.iter().all(|c| c.first_branch.is_some())
    }

    /// `p` with its x wrapped into the box.
    fn in_box(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.x0_m + (p[0] - self.x0_m).rem_euclid(self.box_length_m),
            p[1],
        ]
    }

    /// The first membrane node found inside a wall.
    pub fn check_walls(&self) -> Option<CellFault> {
        for c in &self.cells {
            for (k, p) in c.pos.iter().enumerate() {
                if !(p[0].is_finite() && p[1].is_finite()) {
                    return Some(CellFault {
                        reason: format!("cell {} node {k} has a non-finite position", c.id),
                        at_m: None,
                    });
                }
                let (y_lo, y_hi) = self.wall.y_range_m();
                if p[1] <= y_lo || p[1] >= y_hi {
                    return Some(CellFault {
                        reason: format!(
                            "cell {} node {k} at y = {:.4e} m is inside a wall: outside the box \
                             ({y_lo:.4e} to {y_hi:.4e} m), whose y edges are walls",
                            c.id, p[1]
                        ),
                        at_m: Some(self.in_box(*p)),
                    });
                }
                let (d, _) = self.wall.at(p[0], p[1]);
                if d <= 0.0 {
                    let at = self.in_box(*p);
                    return Some(CellFault {
                        reason: format!(
                            "cell {} node {k} at ({:.4e}, {:.4e}) m is inside a wall",
                            c.id, at[0], at[1]
                        ),
                        at_m: Some(at),
                    });
                }
            }
        }
        None
    }

    /// A spring stretched beyond `factor` times its rest length (placed at its middle): the
    /// Hookean membrane is past the range it models (`monitor.max_stretch`). Not a blow-up.
    pub fn check_stretch(&self, factor: f64) -> Option<CellFault> {
        for c in &self.cells {
            let (stretch, i) = c.stretch();
            if stretch > factor {
                let n = c.pos.len();
                let (a, b) = (c.pos[i], c.pos[(i + 1) % n]);
                let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
                return Some(CellFault {
                    reason: format!(
                        "cell {} spring {i} stretched to {stretch:.2} rest lengths, beyond \
                         monitor.max_stretch = {factor}",
                        c.id,
                    ),
                    at_m: mid.iter().all(|v| v.is_finite()).then(|| self.in_box(mid)),
                });
            }
        }
        None
    }

    /// Two cells whose membranes overlap (a node of one inside the other), placed at the
    /// first such node.
    pub fn check_overlap(&self) -> Option<CellFault> {
        let l = self.box_length_m;
        for (i, a) in self.cells.iter().enumerate() {
            let ba = bbox(&a.pos);
            for b in &self.cells[i + 1..] {
                let Some(shift) = boxes_within(ba, bbox(&b.pos), 0.0, l) else {
                    continue;
                };
                let inside = a
                    .pos
                    .iter()
                    .find(|p| inside_polygon([p[0] + shift, p[1]], &b.pos))
                    .or_else(|| {
                        b.pos
                            .iter()
                            .find(|p| inside_polygon([p[0] - shift, p[1]], &a.pos))
                    });
                if let Some(p) = inside {
                    return Some(CellFault {
                        reason: format!("cells {} and {} overlap", a.id, b.id),
                        at_m: Some(self.in_box(*p)),
                    });
                }
            }
        }
        None
    }
}

/// What a cell check found: the message, naming the cell, and where (m, x in the box), when
/// the place is a number.
#[derive(Clone, Debug, PartialEq)]
pub struct CellFault {
    pub reason: String,
    pub at_m: Option<[f64; 2]>,
}

/// A worker's scratch for one cell's forces: the membrane's, the contact forces, and the
/// contact's own.
type Scratch = (membrane::ForceScratch, Vec<[f64; 2]>, ContactScratch);

/// Below this many membrane nodes, per-cell work runs serially: a rayon dispatch costs more
/// than it saves. The result is the same either way.
const PARALLEL_NODES: usize = 2048;

/// Every cell's slot in the contact snapshot (its membrane's points and its bounding box), in
/// cell order, for the caller to fill.
fn snapshot_slots<'a>(
    cells: usize,
    samples: &'a mut Vec<MembraneSamples>,
    boxes: &'a mut Vec<[f64; 4]>,
) -> Vec<(&'a mut MembraneSamples, &'a mut [f64; 4])> {
    samples.resize_with(cells, Default::default);
    boxes.resize(cells, [0.0; 4]);
    samples.iter_mut().zip(boxes.iter_mut()).collect()
}

/// `f(index, cell)` for every cell, in parallel or not.
fn for_each_cell(cells: &mut [Cell], parallel: bool, f: impl Fn(usize, &mut Cell) + Sync + Send) {
    let units = vec![(); cells.len()];
    for_each_cell_with(cells, units, parallel, |k, c, ()| f(k, c));
}

/// `f(index, cell, item)` for every cell and the item of `items` with its index, in parallel
/// or not.
fn for_each_cell_with<X: Send>(
    cells: &mut [Cell],
    items: Vec<X>,
    parallel: bool,
    f: impl Fn(usize, &mut Cell, X) + Sync + Send,
) {
    use rayon::prelude::*;
    assert_eq!(items.len(), cells.len(), "one item per cell");
    if parallel {
        cells
            .par_iter_mut()
            .zip(items)
            .enumerate()
            .for_each(|(k, (c, x))| f(k, c, x));
    } else {
        cells
            .iter_mut()
            .zip(items)
            .enumerate()
            .for_each(|(k, (c, x))| f(k, c, x));
    }
}

/// Number of branch stations `x_b + k L` at or left of `x` (k >= 0 counted from x_b).
fn sys_crossings(x: f64, xb: f64, l: f64) -> i64 {
    (((x - xb) / l).floor() as i64).saturating_add(1)
}

/// Whether two node sets come closer than `r` (minimal image in x).
fn closer_than(a: &[[f64; 2]], b: &[[f64; 2]], r: f64, l: f64) -> bool {
    if boxes_within(bbox(a), bbox(b), r, l).is_none() {
        return false;
    }
    let r2 = r * r;
    a.iter().any(|p| {
        b.iter().any(|q| {
            let dx = wrap_dx(p[0] - q[0], l);
            let dy = p[1] - q[1];
            dx * dx + dy * dy < r2
        })
    })
}

/// Whether point `p` is inside polygon `poly` (even-odd rule).
fn inside_polygon(p: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::nodes::bbox_serial;
    use super::*;
    use crate::case::{Case, Scene};

    /// The contact forces of every cell with nothing skipped: every point of the membrane
    /// looked up in the wall distance, every other cell's every point visited. It samples the
    /// membranes and takes each pair's periodic image and the force formulas as
    /// [`Contact::gather`] does (so it checks the skipping, not those).
    fn contact_by_brute_force(sys: &CellSystem, ci: usize) -> Vec<[f64; 2]> {
        use crate::cells::contact::{Sample, pair_push, sample_membrane, wall_push};
        let (spec, l) = (&sys.contact, sys.box_length_m);
        let rc = spec.range_m;
        let pos = &sys.cells[ci].pos;
        let n = pos.len();
        let mut out = vec![[0.0; 2]; n];
        let add = |out: &mut Vec<[f64; 2]>, a: &Sample, f: [f64; 2]| {
            out[a.node][0] += (1.0 - a.t) * f[0];
            out[a.node][1] += (1.0 - a.t) * f[1];
            if a.t != 0.0 {
                out[(a.node + 1) % n][0] += a.t * f[0];
                out[(a.node + 1) % n][1] += a.t * f[1];
            }
        };
        let (mut mine, mut theirs) = (Vec::new(), Vec::new());
        sample_membrane(pos, sys.cells[ci].params.l0_m, &mut mine);
        for a in &mine {
            let (d, nrm) = sys.wall.at(a.p[0], a.p[1]);
            if let Some(push) = wall_push(spec, d, nrm) {
                add(&mut out, a, [a.w * push[0], a.w * push[1]]);
            }
        }
        let me = bbox(pos);
        for (oj, other) in sys.cells.iter().enumerate() {
            if oj == ci {
                continue;
            }
            sample_membrane(&other.pos, other.params.l0_m, &mut theirs);
            let ob = bbox(&other.pos);
            let (ca, cb) = (0.5 * (me[0] + me[2]), 0.5 * (ob[0] + ob[2]));
            let shift = wrap_dx(ca - cb, l) - (ca - cb);
            let one_image = (me[2] - me[0]) + (ob[2] - ob[0]) + 2.0 * rc < 0.5 * l;
            for a in &mine {
                for b in &theirs {
                    let dx = if one_image {
                        a.p[0] + shift - b.p[0]
                    } else {
                        wrap_dx(a.p[0] - b.p[0], l)
                    };
                    if let Some(push) = pair_push(spec, dx, a.p[1] - b.p[1]) {
                        let w = a.w * b.w;
                        add(&mut out, a, [w * push[0], w * push[1]]);
                    }
                }
            }
        }
        out
    }

    /// The box of interleaved runs is the box taken node by node, to the bit: with NaN
    /// nodes, zero coordinates of either sign, and node counts around the run length.
    #[test]
    fn the_box_equals_the_node_by_node_box() {
        let mut lcg = Lcg(11);
        for n in [0, 1, 7, 8, 9, 76, 150] {
            let mut pos: Vec<[f64; 2]> = (0..n)
                .map(|_| [40e-6 * lcg.next_sym(), 20e-6 + 5e-6 * lcg.next_sym()])
                .collect();
            let same = |pos: &[[f64; 2]]| {
                bbox(pos).map(f64::to_bits) == bbox_serial(pos).map(f64::to_bits)
            };
            assert!(same(&pos), "{n} nodes");
            if n > 3 {
                pos[1][0] = f64::NAN;
                assert!(same(&pos), "{n} nodes, one NaN");
                pos[2] = [-0.0, 0.0];
                pos[3] = [0.0, -0.0];
                assert!(same(&pos), "{n} nodes, zeros");
            }
        }
    }

    /// The snapshot contact reads is every cell's current nodes and box: after a move (which
    /// writes it), and after the nodes are changed by hand and `positions_changed` is called
    /// (which makes the next spread copy them), with rings of two node counts.
    #[test]
    fn the_contact_snapshot_follows_the_nodes() {
        let mut case = Case::parse(include_str!("../../cases/paper/asym_hct16.ron"), "hct")
            .expect("the shipped case parses");
        case.lattice.dx_m = 0.5e-6;
        case.cells.as_mut().expect("the case has cells").files[1].nodes = 50;
        let scene = Scene::new(case, "test").expect("the case is valid");
        let g = scene.geometry.grid;
        let mut sim = crate::sim::Simulation::<f64>::new(scene);
        let sys = sim.cells_mut().expect("the case has cells");
        let n = g.nx * g.ny;
        let mut rows = vec![false; g.ny];
        let (ux, uy) = (vec![1e-3; n], vec![-2e-4; n]);
        let matches = |sys: &CellSystem| {
            sys.cells.iter().enumerate().all(|(k, c)| {
                let mut want = MembraneSamples::default();
                want.fill(&c.pos, c.params.l0_m);
                sys.samples[k] == want && sys.boxes[k] == bbox(&c.pos)
            })
        };
        sys.forces_and_spread(&g, 1.0, &mut rows);
        assert!(matches(sys) && !sys.snapshot_fresh);
        sys.interpolate_and_move(&g, &ux, &uy, 1.0, 1e-6, 0.0);
        assert!(
            sys.snapshot_fresh && matches(sys),
            "the move leaves the snapshot"
        );
        for p in &mut sys.cells[3].pos {
            p[0] += 0.1e-6;
        }
        sys.positions_changed();
        assert!(!sys.snapshot_fresh && !sys.stencils_fresh);
        sys.forces_and_spread(&g, 1.0, &mut rows);
        assert!(matches(sys), "the spread copies the nodes changed by hand");
    }

    /// The searches that pass over cells and pairs out of range skip nothing that counts: on
    /// cells crowded together and pushed against the walls and each other, the contact forces
    /// equal the brute-force sums to the bit: 80 cells at the default range, and 16 at a range
    /// of several spacings (where the wall distance field is sampled furthest out).
    #[test]
    fn contact_search_skips_only_what_is_out_of_range() {
        let hct80 = include_str!("../../cases/paper/asym_hct80.ron");
        check_contact_search(hct80, None, false);
        // Every other cell one box length on: its neighbours meet it through the periodic
        // image, not side by side.
        check_contact_search(hct80, None, true);
        // (At this range 80 cells do not fit: placement keeps them a range apart.)
        check_contact_search(
            include_str!("../../cases/paper/asym_hct16.ron"),
            Some(2.4e-6),
            false,
        );
    }

    fn check_contact_search(case_ron: &str, range_m: Option<f64>, odd_one_box_on: bool) {
        let mut case = Case::parse(case_ron, "hct").expect("the shipped case parses");
        case.lattice.dx_m = 0.5e-6;
        if let Some(r) = range_m {
            case.cells
                .as_mut()
                .expect("the case has cells")
                .contact
                .range_m = r;
        }
        let scene = Scene::new(case, "test").expect("the case is valid");
        let mut sim = crate::sim::Simulation::<f64>::new(scene);
        let sys = sim.cells_mut().expect("the case has cells");
        // Squeeze: every cell moves towards its left neighbour, and every other one towards
        // the nearer parent wall, the others towards the axis (and the other file), by
        // seeded amounts, so that walls and neighbours on every side come within the contact
        // range (some nodes end up inside a wall or another cell, which the search must see).
        let mut lcg = Lcg(7);
        let l = sys.box_length_m;
        for (k, c) in sys.cells.iter_mut().enumerate() {
            let cen = c.centroid();
            let outward = if cen[1] < 20e-6 { -1.0 } else { 1.0 };
            let toward_wall = if k % 2 == 0 { outward } else { -outward };
            let (sx, sy) = (
                -0.6e-6 * (1.0 + lcg.next_sym()),
                1.2e-6 * (1.0 + lcg.next_sym()),
            );
            let image = if odd_one_box_on && k % 2 == 1 { l } else { 0.0 };
            for p in &mut c.pos {
                p[0] += sx + image;
                p[1] += toward_wall * sy;
            }
        }
        sys.snapshot_for_contact();
        let contact = Contact::new(
            sys.contact,
            &sys.wall,
            sys.box_length_m,
            &sys.boxes,
            &sys.samples,
        );
        let (mut in_range, mut total) = (0, 0);
        let (mut got, mut scratch) = (Vec::new(), ContactScratch::default());
        for ci in 0..sys.cells.len() {
            contact.gather(ci, sys.cells[ci].pos.len(), &mut got, &mut scratch);
            let want = contact_by_brute_force(sys, ci);
            assert_eq!(got.len(), want.len());
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    g[0].to_bits() == w[0].to_bits() && g[1].to_bits() == w[1].to_bits(),
                    "range {range_m:?} ({odd_one_box_on}), cell {ci} node {k}: search {g:?}, \
                     brute force {w:?}"
                );
                total += 1;
                if w[0] != 0.0 || w[1] != 0.0 {
                    in_range += 1;
                }
            }
        }
        // The squeeze must bring a fair share of nodes into range and leave a fair share out
        // of it, else the skipping is not exercised.
        assert!(
            in_range * 20 > total && (total - in_range) * 20 > total,
            "range {range_m:?}: {in_range} of {total} nodes feel a contact force"
        );
    }
}
