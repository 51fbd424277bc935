//! The points of a sweep: expanding case files and specs into named points (the cartesian
//! product of the `vary` axes, times the ensemble members), each validated, and where each
//! point's files lie in the sweep directory.

use super::spec::{EnsembleSpec, Vary, is_spec, parse_spec, spec_error};
use crate::case::{Case, InputError, Overrides, Scene};
use std::path::{Path, PathBuf};

/// One run of a sweep.
#[derive(Clone, Debug)]
pub struct Point {
    /// Directory and file name: `<base stem>[_<param><value>...][_e<k>]`.
    pub name: String,
    /// The effective case.
    pub case: Case,
    /// The parameters that make this point, in order, as (name, value).
    pub params: Vec<(String, String)>,
}

impl Point {
    pub fn case_file(&self, dir: &Path) -> PathBuf {
        dir.join("cases").join(format!("{}.ron", self.name))
    }
    pub fn out_dir(&self, dir: &Path) -> PathBuf {
        dir.join(&self.name)
    }
    pub fn log_file(&self, dir: &Path) -> PathBuf {
        dir.join("logs").join(format!("{}.log", self.name))
    }
    /// The summary the point's run writes (a rerun deletes it, and the run's other files,
    /// first).
    pub fn summary_file(&self, dir: &Path) -> PathBuf {
        self.out_dir(dir).join(crate::io::summary::SUMMARY_FILE)
    }
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "case".into())
}

fn short(v: f64) -> String {
    format!("{v:e}")
}

