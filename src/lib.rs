//! rbcflow: red blood cells through microvessel bifurcations, on a D2Q9 lattice Boltzmann
//! fluid.
//!
//! It reproduces and extends Wang, Rongin & Xing, *A micro-scale simulation of red blood cell
//! passage through symmetric and asymmetric bifurcated vessels* (Sci. Rep. 2016): the paper's
//! spring membranes and cosine-kernel immersed-boundary coupling, with its finite-element
//! Navier-Stokes solver replaced by a lattice Boltzmann one. The `rbcflow` binary runs case
//! files (`rbcflow run CASE --out DIR`); this library is what it is built from.
//!
//! # The modules, in the order data flows
//!
//! A case file (RON, SI units) is parsed and checked into a [`case::Scene`], which holds the
//! wall mask, the lattice units and the placed cells; a [`sim::Simulation`] steps it; the
//! [`run`] loop calls the observers and writers between steps; studies drive many runs.
//! Imports point one way only, down this list:
//!
//! | module | what it holds | units |
//! |---|---|---|
//! | [`numeric`], [`fnv`] | rounding and wrapping helpers; the FNV-1a hash of digests | - |
//! | [`geometry`] | shapes, the node-centred wall mask, the signed wall distance | SI |
//! | [`lattice`] | the D2Q9 stencil, equilibrium, BGK/TRT collision, Guo forcing, bounce-back (half-way, Bouzidi), the populations and their kernels | lattice |
//! | [`cells`] | the spring membrane, the IB kernels and coupling, contact, placement, per-cell records, the cells section of a case | SI |
//! | [`case`] | the case schema, overrides, the checked [`case::Scene`], cost estimates, and [`case::units`], the one SI/lattice conversion | SI |
//! | [`observe`] | fluxes, profiles, steady state, cell-free layer, divergence checks | SI out |
//! | [`sim`] | the time step: forces, spreading, stream-collide, interpolation and moving | lattice |
//! | [`io`] | summary JSON, CSV, VTK, PNG, GIF, checkpoints; atomic writes | SI |
//! | [`run`] | the run loop: stop rules, when each observer and writer is due | - |
//! | [`study`] | sweeps and ensembles, comparison with a reference, the benchmark, the speed/accuracy estimate | SI |
//!
//! docs/architecture.md in the repository gives the order of a step, which module owns which
//! state, and where to add a kernel, a boundary rule or an observable.

pub mod case;
pub mod cells;
pub mod fnv;
pub mod geometry;
pub mod io;
pub mod lattice;
pub mod numeric;
pub mod observe;
pub mod run;
pub mod sim;
pub mod study;

/// The crate version, as in Cargo.toml.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// FNV-1a 64 (hex) of the source this binary was built from: src/, assets/, Cargo.toml,
/// Cargo.lock and the files src/ includes with `include_str!`/`include_bytes!`, except the
/// study tables under validation/ that only `rbcflow info`'s estimate reads (see build.rs). Equal digests mean the same code and dependency versions, on any
/// machine. `summary.json` records it, and `rbcflow sweep` reuses a completed point only when
/// the digest it ran under is this one.
pub const SOURCE_DIGEST: &str = env!("RBCFLOW_SOURCE_DIGEST");
