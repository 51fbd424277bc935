//! Spring membrane of a two-dimensional red blood cell (Wang, Rongin & Xing, Sci. Rep. 2016,
//! eqs. 9-13, after Tsubota et al.).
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

use crate::lattice::simd::{Simd, dispatch};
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

/// `nodes` points on the circle of radius `r0_m` about the origin, counter-clockwise, node 0 at
/// angle 0.
pub fn circle(nodes: usize, r0_m: f64) -> Vec<[f64; 2]> {
    (0..nodes)
        .map(|i| {
            let phi = 2.0 * PI * i as f64 / nodes as f64;
            [r0_m * phi.cos(), r0_m * phi.sin()]
        })
        .collect()
}

/// Signed shoelace area (m^2), positive for a counter-clockwise ring. Coordinates are taken
/// relative to node 0, so cells far from the origin lose no precision.
#[inline]
pub fn area(pos: &[[f64; 2]]) -> f64 {
    let n = pos.len();
    if n < 3 {
        return 0.0;
    }
    let o = pos[0];
    let mut twice = 0.0;
    let mut prev = sub(pos[1], o);
    for p in &pos[2..] {
        let cur = sub(*p, o);
        twice += cross(prev, cur);
        prev = cur;
    }
    0.5 * twice
}

/// Sum of the edge lengths of the closed ring (m).
pub fn perimeter(pos: &[[f64; 2]]) -> f64 {
    let n = pos.len();
    (0..n)
        .map(|i| {
            let d = sub(pos[(i + 1) % n], pos[i]);
            dot(d, d).sqrt()
        })
        .sum()
}

/// Area centroid of the polygon (m). Falls back to the node mean for a degenerate
/// (zero-area) ring.
pub fn centroid(pos: &[[f64; 2]]) -> [f64; 2] {
    let n = pos.len();
    if n == 0 {
        return [0.0, 0.0];
    }
    let o = pos[0];
    let mut twice_a = 0.0;
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let p = sub(pos[i], o);
        let q = sub(pos[(i + 1) % n], o);
        let c = cross(p, q);
        twice_a += c;
        cx += (p[0] + q[0]) * c;
        cy += (p[1] + q[1]) * c;
    }
    let scale: f64 = pos
        .iter()
        .map(|p| {
            let d = sub(*p, o);
            dot(d, d)
        })
        .fold(0.0, f64::max);
    if twice_a.abs() <= 1e-12 * scale {
        let (sx, sy) = pos
            .iter()
            .fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
        return [sx / n as f64, sy / n as f64];
    }
    [o[0] + cx / (3.0 * twice_a), o[1] + cy / (3.0 * twice_a)]
}

/// The three energies (J/m) of the ring `pos` (at least 3 nodes).
pub fn energy(p: &MembraneParams, pos: &[[f64; 2]]) -> Energy {
    let n = pos.len();
    assert!(n >= 3, "a membrane ring needs at least 3 nodes");
    let inv_l0 = 1.0 / p.l0_m;
    let (mut st, mut be) = (0.0, 0.0);
    for i in 0..n {
        let im = if i == 0 { n - 1 } else { i - 1 };
        let ip = if i + 1 == n { 0 } else { i + 1 };
        let a = sub(pos[i], pos[im]);
        let b = sub(pos[ip], pos[i]);
        let lb = dot(b, b).sqrt();
        let strain = (lb - p.l0_m) * inv_l0;
        st += strain * strain;
        let c = dot(a, b) / (dot(a, a).sqrt() * lb);
        be += (1.0 - c) / (1.0 + c);
    }
    let ds = (area(pos) - p.area_eq_m2) / p.area_eq_m2;
    Energy {
        stretch: 0.5 * p.k_l * st,
        bend: 0.5 * p.k_b * be,
        area: 0.5 * p.k_s * ds * ds,
    }
}

/// Overwrites `out` with F_i = -grad_i(E_l + E_b + Gamma_s); returns the energy.
///
/// Forces are per unit depth (N/m). `out.len()` must equal `pos.len()` (at least 3). This
/// allocates its scratch; a caller that evaluates the forces every step keeps a
/// [`ForceScratch`] and calls [`forces_with`].
pub fn forces(p: &MembraneParams, pos: &[[f64; 2]], out: &mut [[f64; 2]]) -> Energy {
    forces_with(p, pos, out, &mut ForceScratch::default())
}

/// Per-edge and per-node terms of [`forces_with`], kept between calls so that the step
/// allocates nothing. Structure of arrays, so that each pass is a unit-stride loop the compiler
/// vectorises.
#[derive(Clone, Debug, Default)]
pub struct ForceScratch {
    /// Edge i (node i -> i+1): vector, length and inverse length.
    bx: Vec<f64>,
    by: Vec<f64>,
    lb: Vec<f64>,
    inv_lb: Vec<f64>,
    /// Node i's terms: `t_next` goes to node i+1, `t_here` to node i, `dca` is taken from
    /// node i-1; `strain2` and `bend` are the energy terms.
    t_next: Vec<[f64; 2]>,
    t_here: Vec<[f64; 2]>,
    dca: Vec<[f64; 2]>,
    strain2: Vec<f64>,
    bend: Vec<f64>,
}

