//! The sweep's table: one row per point read from its `summary.json`, written as `index.csv`
//! and `sweep.json`, and the sweep's outcome over every row.

use super::points::{Point, summary};
use serde::Serialize;
use std::path::Path;

/// The statuses of a finished run: its point needs no rerun, and its row counts towards the
/// sweep's [`outcome`].
const FINISHED: [&str; 3] = ["completed", "diverged", "over_stretched"];

/// A sweep's outcome over every point in its table, whether this invocation ran it or reused
/// it: [`Outcome::Failed`] when any point has no result, was interrupted or stale, or exited
/// with a code other than 0 and `diverged_code`; else [`Outcome::Diverged`] when any
/// diverged; else [`Outcome::Completed`].
pub fn outcome(rows: &[SweepRow], codes: &[Option<i32>], stop_codes: &[i32]) -> Outcome {
    let failed = codes
        .iter()
        .flatten()
        .any(|&c| c != 0 && !stop_codes.contains(&c))
        || rows.iter().any(|r| !FINISHED.contains(&r.status.as_str()));
    if failed {
        Outcome::Failed
    } else if rows.iter().any(|r| r.status == "diverged") {
        Outcome::Diverged
    } else if rows.iter().any(|r| r.status == "over_stretched") {
        Outcome::OverStretched
    } else {
        Outcome::Completed
    }
}

/// See [`outcome`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    Completed,
    Diverged,
    /// None diverged, but some stopped at the stretch guard.
    OverStretched,
    Failed,
}

/// One row of `index.csv`.
#[derive(Clone, Debug, Serialize, Default)]
pub struct SweepRow {
    pub case: String,
    pub params: Vec<(String, String)>,
    /// `completed`, `diverged`, `interrupted`, `missing` when there is no summary.json, or
    /// `stale` when the summary is of another case than the point's.
    pub status: String,
    pub reason: String,
    /// The process exit code, when this invocation ran the point.
    pub exit_code: Option<i32>,
    pub time_s: Option<f64>,
    pub steps: Option<u64>,
    pub wall_s: Option<f64>,
    pub fluid_mlups: Option<f64>,
    pub cells: Option<u64>,
    pub upper: Option<u64>,
    pub lower: Option<u64>,
    pub pending: Option<u64>,
    pub parent_flux_m2_s: Option<f64>,
    pub flow_ratio: Option<f64>,
    pub separation_efficiency: Option<f64>,
    pub mean_transit_velocity_m_s: Option<f64>,
    pub cfl_thickness_m: Option<f64>,
    pub area_drift_max_rel: Option<f64>,
    /// The steady partition (`partition` in summary.json): measured passages, FQE of the
    /// upper branch with its 95 % interval, FQB of the upper branch, and the discharge and
    /// tube hematocrits of the parent and of each branch.
    pub passages: Option<u64>,
    pub fqe_upper: Option<f64>,
    pub fqe_upper_ci95_low: Option<f64>,
    pub fqe_upper_ci95_high: Option<f64>,
    pub fqb_upper: Option<f64>,
    pub hd_parent: Option<f64>,
    pub ht_parent: Option<f64>,
    pub hd_upper: Option<f64>,
    pub ht_upper: Option<f64>,
    pub hd_lower: Option<f64>,
    pub ht_lower: Option<f64>,
    pub state_digest: Option<String>,
    /// [`crate::SOURCE_DIGEST`] of the build that ran the point.
    pub source_digest: Option<String>,
}

fn get<'a>(v: &'a serde_json::Value, path: &[&str]) -> Option<&'a serde_json::Value> {
    let mut v = v;
    for p in path {
        v = v.get(p)?;
    }
    Some(v)
}

