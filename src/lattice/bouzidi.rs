//! Wall boundary treatment: Bouzidi's linearly interpolated bounce-back (Bouzidi, Firdaouss
//! & Lallemand, Phys. Fluids 13, 3452, 2001), for walls that do not lie half-way between nodes.
//!
//! For a fluid node `x` whose neighbour `x + c_p` is solid, let `delta` in (0, 1] be the
//! fraction of the link from `x` to `x + c_p` that is fluid (the wall cuts the link at
//! `x + delta c_p`). The population that must arrive at `x` along `q = opp(p)` is built from
//! post-collision populations `f*`:
//!
//! - `delta < 1/2`: `f_q(x) = 2 delta f*_p(x) + (1 - 2 delta) f*_p(x - c_p)`;
//! - `delta >= 1/2`: `f_q(x) = f*_p(x) / (2 delta) + (1 - 1/(2 delta)) f*_q(x)`.
//!
//! `delta = 1/2` is half-way bounce-back. The coefficients sum to one, so the rule holds for
//! the weight-shifted stored populations too. Where `x - c_p` is itself solid (a gap one node
//! wide), the `delta < 1/2` rule has nothing to interpolate with and half-way bounce-back is
//! used. Unlike half-way bounce-back, the interpolation does not conserve mass exactly.
//!
//! The fractions come from the geometry's own description (the shapes, not the mask): each
//! link is bisected on the region formula to 1e-12 of its length.
//!
//! **Moving walls** (Ladd's momentum correction, with Bouzidi's weighting for cut links): a
//! wall moving at `u_w` adds `2 w_q rho_0 (c_q . u_w) / c_s^2` to the population that
//! arrives along q, times `1/(2 delta)` where `delta > 1/2` ([`moving_wall_shift`]). At
//! `delta = 1/2` this is Ladd's half-way rule. On a straight wall moving along itself the
//! shifts of a node's links cancel in pairs (`c_q . u_w` is odd in `c_x`), so mass stays exact
//! with half-way walls.

use super::plan::StreamPlan;
use super::stencil::{CS2, CX, CY, OPP, Q, W};
use crate::geometry::{Grid, Region, is_fluid};

/// Fractions at or this close to 1/2 are taken as exactly 1/2 (half-way bounce-back), so a
/// straight wall half-way between nodes is treated exactly as before.
const SNAP: f64 = 1e-9;

/// For every edge node of `plan` (row by row, in the plan's order) and every pull direction
/// `q` that the node bounces back, the wall fraction `delta` of the link along `opp(q)`;
/// entries for directions without a wall are 0.5 and unused.
pub fn link_fractions(plan: &StreamPlan, grid: &Grid, regions: &[Region]) -> Vec<Vec<[f64; Q]>> {
    let y_top = grid.origin_m.1 + grid.ny as f64 * grid.dx_m;
    let y_bottom = grid.origin_m.1;
    let fluid = |x: f64, y: f64| y > y_bottom && y < y_top && is_fluid(regions, x, y);
    let xl = grid.nx as f64 * grid.dx_m;
    let wrap = |x: f64| grid.origin_m.0 + (x - grid.origin_m.0).rem_euclid(xl);
    plan.rows
        .iter()
        .enumerate()
        .map(|(j, row)| {
            row.edge
                .iter()
                .map(|e| {
                    let mut d = [0.5; Q];
                    let (x0, y0) = (grid.x_m(e.i as usize), grid.y_m(j));
                    for (q, dq) in d.iter_mut().enumerate().skip(1) {
                        if e.walls & (1 << q) == 0 {
                            continue;
                        }
                        let p = OPP[q];
                        let (ex, ey) = (CX[p] as f64 * grid.dx_m, CY[p] as f64 * grid.dx_m);
                        let at = |t: f64| fluid(wrap(x0 + t * ex), y0 + t * ey);
                        // Fluid at t = 0, wall at t = 1 (the mask says so); bisect.
                        let (mut lo, mut hi) = (0.0f64, 1.0f64);
                        if at(1.0) {
                            // The shapes say fluid where the mask (or the box edge) says
                            // wall: keep half-way bounce-back.
                            continue;
                        }
                        while hi - lo > 1e-12 {
                            let mid = 0.5 * (lo + hi);
                            if at(mid) {
                                lo = mid;
                            } else {
                                hi = mid;
                            }
                        }
                        let t = 0.5 * (lo + hi);
                        *dq = if (t - 0.5).abs() < SNAP {
                            0.5
                        } else {
                            t.clamp(1e-6, 1.0)
                        };
                    }
                    d
                })
                .collect()
        })
        .collect()
}

/// What a wall moving at `u_w_lat` (lattice units) adds to the population arriving along `q`
/// across a link cut at fraction `delta`: `2 w_q (c_q . u_w) / c_s^2`, over `2 delta` where
/// `delta > 1/2`. The reference density is 1 (the lattice's), so the shift is linear in
/// `u_w`.
#[inline]
pub fn moving_wall_shift(delta: f64, q: usize, u_w_lat: [f64; 2]) -> f64 {
    let cu = CX[q] as f64 * u_w_lat[0] + CY[q] as f64 * u_w_lat[1];
    let ladd = 2.0 * W[q] * cu / CS2;
    if delta > 0.5 {
        ladd / (2.0 * delta)
    } else {
        ladd
    }
}