impl ForceScratch {
    fn resize(&mut self, n: usize) {
        for v in [&mut self.bx, &mut self.by, &mut self.lb, &mut self.inv_lb] {
            v.resize(n, 0.0);
        }
        for v in [&mut self.t_next, &mut self.t_here, &mut self.dca] {
            v.resize(n, [0.0; 2]);
        }
        self.strain2.resize(n, 0.0);
        self.bend.resize(n, 0.0);
    }
}

/// [`forces`] with caller-kept scratch: no allocation once `scratch` has grown to the ring.
///
/// Three passes instead of one loop that scatters into three nodes: the edges (their square
/// roots and divisions vectorise), each node's bending, stretch and area terms, and a gather
/// that adds each node's three contributions. The gather adds them in the order the scatter
/// loop did (node i receives from node i-1, then its own, then from node i+1; node 0 and node
/// n-1 as the wrap made them), so the forces are the same to the last bit.
///
/// Compiled for the widest instruction set this CPU runs ([`Simd::active`]; every level gives
/// the same bits).
pub fn forces_with(
    p: &MembraneParams,
    pos: &[[f64; 2]],
    out: &mut [[f64; 2]],
    scratch: &mut ForceScratch,
) -> Energy {
    forces_with_simd(Simd::active(), p, pos, out, scratch)
}

dispatch!(
    /// [`forces_with`] compiled for the instruction set `simd`.
    pub(crate) fn forces_with_simd<>(
        p: &MembraneParams, pos: &[[f64; 2]], out: &mut [[f64; 2]], scratch: &mut ForceScratch
    ) -> Energy => forces_with_body
);

#[inline(always)]
fn forces_with_body(
    p: &MembraneParams,
    pos: &[[f64; 2]],
    out: &mut [[f64; 2]],
    scratch: &mut ForceScratch,
) -> Energy {
    let n = pos.len();
    assert!(n >= 3, "a membrane ring needs at least 3 nodes");
    assert_eq!(out.len(), n, "force buffer and ring differ in length");

    let s_e = p.area_eq_m2;
    let ds = (area(pos) - s_e) / s_e;
    // -dGamma/ds times the 1/2 of the shoelace gradient.
    let ca = -0.5 * p.k_s * ds / s_e;
    let l0 = p.l0_m;
    let inv_l0 = 1.0 / l0;
    let cl = p.k_l * inv_l0 * inv_l0;
    let k_b = p.k_b;

    scratch.resize(n);
    let sc = scratch;

    // 1. Edges.
    {
        let (bx, by) = (&mut sc.bx[..n], &mut sc.by[..n]);
        for i in 0..n - 1 {
            let b = sub(pos[i + 1], pos[i]);
            bx[i] = b[0];
            by[i] = b[1];
        }
        let b = sub(pos[0], pos[n - 1]);
        bx[n - 1] = b[0];
        by[n - 1] = b[1];
        for (((l, il), &x), &y) in sc.lb[..n]
            .iter_mut()
            .zip(&mut sc.inv_lb[..n])
            .zip(&sc.bx[..n])
            .zip(&sc.by[..n])
        {
            *l = dot([x, y], [x, y]).sqrt();
            *il = 1.0 / *l;
        }
    }

    // 2. Node i's terms, with a = edge i-1 and b = edge i.
    let node = |a: [f64; 2], inv_la: f64, b: [f64; 2], lb: f64, inv_lb: f64| {
        // Stretch of edge i (i -> i+1): +dE/dl * b/|b| on node i, the opposite on node i+1.
        let strain = (lb - l0) * inv_l0;
        let fs = cl * (lb - l0) * inv_lb;
        let f_edge = [fs * b[0], fs * b[1]];
        // Bending at node i: w = k_b/(1+c)^2, F = w dc/dr.
        let inv_ab = inv_la * inv_lb;
        let c = dot(a, b) * inv_ab;
        let inv_opc = 1.0 / (1.0 + c);
        let bend = (1.0 - c) * inv_opc;
        let w = k_b * inv_opc * inv_opc;
        let wab = w * inv_ab;
        let wa = w * c * inv_la * inv_la;
        let wb = w * c * inv_lb * inv_lb;
        let dca = [wab * b[0] - wa * a[0], wab * b[1] - wa * a[1]];
        let dcb = [wab * a[0] - wb * b[0], wab * a[1] - wb * b[1]];
        // Area at node i: ds/dr_i = perp(r_{i+1} - r_{i-1})/2 with r_{i+1} - r_{i-1} = a + b.
        let fa = [ca * (a[1] + b[1]), -ca * (a[0] + b[0])];
        let t_here = [
            f_edge[0] + dca[0] - dcb[0] + fa[0],
            f_edge[1] + dca[1] - dcb[1] + fa[1],
        ];
        let t_next = [dcb[0] - f_edge[0], dcb[1] - f_edge[1]];
        (t_next, t_here, dca, strain * strain, bend)
    };
    let (e0, e1) = (n - 1, 0);
    let r = node(
        [sc.bx[e0], sc.by[e0]],
        sc.inv_lb[e0],
        [sc.bx[e1], sc.by[e1]],
        sc.lb[e1],
        sc.inv_lb[e1],
    );
    (
        sc.t_next[0],
        sc.t_here[0],
        sc.dca[0],
        sc.strain2[0],
        sc.bend[0],
    ) = r;
    {
        let (bx, by, lb, inv_lb) = (&sc.bx[..n], &sc.by[..n], &sc.lb[..n], &sc.inv_lb[..n]);
        let terms = sc.t_next[1..n]
            .iter_mut()
            .zip(&mut sc.t_here[1..n])
            .zip(&mut sc.dca[1..n])
            .zip(&mut sc.strain2[1..n])
            .zip(&mut sc.bend[1..n]);
        let edges = bx[..n - 1]
            .iter()
            .zip(&by[..n - 1])
            .zip(&inv_lb[..n - 1])
            .zip(bx[1..].iter().zip(&by[1..]).zip(&lb[1..]).zip(&inv_lb[1..]));
        for (((((tn, th), d), s2), be), (((&ax, &ay), &ila), (((&bx, &by), &lb), &ilb))) in
            terms.zip(edges)
        {
            (*tn, *th, *d, *s2, *be) = node([ax, ay], ila, [bx, by], lb, ilb);
        }
    }

    // 3. Gather: node i gets t_next of i-1, its t_here, minus dca of i+1, in this order, and
    // nodes 0 and n-1 in the order the ring's wrap gave them.
    let (tn, th, dca) = (&sc.t_next[..n], &sc.t_here[..n], &sc.dca[..n]);
    for i in 1..n - 1 {
        out[i] = [
            0.0 + tn[i - 1][0] + th[i][0] - dca[i + 1][0],
            0.0 + tn[i - 1][1] + th[i][1] - dca[i + 1][1],
        ];
    }
    out[0] = [
        0.0 + th[0][0] - dca[1][0] + tn[n - 1][0],
        0.0 + th[0][1] - dca[1][1] + tn[n - 1][1],
    ];
    out[n - 1] = [
        0.0 - dca[0][0] + tn[n - 2][0] + th[n - 1][0],
        0.0 - dca[0][1] + tn[n - 2][1] + th[n - 1][1],
    ];

    let (mut st, mut be) = (0.0, 0.0);
    for (&s2, &b) in sc.strain2[..n].iter().zip(&sc.bend[..n]) {
        st += s2;
        be += b;
    }
    Energy {
        stretch: 0.5 * p.k_l * st,
        bend: 0.5 * k_b * be,
        area: 0.5 * p.k_s * ds * ds,
    }
}

