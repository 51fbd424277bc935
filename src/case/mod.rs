//! Case files: the RON schema (SI units, unknown fields denied) and its validation into a
//! [`Scene`], the checked description that the rest of the program consumes.
//!
//! Nothing downstream reads the case file; it reads the `Scene`.
//!
//! The schema's structs and their defaults are in `schema`; reading a case file and
//! [`InputError`] in `parse`; the command-line [`Overrides`] in `overrides`; the [`Scene`] and
//! its checks in `scene`; and what a run is expected to cost, [`Estimate`], in `estimate`.
//! [`units`] converts between SI and lattice units.

pub mod units;

mod estimate;
mod overrides;
mod parse;
mod scene;
mod schema;

pub use estimate::{
    Estimate, ONE_THREAD_FLUID_MLUPS, ONE_THREAD_FLUID_MLUPS_WITH_CELLS, ONE_THREAD_IB_NS_PER_NODE,
    available_memory_bytes, memory_estimate_bytes, one_thread_wall_s,
};
pub use overrides::Overrides;
pub use parse::InputError;
pub use scene::{
    MAX_CONTACT_SPACINGS, MAX_MEMBRANE_NODES, PackedSuspension, RADIUS_RANGE_M, Scene,
};
pub use schema::{
    Case, DomainSpec, DriveSpec, FluidSpec, FluxSpec, LatticeSpec, MAGIC_POISEUILLE, MonitorSpec,
    ObserveSpec, OutputSpec, Station, StopSpec, WallRule, WallsSpec,
};
