//! `summary.json`: what a run did and what it measured.

use crate::observe::Fluxes;
use serde::Serialize;

#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Completed,
    /// Blew up: a non-finite value, a non-positive density, Mach above the limit, a membrane
    /// node in a wall or two cells overlapping.
    Diverged,
    /// A membrane spring went past `monitor.max_stretch` rest lengths: outside the range the
    /// Hookean membrane models. Nothing blew up; the flow at the stop is measured.
    OverStretched,
    Interrupted,
}

/// Derived lattice parameters and what the run reached.
#[derive(Clone, Debug, Serialize)]
pub struct LatticeSummary {
    pub nx: usize,
    pub ny: usize,
    pub dx_m: f64,
    pub dt_s: f64,
    pub tau: f64,
    pub collision: String,
    /// TRT's magic parameter Lambda (unused by BGK).
    pub trt_magic: f64,
    pub precision: String,
    /// Wall rule: `halfway` or `bouzidi`.
    pub boundary: String,
    /// Largest lattice speed at the end of the run; `null` when the run diverged (the state
    /// it stopped in is not a flow to measure).
    pub u_max_lat: Option<f64>,
    pub mach: Option<f64>,
    /// `u_max w / nu`, with `w` the widest fluid cross-section of the geometry.
    pub reynolds: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub status: Status,
    /// Why the run stopped: `end_time`, `steady_state`, `max_time` or the divergence reason.
    pub reason: String,
    pub case: String,
    pub time_s: f64,
    pub steps: u64,
    pub wall_s: f64,
    /// Million box-node updates per second (lbmpy's convention).
    pub mlups: f64,
    /// Million fluid-node updates per second.
    pub fluid_mlups: f64,
    pub threads: usize,
    pub lattice: LatticeSummary,
    /// The fluxes at the end; `null` when the run diverged.
    pub flux_m2_s: Option<Fluxes>,
    /// `(M(t) - M(0)) / M(0)` over the fluid nodes; `null` where it is not finite.
    pub mass_drift_rel: Option<f64>,
    /// Last relative velocity change per unit time (1/s), when it was measured.
    pub steady_residual_per_s: Option<f64>,
    /// Where and when a divergence (or, for `over_stretched`, the spring past the guard) was
    /// detected.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub divergence: Option<DivergenceSummary>,
    /// The guard `monitor.max_stretch` (rest lengths) the run had; cell runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_stretch_limit: Option<f64>,
    /// Parent flux over the smaller branch's flux (the paper's flow ratio); cell runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flow_ratio: Option<f64>,
    /// Share of the cells that took the branch with the larger flux, pending cells counted in
    /// the denominator; cell runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub separation_efficiency: Option<f64>,
    /// The same share among the cells that have passed the branch station.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub separation_efficiency_passed: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cells: Option<CellsSummary>,
    /// The steady partition over many passages ([`crate::observe::partition`]); runs with
    /// cells only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub partition: Option<crate::observe::partition::PartitionSummary>,
    /// FNV-1a 64 (hex) of the bits of every population and membrane node position at the end:
    /// equal digests mean bit-identical final states.
    pub state_digest: String,
    /// [`crate::case::Case::digest`] of the case this run ran, overrides applied.
    pub case_digest: String,
    /// The rbcflow version and [`crate::SOURCE_DIGEST`] of the build that ran it (the digests
    /// of both, joined by `+`, when a resume from a checkpoint changed builds).
    pub rbcflow_version: String,
    pub source_digest: String,
}

/// The `cells` object of `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct CellsSummary {
    pub count: usize,
    /// The IB kernel the run used (`cosine`, `peskin4`, `roma3`, `linear2`).
    pub kernel: String,
    /// Cells whose first passage through the branch station was above the island centre.
    pub upper: usize,
    pub lower: usize,
    /// Cells that have not passed yet.
    pub pending: usize,
    /// Cell area over fluid area (the paper's 2D hematocrit).
    pub hematocrit: f64,
    pub area_drift_max_rel: f64,
    /// The largest spring length over its rest length any cell reached (at the monitor's
    /// samples and at the end).
    pub max_stretch: f64,
    /// Mean over the cells that completed a transit of one box length.
    pub mean_transit_velocity_m_s: Option<f64>,
    /// Cell-free layer in the straight parent channel (docs/model.md, "Branch passages and observables"), second half of the run.
    pub cfl_thickness_m: Option<f64>,
    /// Each file's membrane constant per unit depth, how the case gave it, and its capillary
    /// numbers in the parent channel.
    pub stiffness: Vec<crate::cells::stiffness::FileStiffness>,
    /// The case's reference partition (`cells.reference`), if it gives one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<crate::cells::ReferencePartition>,
    /// The first file's stretching capillary number `mu gammadot r0 / (k_l / l0)` at the
    /// imposed shear rate (`stiffness[0].capillary_numbers.stretching`).
    pub capillary_number: Option<f64>,
    /// The cells' shapes over the second half of the run, when recorded
    /// ([`crate::observe::shape`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shape: Option<crate::observe::shape::ShapeSummary>,
}

#[derive(Clone, Debug, Serialize)]
pub struct DivergenceSummary {
    pub step: u64,
    pub time_s: f64,
    /// Whether one of the case's own checks found it (at a monitor, profile, VTK or snapshot
    /// step), where every run of the case by this build finds it; false when it was found by
    /// the extra check made before a checkpoint or on an interruption, at a step a run
    /// without them does not check.
    pub scheduled: bool,
    pub x_m: Option<f64>,
    pub y_m: Option<f64>,
}

/// The run's summary, in its output directory.
pub const SUMMARY_FILE: &str = "summary.json";

pub fn write_summary(dir: &std::path::Path, s: &Summary) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(s).map_err(std::io::Error::other)?;
    super::atomic_write(&dir.join(SUMMARY_FILE), text.as_bytes())
}