/// Node mean and unit long axis (largest extent) of the node cloud.
fn principal_frame(pos: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let n = pos.len().max(1) as f64;
    let (sx, sy) = pos
        .iter()
        .fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
    let m = [sx / n, sy / n];
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for p in pos {
        let d = sub(*p, m);
        cxx += d[0] * d[0];
        cxy += d[0] * d[1];
        cyy += d[1] * d[1];
    }
    // Major eigenvector of [[cxx, cxy], [cxy, cyy]].
    let ang = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let e1 = [ang.cos(), ang.sin()];
    let (l1, l2) = extents(pos, e1);
    if l2 > l1 {
        (m, [-e1[1], e1[0]])
    } else {
        (m, e1)
    }
}

/// Extents of `pos` along `e` and along its normal.
fn extents(pos: &[[f64; 2]], e: [f64; 2]) -> (f64, f64) {
    let en = [-e[1], e[0]];
    let (mut lo1, mut hi1, mut lo2, mut hi2) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pos {
        let u = dot(*p, e);
        let v = dot(*p, en);
        lo1 = lo1.min(u);
        hi1 = hi1.max(u);
        lo2 = lo2.min(v);
        hi2 = hi2.max(v);
    }
    if pos.is_empty() {
        return (0.0, 0.0);
    }
    (hi1 - lo1, hi2 - lo2)
}

/// Extent along the principal long axis and across it (length, thickness), without rotating.
///
/// The axes are the principal axes of the node cloud (covariance of the node positions); of the
/// two, the one with the larger extent is the long axis, so `length >= thickness`.
pub fn length_thickness(pos: &[[f64; 2]]) -> (f64, f64) {
    let (_, e) = principal_frame(pos);
    extents(pos, e)
}

