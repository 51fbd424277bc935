//! Geometry: shapes in SI coordinates, combined in order by union and difference, sampled at
//! node centres into a wall mask.
//!
//! Node `(i, j)` sits at `origin + ((i + 1/2) dx, (j + 1/2) dx)`, so a straight wall on a
//! multiple of `dx` from the origin lies exactly half-way between two nodes, where half-way
//! bounce-back puts it.

use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// A primitive region. "Inside" is strict: a node exactly on the boundary is outside.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Shape {
    /// The band `y_min < y < y_max`, infinite in x (a straight channel).
    Strip { y_min_m: f64, y_max_m: f64 },
    /// `((x - cx)/a)^2 + ((y - cy)/b)^2 < 1`.
    Ellipse {
        centre_m: (f64, f64),
        semi_axes_m: (f64, f64),
    },
    /// The axis-aligned rectangle `min < (x, y) < max`.
    Box {
        min_m: (f64, f64),
        max_m: (f64, f64),
    },
}

impl Shape {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        match *self {
            Shape::Strip { y_min_m, y_max_m } => y > y_min_m && y < y_max_m,
            Shape::Ellipse {
                centre_m: (cx, cy),
                semi_axes_m: (a, b),
            } => {
                let (u, v) = ((x - cx) / a, (y - cy) / b);
                u * u + v * v < 1.0
            }
            Shape::Box {
                min_m: (x0, y0),
                max_m: (x1, y1),
            } => x > x0 && x < x1 && y > y0 && y < y1,
        }
    }

    /// Why the shape is degenerate, if it is.
    pub fn check(&self) -> Result<(), String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match *self {
            Shape::Strip { y_min_m, y_max_m } => {
                if !finite(&[y_min_m, y_max_m]) || y_min_m >= y_max_m {
                    return Err(format!(
                        "strip needs finite y_min_m < y_max_m, got {y_min_m} and {y_max_m}"
                    ));
                }
            }
            Shape::Ellipse {
                centre_m: (cx, cy),
                semi_axes_m: (a, b),
            } => {
                if !finite(&[cx, cy, a, b]) || a <= 0.0 || b <= 0.0 {
                    return Err(format!(
                        "ellipse needs a finite centre and positive semi-axes, got ({a}, {b})"
                    ));
                }
            }
            Shape::Box {
                min_m: (x0, y0),
                max_m: (x1, y1),
            } => {
                if !finite(&[x0, y0, x1, y1]) || x0 >= x1 || y0 >= y1 {
                    return Err("box needs finite min_m < max_m in both x and y".into());
                }
            }
        }
        Ok(())
    }
}

/// One step of the geometry description, applied in order to a box that starts all wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Region {
    /// Make the inside of the shape fluid.
    Union(Shape),
    /// Make the inside of the shape wall.
    Difference(Shape),
}

/// The lattice grid in SI coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub dx_m: f64,
    /// Lower-left corner of the box (not a node: the first node is half a spacing inside).
    pub origin_m: (f64, f64),
}

impl Grid {
    pub fn x_m(&self, i: usize) -> f64 {
        self.origin_m.0 + (i as f64 + 0.5) * self.dx_m
    }
    pub fn y_m(&self, j: usize) -> f64 {
        self.origin_m.1 + (j as f64 + 0.5) * self.dx_m
    }
    /// Column whose centre is nearest to `x_m`, clamped into the box.
    pub fn column_nearest(&self, x_m: f64) -> usize {
        let i = ((x_m - self.origin_m.0) / self.dx_m - 0.5).round();
        i.clamp(0.0, (self.nx - 1) as f64) as usize
    }
    pub fn nodes(&self) -> usize {
        self.nx * self.ny
    }
}

/// The sampled geometry.
#[derive(Clone, Debug)]
pub struct Geometry {
    pub grid: Grid,
    /// `solid[[j, i]]`: true where the node is wall.
    pub solid: Array2<bool>,
}

