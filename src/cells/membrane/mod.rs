//! Spring membrane of a two-dimensional red blood cell (Wang, Rongin & Xing, Sci. Rep. 2016,
//! eqs. 9-13, after Tsubota et al.).
//!
//! The items live in three private submodules and are all re-exported here: `polygon` (the
//! ring's area, perimeter, centroid and principal frame), `elastic` (the quasi-energy and its
//! analytic forces) and `relax` (the equilibrium shape of eq. 13). The constants
//! ([`MembraneParams`]), the energy parts ([`Energy`]) and the small vector helpers are defined
//! here.
//!
//! # Model
//!
//! A cell is a closed ring of `N` nodes `r_i` (SI metres, `[f64; 2]`, counter-clockwise, indices
//! cyclic), built from a circle of radius `r0`. With the edge vectors `d_i = r_{i+1} - r_i`,
//! `l_i = |d_i|`, the quasi-energy is `E_q = E_l + E_b + Gamma_s`:
//!
//! * stretch (eq. 9): `E_l = k_l/2 * sum_i ((l_i - l0)/l0)^2`, with `l0 = 2 r0 sin(pi/N)` the edge
//!   of the regular `N`-gon inscribed in the initial circle (so the initial ring is unstrained);
//! * bending (eq. 10): `E_b = k_b/2 * sum_i tan^2(theta_i/2)`, `theta_i` the turning angle at
//!   node `i` between `a = r_i - r_{i-1}` and `b = r_{i+1} - r_i`. It is evaluated without any
//!   trigonometric call as `tan^2(theta/2) = (1 - c)/(1 + c)`, `c = cos theta = a.b/(|a||b|)`
//!   (it diverges as `theta -> pi`, a hairpin fold, and is undefined for a zero-length edge);
//! * area penalty (eq. 11): `Gamma_s = k_s/2 * ((s - s_e)/s_e)^2`, `s` the signed shoelace area
//!   of the polygon (positive counter-clockwise) and `s_e = s* s0` the target area. Here `s0` is
//!   the area `pi r0^2` of the **circle**, not of the inscribed polygon (which is smaller by
//!   about 0.11 % for `N = 76`); the reduced area `s*` is always relative to `pi r0^2`.
//!
//! The paper sets `k_l = k_b` and `k_s = 1e4 k_b` ([`MembraneParams::paper`]).
//!
//! # Units
//!
//! The problem is two-dimensional, so every energy is an energy **per unit depth** (J/m) and
//! `k_l`, `k_b`, `k_s` are in J/m (numerically the paper's values, which it writes as "N m").
//! Node forces `F_i = -dE_q/dr_i` (eq. 12) are therefore forces per unit depth, N/m, which is what
//! the immersed-boundary spreading expects.
//!
//! # Exact gradients (what [`forces`] computes)
//!
//! * stretch: `dE_l/dl_i = k_l (l_i - l0)/l0^2`, `dl_i/dr_{i+1} = d_i/l_i = -dl_i/dr_i`, so edge
//!   `i` adds `+k_l (l_i - l0)/l0^2 * d_i/l_i` to `F_i` and the opposite to `F_{i+1}`;
//! * bending: `d tan^2(theta/2)/dc = -2/(1 + c)^2`, so `-dE_b/dc = k_b/(1 + c)^2 =: w`, and with
//!   `dc/da = b/(|a||b|) - c a/|a|^2`, `dc/db = a/(|a||b|) - c b/|b|^2` node `i`'s angle adds
//!   `-w dc/da` to `F_{i-1}`, `w (dc/da - dc/db)` to `F_i` and `w dc/db` to `F_{i+1}`;
//! * area: `ds/dx_i = (y_{i+1} - y_{i-1})/2`, `ds/dy_i = (x_{i-1} - x_{i+1})/2` and
//!   `dGamma_s/ds = k_s (s - s_e)/s_e^2`, so `F_i = -k_s (s - s_e)/s_e^2 * ds/dr_i`.
//!
//! All three energies are invariant under translations and rotations, so the forces sum to zero
//! and exert no net torque (checked by the tests, as is the match with finite differences).
//! [`forces_with`] makes one cheap pass for the area, then three unit-stride passes over the
//! ring (edges, node terms, a gather of each node's three contributions), computes each edge
//! vector and length once for both of its neighbours, and allocates nothing once its
//! [`ForceScratch`] has grown; [`forces`] is the same with a scratch of its own.
//!
//! # Equilibrium shapes (eq. 13)
//!
//! [`equilibrium_shape`] starts from the circle, deflates it with the penalty towards
//! `s_e = s* s0` and integrates the damped dynamics `m r_i'' + gamma r_i' = F_i` with the
//! paper's Table 1 values read as **per-node** values: `m = 2.0e-4 g = 2.0e-7 kg` for each node
//! and `gamma = 8.8e-7 N s/m` for each node. The final shape is the minimum of `E_q`: it does not
//! depend on `m`, `gamma` or `k_b`, only the path and the cost of getting there do (the tests
//! check this node by node; the shapes agree to about 1e-15 m).
//!
//! *Seed.* A perfect circle is a symmetric (saddle) equilibrium of the deflation: it would only
//! shrink uniformly and buckle at some moment set by round-off. The initial ring is therefore the
//! circle with a tiny elliptical (mode-2) perturbation `r(phi) = r0 (1 + eps cos 2 phi)`,
//! `eps = RelaxOptions::seed_perturbation` (default 1e-3). It keeps the mirror symmetries about
//! both axes (for `N` a multiple of 4 nodes map onto nodes), which the dynamics preserve. This
//! matters because the relaxed ring has a nearly free mode besides the three rigid ones: sliding
//! all nodes along the contour costs almost nothing (Hessian eigenvalue ~1e-10 N/m against
//! ~1e-3 N/m for the softest shape mode), so without the symmetry the node placement would be
//! set by noise. The under-damped dynamics may finish elongated along either seed axis.
//!
//! *Deflation ramp (a deviation from the literal procedure).* Imposing `s_e = s* s0` at once
//! does not work with the paper's `m` and `gamma`: the initial penalty energy for `s* = 0.481`
//! is `k_s/2 (1/s* - 1)^2 ~= 0.58 k_s`, more than `Gamma_s` at zero area (`k_s/2`), and the
//! damping ratio of the area mode is about 1e-4, so the ring implodes through zero area within
//! a few hundred steps and the run diverges; it diverges for `s* = 0.7` and `0.9` too, and at
//! any time step (tried down to 1/16 of the default). The target area is therefore lowered
//! smoothly (smoothstep in time) from the seeded ring's own area (so `Gamma_s(0) = 0`) to
//! `s* s0` over `T_d = RelaxOptions::deflation_damping_times * m/gamma` (default 2, i.e.
//! `T_d ~= 0.45 s`; anything above ~0.05 damping times also works) and then held fixed. The
//! minimum sought is unchanged.
//!
//! *Integrator.* Semi-implicit (symplectic) Euler with the damping taken implicitly:
//! `v <- (v + dt F(r)/m) / (1 + gamma dt/m)`, `r <- r + dt v`. It is stable for `omega dt < 2`
//! for every mode, whatever `gamma`.
//!
//! *Time step.* The stiffest mode is bounded by adding the largest eigenvalues of the three
//! linearised Hessians: stretch `4 k_l/l0^2` (the zig-zag of a spring chain), bending
//! `1.5 * 4 k_b/l0^2` (the transverse zig-zag, `k_b/4 * 16/l0^2`, with a 50 % margin for the
//! stiffening of `tan^2` at finite angles) and area `k_s N l0^2 / s_e^2` (the rank-one penalty,
//! `k_s |grad s|^2 / s_e^2` with `|ds/dr_i| ~= l0`; it dominates for `k_s = 1e4 k_b`). With
//! `omega_max = sqrt(k_max/m)` the step is `dt = RelaxOptions::dt_fraction * 2/omega_max`
//! (default 0.8). For the paper's values (`k_b = 3e-13`, `s* = 0.481`) the bound gives
//! `omega_max = 2.7e4 /s` against a true 2.1e4 /s (Hessian of the relaxed shape), so
//! `dt = 6.0e-5 s`; runs stay stable up to `dt_fraction ~= 1.1` and blow up at 1.3. The literal
//! `m` and `gamma` are used: the amplitude e-folding time `2m/gamma ~= 0.45 s` costs about
//! 7 500 steps, and a shape converges in about 1.5e5 steps (0.1-0.3 s in release mode); the
//! step count grows as `sqrt(k_b)`. If an attempt still produces a non-finite energy it is
//! restarted from the seed with half the step (at most four restarts).
//!
//! *Stopping rule ("the quasi-energy stops decreasing").* After the ramp, every `window_steps`
//! steps (default 4 000, more than three periods of the softest shape mode, whatever `k_b`,
//! `m`: the period in steps is `~ 2 pi sqrt(k_max/k_min)/(2 dt_fraction)`) the mechanical energy
//! `H = E_q + sum m |v|^2/2` is compared with its value one window earlier. The run has
//! converged when, for one whole window,
//! 1. `H` decreased by at most `energy_rtol * |H|` (default 1e-12) or increased, and
//! 2. the largest node speed stayed, at every step of the window, below
//!    `speed_tol * l0 * gamma/m` (default `speed_tol = 1e-6`, i.e. about 1e-12 m/s: no node
//!    could coast more than `1e-6 l0` against friction alone; round-off holds speeds near
//!    1e-16 m/s).
//!
//! A run that reaches `max_steps` first is returned with `converged = false` (so is one whose
//! every attempt diverged; its nodes are then not finite).
//!
//! *Post-processing.* The relaxed ring is translated so that its **area centroid**
//! ([`centroid`]) is at the origin and rotated about it so that the principal axis of largest
//! extent of the node cloud lies along x ([`centre_and_align`]); the counter-clockwise order is
//! kept and the numbering is shifted cyclically so that node 0 is the node nearest the +x axis
//! (a rim tip).

