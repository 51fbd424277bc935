//! Property tests (proptest) of the membrane forces: no net force or torque, minus the
//! energy gradient, the same under rigid motion.
//!
//! Each property is a `check_*` function returning `Err` with a description when it does not
//! hold; the proptest blocks run them on random inputs, and the plain `#[test]` at the end
//! feeds them deliberately wrong data to show that each one can fail.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rbcflow::cells::membrane::{self, MembraneParams};
use std::f64::consts::PI;

fn fail(e: String) -> TestCaseError {
    TestCaseError::fail(e)
}

// ---------------------------------------------------------------------------------------------
// Membrane
// ---------------------------------------------------------------------------------------------

/// A smoothly perturbed circle and the membrane constants to evaluate it with.
#[derive(Clone, Debug)]
struct Ring {
    nodes: usize,
    r0_m: f64,
    /// Radial modes k = 2, 3, ...: (relative amplitude, phase).
    radial: Vec<(f64, f64)>,
    /// Tangential displacement: (mode, amplitude as a fraction of the node spacing, phase).
    tangential: (usize, f64, f64),
    centre_m: (f64, f64),
    k_b: f64,
    reduced_area: f64,
    /// Which energies are on: bit 0 stretch, bit 1 bending, bit 2 area (never 0).
    parts: u8,
}

impl Ring {
    fn positions(&self) -> Vec<[f64; 2]> {
        let n = self.nodes as f64;
        let (m, ta, tp) = self.tangential;
        (0..self.nodes)
            .map(|i| {
                let phi0 = 2.0 * PI * i as f64 / n;
                let phi = phi0 + ta * (2.0 * PI / n) * (m as f64 * phi0 + tp).sin();
                let rel: f64 = self
                    .radial
                    .iter()
                    .enumerate()
                    .map(|(k, (a, p))| a * ((k + 2) as f64 * phi + p).cos())
                    .sum();
                let r = self.r0_m * (1.0 + rel);
                [
                    self.centre_m.0 + r * phi.cos(),
                    self.centre_m.1 + r * phi.sin(),
                ]
            })
            .collect()
    }

    fn params(&self) -> MembraneParams {
        let mut p = MembraneParams::paper(self.k_b, self.reduced_area, self.r0_m, self.nodes);
        if self.parts & 1 == 0 {
            p.k_l = 0.0;
        }
        if self.parts & 2 == 0 {
            p.k_b = 0.0;
        }
        if self.parts & 4 == 0 {
            p.k_s = 0.0;
        }
        p
    }
}

fn ring() -> impl Strategy<Value = Ring> {
    (8usize..=120).prop_flat_map(|nodes| {
        // Smooth: radial modes up to k = 5 but never finer than N/4.
        let modes = (nodes / 4).clamp(1, 4);
        // Amplitudes of at least 0.5 % keep every energy (hence every force) well away from zero.
        let amp = prop_oneof![0.005f64..0.05, -0.05f64..-0.005];
        (
            Just(nodes),
            1.0e-6f64..5.0e-6,
            prop::collection::vec((amp, 0.0f64..2.0 * PI), 1..=modes),
            (1usize..=3, 0.05f64..0.25, 0.0f64..2.0 * PI),
            (-50.0e-6f64..50.0e-6, -50.0e-6f64..50.0e-6),
            -14.0f64..-10.0,
            prop_oneof![0.45f64..0.85, 1.02f64..1.2],
            1u8..=7,
        )
            .prop_map(
                |(nodes, r0_m, radial, tangential, centre_m, log_kb, reduced_area, parts)| Ring {
                    nodes,
                    r0_m,
                    radial,
                    tangential,
                    centre_m,
                    k_b: 10f64.powf(log_kb),
                    reduced_area,
                    parts,
                },
            )
    })
}

