//! `rbcflow sweep`: many runs, each an independent `rbcflow run` process, and one table of
//! what they gave.
//!
//! A sweep is a list of *points*. Points come from case files given on the command line (one
//! point each) or from a sweep spec, a RON file that names a base case and the values to vary
//! (told from a case file by its top-level struct, `Sweep` rather than `Case`, after any RON
//! comments and `#![enable(..)]` attributes):
//!
//! ```ron
//! Sweep(
//!     base: "../empty_asymmetric.ron",          // relative to the spec file
//!     vary: (dx_m: [0.5e-6, 0.25e-6], collision: [Bgk, Trt]),
//!     ensemble: (members: 8, max_shift_m: 0.05e-6),   // optional: cell cases only
//! )
//! ```
//!
//! The points are the cartesian product of the `vary` lists (fields: `dx_m`, `tau`,
//! `collision`, `precision`, `kernel`, `until_s`, `boundary`, `k_b`), in that order, times the ensemble
//! members. Command-line overrides apply to every point first; the spec's values then win.
//! `kernel` and `k_b` set only the cells: a base case without cells is refused with either
//! (its points would all be the same), as it is with an ensemble.
//!
//! Layout of a sweep directory `DIR`:
//! - `DIR/cases/<point>.ron`: each point's self-contained case (overrides applied);
//! - `DIR/<point>/`: its run (summary.json, profiles.csv, vtk/, ...);
//! - `DIR/logs/<point>.log`: its standard error;
//! - `DIR/index.csv`, `DIR/sweep.json`: one row per point, its parameters and key results;
//! - `DIR/ensemble.csv`: per ensemble, the spread of the partition counts;
//! - `DIR/sweep.slurm`, `DIR/cases.txt`: a job array for a batch scheduler (`--emit`).
//!
//! [`run_points`] runs the points, each as its own `rbcflow run` process. A point whose
//! `summary.json` says `completed`, or `diverged` at one of the case's own checks (such a
//! divergence is a result of the case and the code), is skipped when the sweep runs again, so
//! an interrupted sweep resumes where it stopped, provided that run was of the point's case as
//! it is now and by a build from the same source (see [`earlier`]); otherwise the point runs
//! again. A point that fails is
//! recorded (status, exit code, reason) and does not stop the others; [`outcome`] sums up the
//! table.
//!
//! The code is split by concept: `spec` reads sweep specs, `points` expands the inputs into
//! named points (the cartesian product of the axes, times the ensemble members), `resume`
//! classifies a point's earlier run, `run` runs the points as processes, `table` gathers
//! their summaries into `index.csv` and `sweep.json` and sums up the outcome, `ensemble`
//! writes `ensemble.csv`, and `slurm` emits a job array.

mod ensemble;
pub mod path;
mod points;
mod resume;
mod run;
mod slurm;
mod spec;
mod table;
#[cfg(test)]
mod tests;

pub use ensemble::write_ensemble;
pub use points::{Point, points, write_cases};
pub use resume::{Earlier, earlier};
pub use run::{Ran, RunPlan, run_points};
pub use slurm::slurm_script;
pub use spec::{EnsembleSpec, SweepSpec, Vary, parse_spec};
pub use table::{Outcome, SweepRow, collect, outcome, read_row, to_csv};
