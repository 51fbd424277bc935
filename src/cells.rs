//! Red blood cells in a run: placement from files of cells, per-cell state with unwrapped
//! positions, contact forces, and the per-cell observables (branch passages, transit, shape).
//!
//! Membrane mechanics live in [`crate::membrane`], the fluid coupling in [`crate::ib`]; this
//! module owns what is specific to many cells in a box: where they start, how they push each
//! other and the walls apart, and what is recorded about each.
//!
//! Contact (the repulsion between membranes and from the walls) lives in [`crate::contact`].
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

pub use crate::contact::ContactSpec;
use crate::contact::{Contact, ContactScratch, Sample, boxes_within, sample_membrane, wrap_dx};
use crate::geometry::{Geometry, WallDistance};
use crate::ib::{self, Kernel};
use crate::membrane::{self, MembraneParams};
use crate::stiffness::Stiffness;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// How a cell's long axis points at the start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Orientation {
    /// Long axis along y, across the flow (the paper's).
    #[default]
    Upright,
    /// Long axis along x.
    Flat,
}

/// A file of identical cells.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellFile {
    pub count: usize,
    /// Centre-to-centre distance along the file.
    pub gap_m: f64,
    /// Centre of the first cell.
    #[serde(default = "default_first_x")]
    pub first_x_m: f64,
    pub y_m: f64,
    /// s* = s_e / (pi r0^2).
    pub reduced_area: f64,
    /// Bending constant k_b: a number in J/m (per unit depth), or the paper's energy with the
    /// depth that converts it (`Slab(energy_j, depth_m)`, see [`crate::stiffness`]); k_l = k_b
    /// and k_s = 1e4 k_b.
    pub k_b: Stiffness,
    #[serde(default = "default_nodes")]
    pub nodes: usize,
    /// Radius of the circle the membrane is built from.
    #[serde(default = "default_radius")]
    pub radius_m: f64,
    #[serde(default)]
    pub orientation: Orientation,
    /// If neighbours `gap_m` apart would come within the contact range of each other (the
    /// paper's 3.75 um gap for its s* = 0.9 cell, 4.02 um thick), place them at the smallest
    /// gap that clears it instead, to 0.01 um, and report it ([`CellSystem::widened_gaps`]).
    /// The file keeps its line; only the spacing along it grows.
    #[serde(default)]
    pub widen_gap: bool,
}

fn default_first_x() -> f64 {
    2.5e-6
}
fn default_nodes() -> usize {
    76
}
fn default_radius() -> f64 {
    2.8e-6
}

/// Seeded random shift of every initial position.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PerturbSpec {
    pub seed: u64,
    pub max_shift_m: f64,
}

/// The `cells` section of a case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellsSpec {
    #[serde(default)]
    pub kernel: Kernel,
    #[serde(default)]
    pub contact: ContactSpec,
    pub files: Vec<CellFile>,
    #[serde(default)]
    pub perturb: PerturbSpec,
    /// A published partition to set the run's beside (`run` prints both; `summary.json`
    /// carries it): the shipped paper cases give Tables 2-3's.
    #[serde(default)]
    pub reference: Option<ReferencePartition>,
}

/// Cells counted in each daughter branch by someone else, and who.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferencePartition {
    pub source: String,
    pub upper: usize,
    pub lower: usize,
}

/// A widened gap is a whole multiple of this (m): 0.01 um.
const GAP_STEP_M: f64 = 1e-8;

/// Vertical offsets (um) tried, in this order, at each candidate x before the scan moves on.
const PLACEMENT_Y_OFFSETS_UM: [f64; 21] = [
    0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.0, -2.0, 2.5, -2.5, 3.0, -3.0, 3.5, -3.5, 4.0, -4.0,
    4.5, -4.5, 5.0, -5.0,
];

/// A file whose gap [`CellFile::widen_gap`] widened.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WidenedGap {
    pub file: usize,
    pub asked_m: f64,
    pub used_m: f64,
    /// The cell's extent along the file (x), which the gap must exceed by the clearance.
    pub cell_extent_m: f64,
}

