//! The streaming plan: which nodes the kernel visits and how.
//!
//! Built once from the wall mask. Each row holds its fluid nodes as
//! - *bulk runs*: contiguous nodes whose eight neighbours are all fluid and that are not on the
//!   periodic seam, streamed with fixed offsets and no tests; and
//! - *edge nodes*: fluid nodes next to a wall or on the seam, each with its wall-link mask.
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

/// The fluid nodes of one row.
#[derive(Clone, Debug, Default)]
pub struct RowPlan {
    pub bulk: Vec<Range<u32>>,
    pub edge: Vec<EdgeNode>,
}

/// Streaming plan for a whole lattice.
#[derive(Clone, Debug)]
pub struct StreamPlan {
    pub nx: usize,
    pub ny: usize,
    pub rows: Vec<RowPlan>,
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
