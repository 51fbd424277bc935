//! The streaming plan: which nodes the kernel visits and how.
//!
//! Built once from the wall mask. Each row holds its fluid nodes as
//! - *bulk runs*: contiguous nodes whose eight neighbours are all fluid and that are not on the
//!   periodic seam, streamed with fixed offsets and no tests; and
//! - *edge nodes*: fluid nodes next to a wall or on the seam, each with its wall-link mask.
//!
//! For the in-place kernel the edge nodes are also grouped: the ones off the seam into *wall
//! runs* of contiguous nodes that share a mask (a straight wall is one run per row), which
//! stream with fixed offsets like bulk runs, and the *seam* nodes, which wrap in x.
//!
//! Solid nodes appear nowhere, so they cost nothing.

use super::boundary;
use std::ops::Range;

/// A fluid node that needs per-link treatment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EdgeNode {
    /// Column index.
    pub i: u32,
    /// Bounce-back mask from [`boundary::wall_links`].
    pub walls: u16,
}

/// Contiguous edge nodes of one row, off the periodic seam, that share a wall-link mask.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WallRun {
    /// Columns `start..end`.
    pub cols: Range<u32>,
    /// The common bounce-back mask.
    pub walls: u16,
}

/// The fluid nodes of one row.
#[derive(Clone, Debug, Default)]
///
/// The kernels index the populations through these lists without bounds checks, so they are
/// crate-private: only [`StreamPlan::new`] builds them.
pub struct RowPlan {
    pub(crate) bulk: Vec<Range<u32>>,
    /// Every node that is not bulk, in column order.
    pub(crate) edge: Vec<EdgeNode>,
    /// The edge nodes off the seam, grouped by mask.
    pub(crate) walled: Vec<WallRun>,
    /// The edge nodes on the seam (`i = 0` or `i = nx - 1`).
    pub(crate) seam: Vec<EdgeNode>,
}

impl RowPlan {
    /// Fill `walled` and `seam` from `edge`.
    fn group_edges(&mut self, nx: usize) {
        for &e in &self.edge {
            let i = e.i as usize;
            if i == 0 || i + 1 == nx {
                self.seam.push(e);
                continue;
            }
            match self.walled.last_mut() {
                Some(r) if r.cols.end == e.i && r.walls == e.walls => r.cols.end += 1,
                _ => self.walled.push(WallRun {
                    cols: e.i..e.i + 1,
                    walls: e.walls,
                }),
            }
        }
    }
}

/// Streaming plan for a whole lattice.
#[derive(Clone, Debug)]
pub struct StreamPlan {
    pub nx: usize,
    pub ny: usize,
    /// One plan per row; crate-private, like [`RowPlan`]'s lists.
    pub(crate) rows: Vec<RowPlan>,
    pub fluid_nodes: usize,
}

impl StreamPlan {
    /// Build the plan from a row-major solid mask (`solid[j * nx + i]`).
    pub fn new(solid: &[bool], nx: usize, ny: usize) -> Self {
        assert_eq!(solid.len(), nx * ny);
        let mut rows = Vec::with_capacity(ny);
        let mut fluid_nodes = 0;
        for j in 0..ny {
            let mut row = RowPlan::default();
            let mut run_start: Option<u32> = None;
            for i in 0..nx {
                let idx = j * nx + i;
                let mut is_bulk = false;
                if !solid[idx] {
                    fluid_nodes += 1;
                    let walls = boundary::wall_links(solid, nx, ny, i, j);
                    let seam = i == 0 || i + 1 == nx;
                    if walls == 0 && !seam {
                        is_bulk = true;
                    } else {
                        row.edge.push(EdgeNode { i: i as u32, walls });
                    }
                }
                match (is_bulk, run_start) {
                    (true, None) => run_start = Some(i as u32),
                    (false, Some(s)) => {
                        row.bulk.push(s..i as u32);
                        run_start = None;
                    }
                    _ => {}
                }
            }
            if let Some(s) = run_start {
                row.bulk.push(s..nx as u32);
            }
            row.group_edges(nx);
            rows.push(row);
        }
        StreamPlan {
            nx,
            ny,
            rows,
            fluid_nodes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_rows() {
        // 6 x 4, rows 0 and 3 solid.
        let (nx, ny) = (6, 4);
        let solid: Vec<bool> = (0..nx * ny).map(|k| k / nx == 0 || k / nx == 3).collect();
        let p = StreamPlan::new(&solid, nx, ny);
        assert_eq!(p.fluid_nodes, 12);
        assert!(p.rows[0].bulk.is_empty() && p.rows[0].edge.is_empty());
        // every fluid row touches a wall, so all its nodes are edge nodes
        assert_eq!(p.rows[1].edge.len(), 6);
        assert!(p.rows[1].bulk.is_empty());
        // ... the four off the seam in one wall run
        let below = boundary::wall_links(&solid, nx, ny, 2, 1);
        assert_ne!(below, 0);
        assert_eq!(
            p.rows[1].walled,
            vec![WallRun {
                cols: 1..5,
                walls: below
            }]
        );
        assert_eq!(p.rows[1].seam.len(), 2);
    }

    /// Bulk runs, wall runs and seam nodes cover every fluid node once, each wall run's
    /// nodes carry its mask, and a wall run that bounces back along x is one node long
    /// (its neighbour in x is fluid, so it cannot share the mask); that is what keeps the
    /// in-place kernel's slices of a run disjoint.
    #[test]
    fn wall_runs_cover_the_edge_nodes() {
        let (nx, ny) = (23, 17);
        let solid: Vec<bool> = (0..nx * ny)
            .map(|k| {
                let (x, y) = ((k % nx) as f64 - 11.0, (k / nx) as f64 - 8.0);
                k / nx == 0 || k / nx == ny - 1 || (x * x / 30.0 + y * y / 8.0) < 1.0
            })
            .collect();
        let p = StreamPlan::new(&solid, nx, ny);
        let mut seen = vec![0; nx * ny];
        for (j, row) in p.rows.iter().enumerate() {
            let mut mark = |i: u32| seen[j * nx + i as usize] += 1;
            row.bulk.iter().flat_map(|r| r.clone()).for_each(&mut mark);
            row.seam.iter().for_each(|e| mark(e.i));
            for r in &row.walled {
                r.cols.clone().for_each(&mut mark);
                for i in r.cols.clone() {
                    assert_eq!(boundary::wall_links(&solid, nx, ny, i as usize, j), r.walls);
                }
                let along_x = (1 << 1) | (1 << 3);
                assert!(r.walls & along_x == 0 || r.cols.len() == 1, "{r:?}");
            }
        }
        for k in 0..nx * ny {
            assert_eq!(seen[k], usize::from(!solid[k]), "node {k}");
        }
        assert!(
            p.rows
                .iter()
                .any(|r| r.walled.iter().any(|w| w.cols.len() > 3))
        );
    }

    #[test]
    fn open_box_has_bulk_runs_inside_the_seam() {
        let (nx, ny) = (8, 5);
        let solid = vec![false; nx * ny];
        let p = StreamPlan::new(&solid, nx, ny);
        assert_eq!(p.rows[2].bulk, vec![1..7]);
        assert_eq!(p.rows[2].edge.len(), 2);
        // the first and last rows face the box edges in y
        assert!(p.rows[0].bulk.is_empty());
    }
}
