//! The signed distance to the wall, for contact: sampled at the nodes, read anywhere.

use super::{Geometry, Grid};

/// Signed distance to the wall, sampled at the nodes and interpolated bilinearly.
///
/// The wall surface is taken half-way between a fluid node and its nearest solid node, as
/// half-way bounce-back sees it: at a fluid node, `d = min |x - x_s| - dx/2` over solid nodes
/// `x_s`; at a solid node, `d = -(min |x - x_f| - dx/2)` over fluid nodes. The y edges of the
/// box count as walls (a row of solid nodes just outside). Distances are searched within a
/// square window of `band_nodes` spacings each way, and the node distance `min |x - x_s|` is
/// capped at `band_nodes` spacings: a window's corners reach further than its sides, and
/// without the cap a node just beyond the band could read a farther in-window node. Capped,
/// the node values are exactly `min(D, band) - dx/2` for the true node distance `D`, which
/// changes by at most one spacing per spacing (what the contact search's bounds assume); `d`
/// saturates at `band - dx/2` ([`WallDistance::band_m`]). This is exact for straight
/// axis-aligned walls and within a fraction of `dx` of the staircased ellipses.
#[derive(Clone, Debug)]
pub struct WallDistance {
    grid: Grid,
    /// Row-major, metres.
    d: Vec<f64>,
    band_m: f64,
    /// Per node (i, j): whether the smallest of `d` at the corners of the bilinear cell that
    /// starts there, (i, j) to (i + 1, j + 1) as [`WallDistance::at`] picks them, is below the
    /// range given to [`WallDistance::set_near`] (plus a rounding margin). Where it is not,
    /// every point of that cell is at least that range from the walls.
    near: Vec<bool>,
    /// `near` summarised over blocks of [`NEAR_BLOCK`] x [`NEAR_BLOCK`] nodes (row-major,
    /// `nx.div_ceil(NEAR_BLOCK)` blocks a row): whether any node of the block is near.
    near_blocks: Vec<bool>,
}

/// The side (in nodes) of the blocks of [`WallDistance::any_near_in`].
const NEAR_BLOCK: usize = 4;

impl WallDistance {
    pub fn new(geometry: &Geometry, band_nodes: usize) -> Self {
        let g = geometry.grid;
        let (nx, ny) = (g.nx as i64, g.ny as i64);
        let r = band_nodes as i64;
        let solid_at = |i: i64, j: i64| -> bool {
            if j < 0 || j >= ny {
                return true;
            }
            geometry.solid[[j as usize, i.rem_euclid(nx) as usize]]
        };
        let mut d = vec![0.0; g.nodes()];
        for j in 0..ny {
            for i in 0..nx {
                let me = solid_at(i, j);
                let mut best2 = i64::MAX;
                for dj in -r..=r {
                    for di in -r..=r {
                        let q = di * di + dj * dj;
                        if q < best2 && solid_at(i + di, j + dj) != me {
                            best2 = q;
                        }
                    }
                }
                // Every node within r spacings lies in the window, so below the cap the
                // search is exact; above it (nothing found, or only a corner of the window)
                // the true distance is beyond the cap too.
                let dist = (best2 as f64).sqrt().min(r as f64) * g.dx_m - 0.5 * g.dx_m;
                d[(j * nx + i) as usize] = if me { -dist } else { dist };
            }
        }
        let mut w = WallDistance {
            grid: g,
            d,
            band_m: r as f64 * g.dx_m - 0.5 * g.dx_m,
            near: vec![],
            near_blocks: vec![],
        };
        w.set_near(f64::INFINITY);
        w
    }

