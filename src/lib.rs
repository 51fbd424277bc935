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
pub mod geometry;
pub mod ib;
pub mod lattice;
pub mod membrane;
pub mod numeric;
pub mod observe;
pub mod output;
pub mod sim;
pub mod sweep;
pub mod units;
