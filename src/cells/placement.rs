//! Placement: where the cells of each file start, the gap widening that clears contact, and
//! the seeded perturbation (see the module docs of [`crate::cells`]).

use super::membrane::{self, MembraneParams};
use super::{
    BranchStation, Cell, CellFile, CellSystem, CellsSpec, ContactSpec, Orientation, ShapeCache,
    SuspensionSpec, bbox, closer_than,
};
use super::{IbPhases, ib, sys_crossings};
use crate::geometry::{Geometry, WallDistance};
use serde::Serialize;

/// A widened gap is a whole multiple of this (m): 0.01 um.
const GAP_STEP_M: f64 = 1e-8;

/// Vertical offsets (um) tried, in this order, at each candidate x before the scan moves on.
const PLACEMENT_Y_OFFSETS_UM: [f64; 21] = [
    0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.0, -2.0, 2.5, -2.5, 3.0, -3.0, 3.5, -3.5, 4.0, -4.0,
    4.5, -4.5, 5.0, -5.0,
];

/// A file whose gap [`super::CellFile::widen_gap`] widened.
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
/// A relaxed shape's nodes (long axis along x) turned as `orientation` says.
fn oriented(nodes: &[[f64; 2]], orientation: Orientation) -> Vec<[f64; 2]> {
    match orientation {
        Orientation::Flat => nodes.to_vec(),
        // rotate by +90 degrees: (x, y) -> (-y, x)
        Orientation::Upright => nodes.iter().map(|p| [-p[1], p[0]]).collect(),
        Orientation::Degrees(a) => {
            let (s, c) = a.to_radians().sin_cos();
            nodes
                .iter()
                .map(|p| [c * p[0] - s * p[1], s * p[0] + c * p[1]])
                .collect()
        }
    }
}

/// The wall distance that placement and contact read, and the clearance a placed cell keeps
/// from the walls (the contact range; zero with contact off).
fn wall_field(contact: &ContactSpec, geometry: &Geometry) -> (WallDistance, f64) {
    let g = geometry.grid;
    // The distance field is needed out to the contact range (a disabled contact's range
    // is ignored), and never beyond the box.
    let range = if contact.enabled {
        contact.range_m
    } else {
        0.0
    };
    // Computed in f64 and bounded before the conversion, so no range can overflow it.
    let band =
        ((range.max(2.0 * g.dx_m) / g.dx_m).ceil() + 3.0).min(g.nx.max(g.ny) as f64) as usize;
    let mut wall = WallDistance::new(geometry, band);
    if contact.enabled {
        wall.set_near(contact.range_m);
    }
    (wall, range)
}

/// Placement's one test, for files and suspensions alike: whether a cell at `pos` clears the
/// walls by `clearance` and every cell in `others` by the clearance (one lattice spacing at
/// least) in the periodic box of length `l`.
fn fits<'a>(
    pos: &[[f64; 2]],
    wall: &WallDistance,
    clearance: f64,
    dx_m: f64,
    l: f64,
    mut others: impl Iterator<Item = &'a [[f64; 2]]>,
) -> bool {
    pos.iter().all(|p| wall.at(p[0], p[1]).0 > clearance)
        && others.all(|c| !closer_than(pos, c, clearance.max(dx_m), l))
}

/// Random tries for each cell of a suspension before the target is given up.
const PACKING_TRIES: usize = 20_000;

/// A suspension as packed: its cells as files of one, and the hematocrit they make.
#[derive(Clone, Debug, PartialEq)]
pub struct Packed {
    pub files: Vec<CellFile>,
    /// The cells' area over the fluid's (2D).
    pub hematocrit: f64,
    /// The fluid's area (m^2) and one cell's (its relaxed shape's polygon).
    pub fluid_area_m2: f64,
    pub cell_area_m2: f64,
}