    /// Mark where a point can be closer to the walls than `range_m` (see
    /// [`WallDistance::at_if_closer`]).
    pub fn set_near(&mut self, range_m: f64) {
        let g = self.grid;
        let mut near = vec![true; g.nodes()];
        // The bilinear sum of four corners, each at most band_m in size, rounds to within a
        // few ulps of band_m of the exact value, which is never below the smallest corner:
        // the margin keeps every point whose computed distance is below the range flagged.
        let range_m = range_m + 16.0 * f64::EPSILON * self.band_m.max(range_m.abs());
        if range_m.is_finite() {
            for j0 in 0..g.ny {
                for i0 in 0..g.nx {
                    let (i1, j1) = self.far_corner(i0, j0);
                    let v = |i: usize, j: usize| self.d[j * g.nx + i];
                    let lo = v(i0, j0).min(v(i1, j0)).min(v(i0, j1)).min(v(i1, j1));
                    near[j0 * g.nx + i0] = lo < range_m;
                }
            }
        }
        let nbx = g.nx.div_ceil(NEAR_BLOCK);
        let mut blocks = vec![false; nbx * g.ny.div_ceil(NEAR_BLOCK)];
        for (k, _) in near.iter().enumerate().filter(|(_, n)| **n) {
            let (i, j) = (k % g.nx, k / g.nx);
            blocks[(j / NEAR_BLOCK) * nbx + i / NEAR_BLOCK] = true;
        }
        self.near = near;
        self.near_blocks = blocks;
    }

    /// Whether any point of the box `[x_min, y_min, x_max, y_max]` (m, x unwrapped) may be
    /// closer to the walls than the range given to [`WallDistance::set_near`]: where this is
    /// false, [`WallDistance::at_if_closer`] returns `None` for every point of the box, so a
    /// cell whose bounding box it is can skip the per-node lookups. It reads the flags of the
    /// blocks that the box's bilinear cells fall in; the lattice coordinates grow with the
    /// position, so those cells lie between the ones of the box's two corners.
    pub fn any_near_in(&self, b: [f64; 4]) -> bool {
        if !b.iter().all(|v| v.is_finite()) {
            return true;
        }
        let g = &self.grid;
        let ((x0, y0), (x1, y1)) = (self.coords(b[0], b[1]), self.coords(b[2], b[3]));
        let floor = crate::numeric::floor;
        let (i0, i1) = (floor(x0), floor(x1));
        // A box around the whole circumference, or one of a membrane blown far away (whose
        // indices must stay far from i64's limits): no saving to make.
        if i0.abs().max(i1.abs()) >= 1e15 || i1 - i0 >= g.nx as f64 - 1.0 {
            return true;
        }
        let (i0, i1) = (i0 as i64, i1 as i64);
        let (j0, j1) = (floor(y0) as usize, floor(y1) as usize);
        let nbx = g.nx.div_ceil(NEAR_BLOCK);
        for bj in j0 / NEAR_BLOCK..=j1 / NEAR_BLOCK {
            let mut i = i0;
            while i <= i1 {
                let w = crate::numeric::wrap_index(i, g.nx);
                if self.near_blocks[bj * nbx + w / NEAR_BLOCK] {
                    return true;
                }
                // On to the next block, or to the seam where the last block is short.
                i += (NEAR_BLOCK - w % NEAR_BLOCK).min(g.nx - w) as i64;
            }
        }
        false
    }

    /// A point's coordinates in nodes from node (0, 0)'s centre: x unwrapped, y clamped into
    /// the rows. Each grows (or stays) as the position grows.
    #[inline]
    fn coords(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        let g = &self.grid;
        let fx = (x_m - g.origin_m.0) / g.dx_m - 0.5;
        // (A box one node high has nothing to interpolate between in y.)
        let fy =
            ((y_m - g.origin_m.1) / g.dx_m - 0.5).clamp(0.0, (g.ny as f64 - 1.0 - 1e-9).max(0.0));
        (fx, fy)
    }