/// Expand the inputs (case files and/or specs) into points, apply `over` and `ensemble`
/// (command line), and validate every point. Nothing is written.
pub fn points(
    inputs: &[PathBuf],
    over: &Overrides,
    ensemble: Option<EnsembleSpec>,
) -> Result<Vec<Point>, InputError> {
    let mut out = Vec::new();
    for input in inputs {
        let origin = input.display().to_string();
        if input.is_dir() {
            return Err(spec_error(&origin, "path", "is a directory".into()));
        }
        let text = std::fs::read_to_string(input)
            .map_err(|e| spec_error(&origin, "path", e.to_string()))?;
        let (base_path, base, vary, ens) = if is_spec(&text) {
            let spec = parse_spec(&text, &origin)?;
            let base_path = input.parent().unwrap_or(Path::new(".")).join(&spec.base);
            let base = Case::load(&base_path)?;
            (base_path, base, spec.vary, spec.ensemble.or(ensemble))
        } else {
            (
                input.clone(),
                Case::parse(&text, &origin)?,
                Vary::default(),
                ensemble,
            )
        };
        let mut base = base;
        over.check(&base)?;
        over.apply(&mut base);
        // An axis that sets only the cells would give a cell-free case identical points.
        if base.cells.is_none()
            && let Some(axis) = vary.cells_only_axes().first()
        {
            return Err(spec_error(
                &origin,
                &format!("vary.{axis}"),
                format!(
                    "varies the cells, and the base case {} has none",
                    base_path.display()
                ),
            ));
        }
        // The cartesian product, one axis at a time.
        let mut combos: Vec<(Case, Vec<(String, String)>)> = vec![(base, vec![])];
        macro_rules! axis {
            ($list:expr, $name:expr, $tag:expr, |$c:ident, $v:ident| $set:expr) => {
                if !$list.is_empty() {
                    let mut next = Vec::new();
                    for (case, params) in &combos {
                        for $v in &$list {
                            let mut $c = case.clone();
                            $set;
                            let mut p = params.clone();
                            p.push(($name.to_string(), $tag));
                            next.push(($c, p));
                        }
                    }
                    combos = next;
                }
            };
        }
        axis!(vary.dx_m, "dx_m", short(*v), |c, v| c.lattice.dx_m = *v);
        axis!(vary.tau, "tau", short(*v), |c, v| c.lattice.tau = *v);
        axis!(vary.collision, "collision", v.name().to_string(), |c, v| {
            c.lattice.collision = *v
        });
        axis!(vary.precision, "precision", v.name().to_string(), |c, v| {
            c.lattice.precision = *v
        });
        axis!(
            vary.kernel,
            "kernel",
            v.name().to_string(),
            |c, v| if let Some(cells) = c.cells.as_mut() {
                cells.kernel = *v
            }
        );
        axis!(vary.until_s, "until_s", short(*v), |c, v| c.stop =
            crate::case::StopSpec::Time { end_s: *v });
        axis!(vary.boundary, "boundary", v.name().to_string(), |c, v| {
            c.lattice.boundary = *v
        });
        axis!(
            vary.k_b,
            "k_b",
            short(*v),
            |c, v| if let Some(cells) = c.cells.as_mut() {
                for f in &mut cells.files {
                    f.k_b = crate::cells::stiffness::Stiffness::PerDepth(*v);
                }
            }
        );
        for (k, (path, values)) in vary.paths.iter().enumerate() {
            let at = format!("vary.paths[{k}]");
            let blame = |m: String| spec_error(&origin, &at, m);
            let integer = super::path::check(&combos[0].0, path).map_err(blame)?;
            if values.is_empty() {
                return Err(blame(format!("`{path}` has no values")));
            }
            if vary.paths[..k].iter().any(|(p, _)| p == path) {
                return Err(blame(format!("`{path}` is varied twice")));
            }
            let mut next = Vec::new();
            for (case, params) in &combos {
                for &v in values {
                    let c = super::path::set(case, path, v).map_err(blame)?;
                    let mut p = params.clone();
                    let tag = if integer { format!("{v}") } else { short(v) };
                    p.push((path.clone(), tag));
                    next.push((c, p));
                }
            }
            combos = next;
        }
        let base_stem = stem(input);
        for (case, params) in combos {
            let mut name = base_stem.clone();
            for (k, v) in &params {
                let tag = match k.as_str() {
                    "dx_m" => "dx",
                    "until_s" => "until",
                    "collision" | "precision" | "kernel" | "boundary" => "",
                    other => other,
                };
                let tag = if vary.paths.iter().any(|(p, _)| p == k) {
                    super::path::file_tag(k)
                } else {
                    tag.to_string()
                };
                name += &format!("_{tag}{v}");
            }
            let members = match ens {
                None => vec![None],
                Some(e) => {
                    if e.members == 0 {
                        return Err(spec_error(
                            &origin,
                            "ensemble.members",
                            "must be >= 1".into(),
                        ));
                    }
                    if !(e.max_shift_m.is_finite() && e.max_shift_m > 0.0) {
                        return Err(spec_error(
                            &origin,
                            "ensemble.max_shift_m",
                            format!("must be a positive length in metres, got {}", e.max_shift_m),
                        ));
                    }
                    if case.cells.is_none() {
                        return Err(spec_error(
                            &base_path.display().to_string(),
                            "cells",
                            "an ensemble perturbs the cells, and this case has none".into(),
                        ));
                    }
                    (1..=e.members).map(|k| Some((k, e.max_shift_m))).collect()
                }
            };
            for m in members {
                let mut c = case.clone();
                let mut p = params.clone();
                let mut n = name.clone();
                if let Some((k, shift)) = m {
                    let cells = c.cells.as_mut().expect("checked above");
                    cells.perturb.seed = k as u64;
                    cells.perturb.max_shift_m = shift;
                    n += &format!("_e{k}");
                    p.push(("member".into(), k.to_string()));
                }
                c.name = n.clone();
                Scene::new(c.clone(), &format!("{origin} (point {n})"))
                    .map_err(|e| over.blame(e, &c))?;
                out.push(Point {
                    name: n,
                    case: c,
                    params: p,
                });
            }
        }
    }
    for (i, a) in out.iter().enumerate() {
        if out[i + 1..].iter().any(|b| b.name == a.name) {
            return Err(spec_error(
                "command line",
                "cases",
                format!(
                    "two points would both be called {} (same file name)",
                    a.name
                ),
            ));
        }
    }
    Ok(out)
}

/// Write every point's case file into `DIR/cases/`.
pub fn write_cases(points: &[Point], dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir.join("cases"))?;
    for p in points {
        let text = ron::ser::to_string_pretty(&p.case, ron::ser::PrettyConfig::default())
            .map_err(std::io::Error::other)?;
        crate::io::atomic_write(&p.case_file(dir), text.as_bytes())?;
    }
    Ok(())
}