/// Whether the point `(x, y)` (m) is fluid: `regions` applied in order to a plane that
/// starts as all wall. The mask is this sampled at the node centres.
pub fn is_fluid(regions: &[Region], x: f64, y: f64) -> bool {
    let mut fluid = false;
    for r in regions {
        match r {
            Region::Union(s) if s.contains(x, y) => fluid = true,
            Region::Difference(s) if s.contains(x, y) => fluid = false,
            _ => {}
        }
    }
    fluid
}

impl Geometry {
    /// Sample `regions` at the node centres of `grid`.
    pub fn sample(grid: Grid, regions: &[Region]) -> Self {
        let solid = Array2::from_shape_fn((grid.ny, grid.nx), |(j, i)| {
            !is_fluid(regions, grid.x_m(i), grid.y_m(j))
        });
        Geometry { grid, solid }
    }

    /// The mask as a row-major slice, `solid[j * nx + i]`.
    pub fn solid_slice(&self) -> &[bool] {
        self.solid
            .as_slice()
            .expect("the mask is built in standard layout")
    }

    pub fn fluid_nodes(&self) -> usize {
        self.solid.iter().filter(|s| !**s).count()
    }

    /// Fluid area (m^2 per unit depth), counting each fluid node as `dx^2`.
    pub fn fluid_area_m2(&self) -> f64 {
        self.fluid_nodes() as f64 * self.grid.dx_m * self.grid.dx_m
    }

    /// Length of the longest vertical run of fluid in any column (m): the widest channel
    /// cross-section, used to estimate velocities and relaxation times before a run.
    pub fn widest_cross_section_m(&self) -> f64 {
        self.column_runs().into_iter().max().unwrap_or(0) as f64 * self.grid.dx_m
    }

    /// Median over the columns that hold fluid of their longest vertical fluid run (m): the
    /// width of the channel most of the length has, used for the time a flow takes to settle.
    /// (In the bifurcations the widest run is a short stretch where the branches open, and
    /// its slow viscous mode would make the estimate three times too long.)
    pub fn typical_cross_section_m(&self) -> f64 {
        let mut runs: Vec<usize> = self.column_runs().into_iter().filter(|&r| r > 0).collect();
        if runs.is_empty() {
            return 0.0;
        }
        runs.sort_unstable();
        runs[runs.len() / 2] as f64 * self.grid.dx_m
    }

    /// The longest vertical run of fluid in the column nearest `x_m` (m): the channel's width
    /// there.
    pub fn width_at_m(&self, x_m: f64) -> f64 {
        let i = self.grid.column_nearest(x_m);
        self.column_runs()[i] as f64 * self.grid.dx_m
    }

    /// Per column, the length (in nodes) of its longest vertical run of fluid.
    fn column_runs(&self) -> Vec<usize> {
        (0..self.grid.nx)
            .map(|i| {
                let (mut best, mut run) = (0usize, 0usize);
                for j in 0..self.grid.ny {
                    if self.solid[[j, i]] {
                        run = 0;
                    } else {
                        run += 1;
                        best = best.max(run);
                    }
                }
                best
            })
            .collect()
    }