/// Pack `s` into the fluid of `geometry`: the number of cells nearest the target hematocrit,
/// each at a uniformly random centre in the box and a uniformly random angle, kept where every
/// node clears the walls and every cell placed before as [`CellSystem::place`] would have it
/// (the same `fits` test, so each lands where it was drawn), tried `PACKING_TRIES` (20 000) times per cell. The seed alone
/// sets the result. Refused (with the largest hematocrit reached) when a cell finds no room.
pub fn pack(
    s: &SuspensionSpec,
    contact: &ContactSpec,
    geometry: &Geometry,
    shapes: &mut ShapeCache,
) -> Result<Packed, String> {
    let g = geometry.grid;
    let (l, h) = (g.nx as f64 * g.dx_m, g.ny as f64 * g.dx_m);
    let shape = shapes.get(s.nodes, s.radius_m, s.reduced_area).clone();
    if !shape.converged {
        return Err(format!(
            "the equilibrium shape for s* = {} did not converge",
            s.reduced_area
        ));
    }
    let cell_area_m2 = membrane::area(&shape.nodes);
    let fluid_area_m2 = geometry.fluid_nodes() as f64 * g.dx_m * g.dx_m;
    let target = (s.hematocrit * fluid_area_m2 / cell_area_m2).round() as usize;
    if target == 0 {
        return Err(format!(
            "hematocrit {} is less than one cell in this fluid (one cell is {:.4} of it)",
            s.hematocrit,
            cell_area_m2 / fluid_area_m2
        ));
    }
    let (wall, clearance) = wall_field(contact, geometry);
    let mut rng = Lcg(s.seed ^ 0xA076_1D64_78BD_642F);
    let mut unit = || 0.5 * (rng.next_sym() + 1.0);
    let mut placed: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut files = Vec::new();
    while files.len() < target {
        let mut found = None;
        for _ in 0..PACKING_TRIES {
            let x = g.origin_m.0 + l * unit();
            let y = g.origin_m.1 + h * unit();
            let degrees = s.max_tilt_deg * (2.0 * unit() - 1.0);
            let template = oriented(&shape.nodes, Orientation::Degrees(degrees));
            // Where `place` puts a file's first cell: the same arithmetic, the same bits.
            let cx = g.origin_m.0 + (x - g.origin_m.0).rem_euclid(l);
            let pos: Vec<[f64; 2]> = template.iter().map(|p| [p[0] + cx, p[1] + y]).collect();
            if fits(
                &pos,
                &wall,
                clearance,
                g.dx_m,
                l,
                placed.iter().map(|c| &c[..]),
            ) {
                found = Some((x, y, degrees, pos));
                break;
            }
        }
        let Some((x, y, degrees, pos)) = found else {
            let reached = files.len() as f64 * cell_area_m2 / fluid_area_m2;
            return Err(format!(
                "hematocrit {} cannot be packed with seed {}: cell {} of {target} \
                 found no room in {PACKING_TRIES} tries; the largest hematocrit reached is {reached:.4} \
                 ({} cells)",
                s.hematocrit,
                s.seed,
                files.len() + 1,
                files.len()
            ));
        };
        placed.push(pos);
        files.push(s.file_at(x, y, degrees));
    }
    Ok(Packed {
        hematocrit: files.len() as f64 * cell_area_m2 / fluid_area_m2,
        files,
        fluid_area_m2,
        cell_area_m2,
    })
}

impl CellSystem {
    pub fn place(
        spec: &CellsSpec,
        geometry: &Geometry,
        station: BranchStation,
        shapes: &mut ShapeCache,
    ) -> Result<CellSystem, String> {
        let g = geometry.grid;
        let l = g.nx as f64 * g.dx_m;
        let (wall, clearance) = wall_field(&spec.contact, geometry);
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
            let template = oriented(&shape.nodes, f.orientation);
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
                        let others = cells.iter().map(|c| &c.pos[..]);
                        if fits(&pos, &wall, clearance, g.dx_m, l, others) {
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
                    passage_branches: vec![],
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
        };
        for c in &mut sys.cells {
            c.crossings = sys_crossings(c.centroid()[0], station.x_m, l);
        }

        if let Some(e) = sys.check_walls().or_else(|| sys.check_overlap()) {
            return Err(format!("initial placement: {}", e.reason));
        }
        Ok(sys)
    }
}