mod elastic;
mod polygon;
mod relax;

pub use elastic::{ForceScratch, energy, forces, forces_with};
pub use polygon::{area, centre_and_align, centroid, circle, length_thickness, perimeter};
pub use relax::{RelaxOptions, RelaxedShape, equilibrium_shape};

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Membrane constants of one cell (SI; energies per unit depth, J/m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MembraneParams {
    /// Stretch constant `k_l` (J/m), eq. 9.
    pub k_l: f64,
    /// Bending constant `k_b` (J/m), eq. 10.
    pub k_b: f64,
    /// Area penalty constant `k_s` (J/m), eq. 11.
    pub k_s: f64,
    /// Rest length `l0` of every edge (m).
    pub l0_m: f64,
    /// Target area `s_e` (m^2).
    pub area_eq_m2: f64,
}

impl MembraneParams {
    /// The paper's: k_l = k_b, k_s = 1e4 k_b, l0 = 2 r0 sin(pi/N), s_e = s* pi r0^2.
    ///
    /// `s0 = pi r0^2` is the area of the circle, not of the inscribed `N`-gon.
    pub fn paper(k_b: f64, reduced_area: f64, r0_m: f64, nodes: usize) -> Self {
        assert!(nodes >= 3, "a membrane ring needs at least 3 nodes");
        MembraneParams {
            k_l: k_b,
            k_b,
            k_s: 1.0e4 * k_b,
            l0_m: 2.0 * r0_m * (PI / nodes as f64).sin(),
            area_eq_m2: reduced_area * PI * r0_m * r0_m,
        }
    }
}

/// The three parts of the quasi-energy `E_q` (J/m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// `E_l`, eq. 9.
    pub stretch: f64,
    /// `E_b`, eq. 10.
    pub bend: f64,
    /// `Gamma_s`, eq. 11.
    pub area: f64,
}

impl Energy {
    /// `E_q = E_l + E_b + Gamma_s` (J/m).
    pub fn total(&self) -> f64 {
        self.stretch + self.bend + self.area
    }
}

#[inline(always)]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline(always)]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[inline(always)]
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// The ring of the unit tests: the paper's cell radius (m) and node count.
#[cfg(test)]
mod test_ring {
    pub(super) const R0: f64 = 2.8e-6;
    pub(super) const N: usize = 76;
}
