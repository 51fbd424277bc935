//! Equilibrium shapes (eq. 13): the damped relaxation of a seeded circle under a smooth
//! deflation ramp, its stopping rule, and the centred, aligned and renumbered result.

use super::elastic::{ForceScratch, forces_with};
use super::polygon::{area, centre_and_align, extents, perimeter};
use super::{MembraneParams, dot};
use std::f64::consts::PI;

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
    use super::super::polygon::centroid;
    use super::super::sub;
    use super::super::test_ring::{N, R0};
    use super::*;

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
}
