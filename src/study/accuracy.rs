//! The expected error of a case's settings, from the speed/accuracy study.
//!
//! `validation/pareto.py` measures, for the empty asymmetric bifurcation, the flow-ratio and
//! parent-flux errors against the finite-element Navier-Stokes solution over dx, tau, the
//! collision model, the precision and the wall rule, and, for one cell through the same
//! bifurcation, how far its speed moves from the run at the shipped settings (dx 0.25 um,
//! tau 1, TRT, f64, cosine kernel) over dx, tau, the IB kernel, the collision model and the
//! precision; a cell run that broke is recorded as such. Its CSV is compiled in, and
//! `rbcflow info` quotes the measured point nearest to the case's settings.
//! `validation/lbm_vs_fem.py` adds the same errors at dx = 0.125 um (tau = 1, f64), which the
//! speed/accuracy study does not run; its CSV is compiled in too. These are the errors of
//! those two scenes; another geometry has its own, and nothing here extrapolates.

use crate::case::Scene;
use serde::Serialize;

/// The study's raw numbers, as committed.
const STUDY_CSV: &str = include_str!("../../validation/pareto.csv");
/// The LBM-against-FEM table (empty flows at tau = 1, f64, down to dx = 0.125 um), as committed.
const FEM_CSV: &str = include_str!("../../validation/lbm_vs_fem.csv");

/// What the study measured nearest to a case's settings.
#[derive(Clone, Debug, Serialize)]
pub struct Expected {
    /// Which scene the figures come from.
    pub scene: &'static str,
    /// The settings of the measured point (which may differ from the case's in dx or tau).
    pub measured_at: String,
    /// Whether the measured point has exactly the case's settings.
    pub exact: bool,
    /// Flow-ratio error against the FEM (empty flow) or speed difference from the reference
    /// run (one cell), relative; `None` when the study's run at exactly these settings broke.
    pub error: Option<f64>,
    /// Why the study's run at exactly these settings stopped early (one cell), if it did.
    pub stopped: Option<String>,
    /// What `error` is.
    pub quantity: &'static str,
    /// Parent-flux error against the FEM (empty flow only), relative.
    pub parent_flux_error: Option<f64>,
    /// For the cell study's reference point, whose own difference is zero by construction:
    /// how far the same settings at twice the spacing move the cell speed (relative). With the
    /// first-order convergence of staircased walls, that is about the reference's own error.
    pub coarser_dx_difference: Option<f64>,
}

struct Row<'a> {
    /// The report the row comes from.
    source: &'static str,
    part: &'a str,
    dx_m: f64,
    tau: f64,
    collision: &'a str,
    precision: &'a str,
    boundary: &'a str,
    kernel: &'a str,
    ratio_err: Option<f64>,
    parent_err: Option<f64>,
    transit_err: Option<f64>,
    /// The cell's transit velocity (m/s; cell rows only).
    transit: Option<f64>,
    /// The run's status (cell rows: "completed", "diverged", ...; empty for the others).
    status: &'a str,
}

fn rows() -> Vec<Row<'static>> {
    let mut all = study_rows();
    all.extend(fem_rows());
    all
}

/// The asymmetric rows of the LBM-against-FEM table. Its errors are signed; the study's, and
/// these, are quoted as magnitudes.
fn fem_rows() -> Vec<Row<'static>> {
    let mut lines = FEM_CSV.lines();
    let Some(header) = lines.next() else {
        return Vec::new();
    };
    let cols: Vec<&str> = header.split(',').collect();
    let at = |name: &str| cols.iter().position(|c| *c == name);
    let (Some(geom), Some(dx), Some(coll), Some(bnd), Some(re), Some(pe)) = (
        at("geometry"),
        at("dx_m"),
        at("collision"),
        at("boundary"),
        at("flow_ratio_rel"),
        at("parent_rel"),
    ) else {
        return Vec::new();
    };
    lines
        .filter_map(|l| {
            let f: Vec<&'static str> = l.split(',').collect();
            let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
            if *f.get(geom)? != "asym" {
                return None;
            }
            Some(Row {
                source: "validation/lbm_vs_fem.md",
                part: "flow",
                dx_m: num(dx)?,
                tau: 1.0,
                collision: f.get(coll)?,
                precision: "f64",
                boundary: f.get(bnd)?,
                kernel: "",
                ratio_err: num(re).map(f64::abs),
                parent_err: num(pe).map(f64::abs),
                transit_err: None,
                transit: None,
                status: "",
            })
        })
        .collect()
}

