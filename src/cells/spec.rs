//! The cells section of a case file: files of identical cells, the seeded perturbation and
//! the reference partition a run is compared with. SI units throughout.

use crate::cells::contact::ContactSpec;
use crate::cells::ib::Kernel;
use crate::cells::stiffness::Stiffness;
use serde::{Deserialize, Serialize};

/// How a cell's long axis points at the start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum Orientation {
    /// Long axis along y, across the flow (the paper's).
    #[default]
    Upright,
    /// Long axis along x.
    Flat,
    /// Long axis this many degrees anticlockwise from +x (a packed suspension's cells).
    Degrees(f64),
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
    /// depth that converts it (`Slab(energy_j, depth_m)`, see [`crate::cells::stiffness`]); k_l = k_b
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
    /// gap that clears it instead, to 0.01 um, and report it ([`super::CellSystem::widened_gaps`]).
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

/// Identical cells at random positions and orientations, filling the fluid to a target tube
/// hematocrit (HemoCell's packCells idea, in 2D): placed one after the other where they clear
/// the walls and every cell placed before by the contact range, deterministically for a seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuspensionSpec {
    /// Target tube hematocrit: the cells' area over the fluid's (2D area fraction), in (0, 1).
    pub hematocrit: f64,
    /// s* = s_e / (pi r0^2).
    pub reduced_area: f64,
    /// Bending constant k_b, as in a file of cells.
    pub k_b: Stiffness,
    #[serde(default = "default_nodes")]
    pub nodes: usize,
    #[serde(default = "default_radius")]
    pub radius_m: f64,
    /// Seed of the positions and orientations.
    #[serde(default)]
    pub seed: u64,
    /// The long axes lie within this many degrees of the flow (+x): 90 (the default) is any
    /// angle; smaller values align the cells with the flow, which packs denser.
    #[serde(default = "default_tilt")]
    pub max_tilt_deg: f64,
}

fn default_tilt() -> f64 {
    90.0
}

impl SuspensionSpec {
    /// The file of one of its cells at `(x_m, y_m)`, long axis at `degrees`: what a packed
    /// suspension becomes in the effective case.
    pub fn file_at(&self, x_m: f64, y_m: f64, degrees: f64) -> CellFile {
        CellFile {
            count: 1,
            gap_m: 2.0 * self.radius_m,
            first_x_m: x_m,
            y_m,
            reduced_area: self.reduced_area,
            k_b: self.k_b,
            nodes: self.nodes,
            radius_m: self.radius_m,
            orientation: Orientation::Degrees(degrees),
            widen_gap: false,
        }
    }
}

/// The `cells` section of a case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellsSpec {
    #[serde(default)]
    pub kernel: Kernel,
    #[serde(default)]
    pub contact: ContactSpec,
    /// Files of cells on lines; empty with a `suspension`.
    #[serde(default)]
    pub files: Vec<CellFile>,
    /// A suspension packed to a hematocrit instead of files (a case gives one or the
    /// other). [`crate::case::Scene::new`] packs it and writes its cells into `files`, one file
    /// of one cell each, so the effective case (a checkpoint's, a sweep point's) holds them.
    #[serde(default)]
    pub suspension: Option<SuspensionSpec>,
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