/// Read one point's summary.json into a row (status `missing` if absent or unreadable).
pub fn read_row(p: &Point, dir: &Path, exit_code: Option<i32>) -> SweepRow {
    let path = p.summary_file(dir);
    let Some(v) = summary(p, dir) else {
        return SweepRow {
            case: p.name.clone(),
            params: p.params.clone(),
            status: "missing".into(),
            reason: format!("no readable {}", path.display()),
            exit_code,
            ..Default::default()
        };
    };
    let num = |path: &[&str]| get(&v, path).and_then(|x| x.as_f64());
    let int = |path: &[&str]| get(&v, path).and_then(|x| x.as_u64());
    let s = |k: &str| v.get(k).and_then(|x| x.as_str()).unwrap_or("").to_string();
    // A run of another case (the spec, its base case or an override changed since) is not
    // this point's result. Summaries from before case digests existed cannot say; they are
    // taken as they are.
    let stale = v
        .get("case_digest")
        .and_then(|x| x.as_str())
        .is_some_and(|d| d != p.case.digest());
    let (status, reason) = if stale {
        (
            "stale".to_string(),
            format!(
                "{} is of another case than this point's (was {}: {}); run the sweep with \
                 --out to redo it",
                path.display(),
                s("status"),
                s("reason")
            ),
        )
    } else {
        (s("status"), s("reason"))
    };
    SweepRow {
        case: p.name.clone(),
        params: p.params.clone(),
        status,
        reason,
        exit_code,
        time_s: num(&["time_s"]),
        steps: int(&["steps"]),
        wall_s: num(&["wall_s"]),
        fluid_mlups: num(&["fluid_mlups"]),
        cells: int(&["cells", "count"]),
        upper: int(&["cells", "upper"]),
        lower: int(&["cells", "lower"]),
        pending: int(&["cells", "pending"]),
        parent_flux_m2_s: num(&["flux_m2_s", "parent"]),
        // A run that stopped early reports zero fluxes: no ratio (0/0 would write NaN).
        flow_ratio: num(&["flow_ratio"]).or_else(|| {
            let f = |k| num(&["flux_m2_s", k]);
            Some(f("parent")? / f("upper")?.abs().min(f("lower")?.abs())).filter(|r| r.is_finite())
        }),
        separation_efficiency: num(&["separation_efficiency"]),
        mean_transit_velocity_m_s: num(&["cells", "mean_transit_velocity_m_s"]),
        cfl_thickness_m: num(&["cells", "cfl_thickness_m"]),
        area_drift_max_rel: num(&["cells", "area_drift_max_rel"]),
        passages: int(&["partition", "passages"])
            .filter(|_| get(&v, &["partition", "window_start_s"]).is_some_and(|w| !w.is_null())),
        fqe_upper: num(&["partition", "fqe_upper"]),
        fqe_upper_ci95_low: get(&v, &["partition", "fqe_upper_ci95"])
            .and_then(|x| x.get(0)?.as_f64()),
        fqe_upper_ci95_high: get(&v, &["partition", "fqe_upper_ci95"])
            .and_then(|x| x.get(1)?.as_f64()),
        fqb_upper: num(&["partition", "fqb_upper"]),
        hd_parent: num(&["partition", "parent", "discharge"]),
        ht_parent: num(&["partition", "parent", "tube"]),
        hd_upper: num(&["partition", "upper_branch", "discharge"]),
        ht_upper: num(&["partition", "upper_branch", "tube"]),
        hd_lower: num(&["partition", "lower_branch", "discharge"]),
        ht_lower: num(&["partition", "lower_branch", "tube"]),
        state_digest: v
            .get("state_digest")
            .and_then(|x| x.as_str())
            .map(String::from),
        source_digest: v
            .get("source_digest")
            .and_then(|x| x.as_str())
            .map(String::from),
    }
}

fn opt<T: std::fmt::Display>(v: &Option<T>) -> String {
    v.as_ref().map(|x| x.to_string()).unwrap_or_default()
}

/// `index.csv`: a header and one row per point, SI units. The parameter columns are the union
/// of all points' parameter names, in order of first appearance.
pub fn to_csv(rows: &[SweepRow]) -> String {
    let mut keys: Vec<String> = Vec::new();
    for r in rows {
        for (k, _) in &r.params {
            if !keys.contains(k) {
                keys.push(k.clone());
            }
        }
    }
    let mut t = String::from("case,");
    for k in &keys {
        t += &format!("{k},");
    }
    t += "status,reason,exit_code,time_s,steps,wall_s,fluid_mlups,cells,upper,lower,pending,\
          parent_flux_m2_s,flow_ratio,separation_efficiency,mean_transit_velocity_m_s,\
          cfl_thickness_m,area_drift_max_rel,passages,fqe_upper,fqe_upper_ci95_low,\
          fqe_upper_ci95_high,fqb_upper,hd_parent,ht_parent,hd_upper,ht_upper,hd_lower,ht_lower,\
          state_digest,source_digest\n";
    for r in rows {
        let reason = r.reason.replace(['"', ',', '\n'], ";");
        t += &format!("{},", r.case);
        for k in &keys {
            let v = r
                .params
                .iter()
                .find(|(n, _)| n == k)
                .map(|(_, v)| v.as_str());
            t += &format!("{},", v.unwrap_or(""));
        }
        t += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.status,
            reason,
            opt(&r.exit_code),
            opt(&r.time_s),
            opt(&r.steps),
            opt(&r.wall_s),
            opt(&r.fluid_mlups),
            opt(&r.cells),
            opt(&r.upper),
            opt(&r.lower),
            opt(&r.pending),
            opt(&r.parent_flux_m2_s),
            opt(&r.flow_ratio),
            opt(&r.separation_efficiency),
            opt(&r.mean_transit_velocity_m_s),
            opt(&r.cfl_thickness_m),
            opt(&r.area_drift_max_rel),
            opt(&r.passages),
            opt(&r.fqe_upper),
            opt(&r.fqe_upper_ci95_low),
            opt(&r.fqe_upper_ci95_high),
            opt(&r.fqb_upper),
            opt(&r.hd_parent),
            opt(&r.ht_parent),
            opt(&r.hd_upper),
            opt(&r.ht_upper),
            opt(&r.hd_lower),
            opt(&r.ht_lower),
            opt(&r.state_digest),
            opt(&r.source_digest),
        );
    }
    t
}