/// The smallest centre-to-centre distance in x, in whole multiples of `step` (m), at which two
/// copies of the node set `template` come no closer than `clearance` (they lie side by side
/// along x; the periodic box plays no part).
fn smallest_clear_gap(template: &[[f64; 2]], clearance: f64, step: f64) -> f64 {
    let b = bbox(template);
    let apart = |s: f64| {
        !template.iter().any(|p| {
            template.iter().any(|q| {
                let (dx, dy) = (q[0] + s - p[0], q[1] - p[1]);
                dx * dx + dy * dy < clearance * clearance
            })
        })
    };
    // From the extent alone the two certainly clear at `width + clearance`; walk down from
    // there while they still do.
    let mut s = ((b[2] - b[0] + clearance) / step).ceil() * step;
    while s - step > 0.0 && apart(s - step) {
        s -= step;
    }
    s
}

/// Which daughter branch a cell took.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Branch {
    Upper,
    Lower,
}

/// One cell during a run.
#[derive(Clone, Debug)]
pub struct Cell {
    pub id: usize,
    pub params: MembraneParams,
    /// s* the cell was built with.
    pub reduced_area: f64,
    /// Node positions (m), unwrapped in x: a cell that went round the box twice has x > 2 L.
    pub pos: Vec<[f64; 2]>,
    /// Node forces (N/m).
    pub force: Vec<[f64; 2]>,
    /// Node velocities (m/s).
    pub vel: Vec<[f64; 2]>,
    pub start_centroid: [f64; 2],
    pub perimeter0_m: f64,
    /// Times at which the centroid crossed the branch station (x = 70 um + k L).
    pub passages_s: Vec<f64>,
    pub first_branch: Option<Branch>,
    /// Time at which the centroid had moved one box length.
    pub transit_s: Option<f64>,
    /// Largest length / thickness seen.
    pub max_deformation: f64,
    /// Largest |s - s_e| / s_e seen.
    pub area_drift_max_rel: f64,
    /// Largest spring length over its rest length seen (at the monitor's samples).
    pub max_stretch: f64,
    /// Number of branch stations crossed so far.
    crossings: i64,
    /// Centroid of `pos` (m), kept from the last move so that a crossing's time can be
    /// interpolated within the step that made it.
    centroid_m: [f64; 2],
    /// Kernel stencils of `pos`, computed when spreading and reused to interpolate.
    stencils: Vec<ib::Stencil>,
    /// This cell's spread force density (scratch, reused every step).
    patch: ib::Patch,
    /// This cell's seconds in each per-cell phase while phase timing is on
    /// ([`CellSystem::time_phases`]; `add_patches` stays zero here).
    phases: IbPhases,
}

impl Cell {
    /// The dynamic state a checkpoint keeps.
    pub fn state(&self) -> crate::checkpoint::CellState {
        crate::checkpoint::CellState {
            pos: self.pos.clone(),
            force: self.force.clone(),
            vel: self.vel.clone(),
            start_centroid: self.start_centroid,
            perimeter0_m: self.perimeter0_m,
            passages_s: self.passages_s.clone(),
            first_branch_upper: self.first_branch.map(|b| b == Branch::Upper),
            transit_s: self.transit_s,
            max_deformation: self.max_deformation,
            area_drift_max_rel: self.area_drift_max_rel,
            max_stretch: self.max_stretch,
            crossings: self.crossings,
        }
    }

    /// Put back a state from [`Cell::state`]; the node count must match.
    pub fn restore(&mut self, s: &crate::checkpoint::CellState) -> Result<(), String> {
        if s.pos.len() != self.pos.len()
            || s.force.len() != s.pos.len()
            || s.vel.len() != s.pos.len()
        {
            return Err(format!(
                "cell {}: the checkpoint has {} nodes, the case {}",
                self.id,
                s.pos.len(),
                self.pos.len()
            ));
        }
        self.pos.clone_from(&s.pos);
        self.force.clone_from(&s.force);
        self.vel.clone_from(&s.vel);
        self.start_centroid = s.start_centroid;
        self.perimeter0_m = s.perimeter0_m;
        self.passages_s.clone_from(&s.passages_s);
        self.first_branch = s
            .first_branch_upper
            .map(|u| if u { Branch::Upper } else { Branch::Lower });
        self.transit_s = s.transit_s;
        self.max_deformation = s.max_deformation;
        self.area_drift_max_rel = s.area_drift_max_rel;
        self.max_stretch = s.max_stretch;
        self.crossings = s.crossings;
        self.centroid_m = self.centroid();
        Ok(())
    }

