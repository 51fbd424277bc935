//! The point forms of the two operators: [`spread`] point forces onto a lattice-sized field and
//! [`interpolate`] a lattice field at points, computing each point's weights as they go.

use super::kernel::{Kernel, point_weights};
use crate::geometry::Grid;

/// Add the force densities (N/m^3) of point forces `forces` (N/m) at `points` (m) to `fx`, `fy`
/// (length `nx * ny`, row-major `j * nx + i`). Support nodes beyond the y edges are skipped.
pub fn spread(
    kernel: Kernel,
    grid: &Grid,
    points: &[[f64; 2]],
    forces: &[[f64; 2]],
    fx: &mut [f64],
    fy: &mut [f64],
) {
    let (nx, ny) = (grid.nx, grid.ny);
    assert_eq!(points.len(), forces.len(), "one force per point");
    assert_eq!(fx.len(), nx * ny, "fx must have nx * ny entries");
    assert_eq!(fy.len(), nx * ny, "fy must have nx * ny entries");
    let inv_area = 1.0 / (grid.dx_m * grid.dx_m);
    for (p, f) in points.iter().zip(forces) {
        let (wx, cols, wy) = point_weights(kernel, grid, *p);
        let (gx, gy) = (f[0] * inv_area, f[1] * inv_area);
        for (n, &wyn) in wy.w[..wy.len].iter().enumerate() {
            let j = wy.first + n as i64;
            if j < 0 || j >= ny as i64 {
                continue;
            }
            let row = j as usize * nx;
            let (ax, ay) = (gx * wyn, gy * wyn);
            for (&wxm, &i) in wx.w[..wx.len].iter().zip(&cols) {
                let k = row + i;
                fx[k] += ax * wxm;
                fy[k] += ay * wxm;
            }
        }
    }
}