/// Translates `pos` so its area centroid is at the origin and rotates it about that point so the
/// long principal axis (see [`length_thickness`]) lies along x, pointing from the centroid
/// towards node 0's side (so the result is deterministic). Node order is kept.
pub fn centre_and_align(pos: &mut [[f64; 2]]) {
    let c = centroid(pos);
    for p in pos.iter_mut() {
        *p = sub(*p, c);
    }
    let (_, mut e) = principal_frame(pos);
    // Of the two directions along the axis, the one that puts node 0 on the +x side.
    if pos.first().is_some_and(|p0| dot(*p0, e) < 0.0) {
        e = [-e[0], -e[1]];
    }
    // Rotate by -angle(e): x' = e.p, y' = e_perp.p.
    for p in pos.iter_mut() {
        let q = *p;
        *p = [dot(q, e), cross(e, q)];
    }
}

/// Options of [`equilibrium_shape`]: the paper's Table 1 dynamics and the stopping rule.
#[derive(Clone, Debug)]
pub struct RelaxOptions {
    /// Mass of one membrane node (kg). Paper: 2.0e-4 g, read as per node.
    pub mass_kg: f64,
    /// Friction coefficient of one node (N s/m). Paper: 8.8e-7.
    pub friction_n_s_m: f64,
    /// Time step as a fraction of the estimated stability limit `2/omega_max` (0 < f < 1).
    pub dt_fraction: f64,
    /// Duration of the smooth ramp of the target area from the initial ring's area down to
    /// `s* pi r0^2`, in damping times `m/gamma`. 0 imposes the full target at once, which makes
    /// the nearly undamped ring implode for the paper's values (see the module docs).
    pub deflation_damping_times: f64,
    /// Relative amplitude of the mode-2 seed perturbation of the initial circle.
    pub seed_perturbation: f64,
    /// Length of the convergence window (steps).
    pub window_steps: u64,
    /// Largest relative decrease of `E_q + kinetic` over one window that counts as stopped.
    pub energy_rtol: f64,
    /// Largest node speed, in units of `l0 * gamma / m`, allowed throughout the window.
    pub speed_tol: f64,
    /// Safety net: give up (`converged = false`) after this many steps.
    pub max_steps: u64,
}

impl Default for RelaxOptions {
    fn default() -> Self {
        RelaxOptions {
            mass_kg: 2.0e-7,
            friction_n_s_m: 8.8e-7,
            dt_fraction: 0.8,
            deflation_damping_times: 2.0,
            seed_perturbation: 1.0e-3,
            window_steps: 4_000,
            energy_rtol: 1.0e-12,
            speed_tol: 1.0e-6,
            max_steps: 10_000_000,
        }
    }
}

/// A relaxed cell shape, centred on its area centroid with the long axis along x.
#[derive(Clone, Debug)]
pub struct RelaxedShape {
    /// Node positions (m), counter-clockwise.
    pub nodes: Vec<[f64; 2]>,
    /// Extent along x (m).
    pub length_m: f64,
    /// Extent along y (m).
    pub thickness_m: f64,
    /// Reached area over the circle's `pi r0^2`.
    pub area_ratio: f64,
    /// Perimeter (m).
    pub perimeter_m: f64,
    /// Time steps taken (all attempts together).
    pub steps: u64,
    /// Whether the stopping rule was met before `max_steps`.
    pub converged: bool,
}

/// Upper estimate of `omega_max^2 * m`, the largest stiffness (N/m per node) of the ring.
fn max_stiffness(p: &MembraneParams, nodes: usize) -> f64 {
    let l02 = p.l0_m * p.l0_m;
    let stretch = 4.0 * p.k_l / l02;
    let bend = 1.5 * 4.0 * p.k_b / l02;
    let area = p.k_s * nodes as f64 * l02 / (p.area_eq_m2 * p.area_eq_m2);
    stretch + bend + area
}

/// How one integration attempt ended.
enum Outcome {
    Converged,
    MaxSteps,
    Diverged,
}

