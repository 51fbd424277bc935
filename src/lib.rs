//! rbcflow: red blood cells through microvessel bifurcations, on a D2Q9 lattice Boltzmann
//! fluid.
//!
//! Data flow (one way): [`case`] (RON, SI) -> [`case::Scene`] (checked) -> [`units`] (the one
//! SI/lattice conversion) -> [`geometry`] (wall mask) -> [`lattice`] (populations, kernel) ->
//! [`sim`] (the step loop) -> [`observe`] (fluxes, profiles) -> [`output`] (JSON, CSV, VTK).

pub mod accuracy;
pub mod bench;
pub mod case;
pub mod cells;
pub mod checkpoint;
pub mod compare;
pub mod contact;
pub mod fnv;
pub mod geometry;
pub mod ib;
pub mod lattice;
pub mod membrane;
pub mod numeric;
pub mod observe;
pub mod output;
pub mod sim;
pub mod stiffness;
pub mod sweep;
pub mod units;

/// The crate version, as in Cargo.toml.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// FNV-1a 64 (hex) of the source this binary was built from: src/, assets/, Cargo.toml,
/// Cargo.lock and the files src/ includes with `include_str!`/`include_bytes!`, except the
/// study tables under validation/ that only `rbcflow info`'s estimate reads (see build.rs). Equal digests mean the same code and dependency versions, on any
/// machine. `summary.json` records it, and `rbcflow sweep` reuses a completed point only when
/// the digest it ran under is this one.
pub const SOURCE_DIGEST: &str = env!("RBCFLOW_SOURCE_DIGEST");