    /// The bilinear cell of a point: its corner columns and rows and the weights in it.
    #[inline]
    fn cell_of(&self, x_m: f64, y_m: f64) -> (usize, usize, usize, usize, f64, f64) {
        let g = &self.grid;
        let (fx, fy) = self.coords(x_m, y_m);
        let (i0, j0) = (crate::numeric::floor(fx), crate::numeric::floor(fy));
        let (tx, ty) = (fx - i0, fy - j0);
        let i0 = crate::numeric::wrap_index(i0 as i64, g.nx);
        let j0 = j0 as usize;
        let (i1, j1) = self.far_corner(i0, j0);
        (i0, i1, j0, j1, tx, ty)
    }

    /// The corner opposite (i0, j0) of its bilinear cell: x wraps, y stops at the last row.
    /// [`WallDistance::set_near`] and [`WallDistance::at`] both take the cell from here.
    #[inline]
    fn far_corner(&self, i0: usize, j0: usize) -> (usize, usize) {
        let g = &self.grid;
        let i1 = if i0 + 1 == g.nx { 0 } else { i0 + 1 };
        (i1, (j0 + 1).min(g.ny - 1))
    }

    /// [`WallDistance::at`], or `None` where the point is surely at least the range given
    /// to [`WallDistance::set_near`] from the walls: one flag is read instead of four
    /// distances, and where it returns a value, the value is `at`'s to the bit.
    #[inline]
    pub fn at_if_closer(&self, x_m: f64, y_m: f64) -> Option<(f64, [f64; 2])> {
        let c = self.cell_of(x_m, y_m);
        if !self.near[c.2 * self.grid.nx + c.0] {
            return None;
        }
        Some(self.bilinear(c))
    }

    /// Distances beyond this are reported as this.
    pub fn band_m(&self) -> f64 {
        self.band_m
    }

    /// The box's extent in y (m): its two y edges are walls.
    pub fn y_range_m(&self) -> (f64, f64) {
        let g = &self.grid;
        (g.origin_m.1, g.origin_m.1 + g.ny as f64 * g.dx_m)
    }

    /// The lattice spacing the field is sampled on (m).
    pub fn spacing_m(&self) -> f64 {
        self.grid.dx_m
    }

    /// Signed distance (m, positive in the fluid) and its gradient (unit-ish outward normal
    /// from the wall) at a point; x wraps periodically, y is clamped into the box.
    pub fn at(&self, x_m: f64, y_m: f64) -> (f64, [f64; 2]) {
        self.bilinear(self.cell_of(x_m, y_m))
    }

    #[inline]
    fn bilinear(
        &self,
        (i0, i1, j0, j1, tx, ty): (usize, usize, usize, usize, f64, f64),
    ) -> (f64, [f64; 2]) {
        let g = &self.grid;
        let v = |i: usize, j: usize| self.d[j * g.nx + i];
        let (a, b, c, e) = (v(i0, j0), v(i1, j0), v(i0, j1), v(i1, j1));
        let d =
            a * (1.0 - tx) * (1.0 - ty) + b * tx * (1.0 - ty) + c * (1.0 - tx) * ty + e * tx * ty;
        let gx = ((b - a) * (1.0 - ty) + (e - c) * ty) / g.dx_m;
        let gy = ((c - a) * (1.0 - tx) + (e - b) * tx) / g.dx_m;
        (d, [gx, gy])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Region, Shape, paper_bifurcation};

    #[test]
    fn straight_channel_distances_are_exact() {
        let um = 1e-6;
        let grid = Grid {
            nx: 8,
            ny: 40,
            dx_m: 0.5 * um,
            origin_m: (0.0, 0.0),
        };
        let g = Geometry::sample(
            grid,
            &[Region::Union(Shape::Strip {
                y_min_m: 5.0 * um,
                y_max_m: 15.0 * um,
            })],
        );
        let w = WallDistance::new(&g, 6);
        for y in [5.3, 6.0, 6.7, 7.2] {
            let (d, n) = w.at(1.3 * um, y * um);
            assert!((d - (y - 5.0) * um).abs() < 1e-12, "y = {y}: d = {d}");
            assert!(n[0].abs() < 1e-9 && (n[1] - 1.0).abs() < 1e-9);
        }
        let (d, _) = w.at(1.3 * um, 14.0 * um);
        assert!((d - 1.0 * um).abs() < 1e-12);
        // inside the wall it is negative
        let (d, _) = w.at(1.3 * um, 4.5 * um);
        assert!(d < 0.0);
    }