/// Integrates eq. 13 from `pos` (at rest) with step `dt`, ramping the target area from the
/// initial area to `p.area_eq_m2`. Returns how it ended and the steps taken.
fn integrate(
    p: &MembraneParams,
    pos: &mut [[f64; 2]],
    dt: f64,
    opts: &RelaxOptions,
    step_budget: u64,
) -> (Outcome, u64) {
    let n = pos.len();
    let mut vel = vec![[0.0f64; 2]; n];
    let mut f = vec![[0.0f64; 2]; n];
    let m = opts.mass_kg;
    let inv_m = 1.0 / m;
    let damp = 1.0 / (1.0 + opts.friction_n_s_m * dt / m);
    let v_tol = opts.speed_tol * p.l0_m * opts.friction_n_s_m / m;
    let v_tol2 = v_tol * v_tol;
    let window = opts.window_steps.max(1);

    let s_start = area(pos);
    let s_end = p.area_eq_m2;
    let ramp_s = opts.deflation_damping_times.max(0.0) * m / opts.friction_n_s_m;
    let ramp_steps = (ramp_s / dt).ceil() as u64;
    let mut q = *p;

    let mut h_ref = f64::INFINITY;
    let mut window_vmax2 = 0.0f64;
    let mut scratch = ForceScratch::default();
    for step in 0..step_budget {
        if step <= ramp_steps {
            let x = if ramp_steps == 0 {
                1.0
            } else {
                step as f64 / ramp_steps as f64
            };
            q.area_eq_m2 = s_start + (s_end - s_start) * x * x * (3.0 - 2.0 * x);
        }
        let e = forces_with(&q, pos, &mut f, &mut scratch).total();
        if !e.is_finite() {
            return (Outcome::Diverged, step);
        }
        let mut v2_sum = 0.0;
        for v in &vel {
            let v2 = dot(*v, *v);
            v2_sum += v2;
            window_vmax2 = window_vmax2.max(v2);
        }
        if step >= ramp_steps && (step - ramp_steps).is_multiple_of(window) {
            let h = e + 0.5 * m * v2_sum;
            if h_ref - h <= opts.energy_rtol * h.abs() && window_vmax2 <= v_tol2 {
                return (Outcome::Converged, step);
            }
            h_ref = h;
            window_vmax2 = 0.0;
        }
        for ((r, v), fi) in pos.iter_mut().zip(vel.iter_mut()).zip(f.iter()) {
            v[0] = (v[0] + dt * fi[0] * inv_m) * damp;
            v[1] = (v[1] + dt * fi[1] * inv_m) * damp;
            r[0] += dt * v[0];
            r[1] += dt * v[1];
        }
    }
    (Outcome::MaxSteps, step_budget)
}

