//! Immersed-boundary coupling: spreading membrane forces onto the lattice and interpolating
//! lattice velocities back onto the membrane (Wang, Rongin & Xing, Sci. Rep. 2016, eqs. 4-8).
//!
//! # Kernel
//!
//! Both operations use the same tensor-product kernel
//! `D(X - x) = delta(X1 - x1) delta(X2 - x2)` with `delta(z) = phi(z / dx) / dx`, where `phi(r)`
//! is a 1D kernel of the distance `r` measured in lattice spacings:
//!
//! | [`Kernel`] | `phi(r)` | support | sum | first moment | sum of squares |
//! |---|---|---|---|---|---|
//! | [`Kernel::Cosine`] (paper, eq. 6, the default) | `(1 + cos(pi r / 2)) / 4`, `abs(r) <= 2` | 4 | 1 | not zero, up to 0.0211 dx | 3/8 |
//! | [`Kernel::Peskin4`] | Peskin's 4-point kernel | 4 | 1 | 0 | 3/8 |
//! | [`Kernel::Roma3`] | Roma, Peskin & Berger 3-point kernel | 3 | 1 | 0 | 1/2 |
//! | [`Kernel::Linear2`] | `1 - abs(r)`, `abs(r) <= 1` | 2 | 1 | 0 | 1/2 to 1 |
//!
//! The sums are over the nodes of the support, for any position of the point. The cosine
//! kernel's discrete first moment `m1(r) = sum_k (k - r) phi(r - k)` is
//! `1/2 - r - (cos(pi r / 2) - sin(pi r / 2)) / 2` for a fractional position `r` in `[0, 1)`:
//! it vanishes at `r = 0`, `1/2` and `1` but reaches `-0.02109 dx` at `r = 0.213` and
//! `+0.02109 dx` at `r = 0.787` (it is periodic in `r` with period one spacing). So the
//! cosine kernel interpolates constants exactly but a linear velocity field only to within
//! `|grad u| * 0.0211 dx` per axis, and the spread force has its centroid shifted by up to
//! `0.0211 dx` from the membrane node (the total force is still exact). The other three kernels
//! reproduce linear fields exactly (to round-off).
//!
//! # Support nodes
//!
//! Along each axis the point's position is written in lattice units relative to node 0's centre,
//! `r = (X - x_0) / dx`. For an even support `s` the nodes are `floor(r) - s/2 + 1 ..= floor(r) +
//! s/2` (two on each side for the 4-point kernels, the bracketing pair for the linear one); for
//! Roma 3 they are the nearest node `floor(r + 1/2)` and its two neighbours. These are exactly
//! the nodes the kernel can cover, so the weights sum to 1 wherever the point is.
//!
//! # Units
//!
//! A membrane node at `X` carrying a force `F` (N/m, i.e. per unit depth of the 2D problem)
//! adds the force density `F phi(rx) phi(ry) / dx^2` (N/m^3) to every lattice node of its
//! support ([`spread`], eq. 4), so that `sum_nodes f dx^2 = sum_points F`. Interpolation
//! ([`interpolate`], eq. 7) is `U(X) = sum u(x) phi(rx) phi(ry)`: the `dx^2` of the quadrature
//! cancels the `1 / dx^2` of the delta function, and `u` may be in any consistent units (SI or
//! lattice), which `U` then shares. With the same kernel the two operators are adjoint:
//! `sum_nodes u . f dx^2 = sum_points U . F`.
//!
//! # Boundaries
//!
//! * x is periodic: node indices are wrapped with `rem_euclid(nx)`, so points may lie anywhere
//!   in x, including left of the origin or beyond `origin + nx dx` (cells that cross the seam).
//! * y is not periodic: support nodes with `j` outside `[0, ny)` do not exist and are skipped.
//!   Near the y edges the kernel is therefore truncated: part of a spread force is lost and the
//!   interpolation weights sum to less than 1 (nothing is renormalised). In practice those edges
//!   are walls, and contact forces keep cells more than two spacings away from them.
//!
//! Both functions loop over the points in order (serial, deterministic), compute the 1D weights
//! once per point and per axis, and allocate nothing.
//!
//! # Layout
//!
//! * `kernel`: the 1D kernels ([`Kernel`]) and their weights on the lattice ([`weights_1d`]).
//! * `direct`: the point forms, [`spread`] and [`interpolate`].
//! * `stencil`: a point's precomputed support ([`Stencil`], [`stencils`]) and interpolation from
//!   it ([`interpolate_stencils`]).
//! * `patch`: the force density one cell spreads ([`Patch`]) and its sum over the lattice
//!   ([`add_patches`], [`covered_rows`]).
//! * `patch_force`: the row-by-row assembly of that sum in the lattice pass ([`PatchForce`]).

mod direct;
mod kernel;
mod patch;
mod patch_force;
mod stencil;

pub use direct::{interpolate, spread};
pub use kernel::{Kernel, Weights1D, weights_1d};
pub use patch::{Patch, add_patches, covered_rows};
pub use patch_force::PatchForce;
pub use stencil::{Stencil, interpolate_stencils, stencils};

#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests;