fn norm(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

fn max_norm(f: &[[f64; 2]]) -> f64 {
    f.iter().map(|v| norm(*v)).fold(0.0, f64::max)
}

/// `err <= tol`, false for NaN.
fn within(err: f64, tol: f64) -> bool {
    err <= tol
}

fn forces_of(p: &MembraneParams, pos: &[[f64; 2]]) -> (Vec<[f64; 2]>, membrane::Energy) {
    let mut f = vec![[0.0; 2]; pos.len()];
    let e = membrane::forces(p, pos, &mut f);
    (f, e)
}

/// Round-off yardstick for the forces: the largest magnitude, over the nodes, of the individual
/// gradient terms that [`membrane::forces`] adds up (module docs, "Exact gradients"). Near a
/// circle the bending terms of neighbouring angles nearly cancel, so the net forces can be
/// thousands of times smaller than this; round-off scales with it, not with the net force.
fn gross_force_scale(p: &MembraneParams, pos: &[[f64; 2]]) -> f64 {
    let n = pos.len();
    let s = membrane::area(pos);
    let ca = (p.k_s * (s - p.area_eq_m2) / (p.area_eq_m2 * p.area_eq_m2)).abs();
    (0..n)
        .map(|i| {
            let (rm, r, rp) = (pos[(i + n - 1) % n], pos[i], pos[(i + 1) % n]);
            let a = [r[0] - rm[0], r[1] - rm[1]];
            let b = [rp[0] - r[0], rp[1] - r[1]];
            let (la, lb) = (norm(a), norm(b));
            let c = (a[0] * b[0] + a[1] * b[1]) / (la * lb);
            let stretch = p.k_l * (lb - p.l0_m).abs() / (p.l0_m * p.l0_m);
            let bend = p.k_b / ((1.0 + c) * (1.0 + c)) * 2.0 * (1.0 / la + 1.0 / lb);
            let area = 0.5 * ca * norm([a[0] + b[0], a[1] + b[1]]);
            stretch + bend + area
        })
        .fold(0.0, f64::max)
}

/// Stiffness yardstick (N/m per node), an upper estimate of how much a force changes when one
/// node moves by unit distance: stretch `4 k_l / l0^2`, bending `16 k_b / ((1 + c)^2 l^2)`,
/// area `k_s (|s - s_e| + N l^2) / s_e^2` (the rank-one penalty, `|ds/dr| ~ l`). A coordinate
/// rounded by `eps |x|` moves the forces by about `K eps |x|`.
fn stiffness_scale(p: &MembraneParams, pos: &[[f64; 2]]) -> f64 {
    let n = pos.len();
    let (mut lmin, mut lmax, mut opc_min) = (f64::INFINITY, 0.0f64, f64::INFINITY);
    for i in 0..n {
        let (rm, r, rp) = (pos[(i + n - 1) % n], pos[i], pos[(i + 1) % n]);
        let a = [r[0] - rm[0], r[1] - rm[1]];
        let b = [rp[0] - r[0], rp[1] - r[1]];
        let (la, lb) = (norm(a), norm(b));
        lmin = lmin.min(lb);
        lmax = lmax.max(lb);
        opc_min = opc_min.min(1.0 + (a[0] * b[0] + a[1] * b[1]) / (la * lb));
    }
    let s_e = p.area_eq_m2;
    let ds = (membrane::area(pos) - s_e).abs();
    4.0 * p.k_l / (p.l0_m * p.l0_m)
        + 16.0 * p.k_b / (opc_min * opc_min * lmin * lmin)
        + p.k_s * (ds + n as f64 * lmax * lmax) / (s_e * s_e)
}

/// Largest coordinate magnitude: coordinates of size `|x|` carry a rounding of `eps |x|`.
fn coordinate_scale(pos: &[[f64; 2]]) -> f64 {
    pos.iter()
        .map(|r| r[0].abs().max(r[1].abs()))
        .fold(0.0, f64::max)
}

/// The forces sum to zero: `|sum F| <= N (1e-13 max|F| + 4 eps G)`, `G` the gross scale (each
/// gradient term is added to one node and subtracted from another, so only the summation
/// rounds).
fn check_net_force(f: &[[f64; 2]], gross: f64) -> Result<(), String> {
    let fmax = max_norm(f);
    if !(fmax > 0.0 && fmax.is_finite()) {
        return Err(format!("largest force is {fmax:e}"));
    }
    let s = f.iter().fold([0.0, 0.0], |s, v| [s[0] + v[0], s[1] + v[1]]);
    let n = f.len() as f64;
    let tol = n * (1e-13 * fmax + 4.0 * f64::EPSILON * gross);
    if !within(norm(s), tol) {
        return Err(format!(
            "|sum F| = {:e} > {tol:e} (max|F| {fmax:e}, gross {gross:e})",
            norm(s)
        ));
    }
    Ok(())
}

/// No net torque about the centroid, relative to sum |r - c| |F|.
fn check_net_torque(pos: &[[f64; 2]], f: &[[f64; 2]]) -> Result<(), String> {
    let c = membrane::centroid(pos);
    let (mut tq, mut scale) = (0.0, 0.0);
    for (r, v) in pos.iter().zip(f) {
        let d = [r[0] - c[0], r[1] - c[1]];
        tq += d[0] * v[1] - d[1] * v[0];
        scale += norm(d) * norm(*v);
    }
    let rel = tq.abs() / scale;
    let tol = 1e-13 * f.len() as f64;
    if !within(rel, tol) {
        return Err(format!(
            "|torque| / sum |r - c||F| = {rel:e} > {tol:e} (torque {tq:e})"
        ));
    }
    Ok(())
}

/// Relative step of the finite differences: nodes move by `FD_STEP * l0`.
const FD_STEP: f64 = 1e-5;
/// Allowed mismatch relative to the size of the directional derivative.
const FD_RTOL: f64 = 1e-6;

/// Round-off estimate of [`membrane::energy`] at `pos` (J/m), from its formulas, with `eps` the
/// unit round-off and every coordinate (of size up to `|x|`) already rounded by `eps |x|`:
///
/// * stretch: `l_i` is off by `eps (l_i + 2 |x|)`, so `E_l` by `k_l sum |strain_i| that / l0`;
/// * bending: `c_i` is off by a few `eps` (the products and the square root) plus
///   `sin(theta_i) 2 eps |x| / l_i` (the edge directions); `(1 - c)/(1 + c)` moves by
///   `2/(1 + c)^2` times that. The first part does not shrink with the turning angle, so the
///   bending energy of a near-circle with many nodes has a relative precision of only about
///   `N^2 eps`: this term dominates for fine rings;
/// * area: the shoelace sum is off by `eps sum |r_i - r_0| l_i` plus `eps |x|` times the
///   perimeter, and `Gamma_s` by `k_s |s - s_e| / s_e^2` times that.
fn energy_roundoff(p: &MembraneParams, pos: &[[f64; 2]]) -> f64 {
    let eps = f64::EPSILON;
    let n = pos.len();
    let x = coordinate_scale(pos);
    let (mut stretch, mut bend, mut shoelace, mut perim) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let (rm, r, rp) = (pos[(i + n - 1) % n], pos[i], pos[(i + 1) % n]);
        let a = [r[0] - rm[0], r[1] - rm[1]];
        let b = [rp[0] - r[0], rp[1] - r[1]];
        let (la, lb) = (norm(a), norm(b));
        let c = (a[0] * b[0] + a[1] * b[1]) / (la * lb);
        let sin = (a[0] * b[1] - a[1] * b[0]).abs() / (la * lb);
        let strain = (lb - p.l0_m) / p.l0_m;
        stretch += strain.abs() * eps * (lb + 2.0 * x) / p.l0_m;
        bend += 2.0 / ((1.0 + c) * (1.0 + c)) * eps * (4.0 + sin * 2.0 * x / la.min(lb));
        shoelace += eps * norm([r[0] - pos[0][0], r[1] - pos[0][1]]) * lb;
        perim += lb;
    }
    let s_e = p.area_eq_m2;
    let ds = (membrane::area(pos) - s_e).abs();
    let area = p.k_s * ds / (s_e * s_e) * (shoelace + eps * x * perim);
    p.k_l * stretch + 0.5 * p.k_b * bend + area
}