/// Relaxes the circle of radius `r0_m` (`nodes` nodes) under eq. 13 to the minimum of `E_q` with
/// the paper's constants for `k_b` and `s* = reduced_area`; see the module docs for the scheme.
///
/// Should an attempt diverge (non-finite energy), it is restarted from the seeded circle with
/// half the time step, at most four times; `steps` counts all attempts.
pub fn equilibrium_shape(
    nodes: usize,
    r0_m: f64,
    reduced_area: f64,
    k_b: f64,
    opts: &RelaxOptions,
) -> RelaxedShape {
    assert!(nodes >= 3, "a membrane ring needs at least 3 nodes");
    assert!(
        opts.mass_kg > 0.0 && opts.friction_n_s_m > 0.0,
        "mass and friction must be positive"
    );
    let p = MembraneParams::paper(k_b, reduced_area, r0_m, nodes);
    let eps = opts.seed_perturbation;
    let seed: Vec<[f64; 2]> = (0..nodes)
        .map(|i| {
            let phi = 2.0 * PI * i as f64 / nodes as f64;
            let r = r0_m * (1.0 + eps * (2.0 * phi).cos());
            [r * phi.cos(), r * phi.sin()]
        })
        .collect();

    let omega_max = (max_stiffness(&p, nodes) / opts.mass_kg).sqrt();
    let mut dt = opts.dt_fraction * 2.0 / omega_max;
    let mut steps = 0u64;
    let mut converged = false;
    let mut pos = seed.clone();
    for _attempt in 0..5 {
        pos.copy_from_slice(&seed);
        let budget = opts.max_steps.saturating_sub(steps);
        let (outcome, taken) = integrate(&p, &mut pos, dt, opts, budget);
        steps += taken;
        match outcome {
            Outcome::Converged => {
                converged = true;
                break;
            }
            Outcome::MaxSteps => break,
            Outcome::Diverged => dt *= 0.5,
        }
    }

    centre_and_align(&mut pos);
    // Canonical numbering: node 0 is the node closest in direction to the +x axis (a rim tip).
    // The relaxation may elongate the ring along either seed axis, so this is what makes two
    // relaxations comparable node by node.
    let first = pos
        .iter()
        .enumerate()
        .map(|(i, r)| (i, r[1].atan2(r[0]).abs()))
        .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b })
        .0;
    pos.rotate_left(first);
    let (length_m, thickness_m) = extents(&pos, [1.0, 0.0]);
    RelaxedShape {
        length_m,
        thickness_m,
        area_ratio: area(&pos) / (PI * r0_m * r0_m),
        perimeter_m: perimeter(&pos),
        nodes: pos,
        steps,
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R0: f64 = 2.8e-6;
    const N: usize = 76;

    /// Deterministic ring: circle of radius R0 about (cx, cy), each node moved by up to
    /// `amp * l0` in x and y by a small LCG.
    fn perturbed_ring(amp: f64, cx: f64, cy: f64) -> Vec<[f64; 2]> {
        let l0 = 2.0 * R0 * (PI / N as f64).sin();
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut rnd = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        circle(N, R0)
            .into_iter()
            .map(|p| [cx + p[0] + amp * l0 * rnd(), cy + p[1] + amp * l0 * rnd()])
            .collect()
    }

    fn fd_check(p: &MembraneParams, pos: &[[f64; 2]], which: &str) {
        let n = pos.len();
        let mut f = vec![[0.0; 2]; n];
        let e = forces(p, pos, &mut f);
        let e_ref = energy(p, pos);
        let et = e.total().abs().max(e_ref.total().abs());
        assert!(
            (e.total() - e_ref.total()).abs() <= 1e-12 * et,
            "{which}: energy mismatch"
        );
        let h = 1e-6 * p.l0_m;
        let fmax = f
            .iter()
            .map(|v| v[0].abs().max(v[1].abs()))
            .fold(0.0, f64::max);
        assert!(fmax > 0.0, "{which}: zero forces");
        let mut worst = 0.0f64;
        let mut q = pos.to_vec();
        for i in 0..n {
            for d in 0..2 {
                let x = q[i][d];
                q[i][d] = x + h;
                let ep = energy(p, &q).total();
                q[i][d] = x - h;
                let em = energy(p, &q).total();
                q[i][d] = x;
                let fd = -(ep - em) / (2.0 * h);
                worst = worst.max((fd - f[i][d]).abs() / fmax);
            }
        }
        println!("{which}: max |F_fd - F| / max|F| = {worst:.2e}");
        assert!(
            worst < 1e-6,
            "{which}: finite-difference mismatch {worst:e}"
        );
    }

    #[test]
    fn membrane_forces_match_finite_differences() {
        let pos = perturbed_ring(0.05, 1.3e-6, -0.7e-6);
        let full = MembraneParams::paper(3e-13, 0.7, R0, N);
        fd_check(&full, &pos, "total");
        fd_check(
            &MembraneParams {
                k_b: 0.0,
                k_s: 0.0,
                ..full
            },
            &pos,
            "stretch",
        );
        fd_check(
            &MembraneParams {
                k_l: 0.0,
                k_s: 0.0,
                ..full
            },
            &pos,
            "bend",
        );
        fd_check(
            &MembraneParams {
                k_l: 0.0,
                k_b: 0.0,
                ..full
            },
            &pos,
            "area",
        );
        // A strongly bent ring (large turning angles) as well.
        let star: Vec<[f64; 2]> = (0..N)
            .map(|i| {
                let phi = 2.0 * PI * i as f64 / N as f64;
                let r = R0 * (1.0 + 0.3 * (5.0 * phi).cos());
                [r * phi.cos(), r * phi.sin()]
            })
            .collect();
        fd_check(&full, &star, "star");
    }

    #[test]
    fn membrane_forces_balance() {
        let full = MembraneParams::paper(3e-13, 0.481, R0, N);
        let pos = perturbed_ring(0.05, 40e-6, 15e-6);
        let mut f = vec![[0.0; 2]; N];
        forces(&full, &pos, &mut f);
        let (mut sx, mut sy, mut tq) = (0.0, 0.0, 0.0);
        let (mut fabs, mut tabs) = (0.0, 0.0);
        for (r, fi) in pos.iter().zip(&f) {
            sx += fi[0];
            sy += fi[1];
            tq += cross(*r, *fi);
            let fm = dot(*fi, *fi).sqrt();
            fabs += fm;
            tabs += dot(*r, *r).sqrt() * fm;
        }
        println!("net force {sx:e} {sy:e} (scale {fabs:e}), torque {tq:e} (scale {tabs:e})");
        assert!(sx.abs() < 1e-13 * fabs && sy.abs() < 1e-13 * fabs);
        assert!(tq.abs() < 1e-12 * tabs);
    }

    #[test]
    fn membrane_geometry_helpers() {
        let c = circle(N, R0);
        assert!((c[0][0] - R0).abs() < 1e-20 && c[0][1] == 0.0);
        let poly = 0.5 * N as f64 * R0 * R0 * (2.0 * PI / N as f64).sin();
        assert!((area(&c) - poly).abs() < 1e-12 * poly);
        let rev: Vec<_> = c.iter().rev().copied().collect();
        assert!((area(&rev) + poly).abs() < 1e-12 * poly);
        let l0 = 2.0 * R0 * (PI / N as f64).sin();
        assert!((perimeter(&c) - N as f64 * l0).abs() < 1e-12 * l0);
        let shifted: Vec<_> = c.iter().map(|p| [p[0] + 5e-6, p[1] - 3e-6]).collect();
        let g = centroid(&shifted);
        assert!((g[0] - 5e-6).abs() < 1e-18 && (g[1] + 3e-6).abs() < 1e-18);
        // A rotated ellipse: length and thickness are its axes.
        let th: f64 = 0.6;
        let ell: Vec<[f64; 2]> = (0..400)
            .map(|i| {
                let phi = 2.0 * PI * i as f64 / 400.0;
                let (x, y) = (3e-6 * phi.cos(), 1e-6 * phi.sin());
                [x * th.cos() - y * th.sin(), x * th.sin() + y * th.cos()]
            })
            .collect();
        let (l, t) = length_thickness(&ell);
        assert!(
            (l - 6e-6).abs() < 1e-9 && (t - 2e-6).abs() < 1e-9,
            "{l} {t}"
        );
        let mut e2 = ell.clone();
        centre_and_align(&mut e2);
        let (lx, ty) = extents(&e2, [1.0, 0.0]);
        assert!((lx - 6e-6).abs() < 1e-9 && (ty - 2e-6).abs() < 1e-9);
        assert!(area(&e2) > 0.0);
    }

    /// Vertical extent of the polygon's intersection with the line x = x0.
    fn thickness_at(pos: &[[f64; 2]], x0: f64) -> f64 {
        let n = pos.len();
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for i in 0..n {
            let (p, q) = (pos[i], pos[(i + 1) % n]);
            if (p[0] - x0) * (q[0] - x0) <= 0.0 && p[0] != q[0] {
                let t = (x0 - p[0]) / (q[0] - p[0]);
                let y = p[1] + t * (q[1] - p[1]);
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
        if hi < lo { 0.0 } else { hi - lo }
    }

    #[test]
    fn membrane_equilibrium_shapes() {
        let opts = RelaxOptions::default();
        let l0 = 2.0 * R0 * (PI / N as f64).sin();
        let p_init = N as f64 * l0;
        for &s in &[0.481, 0.7, 0.9] {
            let t0 = std::time::Instant::now();
            let sh = equilibrium_shape(N, R0, s, 3e-13, &opts);
            let el = t0.elapsed();
            let t_centre = thickness_at(&sh.nodes, 0.0);
            let t_max = (0..=400)
                .map(|k| thickness_at(&sh.nodes, sh.length_m * (k as f64 / 400.0 - 0.5)))
                .fold(0.0, f64::max);
            println!(
                "s* = {s}: length {:.4} um, thickness {:.4} um (centre {:.4} um, max {:.4} um), \
                 area ratio {:.6}, perimeter {:.4} um (initial {:.4} um, {:+.3} %), steps {}, \
                 converged {}, {:.0} ms",
                sh.length_m * 1e6,
                sh.thickness_m * 1e6,
                t_centre * 1e6,
                t_max * 1e6,
                sh.area_ratio,
                sh.perimeter_m * 1e6,
                p_init * 1e6,
                100.0 * (sh.perimeter_m / p_init - 1.0),
                sh.steps,
                sh.converged,
                el.as_secs_f64() * 1e3
            );
            assert!(sh.converged);
            assert!((sh.area_ratio / s - 1.0).abs() < 1e-3);
            assert!((sh.perimeter_m / p_init - 1.0).abs() < 1e-2);
            let g = centroid(&sh.nodes);
            assert!(g[0].abs() < 1e-6 * R0 && g[1].abs() < 1e-6 * R0);
            assert!(sh.length_m >= sh.thickness_m);
            if s == 0.481 {
                assert!(t_centre < t_max, "not biconcave: {t_centre} vs {t_max}");
            }
        }
    }

    /// Largest distance between corresponding nodes of two rings.
    fn max_node_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(p, q)| dot(sub(*p, *q), sub(*p, *q)).sqrt())
            .fold(0.0, f64::max)
    }

    #[test]
    fn membrane_shape_independent_of_k_b() {
        let opts = RelaxOptions::default();
        let a = equilibrium_shape(N, R0, 0.481, 3e-13, &opts);
        let b = equilibrium_shape(N, R0, 0.481, 3e-12, &opts);
        assert!(a.converged && b.converged);
        let dl = (a.length_m / b.length_m - 1.0).abs();
        let dt = (a.thickness_m / b.thickness_m - 1.0).abs();
        let dn = max_node_distance(&a.nodes, &b.nodes);
        println!("k_b 3e-13 vs 3e-12: length {dl:.2e}, thickness {dt:.2e}, node-wise {dn:.2e} m");
        assert!(dl < 1e-3 && dt < 1e-3);
        assert!(dn < 1e-4 * R0, "node-wise difference {dn:e} m");
    }

    #[test]
    fn membrane_shape_independent_of_mass_and_friction() {
        let base = RelaxOptions::default();
        let a = equilibrium_shape(N, R0, 0.481, 3e-13, &base);
        for (mf, gf) in [(0.1, 1.0), (1.0, 20.0)] {
            let opts = RelaxOptions {
                mass_kg: base.mass_kg * mf,
                friction_n_s_m: base.friction_n_s_m * gf,
                ..base.clone()
            };
            let b = equilibrium_shape(N, R0, 0.481, 3e-13, &opts);
            assert!(b.converged);
            let dn = max_node_distance(&a.nodes, &b.nodes);
            println!(
                "m x{mf}, gamma x{gf}: {} steps, node-wise {dn:.2e} m",
                b.steps
            );
            assert!(dn < 1e-4 * R0, "node-wise difference {dn:e} m");
        }
    }

    /// The single scatter loop [`forces_with`] replaced, kept as the reference it must
    /// equal bit for bit.
    fn forces_scatter(p: &MembraneParams, pos: &[[f64; 2]], out: &mut [[f64; 2]]) -> Energy {
        let n = pos.len();
        assert!(n >= 3, "a membrane ring needs at least 3 nodes");
        assert_eq!(out.len(), n, "force buffer and ring differ in length");

        let s_e = p.area_eq_m2;
        let ds = (area(pos) - s_e) / s_e;
        // -dGamma/ds times the 1/2 of the shoelace gradient.
        let ca = -0.5 * p.k_s * ds / s_e;
        let l0 = p.l0_m;
        let inv_l0 = 1.0 / l0;
        let cl = p.k_l * inv_l0 * inv_l0;
        let k_b = p.k_b;

        out.fill([0.0, 0.0]);
        let (mut st, mut be) = (0.0, 0.0);

        let mut cur = pos[0];
        let mut a = sub(cur, pos[n - 1]);
        let mut inv_la = 1.0 / dot(a, a).sqrt();
        for i in 0..n {
            let im = if i == 0 { n - 1 } else { i - 1 };
            let ip = if i + 1 == n { 0 } else { i + 1 };
            let next = pos[ip];
            let b = sub(next, cur);
            let lb = dot(b, b).sqrt();
            let inv_lb = 1.0 / lb;

            // Stretch of edge i (i -> i+1): +dE/dl * b/|b| on node i, the opposite on node i+1.
            let strain = (lb - l0) * inv_l0;
            st += strain * strain;
            let fs = cl * (lb - l0) * inv_lb;
            let f_edge = [fs * b[0], fs * b[1]];

            // Bending at node i: w = k_b/(1+c)^2, F = w dc/dr.
            let inv_ab = inv_la * inv_lb;
            let c = dot(a, b) * inv_ab;
            let inv_opc = 1.0 / (1.0 + c);
            be += (1.0 - c) * inv_opc;
            let w = k_b * inv_opc * inv_opc;
            let wab = w * inv_ab;
            let wa = w * c * inv_la * inv_la;
            let wb = w * c * inv_lb * inv_lb;
            let dca = [wab * b[0] - wa * a[0], wab * b[1] - wa * a[1]];
            let dcb = [wab * a[0] - wb * b[0], wab * a[1] - wb * b[1]];

            // Area at node i: ds/dr_i = perp(r_{i+1} - r_{i-1})/2 with r_{i+1} - r_{i-1} = a + b.
            let fa = [ca * (a[1] + b[1]), -ca * (a[0] + b[0])];

            let fm = &mut out[im];
            fm[0] -= dca[0];
            fm[1] -= dca[1];
            let fi = &mut out[i];
            fi[0] += f_edge[0] + dca[0] - dcb[0] + fa[0];
            fi[1] += f_edge[1] + dca[1] - dcb[1] + fa[1];
            let fp = &mut out[ip];
            fp[0] += dcb[0] - f_edge[0];
            fp[1] += dcb[1] - f_edge[1];

            cur = next;
            a = b;
            inv_la = inv_lb;
        }

        Energy {
            stretch: 0.5 * p.k_l * st,
            bend: 0.5 * k_b * be,
            area: 0.5 * p.k_s * ds * ds,
        }
    }

    #[test]
    fn three_passes_equal_the_scatter_loop_bit_for_bit() {
        let mut scratch = ForceScratch::default();
        for (k, &n) in [3usize, 4, 7, 76, 200].iter().enumerate() {
            for amp in [0.0, 0.05, 0.3] {
                let r0 = 3.9e-6;
                let mut pos = circle(n, r0);
                let mut seed = 12345u64 + k as u64;
                for q in &mut pos {
                    for v in q.iter_mut() {
                        seed = seed
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407);
                        *v += amp * r0 * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                    }
                    q[0] += 70e-6;
                }
                let p = MembraneParams::paper(3e-13, 0.7, r0, n);
                let mut a = vec![[0.0; 2]; n];
                let ea = forces_scatter(&p, &pos, &mut a);
                // Every instruction-set level this CPU runs, with scratch reused from rings of
                // other sizes, as cells of different rings would leave it.
                let levels = [Simd::Generic, Simd::Avx2, Simd::Avx512];
                for &simd in levels.iter().filter(|&&s| s <= Simd::detected()) {
                    let mut b = vec![[0.0; 2]; n];
                    let eb = forces_with_simd(simd, &p, &pos, &mut b, &mut scratch);
                    for i in 0..n {
                        for c in 0..2 {
                            assert_eq!(
                                a[i][c].to_bits(),
                                b[i][c].to_bits(),
                                "n {n} amp {amp} node {i} {}",
                                simd.name()
                            );
                        }
                    }
                    for (x, y) in [
                        (ea.stretch, eb.stretch),
                        (ea.bend, eb.bend),
                        (ea.area, eb.area),
                    ] {
                        assert_eq!(x.to_bits(), y.to_bits(), "energy, n {n}");
                    }
                }
            }
        }
    }
}
