//! The lattice Boltzmann fluid solver, in lattice units throughout.
//!
//! - [`stencil`]: the D2Q9 velocity set
//! - [`equilibrium`]: the equilibrium distribution
//! - [`collision`]: BGK and TRT
//! - [`forcing`]: Guo forcing
//! - [`boundary`]: half-way bounce-back
//! - [`bouzidi`]: interpolated bounce-back for curved walls
//! - [`plan`]: which nodes are streamed and how (fluid runs, wall links)
//! - [`precision`]: f32 or f64 population storage
//! - [`real`]: the arithmetic type (one node, or four at once)
//! - [`simd`]: which instruction set the kernels run (AVX-512, AVX2 or none)
//! - [`node`]: one node's update, its body force and where its velocity goes (both kernels)
//! - [`fluid`]: the populations and the fused stream-collide kernel (two-grid); inside it, the
//!   storage layouts, the interpolated wall links, the in-place step's row tasks, fused
//!   in-place steps (temporal blocking) and the moments
//! - [`inplace`]: the in-place (AA pattern) stream-collide kernel, the default

pub mod boundary;
pub mod bouzidi;
pub mod collision;
pub mod equilibrium;
pub mod fluid;
pub mod forcing;
pub mod inplace;
pub mod node;
pub mod plan;
pub mod precision;
pub mod real;
pub mod simd;
pub mod stencil;

pub use collision::{Bgk, Collision, CollisionKind, Trt};
pub use fluid::{
    BodyForce, FieldForce, Fluid, Moments, NoVelocity, RowTask, Streaming, UniformForce,
    VelocityField, VelocitySink,
};
pub use plan::StreamPlan;
pub use precision::{Precision, Storage};
