//! The quasi-energy `E_q = E_l + E_b + Gamma_s` of a ring (eqs. 9-11) and its exact negative
//! gradient, the node forces of eq. 12, computed in three unit-stride passes with a reusable
//! scratch and compiled for the widest instruction set the CPU runs.

use super::polygon::area;
use super::{Energy, MembraneParams, dot, sub};
use crate::lattice::simd::{Simd, dispatch};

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

#[cfg(test)]
mod tests {
    use super::super::cross;
    use super::super::polygon::circle;
    use super::super::test_ring::{N, R0};
    use super::*;
    use std::f64::consts::PI;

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