/// Central difference of `energy` along `dir` (components in [-1, 1], in units of `l0`)
/// against the forces: `E(x + h v) - E(x - h v) = -F . (x_+ - x_-)` to second order.
///
/// The step is relative (`h = FD_STEP * l0`, so that every node moves by a fixed fraction of
/// an edge whatever the ring's size): the truncation error (~h^2) is then about 1e-10 of the
/// derivative, and the difference of the energies stays far above their round-off. The
/// tolerance is `FD_RTOL` of `sum |F_i . dx_i|` (the derivative's scale, immune to
/// cancellation) plus four times the round-off of the two energies ([`energy_roundoff`]).
fn check_finite_difference(
    p: &MembraneParams,
    pos: &[[f64; 2]],
    f: &[[f64; 2]],
    dir: &[[f64; 2]],
) -> Result<(), String> {
    let h = FD_STEP * p.l0_m;
    let shifted = |sign: f64| -> Vec<[f64; 2]> {
        pos.iter()
            .zip(dir)
            .map(|(r, d)| [r[0] + sign * h * d[0], r[1] + sign * h * d[1]])
            .collect()
    };
    let (xp, xm) = (shifted(1.0), shifted(-1.0));
    let (ep, em) = (
        membrane::energy(p, &xp).total(),
        membrane::energy(p, &xm).total(),
    );
    let (mut pred, mut scale) = (0.0, 0.0);
    for i in 0..pos.len() {
        // The displacement actually applied, after rounding of the coordinates.
        let dx = [xp[i][0] - xm[i][0], xp[i][1] - xm[i][1]];
        let w = -(f[i][0] * dx[0] + f[i][1] * dx[1]);
        pred += w;
        scale += w.abs();
    }
    let fd = ep - em;
    let noise = 4.0 * (energy_roundoff(p, &xp) + energy_roundoff(p, &xm));
    let tol = FD_RTOL * scale + noise;
    if !within((fd - pred).abs(), tol) {
        return Err(format!(
            "E(x+) - E(x-) = {fd:e}, -F.dx = {pred:e}: mismatch {:e} > tolerance {tol:e} \
             (scale {scale:e}, round-off part {noise:e})",
            (fd - pred).abs()
        ));
    }
    Ok(())
}

