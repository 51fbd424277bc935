//! Geometry: shapes in SI coordinates, combined in order by union and difference, sampled at
//! node centres into a wall mask.
//!
//! Node `(i, j)` sits at `origin + ((i + 1/2) dx, (j + 1/2) dx)`, so a straight wall on a
//! multiple of `dx` from the origin lies exactly half-way between two nodes, where half-way
//! bounce-back puts it.

mod wall_distance;

pub use wall_distance::WallDistance;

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

/// The paper's bifurcation (Wang, Rongin & Xing 2016): the 20 um parent strip, the big
/// ellipse and the island, with the island's centre at `island_cy_m` (20 um symmetric, 23 um
/// asymmetric). docs/model.md, "The geometry", gives the reconstruction.
pub fn paper_bifurcation(island_cy_m: f64) -> Vec<Region> {
    vec![
        Region::Union(Shape::Strip {
            y_min_m: 10e-6,
            y_max_m: 30e-6,
        }),
        Region::Union(Shape::Ellipse {
            centre_m: (70e-6, 20e-6),
            semi_axes_m: (34e-6, 18e-6),
        }),
        Region::Difference(Shape::Ellipse {
            centre_m: (70e-6, island_cy_m),
            semi_axes_m: (20e-6, 8e-6),
        }),
    ]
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