fn study_rows() -> Vec<Row<'static>> {
    let mut lines = STUDY_CSV.lines();
    let Some(header) = lines.next() else {
        return Vec::new();
    };
    let cols: Vec<&str> = header.split(',').collect();
    let at = |name: &str| cols.iter().position(|c| *c == name);
    let transit = at("transit");
    let status = at("status");
    let (
        Some(part),
        Some(dx),
        Some(tau),
        Some(coll),
        Some(prec),
        Some(bnd),
        Some(ker),
        Some(re),
        Some(pe),
        Some(te),
    ) = (
        at("part"),
        at("dx_m"),
        at("tau"),
        at("collision"),
        at("precision"),
        at("boundary"),
        at("kernel"),
        at("ratio_err"),
        at("parent_err"),
        at("transit_err"),
    )
    else {
        return Vec::new();
    };
    lines
        .filter_map(|l| {
            let f: Vec<&'static str> = l.split(',').collect();
            let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
            Some(Row {
                source: "validation/pareto.md",
                part: f.get(part)?,
                dx_m: num(dx)?,
                tau: num(tau)?,
                collision: f.get(coll)?,
                precision: f.get(prec)?,
                boundary: f.get(bnd)?,
                kernel: f.get(ker)?,
                ratio_err: num(re),
                parent_err: num(pe),
                transit_err: num(te),
                transit: transit.and_then(num),
                status: status.and_then(|i| f.get(i).copied()).unwrap_or(""),
            })
        })
        .collect()
}

/// The measured point nearest to `scene`'s settings: same collision, precision and wall rule
/// (and kernel, for a cell case), nearest dx and tau on a log scale. `None` when the study has
/// no point with those discrete settings.
pub fn expected(scene: &Scene) -> Option<Expected> {
    let lat = &scene.case.lattice;
    let cells = scene.case.cells.as_ref();
    let (part, kernel) = match cells {
        Some(c) => ("cell", c.kernel.name()),
        None => ("flow", ""),
    };
    let all = rows();
    let distance =
        |r: &Row| (r.dx_m / lat.dx_m).ln().abs() + ((r.tau - 0.5) / (lat.tau - 0.5)).ln().abs();
    let same_kind = |r: &&Row| {
        r.part == part
            && r.collision == lat.collision.name()
            && r.precision == lat.precision.name()
            && (cells.is_some() || r.boundary == lat.boundary.name())
            && (cells.is_none() || r.kernel == kernel)
    };
    // The study ran these very settings and the cell broke: say so, rather than quote a
    // neighbour that held.
    if let Some(r) = all.iter().filter(same_kind).find(|r| {
        cells.is_some() && distance(r) < 1e-9 && !r.status.is_empty() && r.status != "completed"
    }) {
        return Some(Expected {
            scene: "one cell through the asymmetric bifurcation (validation/pareto.md)",
            measured_at: format!(
                "dx = {:e} m, tau = {}, {}, {}, {} kernel",
                r.dx_m, r.tau, r.collision, r.precision, r.kernel
            ),
            exact: true,
            error: None,
            stopped: Some(r.status.to_string()),
            quantity: "cell speed",
            parent_flux_error: None,
            coarser_dx_difference: None,
        });
    }
    let best = all
        .iter()
        .filter(same_kind)
        .filter(|r| {
            if cells.is_some() {
                r.transit_err.is_some()
            } else {
                r.ratio_err.is_some()
            }
        })
        .min_by(|a, b| distance(a).total_cmp(&distance(b)))?;
    let exact = distance(best) < 1e-9;
    let mut at = format!(
        "dx = {:e} m, tau = {}, {}, {}",
        best.dx_m, best.tau, best.collision, best.precision
    );
    if cells.is_some() {
        at += &format!(", {} kernel", best.kernel);
    } else {
        at += &format!(", {} walls", best.boundary);
    }
    Some(if cells.is_some() {
        let error = best.transit_err?;
        let coarser = all.iter().find(|r| {
            r.part == "cell"
                && (r.dx_m / (2.0 * best.dx_m) - 1.0).abs() < 1e-9
                && r.tau == best.tau
                && r.collision == best.collision
                && r.precision == best.precision
                && r.kernel == best.kernel
        });
        let coarser_dx_difference = match (error == 0.0, coarser, best.transit) {
            (true, Some(c), Some(t)) => c.transit.map(|tc| (tc / t - 1.0).abs()),
            _ => None,
        };
        Expected {
            scene: "one cell through the asymmetric bifurcation (validation/pareto.md)",
            measured_at: at,
            exact,
            error: Some(error),
            stopped: None,
            quantity: "cell speed, relative difference from the study's reference run \
                       (dx 0.25 um, tau 1, TRT, f64, cosine kernel)",
            parent_flux_error: None,
            coarser_dx_difference,
        }
    } else {
        Expected {
            scene: if best.source.ends_with("pareto.md") {
                "empty asymmetric bifurcation (validation/pareto.md)"
            } else {
                "empty asymmetric bifurcation (validation/lbm_vs_fem.md)"
            },
            measured_at: at,
            exact,
            error: Some(best.ratio_err?),
            stopped: None,
            quantity: "flow ratio, relative error against the FEM Navier-Stokes solution",
            parent_flux_error: best.parent_err,
            coarser_dx_difference: None,
        }
    })
}