    pub fn centroid(&self) -> [f64; 2] {
        membrane::centroid(&self.pos)
    }
    pub fn area_drift_rel(&self) -> f64 {
        (membrane::area(&self.pos) - self.params.area_eq_m2) / self.params.area_eq_m2
    }

    /// The longest spring now, over its rest length, and its index.
    pub fn stretch(&self) -> (f64, usize) {
        let n = self.pos.len();
        let mut worst = (0.0, 0);
        for i in 0..n {
            let (a, b) = (self.pos[i], self.pos[(i + 1) % n]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            // NaN compares false: a non-finite spring is the wall check's to report.
            if len > worst.0 {
                worst = (len, i);
            }
        }
        (worst.0 / self.params.l0_m, worst.1)
    }
}

/// Relaxed shapes, computed once per (nodes, radius, s*) and reused for every cell.
#[derive(Default)]
pub struct ShapeCache {
    shapes: HashMap<(usize, u64, u64), membrane::RelaxedShape>,
}

impl ShapeCache {
    pub fn get(
        &mut self,
        nodes: usize,
        radius_m: f64,
        reduced_area: f64,
    ) -> &membrane::RelaxedShape {
        self.shapes
            .entry((nodes, radius_m.to_bits(), reduced_area.to_bits()))
            .or_insert_with(|| {
                // The equilibrium shape does not depend on k_b (only the time to reach it does).
                membrane::equilibrium_shape(
                    nodes,
                    radius_m,
                    reduced_area,
                    3e-13,
                    &membrane::RelaxOptions::default(),
                )
            })
    }
    pub fn len(&self) -> usize {
        self.shapes.len()
    }
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }
}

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
    /// `y_m` (README, "Placement"): the cell and how far it is from there `(along x, along
    /// y)` in m, x the shortest way round the periodic box.
    pub placement_moves_m: Vec<(usize, [f64; 2])>,
    /// The files whose gap was widened (`widen_gap`): the file, the gap asked for and the
    /// gap used (m).
    pub widened_gaps: Vec<WidenedGap>,
    /// Whether every cell's `stencils` match its current positions.
    stencils_fresh: bool,
    /// Every cell's bounding box and the points where contact samples its membrane
    /// ([`crate::contact::sample_membrane`]), for contact (scratch, reused every step).
    boxes: Vec<[f64; 4]>,
    samples: Vec<Vec<Sample>>,
    /// Whether `boxes` and `samples` match the cells' positions: the move writes them, in
    /// parallel, so that the next spread needs no serial pass.
    snapshot_fresh: bool,
    /// Whether the phases of the step are timed, and the seconds spent adding the patches.
    timing: bool,
    add_s: f64,
}

/// Time in the cells' part of the step by phase (s), summed since [`CellSystem::time_phases`]
/// switched it on: where the immersed-boundary share goes. The per-cell phases are timed cell
/// by cell and summed over the cells, and `add_patches` row by row, so on several threads
/// each adds up the threads' times; the loop's own bookkeeping is in none. The clock is read
/// ten times per cell and step (a few ns per membrane node), so `rbcflow bench` measures this
/// on a repetition of its own, not on the timed ones.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct IbPhases {
    /// Stretch, bending and area forces (eqs. 9-12).
    pub membrane: f64,
    /// Wall and cell-cell repulsion.
    pub contact: f64,
    /// The kernel's weights and support of every node.
    pub stencils: f64,
    /// Spreading each cell's forces onto its patch.
    pub spread: f64,
    /// Summing the patches into each lattice row's force, inside the lattice pass
    /// ([`crate::ib::PatchForce`]).
    pub add_patches: f64,
    /// Interpolating the velocities, moving the nodes, copying them for the next step's
    /// contact, recording passages (and recomputing the stencils, on a step whose positions
    /// changed since the spreading).
    pub interpolate_move: f64,
}

