//! One cell in a run: its membrane's state with unwrapped positions, its records (passages,
//! transit, deformation, stretch), its checkpointed state, and the cache of relaxed shapes.

use super::IbPhases;
use super::ib;
use super::membrane::{self, MembraneParams};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// One membrane's dynamic state.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CellState {
    pub pos: Vec<[f64; 2]>,
    pub force: Vec<[f64; 2]>,
    pub vel: Vec<[f64; 2]>,
    pub start_centroid: [f64; 2],
    pub perimeter0_m: f64,
    pub passages_s: Vec<f64>,
    /// The branch of each passage, `true` upper (one per `passages_s`).
    pub passages_upper: Vec<bool>,
    /// `Some(true)` upper, `Some(false)` lower.
    pub first_branch_upper: Option<bool>,
    pub transit_s: Option<f64>,
    pub max_deformation: f64,
    pub area_drift_max_rel: f64,
    pub max_stretch: f64,
    pub crossings: i64,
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
    /// The branch each passage of `passages_s` took: the side of `split_y_m` the centroid was
    /// on when it crossed.
    pub passage_branches: Vec<Branch>,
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
    pub(super) crossings: i64,
    /// Centroid of `pos` (m), kept from the last move so that a crossing's time can be
    /// interpolated within the step that made it.
    pub(super) centroid_m: [f64; 2],
    /// Kernel stencils of `pos`, computed when spreading and reused to interpolate.
    pub(super) stencils: Vec<ib::Stencil>,
    /// This cell's spread force density (scratch, reused every step).
    pub(super) patch: ib::Patch,
    /// This cell's seconds in each per-cell phase while phase timing is on
    /// ([`CellSystem::time_phases`]; `add_patches` stays zero here).
    pub(super) phases: IbPhases,
}

impl Cell {
    /// The dynamic state a checkpoint keeps.
    pub fn state(&self) -> CellState {
        CellState {
            pos: self.pos.clone(),
            force: self.force.clone(),
            vel: self.vel.clone(),
            start_centroid: self.start_centroid,
            perimeter0_m: self.perimeter0_m,
            passages_s: self.passages_s.clone(),
            passages_upper: (self.passage_branches.iter())
                .map(|&b| b == Branch::Upper)
                .collect(),
            first_branch_upper: self.first_branch.map(|b| b == Branch::Upper),
            transit_s: self.transit_s,
            max_deformation: self.max_deformation,
            area_drift_max_rel: self.area_drift_max_rel,
            max_stretch: self.max_stretch,
            crossings: self.crossings,
        }
    }

    /// Put back a state from [`Cell::state`]; the node count must match.
    pub fn restore(&mut self, s: &CellState) -> Result<(), String> {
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
        if s.passages_upper.len() != s.passages_s.len() {
            return Err(format!(
                "cell {}: the checkpoint has {} passage times and {} passage branches",
                self.id,
                s.passages_s.len(),
                s.passages_upper.len()
            ));
        }
        self.pos.clone_from(&s.pos);
        self.force.clone_from(&s.force);
        self.vel.clone_from(&s.vel);
        self.start_centroid = s.start_centroid;
        self.perimeter0_m = s.perimeter0_m;
        self.passages_s.clone_from(&s.passages_s);
        self.passage_branches = (s.passages_upper.iter())
            .map(|&u| if u { Branch::Upper } else { Branch::Lower })
            .collect();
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
    pub(super) shapes: HashMap<(usize, u64, u64), membrane::RelaxedShape>,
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