    /// The node distances change by at most one spacing per spacing (the bound the contact
    /// search relies on), and saturate at the band: on the paper's asymmetric bifurcation
    /// (tilted ellipse walls) with a narrow band, where the search window's corners reach
    /// beyond it.
    #[test]
    fn wall_distance_is_one_lipschitz_and_saturates_at_the_band() {
        let um = 1e-6;
        let grid = Grid {
            nx: 280,
            ny: 80,
            dx_m: 0.5 * um,
            origin_m: (0.0, 0.0),
        };
        let g = Geometry::sample(grid, &paper_bifurcation(23.0 * um));
        let exact = WallDistance::new(&g, 80);
        for band in [3, 5, 8] {
            let w = WallDistance::new(&g, band);
            let dx = grid.dx_m;
            assert!((w.band_m() - (band as f64 - 0.5) * dx).abs() < 1e-9 * dx);
            let d = |i: usize, j: usize| w.d[j * grid.nx + i];
            let mut saturated = 0;
            for j in 0..grid.ny {
                for i in 0..grid.nx {
                    assert!(d(i, j).abs() <= w.band_m(), "band {band}: node ({i}, {j})");
                    saturated += (d(i, j).abs() == w.band_m()) as usize;
                    // Below the cap the values are the exact ones (a band wider than the box).
                    let k = j * grid.nx + i;
                    let capped = exact.d[k].signum() * exact.d[k].abs().min(w.band_m());
                    assert_eq!(
                        w.d[k].to_bits(),
                        capped.to_bits(),
                        "band {band}: ({i}, {j})"
                    );
                    let ip = (i + 1) % grid.nx;
                    for (a, b, len) in [
                        (ip, j, 1.0),
                        (i, j + 1, 1.0),
                        (ip, j + 1, std::f64::consts::SQRT_2),
                        (ip, j.wrapping_sub(1), std::f64::consts::SQRT_2),
                    ] {
                        if b >= grid.ny {
                            continue; // (j + 1 past the top, or j - 1 below row 0)
                        }
                        // Across a wall the signed distance jumps by the gap between the
                        // fluid's and the solid's half-spacing offsets: compare magnitudes
                        // on one side only.
                        if (d(i, j) > 0.0) != (d(a, b) > 0.0) {
                            continue;
                        }
                        let jump = (d(i, j) - d(a, b)).abs();
                        assert!(
                            jump <= len * dx * (1.0 + 1e-12),
                            "band {band}: nodes ({i}, {j}) and ({a}, {b}) differ by {} dx",
                            jump / dx
                        );
                    }
                }
            }
            assert!(
                saturated > 0,
                "band {band}: the band must be reached somewhere"
            );
        }
    }

    /// `nx` columns and 40 rows of 0.5 um: a channel from y = 2 to 18 um round an elliptic
    /// island at (10, 10) um, less the `more` shapes.
    fn island_channel(nx: usize, more: &[Shape]) -> Geometry {
        let um = 1e-6;
        let grid = Grid {
            nx,
            ny: 40,
            dx_m: 0.5 * um,
            origin_m: (0.0, 0.0),
        };
        let mut regions = vec![
            Region::Union(Shape::Strip {
                y_min_m: 2.0 * um,
                y_max_m: 18.0 * um,
            }),
            Region::Difference(Shape::Ellipse {
                centre_m: (10.0 * um, 10.0 * um),
                semi_axes_m: (4.0 * um, 2.5 * um),
            }),
        ];
        regions.extend(more.iter().map(|s| Region::Difference(s.clone())));
        Geometry::sample(grid, &regions)
    }