/// The energy `forces` returns equals `energy`.
fn check_energy_consistent(got: membrane::Energy, want: membrane::Energy) -> Result<(), String> {
    for (name, a, b) in [
        ("stretch", got.stretch, want.stretch),
        ("bend", got.bend, want.bend),
        ("area", got.area, want.area),
    ] {
        if !within((a - b).abs(), 1e-12 * a.abs().max(b.abs())) {
            return Err(format!("{name}: forces() says {a:e}, energy() {b:e}"));
        }
    }
    Ok(())
}

/// Rotate by `theta` about the origin, then translate by `t`.
fn move_ring(pos: &[[f64; 2]], theta: f64, t: (f64, f64)) -> Vec<[f64; 2]> {
    let (s, c) = theta.sin_cos();
    pos.iter()
        .map(|r| [c * r[0] - s * r[1] + t.0, s * r[0] + c * r[1] + t.1])
        .collect()
}

/// `g` = forces of `moved`, the ring `pos` rotated by `theta` and translated; it must equal `f`
/// rotated by `theta`, to `1e-9 max|F|` plus round-off: `16 eps (G + K |x|)`, with `G` the
/// gross force scale (rounding of the terms), `K` the stiffness scale and `|x|` the larger
/// coordinate of the two rings (rounding of the moved coordinates).
fn check_rigid_motion(
    p: &MembraneParams,
    pos: &[[f64; 2]],
    f: &[[f64; 2]],
    moved: &[[f64; 2]],
    g: &[[f64; 2]],
    theta: f64,
) -> Result<(), String> {
    let (s, c) = theta.sin_cos();
    let fmax = max_norm(f);
    let mut worst = 0.0f64;
    for (a, b) in f.iter().zip(g) {
        let ra = [c * a[0] - s * a[1], s * a[0] + c * a[1]];
        worst = worst.max(norm([ra[0] - b[0], ra[1] - b[1]]));
    }
    let xmax = coordinate_scale(pos).max(coordinate_scale(moved));
    let gross = gross_force_scale(p, pos);
    let stiff = stiffness_scale(p, pos);
    let tol = 1e-9 * fmax + 16.0 * f64::EPSILON * (gross + stiff * xmax);
    if !within(worst, tol) {
        return Err(format!(
            "max |R F - F'| = {worst:e} > {tol:e} (max|F| {fmax:e}, gross {gross:e}, \
             stiffness {stiff:e})"
        ));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn membrane_forces_sum_to_zero(r in ring()) {
        let (p, pos) = (r.params(), r.positions());
        let (f, _) = forces_of(&p, &pos);
        check_net_force(&f, gross_force_scale(&p, &pos)).map_err(fail)?;
    }

    #[test]
    fn membrane_forces_exert_no_torque(r in ring()) {
        let pos = r.positions();
        let (f, _) = forces_of(&r.params(), &pos);
        check_net_torque(&pos, &f).map_err(fail)?;
    }

    #[test]
    fn membrane_forces_are_minus_the_energy_gradient(
        r in ring(),
        dirs in prop::collection::vec(prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 120), 3),
    ) {
        let p = r.params();
        let pos = r.positions();
        let (f, e) = forces_of(&p, &pos);
        check_energy_consistent(e, membrane::energy(&p, &pos)).map_err(fail)?;
        for d in &dirs {
            let dir: Vec<[f64; 2]> = d[..pos.len()].iter().map(|&(x, y)| [x, y]).collect();
            check_finite_difference(&p, &pos, &f, &dir).map_err(fail)?;
        }
    }

    #[test]
    fn membrane_forces_move_with_the_ring(
        r in ring(),
        theta in 0.0f64..2.0 * PI,
        t in (-50.0e-6f64..50.0e-6, -50.0e-6f64..50.0e-6),
    ) {
        let p = r.params();
        let pos = r.positions();
        let (f, e) = forces_of(&p, &pos);
        let moved = move_ring(&pos, theta, t);
        let (g, e2) = forces_of(&p, &moved);
        check_rigid_motion(&p, &pos, &f, &moved, &g, theta).map_err(fail)?;
        // Translation alone.
        let shifted = move_ring(&pos, 0.0, t);
        let (g, e3) = forces_of(&p, &shifted);
        check_rigid_motion(&p, &pos, &f, &shifted, &g, 0.0).map_err(fail)?;
        for (name, other) in [("rotated", e2.total()), ("translated", e3.total())] {
            let rel = (other - e.total()).abs() / e.total();
            prop_assert!(rel <= 1e-9, "{} ring: energy changed by {:e} (relative)", name, rel);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The checks can fail
// ---------------------------------------------------------------------------------------------

fn sample_ring() -> Ring {
    Ring {
        nodes: 40,
        r0_m: 2.8e-6,
        radial: vec![(0.03, 0.4), (-0.02, 1.0)],
        tangential: (2, 0.1, 0.3),
        centre_m: (12e-6, -7e-6),
        k_b: 3e-13,
        reduced_area: 0.7,
        parts: 7,
    }
}

#[test]
fn membrane_checks_can_fail() {
    let r = sample_ring();
    let p = r.params();
    let pos = r.positions();
    let (f, _) = forces_of(&p, &pos);
    let gross = gross_force_scale(&p, &pos);
    let dir: Vec<[f64; 2]> = (0..pos.len())
        .map(|i| [(i as f64 * 0.7).sin(), (i as f64 * 1.3).cos()])
        .collect();
    check_net_force(&f, gross).unwrap();
    check_net_torque(&pos, &f).unwrap();
    check_finite_difference(&p, &pos, &f, &dir).unwrap();
    let moved = move_ring(&pos, 0.8, (1e-6, 2e-6));
    let g = forces_of(&p, &moved).0;
    check_rigid_motion(&p, &pos, &f, &moved, &g, 0.8).unwrap();

    // A uniform extra force: net force.
    let fmax = max_norm(&f);
    let shifted: Vec<_> = f.iter().map(|v| [v[0] + 1e-9 * fmax, v[1]]).collect();
    assert!(check_net_force(&shifted, gross).is_err());
    // A rigid rotation field (zero net force): torque. It turns about the node mean, so that
    // the added field itself sums to zero.
    let n = pos.len() as f64;
    let m = pos
        .iter()
        .fold([0.0, 0.0], |s, q| [s[0] + q[0] / n, s[1] + q[1] / n]);
    let w = 1e-8 * fmax / r.r0_m;
    let spun: Vec<_> = f
        .iter()
        .zip(&pos)
        .map(|(v, q)| [v[0] - w * (q[1] - m[1]), v[1] + w * (q[0] - m[0])])
        .collect();
    check_net_force(&spun, gross).unwrap();
    assert!(check_net_torque(&pos, &spun).is_err());
    // Forces 0.1 % too large: finite differences.
    let big: Vec<_> = f.iter().map(|v| [1.001 * v[0], 1.001 * v[1]]).collect();
    assert!(check_finite_difference(&p, &pos, &big, &dir).is_err());
    // One of the three parts left out, or with the wrong sign: finite differences.
    for part in [
        MembraneParams {
            k_b: 0.0,
            k_s: 0.0,
            ..p
        },
        MembraneParams {
            k_l: 0.0,
            k_s: 0.0,
            ..p
        },
        MembraneParams {
            k_l: 0.0,
            k_b: 0.0,
            ..p
        },
    ] {
        let (fp, _) = forces_of(&part, &pos);
        let without: Vec<_> = f
            .iter()
            .zip(&fp)
            .map(|(a, b)| [a[0] - b[0], a[1] - b[1]])
            .collect();
        let flipped: Vec<_> = f
            .iter()
            .zip(&fp)
            .map(|(a, b)| [a[0] - 2.0 * b[0], a[1] - 2.0 * b[1]])
            .collect();
        assert!(check_finite_difference(&p, &pos, &without, &dir).is_err());
        assert!(check_finite_difference(&p, &pos, &flipped, &dir).is_err());
    }
    // Forces not rotated with the ring.
    let turned = move_ring(&pos, 0.8, (0.0, 0.0));
    let g = forces_of(&p, &turned).0;
    assert!(check_rigid_motion(&p, &pos, &f, &turned, &g, 0.0).is_err());
}