/// Overwrite `out` with velocities interpolated from `ux`, `uy` (any consistent units; length
/// `nx * ny`, row-major) at `points` (m). Support nodes beyond the y edges are skipped.
pub fn interpolate(
    kernel: Kernel,
    grid: &Grid,
    ux: &[f64],
    uy: &[f64],
    points: &[[f64; 2]],
    out: &mut [[f64; 2]],
) {
    let (nx, ny) = (grid.nx, grid.ny);
    assert_eq!(points.len(), out.len(), "one output per point");
    assert_eq!(ux.len(), nx * ny, "ux must have nx * ny entries");
    assert_eq!(uy.len(), nx * ny, "uy must have nx * ny entries");
    for (p, o) in points.iter().zip(out.iter_mut()) {
        let (wx, cols, wy) = point_weights(kernel, grid, *p);
        let (mut sx, mut sy) = (0.0, 0.0);
        for (n, &wyn) in wy.w[..wy.len].iter().enumerate() {
            let j = wy.first + n as i64;
            if j < 0 || j >= ny as i64 {
                continue;
            }
            let row = j as usize * nx;
            let (mut rx, mut ry) = (0.0, 0.0);
            for (&wxm, &i) in wx.w[..wx.len].iter().zip(&cols) {
                let k = row + i;
                rx += ux[k] * wxm;
                ry += uy[k] * wxm;
            }
            sx += rx * wyn;
            sy += ry * wyn;
        }
        *o = [sx, sy];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cells::ib::test_support::{Rng, box_len, grid};
    use crate::cells::ib::weights_1d;

    #[test]
    fn spreading_conserves_force() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        // Points well inside in y, anywhere in x including across the seam and outside the box.
        let mut points = vec![
            [x_lo - 0.3 * g.dx_m, y_lo + 5.2 * g.dx_m],
            [x_lo + 0.1 * g.dx_m, y_lo + 6.7 * g.dx_m],
            [x_lo + l - 0.2 * g.dx_m, y_lo + 8.0 * g.dx_m],
            [x_lo + l + 1.4 * g.dx_m, y_lo + 9.5 * g.dx_m],
            [x_lo - 2.0 * l + 0.7 * g.dx_m, y_lo + 3.0 * g.dx_m],
        ];
        for _ in 0..200 {
            points.push([
                rng.range(x_lo - l, x_lo + 2.0 * l),
                rng.range(y_lo + 2.0 * g.dx_m, y_lo + (g.ny as f64 - 2.0) * g.dx_m),
            ]);
        }
        let forces: Vec<[f64; 2]> = points
            .iter()
            .map(|_| [rng.range(-1e-6, 1e-6), rng.range(-1e-6, 1e-6)])
            .collect();
        for k in Kernel::all() {
            let mut fx = vec![0.0; g.nodes()];
            let mut fy = vec![0.0; g.nodes()];
            spread(k, &g, &points, &forces, &mut fx, &mut fy);
            let area = g.dx_m * g.dx_m;
            let tx: f64 = fx.iter().sum::<f64>() * area;
            let ty: f64 = fy.iter().sum::<f64>() * area;
            let ex: f64 = forces.iter().map(|f| f[0]).sum();
            let ey: f64 = forces.iter().map(|f| f[1]).sum();
            let scale: f64 = forces.iter().map(|f| f[0].abs() + f[1].abs()).sum();
            assert!(
                (tx - ex).abs() < 1e-12 * scale,
                "{}: fx {tx} vs {ex}",
                k.name()
            );
            assert!(
                (ty - ey).abs() < 1e-12 * scale,
                "{}: fy {ty} vs {ey}",
                k.name()
            );
            // Each point on its own, near the seam.
            for (p, f) in points.iter().zip(&forces).take(5) {
                let mut fx = vec![0.0; g.nodes()];
                let mut fy = vec![0.0; g.nodes()];
                spread(k, &g, &[*p], &[*f], &mut fx, &mut fy);
                let tx: f64 = fx.iter().sum::<f64>() * area;
                let ty: f64 = fy.iter().sum::<f64>() * area;
                assert!((tx - f[0]).abs() < 1e-12 * f[0].abs());
                assert!((ty - f[1]).abs() < 1e-12 * f[1].abs());
            }
        }
    }

    #[test]
    fn spreading_adds_to_existing_field() {
        let g = grid();
        let p = [[0.0, g.origin_m.1 + 5.0 * g.dx_m]];
        let f = [[1.0, -2.0]];
        let mut fx = vec![1.0; g.nodes()];
        let mut fy = vec![0.0; g.nodes()];
        spread(Kernel::Peskin4, &g, &p, &f, &mut fx, &mut fy);
        let tx: f64 = fx.iter().map(|v| v - 1.0).sum::<f64>() * g.dx_m * g.dx_m;
        assert!((tx - 1.0).abs() < 1e-12);
    }

    #[test]
    fn interpolation_reproduces_constant_and_linear_fields() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let mut rng = Rng(12345);
        let (a, b, c) = (0.3, 2.0e5, -7.0e4);
        let mut ux = vec![0.0; g.nodes()];
        let mut uy = vec![0.0; g.nodes()];
        for j in 0..g.ny {
            for i in 0..g.nx {
                let (x, y) = (g.x_m(i), g.y_m(j));
                ux[j * g.nx + i] = a + b * x + c * y;
                uy[j * g.nx + i] = -a;
            }
        }
        let y_in = (y_lo + 2.0 * g.dx_m, y_lo + (g.ny as f64 - 2.0) * g.dx_m);
        // Constant: anywhere in x (across the seam too), away from the y edges.
        let const_pts: Vec<[f64; 2]> = (0..300)
            .map(|_| {
                [
                    rng.range(x_lo - l, x_lo + 2.0 * l),
                    rng.range(y_in.0, y_in.1),
                ]
            })
            .collect();
        // Linear: the support must not wrap, so keep away from the x seam too.
        let lin_pts: Vec<[f64; 2]> = (0..300)
            .map(|_| {
                [
                    rng.range(x_lo + 2.0 * g.dx_m, x_lo + l - 2.0 * g.dx_m),
                    rng.range(y_in.0, y_in.1),
                ]
            })
            .collect();
        let mut out = vec![[0.0; 2]; 300];
        for k in Kernel::all() {
            interpolate(k, &g, &ux, &uy, &const_pts, &mut out);
            for o in &out {
                assert!((o[1] + a).abs() < 1e-14, "{}: constant {}", k.name(), o[1]);
            }
            interpolate(k, &g, &ux, &uy, &lin_pts, &mut out);
            for (p, o) in lin_pts.iter().zip(&out) {
                let exact = a + b * p[0] + c * p[1];
                let err = (o[0] - exact).abs();
                let x0 = g.origin_m.0 + 0.5 * g.dx_m;
                let y0 = g.origin_m.1 + 0.5 * g.dx_m;
                let m1 = |pos: f64, node0: f64| {
                    let w = weights_1d(k, pos, node0, g.dx_m);
                    (0..w.len)
                        .map(|m| (node0 + (w.first + m as i64) as f64 * g.dx_m - pos) * w.w[m])
                        .sum::<f64>()
                };
                let (m1x, m1y) = (m1(p[0], x0), m1(p[1], y0));
                let scale = a.abs() + (b * p[0]).abs() + (c * p[1]).abs();
                if k == Kernel::Cosine {
                    let bound = b.abs() * m1x.abs() + c.abs() * m1y.abs();
                    assert!(err <= bound + 1e-12 * scale, "cosine: {err} > {bound}");
                    // The error is exactly the first-moment term.
                    assert!((o[0] - exact - (b * m1x + c * m1y)).abs() < 1e-12 * scale);
                    assert!(bound <= 0.0212 * g.dx_m * (b.abs() + c.abs()));
                } else {
                    assert!(err < 1e-12 * scale, "{}: linear error {err}", k.name());
                }
            }
        }
    }

    #[test]
    fn spread_and_interpolate_are_adjoint() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let h = g.ny as f64 * g.dx_m;
        let mut rng = Rng(777);
        let ux: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        let uy: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        // Anywhere, including across the seam and within the truncated y edges.
        let points: Vec<[f64; 2]> = (0..150)
            .map(|_| {
                [
                    rng.range(x_lo - l, x_lo + 2.0 * l),
                    rng.range(y_lo - g.dx_m, y_lo + h + g.dx_m),
                ]
            })
            .collect();
        let forces: Vec<[f64; 2]> = (0..150)
            .map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)])
            .collect();
        for k in Kernel::all() {
            let mut fx = vec![0.0; g.nodes()];
            let mut fy = vec![0.0; g.nodes()];
            spread(k, &g, &points, &forces, &mut fx, &mut fy);
            let mut out = vec![[0.0; 2]; points.len()];
            interpolate(k, &g, &ux, &uy, &points, &mut out);
            let area = g.dx_m * g.dx_m;
            let lhs: f64 = (0..g.nodes())
                .map(|n| (ux[n] * fx[n] + uy[n] * fy[n]) * area)
                .sum();
            let rhs: f64 = out
                .iter()
                .zip(&forces)
                .map(|(u, f)| u[0] * f[0] + u[1] * f[1])
                .sum();
            let scale: f64 = out
                .iter()
                .zip(&forces)
                .map(|(u, f)| (u[0] * f[0]).abs() + (u[1] * f[1]).abs())
                .sum();
            assert!(
                (lhs - rhs).abs() < 1e-12 * scale,
                "{}: {lhs} vs {rhs}",
                k.name()
            );
        }
    }

    #[test]
    fn y_edges_truncate_the_kernel() {
        let g = grid();
        // A point on the lowest node's centre: with 4-point support one row (j = -1) is cut.
        let p = [[0.0, g.origin_m.1 + 0.5 * g.dx_m]];
        let mut fx = vec![0.0; g.nodes()];
        let mut fy = vec![0.0; g.nodes()];
        spread(Kernel::Peskin4, &g, &p, &[[1.0, 0.0]], &mut fx, &mut fy);
        let tx: f64 = fx.iter().sum::<f64>() * g.dx_m * g.dx_m;
        let lost = Kernel::Peskin4.phi(1.0) + Kernel::Peskin4.phi(2.0);
        assert!((tx - (1.0 - lost)).abs() < 1e-12);
        // Far outside in y: nothing touched, interpolation gives zero.
        let far = [[0.0, g.origin_m.1 - 10.0 * g.dx_m]];
        let mut fx = vec![0.0; g.nodes()];
        spread(Kernel::Cosine, &g, &far, &[[1.0, 1.0]], &mut fx, &mut fy);
        assert!(fx.iter().all(|&v| v == 0.0));
        let ones = vec![1.0; g.nodes()];
        let mut out = [[9.0; 2]];
        interpolate(Kernel::Cosine, &g, &ones, &ones, &far, &mut out);
        assert_eq!(out, [[0.0, 0.0]]);
    }

    #[test]
    fn positions_outside_the_box_wrap() {
        let g = grid();
        let l = box_len(&g);
        let (x_lo, y_lo) = g.origin_m;
        let y = y_lo + 7.3 * g.dx_m;
        let mut rng = Rng(4242);
        let ux: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        let uy: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
        // (point outside the box, the same point shifted by whole box lengths into it)
        let pairs = [
            (x_lo - 0.3 * g.dx_m, x_lo - 0.3 * g.dx_m + l),
            (x_lo - 1e-3 * g.dx_m, x_lo - 1e-3 * g.dx_m + l),
            (x_lo + l + 0.6 * g.dx_m, x_lo + 0.6 * g.dx_m),
            (x_lo + l + 2.2 * g.dx_m, x_lo + 2.2 * g.dx_m),
            (x_lo + 3.0 * l + 5.1 * g.dx_m, x_lo + 5.1 * g.dx_m),
        ];
        for k in Kernel::all() {
            for &(outside, inside) in &pairs {
                let mut f_out = (vec![0.0; g.nodes()], vec![0.0; g.nodes()]);
                let mut f_in = (vec![0.0; g.nodes()], vec![0.0; g.nodes()]);
                let force = [[0.7, -0.4]];
                spread(k, &g, &[[outside, y]], &force, &mut f_out.0, &mut f_out.1);
                spread(k, &g, &[[inside, y]], &force, &mut f_in.0, &mut f_in.1);
                let peak = f_in.0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let mut touched = 0;
                for n in 0..g.nodes() {
                    assert_eq!(
                        f_out.0[n] != 0.0,
                        f_in.0[n] != 0.0,
                        "{}: node {n}",
                        k.name()
                    );
                    assert!((f_out.0[n] - f_in.0[n]).abs() < 1e-9 * peak);
                    assert!((f_out.1[n] - f_in.1[n]).abs() < 1e-9 * peak);
                    touched += (f_in.0[n] != 0.0) as usize;
                }
                assert!(touched > 0);
                let mut u_out = [[0.0; 2]];
                let mut u_in = [[0.0; 2]];
                interpolate(k, &g, &ux, &uy, &[[outside, y]], &mut u_out);
                interpolate(k, &g, &ux, &uy, &[[inside, y]], &mut u_in);
                assert!((u_out[0][0] - u_in[0][0]).abs() < 1e-9);
                assert!((u_out[0][1] - u_in[0][1]).abs() < 1e-9);
            }
        }
    }
}