    #[test]
    fn at_if_closer_skips_only_points_beyond_the_range() {
        let um = 1e-6;
        let g = island_channel(40, &[]);
        let mut w = WallDistance::new(&g, 8);
        // 0.75 um is a node distance ((sqrt(4) - 1/2) dx): corners exactly at the range.
        for range in [1.1 * um, 0.75 * um] {
            check_at_if_closer(&mut w, range);
        }
    }

    /// `any_near_in` says no only for boxes all of whose points `at_if_closer` skips: boxes
    /// of many sizes, across the periodic seam and past the y edges, every point of a fine
    /// sampling of each checked.
    #[test]
    fn any_near_in_is_false_only_where_every_point_is_skipped() {
        let um = 1e-6;
        // 41 columns, not a multiple of the block side: the last block is short. A small
        // obstacle just past the seam is near only on its side of it.
        let g = island_channel(
            41,
            &[Shape::Ellipse {
                centre_m: (2.5 * um, 10.0 * um),
                semi_axes_m: (0.75 * um, 1.5 * um),
            }],
        );
        let mut w = WallDistance::new(&g, 8);
        w.set_near(0.75 * um);
        let (mut no, mut yes) = (0, 0);
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..3000 {
            let (x, y) = ((-25.0 + 70.0 * next()) * um, (-1.0 + 22.0 * next()) * um);
            let (wx, wy) = (4.0 * next() * next() * um, 4.0 * next() * next() * um);
            let b = [x, y, x + wx, y + wy];
            if w.any_near_in(b) {
                yes += 1;
                continue;
            }
            no += 1;
            for a in 0..=12 {
                for c in 0..=12 {
                    let (px, py) = (x + wx * a as f64 / 12.0, y + wy * c as f64 / 12.0);
                    assert!(
                        w.at_if_closer(px, py).is_none(),
                        "box {b:?} said far, but ({px:e}, {py:e}) is near"
                    );
                }
            }
        }
        assert!(no > 300 && yes > 300, "far {no}, near {yes}");
        // From the box's last column (a block of one) across the seam to the obstacle.
        assert!(w.any_near_in([20.3 * um, 9.5 * um, 21.6 * um, 10.5 * um]));
        assert!(w.at_if_closer(21.6 * um, 10.0 * um).is_some());
        // Not finite, or around the whole box: always near (the caller looks node by node).
        assert!(w.any_near_in([f64::NAN, 9.0 * um, 10.0 * um, 9.5 * um]));
        assert!(w.any_near_in([-5.0 * um, 9.0 * um, 20.0 * um, 9.5 * um]));
        assert!(w.any_near_in([1e300, 9.0 * um, 1e300, 9.5 * um]));
        assert!(w.any_near_in([1e10, 9.0 * um, 1e10 + um, 9.5 * um]));
    }

    fn check_at_if_closer(w: &mut WallDistance, range: f64) {
        let um = 1e-6;
        w.set_near(range);
        let (mut skipped, mut kept) = (0, 0);
        for a in 0..157 {
            for b in 0..149 {
                // x runs past both ends of the box, y past its edges.
                let (x, y) = (
                    (-2.0 + 0.157 * a as f64) * um,
                    (-0.5 + 0.137 * b as f64) * um,
                );
                let exact = w.at(x, y);
                match w.at_if_closer(x, y) {
                    None => {
                        skipped += 1;
                        assert!(
                            exact.0 >= range,
                            "({x:e}, {y:e}) skipped at d = {:e}",
                            exact.0
                        );
                    }
                    Some(v) => {
                        kept += 1;
                        assert_eq!(v.0.to_bits(), exact.0.to_bits());
                        assert_eq!(v.1[0].to_bits(), exact.1[0].to_bits());
                        assert_eq!(v.1[1].to_bits(), exact.1[1].to_bits());
                    }
                }
            }
        }
        // Both outcomes occur, so the test can fail either way.
        assert!(
            skipped > 1000 && kept > 1000,
            "range {range:e}: skipped {skipped}, kept {kept}"
        );
    }
}