/// A point's summary.json, if there is a readable one.
pub(super) fn summary(p: &Point, dir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(p.summary_file(dir)).ok()?;
    serde_json::from_str(&text).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cells::ib::Kernel;

    #[test]
    fn every_vary_field_makes_an_axis() {
        let dir = std::env::temp_dir().join(format!("rbcflow_vary_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let spec = dir.join("s.ron");
        let base = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/single_cell_channel.ron");
        std::fs::write(
            &spec,
            format!(
                "Sweep(base: {base:?}, vary: (dx_m: [5e-7], tau: [1.0], collision: [Trt], \
                 precision: [F64], kernel: [Peskin4], until_s: [1e-5], boundary: [Bouzidi], \
                 k_b: [3e-11]))"
            ),
        )
        .unwrap();
        let p = points(&[spec], &Overrides::default(), None).unwrap();
        let names: Vec<&str> = p[0].params.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(
            names,
            [
                "dx_m",
                "tau",
                "collision",
                "precision",
                "kernel",
                "until_s",
                "boundary",
                "k_b"
            ]
        );
        let c = &p[0].case;
        assert_eq!(c.lattice.boundary, crate::case::WallRule::Bouzidi);
        assert_eq!(c.cells.as_ref().unwrap().kernel, Kernel::Peskin4);
        assert_eq!(
            c.cells.as_ref().unwrap().files[0].k_b,
            crate::cells::stiffness::Stiffness::PerDepth(3e-11)
        );
    }

    /// A cells-only axis over a base case without cells is refused, naming the axis; over a
    /// cell case it makes points that differ.
    #[test]
    fn cells_only_axes_are_refused_on_a_case_without_cells() {
        let dir = std::env::temp_dir().join(format!("rbcflow_cellaxes_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let root = env!("CARGO_MANIFEST_DIR");
        let spec = |base: &str, vary: &str| {
            let p = dir.join("s.ron");
            std::fs::write(
                &p,
                format!("Sweep(base: \"{root}/cases/{base}\", vary: ({vary}))"),
            )
            .unwrap();
            points(&[p], &Overrides::default(), None)
        };
        for (vary, axis) in [
            ("kernel: [Cosine, Peskin4]", "vary.kernel"),
            ("k_b: [3e-13, 3e-11]", "vary.k_b"),
            (
                "dx_m: [1e-6], kernel: [Cosine, Peskin4], k_b: [3e-13, 3e-11]",
                "vary.kernel",
            ),
        ] {
            let e = spec("poiseuille.ron", vary).unwrap_err();
            assert_eq!(e.location, axis, "{e}");
            assert!(e.message.contains("has none"), "{e}");
            assert!(e.message.contains("poiseuille.ron"), "{e}");
        }
        assert_eq!(
            spec("poiseuille.ron", "dx_m: [1e-6, 5e-7]").unwrap().len(),
            2
        );
        let p = spec(
            "single_cell_channel.ron",
            "kernel: [Cosine, Peskin4], k_b: [3e-13, 3e-11]",
        )
        .unwrap();
        assert_eq!(p.len(), 4);
        let digests: std::collections::BTreeSet<String> = p
            .iter()
            .map(|p| {
                let mut c = p.case.clone();
                c.name.clear();
                c.digest()
            })
            .collect();
        assert_eq!(
            digests.len(),
            4,
            "the points differ in more than their names"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A spec file that opens with an attribute or a block comment expands into its points
    /// (it was read as a case: "Expected struct `Case` but found `Sweep`").
    #[test]
    fn a_spec_with_an_attribute_or_block_comment_expands() {
        let dir = std::env::temp_dir().join(format!("rbcflow_spechead_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let base = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/poiseuille.ron");
        for (k, head) in [
            "#![enable(implicit_some)]\n",
            "/* two\n   resolutions */\n",
            "// two\n// resolutions\n",
        ]
        .iter()
        .enumerate()
        {
            let spec = dir.join(format!("s{k}.ron"));
            std::fs::write(
                &spec,
                format!("{head}Sweep(base: {base:?}, vary: (dx_m: [1e-6, 5e-7]))\n"),
            )
            .unwrap();
            let p = points(&[spec], &Overrides::default(), None).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(p.len(), 2, "{head:?}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