/// One line for `rbcflow info`.
pub fn describe(scene: &Scene) -> String {
    match expected(scene) {
        None => "accuracy    not measured for these settings (see validation/pareto.md)\n".into(),
        Some(Expected {
            stopped: Some(status),
            measured_at,
            scene,
            ..
        }) => format!(
            "accuracy    none: the study's run at exactly these settings ({measured_at}) \
             stopped early ({status}), measured on the {scene}\n"
        ),
        // Only the cell study's reference run has a dx sensitivity in place of an error.
        Some(Expected {
            coarser_dx_difference: Some(d),
            exact,
            measured_at,
            scene,
            ..
        }) => format!(
            "accuracy    about {d:.1e} in the cell speed: {} the study's reference run \
             ({measured_at}), measured on the {scene}; twice its dx moves the speed by {d:.1e}, \
             about its own error if the walls' first order holds\n",
            if exact {
                "these are the settings of"
            } else {
                "the nearest point is"
            }
        ),
        Some(e) => {
            let mut s = format!(
                "accuracy    {:.1e} in the {} ({}{}), measured on the {}",
                e.error.unwrap_or(f64::NAN),
                e.quantity,
                if e.exact {
                    "at exactly "
                } else {
                    "nearest point "
                },
                e.measured_at,
                e.scene
            );
            if let Some(p) = e.parent_flux_error {
                s += &format!("; parent flux {p:.1e}");
            }
            s + "\n"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The study's reference point is quoted with its dx sensitivity, not as a zero error.
    #[test]
    fn the_reference_point_quotes_its_dx_sensitivity() {
        let mut case = crate::case::Case::parse(
            &std::fs::read_to_string(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/cases/paper/sym_s0.7_h5.ron"
            ))
            .unwrap(),
            "sym_s0.7_h5",
        )
        .unwrap();
        // The study's reference run is at tau = 1 (the shipped case runs at 3).
        case.lattice.tau = 1.0;
        let scene = Scene::new(case.clone(), "sym_s0.7_h5").unwrap();
        let e = expected(&scene).expect("measured");
        assert!(e.exact && e.error == Some(0.0));
        let d = e.coarser_dx_difference.expect("a dx sensitivity");
        assert!(d > 1e-4 && d < 1e-1, "{d}");
        // `info` leads with that figure, not with the zero.
        let line = describe(&scene);
        assert!(
            line.starts_with(&format!("accuracy    about {d:.1e} in the cell speed: "))
                && line.contains("reference run"),
            "{line}"
        );
        // Settings near the reference but not at it are quoted as its neighbours.
        case.lattice.tau = 1.2;
        let near = Scene::new(case.clone(), "sym_s0.7_h5").unwrap();
        let line = describe(&near);
        assert!(
            line.starts_with("accuracy    about ")
                && line.contains("the nearest point is the study's reference run"),
            "{line}"
        );
        // Another point of the study has a difference of its own, and no such note.
        case.lattice.tau = 2.0;
        let e = expected(&Scene::new(case.clone(), "sym_s0.7_h5").unwrap()).expect("measured");
        assert!(e.exact && e.error.unwrap() > 0.0 && e.coarser_dx_difference.is_none());
        // At dx 0.5 um, tau 5 the study's cell broke: no error is quoted for it.
        case.lattice.dx_m = 0.5e-6;
        case.lattice.tau = 5.0;
        let scene = Scene::new(case, "sym_s0.7_h5").unwrap();
        let e = expected(&scene).expect("recorded");
        assert_eq!(e.stopped.as_deref(), Some("diverged"));
        assert!(e.error.is_none());
        assert!(
            describe(&scene).contains("stopped early"),
            "{}",
            describe(&scene)
        );
    }

    #[test]
    fn the_committed_study_parses() {
        let r = rows();
        assert!(r.iter().any(|r| r.part == "flow" && r.ratio_err.is_some()));
        assert!(r.iter().all(|r| r.dx_m > 0.0 && r.tau > 0.5));
        // The FEM table adds the finest lattice, which the speed/accuracy study lacks.
        assert!(
            r.iter()
                .any(|r| r.source.ends_with("lbm_vs_fem.md") && (r.dx_m - 1.25e-7).abs() < 1e-12)
        );
    }
}