    /// Whether fluid connects the left edge to the right edge (4-connected, not wrapping).
    pub fn has_through_path(&self) -> bool {
        let (nx, ny) = (self.grid.nx, self.grid.ny);
        let mut seen = Array2::from_elem((ny, nx), false);
        let mut stack: Vec<(usize, usize)> = (0..ny)
            .filter(|&j| !self.solid[[j, 0]])
            .map(|j| (j, 0))
            .collect();
        for &(j, i) in &stack {
            seen[[j, i]] = true;
        }
        while let Some((j, i)) = stack.pop() {
            if i + 1 == nx {
                return true;
            }
            let mut push = |jj: usize, ii: usize| {
                if !self.solid[[jj, ii]] && !seen[[jj, ii]] {
                    seen[[jj, ii]] = true;
                    stack.push((jj, ii));
                }
            };
            push(j, i + 1);
            if i > 0 {
                push(j, i - 1);
            }
            if j + 1 < ny {
                push(j + 1, i);
            }
            if j > 0 {
                push(j - 1, i);
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(island_cy: f64, dx: f64) -> Geometry {
        let um = 1e-6;
        let grid = Grid {
            nx: (140.0 / dx).round() as usize,
            ny: (40.0 / dx).round() as usize,
            dx_m: dx * um,
            origin_m: (0.0, 0.0),
        };
        Geometry::sample(
            grid,
            &[
                Region::Union(Shape::Strip {
                    y_min_m: 10.0 * um,
                    y_max_m: 30.0 * um,
                }),
                Region::Union(Shape::Ellipse {
                    centre_m: (70.0 * um, 20.0 * um),
                    semi_axes_m: (34.0 * um, 18.0 * um),
                }),
                Region::Difference(Shape::Ellipse {
                    centre_m: (70.0 * um, island_cy * um),
                    semi_axes_m: (20.0 * um, 8.0 * um),
                }),
            ],
        )
    }

    #[test]
    fn fluid_area_matches_geometry_md() {
        // geometry.md: 2933.6 um^2 sampled at 0.05 um.
        let g = paper(20.0, 0.125);
        let area_um2 = g.fluid_area_m2() * 1e12;
        assert!((area_um2 - 2933.6).abs() < 3.0, "{area_um2}");
        assert!(g.has_through_path());
    }

    #[test]
    fn symmetric_mask_is_mirror_symmetric() {
        let g = paper(20.0, 0.5);
        let ny = g.grid.ny;
        for j in 0..ny {
            for i in 0..g.grid.nx {
                assert_eq!(g.solid[[j, i]], g.solid[[ny - 1 - j, i]]);
            }
        }
    }

    #[test]
    fn typical_section_is_the_parent_and_the_widest_is_where_the_branches_open() {
        for cy in [20.0, 23.0] {
            let g = paper(cy, 0.25);
            let (typical, widest) = (g.typical_cross_section_m(), g.widest_cross_section_m());
            assert!(
                (typical - 20e-6).abs() < 1e-9,
                "island at {cy}: typical {typical:e}"
            );
            assert!(widest > 25e-6, "island at {cy}: widest {widest:e}");
        }
    }

    #[test]
    fn branch_widths_at_mid_section() {
        // geometry.md: asymmetric branches at x = 70 are 7 um (upper) and 13 um (lower) wide.
        let g = paper(23.0, 0.125);
        let i = g.grid.column_nearest(70e-6);
        let (mut up, mut low) = (0, 0);
        for j in 0..g.grid.ny {
            if !g.solid[[j, i]] {
                if g.grid.y_m(j) > 23e-6 {
                    up += 1
                } else {
                    low += 1
                }
            }
        }
        assert!((up as f64 * 0.125 - 7.0).abs() < 0.26);
        assert!((low as f64 * 0.125 - 13.0).abs() < 0.26);
    }

    #[test]
    fn wall_at_ten_um_lies_half_way() {
        let g = paper(20.0, 0.25);
        // nodes at y = 9.875 (wall) and 10.125 (fluid) straddle y = 10
        let j = (10.0 / 0.25) as usize;
        assert!((g.grid.y_m(j - 1) - 9.875e-6).abs() < 1e-15);
        assert!(g.solid[[j - 1, 0]] && !g.solid[[j, 0]]);
    }

    #[test]
    fn closed_channel_has_no_path() {
        let um = 1e-6;
        let grid = Grid {
            nx: 20,
            ny: 10,
            dx_m: um,
            origin_m: (0.0, 0.0),
        };
        let g = Geometry::sample(
            grid,
            &[
                Region::Union(Shape::Strip {
                    y_min_m: 2.0 * um,
                    y_max_m: 8.0 * um,
                }),
                Region::Difference(Shape::Box {
                    min_m: (9.0 * um, 0.0),
                    max_m: (11.0 * um, 10.0 * um),
                }),
            ],
        );
        assert!(!g.has_through_path());
    }
}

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
mod wall_distance_tests {
    use super::*;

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
        let g = Geometry::sample(grid, &crate::bench::bifurcation_regions(23.0 * um));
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
