//! `cells.csv` (one row per cell) and the `cells` object of `summary.json`.

use crate::case::Scene;
use crate::cells::{Branch, CellSystem};
use crate::io::summary::CellsSummary;
use crate::observe::Fluxes;
use std::io;
use std::path::Path;

/// One cell's record.
#[derive(Clone, Debug)]
pub struct CellRow {
    pub id: usize,
    pub reduced_area: f64,
    pub k_b: f64,
    pub start_x_m: f64,
    pub start_y_m: f64,
    pub branch: Option<Branch>,
    pub passages_s: Vec<f64>,
    /// One box length over the time its centroid took to travel it.
    pub transit_velocity_m_s: Option<f64>,
    pub max_deformation: f64,
    pub area_drift_rel: f64,
    pub area_drift_max_rel: f64,
    pub perimeter_change_rel: f64,
    /// Largest spring length over rest length, at the monitor's samples and at the end.
    pub max_stretch: f64,
}

pub fn rows(cells: &CellSystem) -> Vec<CellRow> {
    cells
        .cells
        .iter()
        .map(|c| {
            let per = crate::cells::membrane::perimeter(&c.pos);
            CellRow {
                id: c.id,
                reduced_area: c.reduced_area,
                k_b: c.params.k_b,
                start_x_m: c.start_centroid[0],
                start_y_m: c.start_centroid[1],
                branch: c.first_branch,
                passages_s: c.passages_s.clone(),
                transit_velocity_m_s: c.transit_s.map(|t| cells.box_length_m / t),
                max_deformation: c.max_deformation,
                area_drift_rel: c.area_drift_rel(),
                area_drift_max_rel: c.area_drift_max_rel.max(c.area_drift_rel().abs()),
                perimeter_change_rel: per / c.perimeter0_m - 1.0,
                max_stretch: c.max_stretch.max(c.stretch().0),
            }
        })
        .collect()
}

pub const CELLS_HEADER: &str = "cell_id,reduced_area,k_b_j_m,start_x_m,start_y_m,branch,first_passage_s,passages_s,transit_velocity_m_s,max_deformation,area_drift_rel,area_drift_max_rel,perimeter_change_rel,max_stretch";

pub const PASSAGES_HEADER: &str = "cell_id,passage,time_s,branch,measured";

/// `passages.csv`: every passage of every cell through the branch station, in time order, with
/// the branch it took and whether it falls inside the partition's measurement window (after
/// the last cell's warm-up lap, [`crate::observe::partition`]).
pub fn write_passages_csv(path: &Path, cells: &CellSystem) -> io::Result<()> {
    let t_w = crate::observe::partition::window_start_s(cells);
    let mut rows: Vec<(f64, usize, usize, Branch)> = (cells.cells.iter())
        .flat_map(|c| {
            (c.passages_s.iter().zip(&c.passage_branches))
                .enumerate()
                .map(move |(k, (&t, &b))| (t, c.id, k + 1, b))
        })
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut s = format!("{PASSAGES_HEADER}\n");
    for (t, id, k, b) in rows {
        let branch = match b {
            Branch::Upper => "upper",
            Branch::Lower => "lower",
        };
        let measured = t_w.is_some_and(|w| t > w);
        s.push_str(&format!("{id},{k},{t:e},{branch},{measured}\n"));
    }
    crate::io::atomic_write(path, s.as_bytes())
}

pub fn write_csv(path: &Path, rows: &[CellRow]) -> io::Result<()> {
    let mut s = format!("{CELLS_HEADER}\n");
    let opt = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
    for r in rows {
        let branch = match r.branch {
            Some(Branch::Upper) => "upper",
            Some(Branch::Lower) => "lower",
            None => "pending",
        };
        let passages: Vec<String> = r.passages_s.iter().map(|t| format!("{t:e}")).collect();
        s.push_str(&format!(
            "{},{},{:e},{:e},{:e},{},{},{},{},{},{:e},{:e},{:e},{}\n",
            r.id,
            r.reduced_area,
            r.k_b,
            r.start_x_m,
            r.start_y_m,
            branch,
            opt(r.passages_s.first().copied()),
            passages.join(";"),
            opt(r.transit_velocity_m_s),
            r.max_deformation,
            r.area_drift_rel,
            r.area_drift_max_rel,
            r.perimeter_change_rel,
            r.max_stretch,
        ));
    }
    super::atomic_write(path, s.as_bytes())
}