/// For every edge node of `plan` (row by row) and every pull direction `q` it bounces back,
/// the velocity (lattice units) of the wall its link along `opp(q)` crosses: `top` for links
/// that leave the box through its top edge, `bottom` through its bottom edge, at rest for the
/// geometry's walls inside the box.
pub fn edge_velocities(
    plan: &StreamPlan,
    top: [f64; 2],
    bottom: [f64; 2],
) -> Vec<Vec<[[f64; 2]; Q]>> {
    let ny = plan.rows.len() as isize;
    plan.rows
        .iter()
        .enumerate()
        .map(|(j, row)| {
            row.edge
                .iter()
                .map(|e| {
                    let mut u = [[0.0; 2]; Q];
                    for (q, uq) in u.iter_mut().enumerate().skip(1) {
                        if e.walls & (1 << q) == 0 {
                            continue;
                        }
                        let to = j as isize + CY[OPP[q]] as isize;
                        if to >= ny {
                            *uq = top;
                        } else if to < 0 {
                            *uq = bottom;
                        }
                    }
                    u
                })
                .collect()
        })
        .collect()
}

/// The population arriving along `q` at a node with wall fraction `delta` on the link along
/// `p = opp(q)`: `own_p = f*_p(x)`, `own_q = f*_q(x)`, `behind_p = f*_p(x - c_p)` (`None`
/// where `x - c_p` is solid).
#[inline]
pub fn incoming(delta: f64, own_p: f64, own_q: f64, behind_p: Option<f64>) -> f64 {
    if delta == 0.5 {
        return own_p;
    }
    if delta < 0.5 {
        match behind_p {
            Some(b) => 2.0 * delta * own_p + (1.0 - 2.0 * delta) * b,
            None => own_p,
        }
    } else {
        let inv = 0.5 / delta;
        inv * own_p + (1.0 - inv) * own_q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_moving_wall_shift_is_ladds_weighted_by_bouzidi() {
        let u = [0.01, 0.0];
        // Direction 5 is (1, 1), weight 1/36: 6 w (c . u) at half-way and closer.
        let ladd = 6.0 / 36.0 * 0.01;
        assert!((moving_wall_shift(0.5, 5, u) - ladd).abs() < 1e-18);
        assert_eq!(moving_wall_shift(0.3, 5, u), moving_wall_shift(0.5, 5, u));
        assert!((moving_wall_shift(0.8, 5, u) - ladd / 1.6).abs() < 1e-18);
        // The three links into a node below a top wall moving along x: their shifts cancel.
        let total: f64 = [4, 7, 8]
            .iter()
            .map(|&q| moving_wall_shift(0.5, q, u))
            .sum();
        assert_eq!(total, 0.0);
        assert_eq!(moving_wall_shift(0.5, 4, u), 0.0);
    }
    use crate::geometry::{Geometry, Shape};

    #[test]
    fn fractions_of_a_strip_are_the_wall_offsets() {
        let grid = Grid {
            nx: 4,
            ny: 12,
            dx_m: 1.0,
            origin_m: (0.0, 0.0),
        };
        // Fluid from y = 1.3 to 10: nodes at 1.5 .. 9.5 are fluid.
        let regions = vec![Region::Union(Shape::Strip {
            y_min_m: 1.3,
            y_max_m: 10.0,
        })];
        let g = Geometry::sample(grid, &regions);
        let plan = StreamPlan::new(g.solid_slice(), grid.nx, grid.ny);
        let f = link_fractions(&plan, &grid, &regions);
        // Row 1 (y = 1.5): the wall at 1.3 is 0.2 below along -y (pull direction q = 2, N).
        let d = f[1][0];
        assert!((d[2] - 0.2).abs() < 1e-9, "{d:?}");
        // Diagonals pulled from below cut the same wall at the same height fraction.
        assert!(
            (d[5] - 0.2).abs() < 1e-9 && (d[6] - 0.2).abs() < 1e-9,
            "{d:?}"
        );
        // Row 9 (y = 9.5): the wall at 10 is exactly half-way: snapped to 0.5.
        assert_eq!(f[9][0][4], 0.5);
    }

    #[test]
    fn the_rule_is_half_way_at_one_half_and_linear_in_the_populations() {
        assert_eq!(incoming(0.5, 3.0, 7.0, Some(11.0)), 3.0);
        assert!((incoming(0.25, 3.0, 7.0, Some(11.0)) - (0.5 * 3.0 + 0.5 * 11.0)).abs() < 1e-15);
        assert!((incoming(1.0, 3.0, 7.0, None) - (0.5 * 3.0 + 0.5 * 7.0)).abs() < 1e-15);
        assert_eq!(incoming(0.25, 3.0, 7.0, None), 3.0);
    }
}
