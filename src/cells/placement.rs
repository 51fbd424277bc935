//! Placement: where the cells of each file start, the gap widening that clears contact, and
//! the seeded perturbation (see the module docs of [`crate::cells`]).

use super::membrane::{self, MembraneParams};
use super::{
    BranchStation, Cell, CellSystem, CellsSpec, Orientation, ShapeCache, bbox, closer_than,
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
impl CellSystem {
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