pub fn summarize(
    cells: &CellSystem,
    rows: &[CellRow],
    scene: &Scene,
    cfl_thickness_m: Option<f64>,
) -> CellsSummary {
    let geometry = &scene.geometry;
    let upper = rows
        .iter()
        .filter(|r| r.branch == Some(Branch::Upper))
        .count();
    let lower = rows
        .iter()
        .filter(|r| r.branch == Some(Branch::Lower))
        .count();
    let transits: Vec<f64> = rows.iter().filter_map(|r| r.transit_velocity_m_s).collect();
    CellsSummary {
        count: rows.len(),
        kernel: cells.kernel.name().into(),
        upper,
        lower,
        pending: rows.len() - upper - lower,
        hematocrit: cells.cell_area_m2() / geometry.fluid_area_m2(),
        area_drift_max_rel: rows.iter().fold(0.0, |m, r| m.max(r.area_drift_max_rel)),
        max_stretch: rows.iter().fold(0.0, |m, r| m.max(r.max_stretch)),
        mean_transit_velocity_m_s: (!transits.is_empty())
            .then(|| transits.iter().sum::<f64>() / transits.len() as f64),
        cfl_thickness_m,
        stiffness: scene.stiffness(),
        reference: scene.case.cells.as_ref().and_then(|c| c.reference.clone()),
        capillary_number: scene
            .stiffness()
            .first()
            .map(|f| f.capillary_numbers.stretching),
        shape: None,
    }
}

/// The paper's flow ratio (parent flux over the smaller branch's) and separation efficiency
/// (share of all cells that took the branch with the larger flux). The efficiency is left out
/// when the branch fluxes differ by less than 10 % of the parent flux: then neither branch is
/// "the bigger" (the symmetric geometry).
pub fn partition_ratios(f: &Fluxes, c: &CellsSummary) -> PartitionRatios {
    let small = f.upper.min(f.lower);
    let ratio = (small > 0.0).then(|| f.parent / small);
    let distinct = (f.lower - f.upper).abs() >= 0.1 * f.parent.abs();
    let big_count = if f.lower >= f.upper { c.lower } else { c.upper };
    let passed = c.upper + c.lower;
    PartitionRatios {
        flow_ratio: ratio,
        separation_efficiency: (c.count > 0 && distinct).then(|| big_count as f64 / c.count as f64),
        separation_efficiency_passed: (passed > 0 && distinct)
            .then(|| big_count as f64 / passed as f64),
    }
}

/// What [`partition_ratios`] returns (all `None` for a run without cells).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PartitionRatios {
    /// Parent flux over the smaller branch's.
    pub flow_ratio: Option<f64>,
    /// Cells in the larger-flux branch over all cells, pending ones included.
    pub separation_efficiency: Option<f64>,
    /// Cells in the larger-flux branch over the cells that have passed.
    pub separation_efficiency_passed: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(upper: usize, lower: usize, pending: usize) -> CellsSummary {
        CellsSummary {
            count: upper + lower + pending,
            kernel: "cosine".into(),
            upper,
            lower,
            pending,
            hematocrit: 0.03,
            area_drift_max_rel: 0.0,
            max_stretch: 1.0,
            mean_transit_velocity_m_s: None,
            cfl_thickness_m: None,
            stiffness: vec![],
            reference: None,
            capillary_number: None,
            shape: None,
        }
    }

    #[test]
    fn separation_efficiency_with_and_without_the_pending_cells() {
        let asym = Fluxes {
            parent: 6.0,
            upper: 1.0,
            lower: 5.0,
        };
        let r = partition_ratios(&asym, &cells(1, 3, 4));
        assert_eq!(r.flow_ratio, Some(6.0));
        assert_eq!(r.separation_efficiency, Some(3.0 / 8.0));
        assert_eq!(r.separation_efficiency_passed, Some(3.0 / 4.0));
        // Nothing passed yet: no share among the passed cells.
        let r = partition_ratios(&asym, &cells(0, 0, 8));
        assert_eq!(
            (r.separation_efficiency, r.separation_efficiency_passed),
            (Some(0.0), None)
        );
        // Equal branches (the symmetric geometry): no larger branch, no efficiency.
        let sym = Fluxes {
            parent: 2.0,
            upper: 1.0,
            lower: 1.0,
        };
        let r = partition_ratios(&sym, &cells(5, 3, 0));
        assert_eq!(r.flow_ratio, Some(2.0));
        assert_eq!(
            (r.separation_efficiency, r.separation_efficiency_passed),
            (None, None)
        );
    }
}