/// Write `index.csv` and `sweep.json` for `points` from what `dir` holds now. An error names
/// the file.
pub fn collect(
    points: &[Point],
    dir: &Path,
    exit_codes: &[Option<i32>],
) -> std::io::Result<Vec<SweepRow>> {
    let rows: Vec<SweepRow> = points
        .iter()
        .zip(exit_codes)
        .map(|(p, e)| read_row(p, dir, *e))
        .collect();
    std::fs::create_dir_all(dir).map_err(|e| named(dir, e))?;
    write_named(&dir.join("index.csv"), to_csv(&rows).as_bytes())?;
    let json = serde_json::to_string_pretty(&rows).map_err(std::io::Error::other)?;
    write_named(&dir.join("sweep.json"), json.as_bytes())?;
    Ok(rows)
}

/// `e`, its message led by the path it is about.
fn named(path: &Path, e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// [`crate::io::atomic_write`], its error naming the file.
pub(super) fn write_named(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    crate::io::atomic_write(path, bytes).map_err(|e| named(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::Case;

    /// The outcome reads every row, reused or run: a reused divergence still counts, and any
    /// row without a result, or any run that exited with another error, fails the sweep.
    #[test]
    fn the_outcome_covers_every_row() {
        let row = |status: &str| SweepRow {
            status: status.into(),
            ..Default::default()
        };
        let rows = |st: &[&str]| st.iter().map(|s| row(s)).collect::<Vec<_>>();
        let none = [None, None];
        let stops = [3, 4];
        let all = rows(&["completed", "completed"]);
        assert_eq!(outcome(&all, &none, &stops), Outcome::Completed);
        let div = rows(&["completed", "diverged"]);
        assert_eq!(outcome(&div, &none, &stops), Outcome::Diverged);
        assert_eq!(outcome(&div, &[None, Some(3)], &stops), Outcome::Diverged);
        // A stretch stop is a result too, and a divergence beside it names the sweep's exit.
        let stretched = rows(&["over_stretched", "completed"]);
        assert_eq!(
            outcome(&stretched, &[Some(4), None], &stops),
            Outcome::OverStretched
        );
        assert_eq!(
            outcome(&rows(&["over_stretched", "diverged"]), &none, &stops),
            Outcome::Diverged
        );
        for bad in ["missing", "interrupted", "stale"] {
            assert_eq!(
                outcome(&rows(&["diverged", bad]), &none, &stops),
                Outcome::Failed,
                "{bad}"
            );
        }
        // A completed summary from a run that then exited with an error code.
        assert_eq!(outcome(&all, &[Some(0), Some(1)], &stops), Outcome::Failed);
    }

    /// A diverged run's summary has zero fluxes; its row has no flow ratio, and index.csv
    /// holds no NaN.
    #[test]
    fn a_diverged_summary_gives_no_flow_ratio_and_no_nan() {
        let dir = std::env::temp_dir().join(format!("rbcflow_nan_{}", std::process::id()));
        let p = Point {
            name: "blown".into(),
            case: Case::parse(include_str!("../../../cases/poiseuille.ron"), "t").unwrap(),
            params: vec![],
        };
        std::fs::create_dir_all(p.out_dir(&dir)).unwrap();
        std::fs::write(
            p.summary_file(&dir),
            r#"{"status": "diverged", "reason": "cell 0 spring 1 over-stretched",
                "flux_m2_s": {"parent": 0.0, "upper": 0.0, "lower": 0.0}}"#,
        )
        .unwrap();
        let r = read_row(&p, &dir, Some(3));
        assert_eq!(r.status, "diverged");
        assert!(r.flow_ratio.is_none(), "{:?}", r.flow_ratio);
        let csv = to_csv(&[r]);
        assert!(!csv.to_lowercase().contains("nan"), "{csv}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_summary_is_a_missing_row() {
        let p = Point {
            name: "nope".into(),
            case: Case::parse(include_str!("../../../cases/poiseuille.ron"), "t").unwrap(),
            params: vec![("dx_m".into(), "1e-6".into())],
        };
        let r = read_row(&p, Path::new("/nonexistent-rbcflow-dir"), Some(1));
        assert_eq!(r.status, "missing");
        let csv = to_csv(&[r]);
        assert_eq!(csv.lines().count(), 2);
        assert_eq!(
            csv.lines().next().unwrap().split(',').count(),
            csv.lines().nth(1).unwrap().split(',').count()
        );
    }
}