impl IbPhases {
    /// `f` applied phase by phase to `self` and `o`.
    fn zip_with(self, o: &IbPhases, f: impl Fn(f64, f64) -> f64) -> IbPhases {
        IbPhases {
            membrane: f(self.membrane, o.membrane),
            contact: f(self.contact, o.contact),
            stencils: f(self.stencils, o.stencils),
            spread: f(self.spread, o.spread),
            add_patches: f(self.add_patches, o.add_patches),
            interpolate_move: f(self.interpolate_move, o.interpolate_move),
        }
    }

    /// The phases of `self` and `o` added.
    pub fn plus(self, o: &IbPhases) -> IbPhases {
        self.zip_with(o, |a, b| a + b)
    }

    /// Every phase times `k`.
    pub fn scaled(self, k: f64) -> IbPhases {
        self.zip_with(&self, |a, _| a * k)
    }
}

/// Run `f`, adding its wall time to `acc` if `on`.
#[inline]
fn timed<R>(on: bool, acc: &mut f64, f: impl FnOnce() -> R) -> R {
    if !on {
        return f();
    }
    let t0 = std::time::Instant::now();
    let r = f();
    *acc += t0.elapsed().as_secs_f64();
    r
}

/// Deterministic uniform numbers in [-1, 1) (64-bit LCG, Knuth's constants).
#[derive(Clone, Copy, Debug)]
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_sym(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// Axis-aligned bounding box (x unwrapped) of a node set.
fn bbox(pos: &[[f64; 2]]) -> [f64; 4] {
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

impl CellSystem {
    /// Place the cells of `spec` in `geometry`. Errors name the file, the cell and the
    /// problem; nothing is partially built.
    pub fn place(
        spec: &CellsSpec,
        geometry: &Geometry,
        station: BranchStation,
        shapes: &mut ShapeCache,
    ) -> Result<CellSystem, String> {
        let g = geometry.grid;
        let l = g.nx as f64 * g.dx_m;
        // The distance field is needed out to the contact range (a disabled contact's range
        // is ignored), and never beyond the box.
        let range = if spec.contact.enabled {
            spec.contact.range_m
        } else {
            0.0
        };
        // Computed in f64 and bounded before the conversion, so no range can overflow it.
        let band =
            ((range.max(2.0 * g.dx_m) / g.dx_m).ceil() + 3.0).min(g.nx.max(g.ny) as f64) as usize;
        let mut wall = WallDistance::new(geometry, band);
        if spec.contact.enabled {
            wall.set_near(spec.contact.range_m);
        }
        let clearance = if spec.contact.enabled {
            spec.contact.range_m
        } else {
            0.0
        };
        let mut cells: Vec<Cell> = Vec::new();
        let mut placement_moves_m = Vec::new();
        let mut widened_gaps = Vec::new();
        for (fi, f) in spec.files.iter().enumerate() {
            let shape = shapes.get(f.nodes, f.radius_m, f.reduced_area).clone();
            if !shape.converged {
                return Err(format!(
                    "cells.files[{fi}]: the equilibrium shape for s* = {} did not converge",
                    f.reduced_area
                ));
            }
            let template: Vec<[f64; 2]> = match f.orientation {
                Orientation::Flat => shape.nodes.clone(),
                // rotate by +90 degrees: (x, y) -> (-y, x)
                Orientation::Upright => shape.nodes.iter().map(|p| [-p[1], p[0]]).collect(),
            };
            let params =
                MembraneParams::paper(f.k_b.j_per_m(), f.reduced_area, f.radius_m, f.nodes);
            let mut gap = f.gap_m;
            if f.widen_gap {
                let clear = smallest_clear_gap(&template, clearance.max(g.dx_m), GAP_STEP_M);
                if clear > gap {
                    let b = bbox(&template);
                    widened_gaps.push(WidenedGap {
                        file: fi,
                        asked_m: gap,
                        used_m: clear,
                        cell_extent_m: b[2] - b[0],
                    });
                    gap = clear;
                }
            }
            let mut x = f.first_x_m;
            for k in 0..f.count {
                let id = cells.len();
                let mut placed = None;
                let mut tried = 0.0;
                'scan: while tried <= l {
                    let cx = g.origin_m.0 + (x - g.origin_m.0).rem_euclid(l);
                    for dy in PLACEMENT_Y_OFFSETS_UM {
                        let cy = f.y_m + dy * 1e-6;
                        let pos: Vec<[f64; 2]> =
                            template.iter().map(|p| [p[0] + cx, p[1] + cy]).collect();
                        let wall_ok = pos.iter().all(|p| wall.at(p[0], p[1]).0 > clearance);
                        let cells_ok = cells
                            .iter()
                            .all(|c| !closer_than(&pos, &c.pos, clearance.max(g.dx_m), l));
                        if wall_ok && cells_ok {
                            // From its spot: `first_x_m + k gap_m` (a file's later cells
                            // carry an earlier one's push along x), the shortest way round.
                            let nominal = f.first_x_m + k as f64 * gap;
                            let mx = (cx - nominal + 0.5 * l).rem_euclid(l) - 0.5 * l;
                            let my = dy * 1e-6;
                            if mx.abs() > 1e-3 * g.dx_m || my != 0.0 {
                                placement_moves_m.push((id, [mx, my]));
                            }
                            placed = Some(pos);
                            break 'scan;
                        }
                    }
                    x += 0.5 * g.dx_m;
                    tried += 0.5 * g.dx_m;
                }
                let Some(pos) = placed else {
                    return Err(format!(
                        "cells.files[{fi}]: no room for cell {k} of the file (cell {id}) anywhere on y = {} m without touching a wall or another cell",
                        f.y_m
                    ));
                };
                x += gap;
                let n = pos.len();
                let c0 = membrane::centroid(&pos);
                cells.push(Cell {
                    id,
                    params,
                    reduced_area: f.reduced_area,
                    perimeter0_m: membrane::perimeter(&pos),
                    start_centroid: c0,
                    pos,
                    force: vec![[0.0; 2]; n],
                    vel: vec![[0.0; 2]; n],
                    passages_s: vec![],
                    first_branch: None,
                    transit_s: None,
                    max_deformation: 0.0,
                    area_drift_max_rel: 0.0,
                    max_stretch: 0.0,
                    crossings: 0,
                    centroid_m: c0,
                    stencils: Vec::new(),
                    patch: ib::Patch::default(),
                    phases: IbPhases::default(),
                });
            }
        }
        if spec.perturb.max_shift_m > 0.0 {
            let mut rng = Lcg(spec.perturb.seed ^ 0x9E37_79B9_7F4A_7C15);
            for c in &mut cells {
                let (sx, sy) = (
                    spec.perturb.max_shift_m * rng.next_sym(),
                    spec.perturb.max_shift_m * rng.next_sym(),
                );
                for p in &mut c.pos {
                    p[0] += sx;
                    p[1] += sy;
                }
                c.start_centroid = c.centroid();
                c.centroid_m = c.start_centroid;
            }
        }
        let mut sys = CellSystem {
            cells,
            kernel: spec.kernel,
            contact: spec.contact,
            wall,
            box_length_m: l,
            x0_m: g.origin_m.0,
            station,
            placement_moves_m,
            widened_gaps,
            stencils_fresh: false,
            snapshot_fresh: false,
            boxes: vec![],
            samples: vec![],
            timing: false,
            add_s: 0.0,
        };
        for c in &mut sys.cells {
            c.crossings = sys_crossings(c.centroid()[0], station.x_m, l);
        }

        if let Some(e) = sys.check_walls().or_else(|| sys.check_overlap()) {
            return Err(format!("initial placement: {}", e.reason));
        }
        Ok(sys)
    }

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
                let mut again = Vec::new();
                sample_membrane(&c.pos, c.params.l0_m, &mut again);
                again == *s
            }));
            return;
        }
        for (c, (s, b)) in self.cells.iter().zip(snapshot_slots(
            self.cells.len(),
            &mut self.samples,
            &mut self.boxes,
        )) {
            sample_membrane(&c.pos, c.params.l0_m, s);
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
        let contact = self.contact.enabled.then(|| Contact {
            spec: self.contact,
            wall: &self.wall,
            box_length_m: self.box_length_m,
            boxes: &self.boxes,
            samples: &self.samples,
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

    /// Whether the phases are being timed ([`CellSystem::time_phases`]).
    pub fn timing_phases(&self) -> bool {
        self.timing
    }

    /// Add `s` seconds (the threads' time) to the assembly of the lattice rows from the
    /// patches, a phase that runs inside the lattice pass ([`ib::PatchForce`]).
    pub fn add_assembly_seconds(&mut self, s: f64) {
        if self.timing {
            self.add_s += s;
        }
    }

    /// Start timing the phases of the step (`on`), from zero, or stop.
    pub fn time_phases(&mut self, on: bool) {
        self.timing = on;
        self.add_s = 0.0;
        for c in &mut self.cells {
            c.phases = IbPhases::default();
        }
    }

    /// The phases' seconds since [`CellSystem::time_phases`] switched timing on, each summed
    /// over the cells or rows (on several threads, the threads' times added up).
    pub fn phases(&self) -> IbPhases {
        let p = IbPhases {
            add_patches: self.add_s,
            ..Default::default()
        };
        self.cells.iter().fold(p, |p, c| p.plus(&c.phases))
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
            for (p, v) in c.pos.iter_mut().zip(c.vel.iter_mut()) {
                v[0] *= vel_scale;
                v[1] *= vel_scale;
                p[0] += dt_s * v[0];
                p[1] += dt_s * v[1];
            }
            if let Some((samples, b)) = slot {
                sample_membrane(&c.pos, c.params.l0_m, samples);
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
                c.crossings = k;
                c.passages_s.push(t);
                if c.first_branch.is_none() {
                    c.first_branch = Some(if cen[1] > station.split_y_m {
                        Branch::Upper
                    } else {
                        Branch::Lower
                    });
                }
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
    samples: &'a mut Vec<Vec<Sample>>,
    boxes: &'a mut Vec<[f64; 4]>,
) -> Vec<(&'a mut Vec<Sample>, &'a mut [f64; 4])> {
    samples.resize_with(cells, Vec::new);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::{Case, Scene};

    /// The contact forces of every cell with nothing skipped: every point of the membrane
    /// looked up in the wall distance, every other cell's every point visited. It samples the
    /// membranes and takes each pair's periodic image and the force formulas as
    /// [`Contact::gather`] does (so it checks the skipping, not those).
    fn contact_by_brute_force(sys: &CellSystem, ci: usize) -> Vec<[f64; 2]> {
        use crate::contact::{Sample, pair_push, sample_membrane, wall_push};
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

    /// The snapshot contact reads is every cell's current nodes and box: after a move (which
    /// writes it), and after the nodes are changed by hand and `positions_changed` is called
    /// (which makes the next spread copy them), with rings of two node counts.
    #[test]
    fn the_contact_snapshot_follows_the_nodes() {
        let mut case = Case::parse(include_str!("../cases/paper/asym_hct16.ron"), "hct")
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
                let mut want = Vec::new();
                sample_membrane(&c.pos, c.params.l0_m, &mut want);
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
        let hct80 = include_str!("../cases/paper/asym_hct80.ron");
        check_contact_search(hct80, None, false);
        // Every other cell one box length on: its neighbours meet it through the periodic
        // image, not side by side.
        check_contact_search(hct80, None, true);
        // (At this range 80 cells do not fit: placement keeps them a range apart.)
        check_contact_search(
            include_str!("../cases/paper/asym_hct16.ron"),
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
        let contact = Contact {
            spec: sys.contact,
            wall: &sys.wall,
            box_length_m: sys.box_length_m,
            boxes: &sys.boxes,
            samples: &sys.samples,
        };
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
