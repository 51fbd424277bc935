//! `rbcflow sweep`: many runs, each an independent `rbcflow run` process, and one table of
//! what they gave.
//!
//! A sweep is a list of *points*. Points come from case files given on the command line (one
//! point each) or from a sweep spec, a RON file that names a base case and the values to vary
//! (told from a case file by its top-level struct, `Sweep` rather than `Case`, after any RON
//! comments and `#![enable(..)]` attributes):
//!
//! ```ron
//! Sweep(
//!     base: "../empty_asymmetric.ron",          // relative to the spec file
//!     vary: (dx_m: [0.5e-6, 0.25e-6], collision: [Bgk, Trt]),
//!     ensemble: (members: 8, max_shift_m: 0.05e-6),   // optional: cell cases only
//! )
//! ```
//!
//! The points are the cartesian product of the `vary` lists (fields: `dx_m`, `tau`,
//! `collision`, `precision`, `kernel`, `until_s`, `boundary`, `k_b`), in that order, times the ensemble
//! members. Command-line overrides apply to every point first; the spec's values then win.
//! `kernel` and `k_b` set only the cells: a base case without cells is refused with either
//! (its points would all be the same), as it is with an ensemble.
//!
//! Layout of a sweep directory `DIR`:
//! - `DIR/cases/<point>.ron`: each point's self-contained case (overrides applied);
//! - `DIR/<point>/`: its run (summary.json, profiles.csv, vtk/, ...);
//! - `DIR/logs/<point>.log`: its standard error;
//! - `DIR/index.csv`, `DIR/sweep.json`: one row per point, its parameters and key results;
//! - `DIR/ensemble.csv`: per ensemble, the spread of the partition counts;
//! - `DIR/sweep.slurm`, `DIR/cases.txt`: a job array for a batch scheduler (`--emit`).
//!
//! [`run_points`] runs the points, each as its own `rbcflow run` process. A point whose
//! `summary.json` says `completed`, or `diverged` at one of the case's own checks (such a
//! divergence is a result of the case and the code), is skipped when the sweep runs again, so
//! an interrupted sweep resumes where it stopped, provided that run was of the point's case as
//! it is now and by a build from the same source (see [`earlier`]); otherwise the point runs
//! again. A point that fails is
//! recorded (status, exit code, reason) and does not stop the others; [`outcome`] sums up the
//! table.

use crate::case::{Case, InputError, Overrides, Scene};
use crate::ib::Kernel;
use crate::lattice::{CollisionKind, Precision};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The values a spec varies; an empty list keeps the base case's value.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Vary {
    pub dx_m: Vec<f64>,
    pub tau: Vec<f64>,
    pub collision: Vec<CollisionKind>,
    pub precision: Vec<Precision>,
    /// IB kernel (cells only).
    pub kernel: Vec<Kernel>,
    pub until_s: Vec<f64>,
    /// Membrane stiffness of every cell file (J/m; cells only).
    pub k_b: Vec<f64>,
    pub boundary: Vec<crate::case::WallRule>,
}

impl Vary {
    /// The non-empty axes that set only the cells (`kernel`, `k_b`): a base case without
    /// cells is refused with them, as its points would all be the same.
    pub fn cells_only_axes(&self) -> Vec<&'static str> {
        let Vary {
            dx_m: _,
            tau: _,
            collision: _,
            precision: _,
            kernel,
            until_s: _,
            k_b,
            boundary: _,
        } = self;
        [("kernel", kernel.is_empty()), ("k_b", k_b.is_empty())]
            .into_iter()
            .filter(|(_, empty)| !empty)
            .map(|(name, _)| name)
            .collect()
    }
}

/// Seeded perturbations of every point (cell cases only).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EnsembleSpec {
    pub members: usize,
    pub max_shift_m: f64,
}

/// A sweep spec file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(rename = "Sweep", deny_unknown_fields)]
pub struct SweepSpec {
    pub base: PathBuf,
    #[serde(default)]
    pub vary: Vary,
    #[serde(default)]
    pub ensemble: Option<EnsembleSpec>,
}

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
        self.out_dir(dir).join(crate::sim::SUMMARY_FILE)
    }
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "case".into())
}

/// The name of the top-level struct of a RON text (`Sweep` in `Sweep(base: ..)`), after
/// whitespace, `//` and (nested) `/* */` comments and `#![..]` attributes;
/// empty when it has none (`(base: ..)`) or the text ends first.
fn top_level_name(text: &str) -> &str {
    let mut s = text.strip_prefix('\u{feff}').unwrap_or(text);
    loop {
        s = s.trim_start();
        if let Some(rest) = s.strip_prefix("//") {
            s = rest.find('\n').map_or("", |i| &rest[i + 1..]);
        } else if s.starts_with("/*") {
            // RON block comments nest.
            let mut depth = 0usize;
            let mut i = 0;
            let b = s.as_bytes();
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            s = if depth == 0 { &s[i..] } else { "" };
        } else if s.starts_with("#![") || s.starts_with("#[") {
            // An attribute, `#![enable(implicit_some)]`: up to its closing bracket.
            let mut depth = 0usize;
            let end = s.char_indices().find_map(|(i, c)| match c {
                '[' => {
                    depth += 1;
                    None
                }
                ']' => {
                    depth -= 1;
                    (depth == 0).then_some(i + 1)
                }
                _ => None,
            });
            s = end.map_or("", |i| &s[i..]);
        } else {
            break;
        }
    }
    let end = s
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// Whether a RON text is a sweep spec: its top-level struct is `Sweep` (a case's is `Case`).
fn is_spec(text: &str) -> bool {
    top_level_name(text) == "Sweep"
}

fn spec_error(origin: &str, location: &str, message: String) -> InputError {
    InputError {
        origin: origin.into(),
        location: location.into(),
        message,
    }
}

/// Parse a sweep spec (see the module documentation).
pub fn parse_spec(text: &str, origin: &str) -> Result<SweepSpec, InputError> {
    let options =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    options
        .from_str(text.strip_prefix('\u{feff}').unwrap_or(text))
        .map_err(|e: ron::error::SpannedError| {
            spec_error(
                origin,
                &format!("line {}, column {}", e.span.start.line, e.span.start.col),
                e.code.to_string(),
            )
        })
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
                    f.k_b = crate::stiffness::Stiffness::PerDepth(*v);
                }
            }
        );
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
        crate::output::atomic_write(&p.case_file(dir), text.as_bytes())?;
    }
    Ok(())
}

/// What a sweep that runs again does with a point's earlier run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Earlier {
    /// Finished, from this point's case, by a build from the same source: reused. Finished
    /// means completed, or stopped as diverged at one of the case's own checks: such a
    /// divergence is a result of the case and the code (runs do not depend on the thread
    /// count), so running it again repeats it.
    Reusable,
    /// No run, or one that did not finish (interrupted, half-written, unreadable), or one
    /// that a check made only for a checkpoint or an interruption found diverged
    /// (`divergence.scheduled` false in its summary).
    NotFinished,
    /// Finished, but from another case: the spec, the base case or an override changed.
    OtherCase,
    /// Finished, but by a build from other source, or by one too old to record its case and
    /// source, or resumed from a checkpoint by another build than the one that started it.
    OtherBuild,
}

/// The statuses of a finished run: its point needs no rerun, and its row counts towards the
/// sweep's [`outcome`].
const FINISHED: [&str; 3] = ["completed", "diverged", "over_stretched"];

/// Whether a summary is of a finished run that a sweep may reuse: completed, or diverged at
/// one of the case's own checks (`divergence.scheduled`). A divergence found by the extra
/// check before a checkpoint or on an interruption (a Ctrl-C on a sweep reaches every
/// point's process) is found at a step that a run without them does not check, so it is run
/// again; so is one from a build too old to say.
fn finished(v: &serde_json::Value) -> bool {
    match v["status"].as_str() {
        Some("completed") => true,
        Some("diverged" | "over_stretched") => v["divergence"]["scheduled"] == true,
        _ => false,
    }
}

/// Classify a point's earlier run in `dir` by its summary.json. A finished run is reused only
/// when it ran this point's case ([`Case::digest`]) with a build from the same source
/// ([`crate::SOURCE_DIGEST`]), so resuming a sweep never mixes results of different cases or
/// code into one table.
pub fn earlier(p: &Point, dir: &Path) -> Earlier {
    let Some(v) = summary(p, dir).filter(finished) else {
        return Earlier::NotFinished;
    };
    if v.get("case_digest").is_none() {
        Earlier::OtherBuild
    } else if v["case_digest"] != p.case.digest().as_str() {
        Earlier::OtherCase
    } else if v["source_digest"] != crate::SOURCE_DIGEST {
        Earlier::OtherBuild
    } else {
        Earlier::Reusable
    }
}

/// How [`run_points`] runs a sweep.
pub struct RunPlan<'a> {
    /// The rbcflow executable that runs each point (`rbcflow run`).
    pub exe: &'a Path,
    /// Points run at once.
    pub jobs: usize,
    /// Threads per point.
    pub threads: usize,
    /// Run every point, reusable or not.
    pub force: bool,
}

/// What [`run_points`] did.
pub struct Ran {
    /// Each point's exit code, or `None` where its earlier run was reused.
    pub codes: Vec<Option<i32>>,
    /// How many points ran.
    pub ran: usize,
    /// Wall time of the whole (s).
    pub wall_s: f64,
}

/// Run the points of a sweep that need it ([`earlier`]; all of them with `force`), each as
/// its own `rbcflow run` process into `DIR/<point>/`, `jobs` at a time, its standard error in
/// `DIR/logs/<point>.log`. Says on standard error which points it reuses and why the others
/// run, and reports each point as it ends. An earlier run's files
/// ([`crate::output::clear_run_outputs`]) are deleted before its point runs again, so a rerun
/// that dies cannot leave the old result in the table, nor a rerun that writes less (it
/// diverges sooner, say) leave the old profiles or snapshots beside its own. A point
/// that fails does not stop the others; an I/O error of the sweep itself does (`Err`), with
/// the points already started left to finish.
pub fn run_points(points: &[Point], dir: &Path, plan: &RunPlan) -> Result<Ran, String> {
    let t0 = std::time::Instant::now();
    let mut codes: Vec<Option<i32>> = vec![None; points.len()];
    let earlier: Vec<Earlier> = points.iter().map(|p| earlier(p, dir)).collect();
    let todo: Vec<usize> = (0..points.len())
        .filter(|&i| plan.force || earlier[i] != Earlier::Reusable)
        .collect();
    if !plan.force {
        let count = |e| earlier.iter().filter(|&&x| x == e).count();
        let reused = points.len() - todo.len();
        if reused > 0 {
            eprintln!(
                "sweep       {reused} of {} points already finished in {} (completed or \
                 diverged, by this build); running the other {}",
                points.len(),
                dir.display(),
                todo.len()
            );
        }
        for (e, why) in [
            (
                Earlier::OtherCase,
                "finished, but from another case (the spec, its base case or an override \
                 changed since)",
            ),
            (
                Earlier::OtherBuild,
                "finished, but by a build from other source or by one too old to record its \
                 source (`rbcflow --version` names this one's; `--collect` gathers the old \
                 results as they are)",
            ),
        ] {
            let n = count(e);
            if n > 0 {
                eprintln!("sweep       rerunning {n} point(s) {why}");
            }
        }
    }
    let mut running: Vec<(usize, std::process::Child, std::time::Instant)> = Vec::new();
    let mut next = 0;
    let mut done = 0;
    while done < todo.len() {
        while running.len() < plan.jobs && next < todo.len() {
            let p = &points[todo[next]];
            let log = match std::fs::File::create(p.log_file(dir)) {
                Ok(f) => f,
                Err(e) => return Err(format!("cannot create {}: {e}", p.log_file(dir).display())),
            };
            // An earlier run's files go first: if this run dies before it writes its own
            // summary, the table must not show the old one as this point's result, and
            // profiles, snapshots or a checkpoint of the earlier run must not lie beside
            // the new one's.
            if let Err(e) = crate::output::clear_run_outputs(&p.out_dir(dir)) {
                return Err(format!(
                    "cannot remove the earlier run's files from {}: {e}",
                    p.out_dir(dir).display()
                ));
            }
            // --force: a half-written directory from an interrupted sweep is redone.
            let child = std::process::Command::new(plan.exe)
                .arg("run")
                .arg(p.case_file(dir))
                .arg("--out")
                .arg(p.out_dir(dir))
                .args(["--quiet", "--force", "--threads", &plan.threads.to_string()])
                .stdout(std::process::Stdio::null())
                .stderr(log)
                .spawn();
            match child {
                Ok(ch) => running.push((todo[next], ch, std::time::Instant::now())),
                Err(e) => return Err(format!("cannot start {}: {e}", plan.exe.display())),
            }
            next += 1;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
        let mut k = 0;
        while k < running.len() {
            match running[k].1.try_wait() {
                Ok(Some(status)) => {
                    let (i, _, started) = running.swap_remove(k);
                    codes[i] = Some(status.code().unwrap_or(-1));
                    done += 1;
                    eprintln!(
                        "[{done}/{}] {:<32} exit {:>3}  {:.1} s",
                        todo.len(),
                        points[i].name,
                        codes[i].unwrap(),
                        started.elapsed().as_secs_f64()
                    );
                }
                Ok(None) => k += 1,
                Err(e) => return Err(format!("waiting for a point: {e}")),
            }
        }
    }
    Ok(Ran {
        codes,
        ran: todo.len(),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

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

/// A point's summary.json, if there is a readable one.
fn summary(p: &Point, dir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(p.summary_file(dir)).ok()?;
    serde_json::from_str(&text).ok()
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
          cfl_thickness_m,area_drift_max_rel,state_digest,source_digest\n";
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
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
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

/// [`crate::output::atomic_write`], its error naming the file.
fn write_named(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    crate::output::atomic_write(path, bytes).map_err(|e| named(path, e))
}

/// `DIR/ensemble.csv`: per ensemble (points that differ only in `member`), the members, how
/// many completed, the mean and standard deviation over the completed members of the upper,
/// lower and pending counts, and how many members were left out of those because they did not
/// complete (`left_out`). With no completed member the statistics are empty fields, never NaN.
/// Returns the same as a text table; `None` when no point is an ensemble member. An error
/// names the file.
pub fn write_ensemble(rows: &[SweepRow], dir: &Path) -> std::io::Result<Option<String>> {
    let mut groups: std::collections::BTreeMap<String, Vec<&SweepRow>> = Default::default();
    for r in rows {
        if !r.params.iter().any(|(k, _)| k == "member") {
            continue;
        }
        let base = match r.case.rfind("_e") {
            Some(i) => r.case[..i].to_string(),
            None => r.case.clone(),
        };
        groups.entry(base).or_default().push(r);
    }
    if groups.is_empty() {
        return Ok(None);
    }
    // Mean and sample standard deviation; none of an empty list.
    let stats = |v: &[f64]| -> Option<(f64, f64)> {
        if v.is_empty() {
            return None;
        }
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = if v.len() > 1 {
            v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64
        } else {
            0.0
        };
        Some((m, var.sqrt()))
    };
    let mut csv = String::from(
        "case,members,completed,upper_mean,upper_sd,lower_mean,lower_sd,pending_mean,left_out\n",
    );
    let mut table = format!(
        "{:<28} {:>7} {:>9} {:>13} {:>13} {:>8}\n",
        "ensemble", "members", "completed", "upper", "lower", "pending"
    );
    for (base, rs) in &groups {
        let done: Vec<&&SweepRow> = rs.iter().filter(|r| r.status == "completed").collect();
        let left_out = rs.len() - done.len();
        let vals = |f: fn(&SweepRow) -> Option<u64>| -> Vec<f64> {
            done.iter().filter_map(|r| f(r).map(|x| x as f64)).collect()
        };
        let (up, lo, pe) = (
            stats(&vals(|r| r.upper)),
            stats(&vals(|r| r.lower)),
            stats(&vals(|r| r.pending)),
        );
        let field = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
        csv += &format!(
            "{base},{},{},{},{},{},{},{},{left_out}\n",
            rs.len(),
            done.len(),
            field(up.map(|s| s.0)),
            field(up.map(|s| s.1)),
            field(lo.map(|s| s.0)),
            field(lo.map(|s| s.1)),
            field(pe.map(|s| s.0)),
        );
        table += &format!("{:<28} {:>7} {:>9} ", base, rs.len(), done.len());
        table += &match (up, lo, pe) {
            (Some((um, us)), Some((lm, ls)), Some((pm, _))) => {
                format!("{um:>6.2} +- {us:<4.2} {lm:>6.2} +- {ls:<4.2} {pm:>8.2}")
            }
            _ if done.is_empty() => format!("{:<38}", "no completed member"),
            _ => format!("{:<38}", "no counts in the completed members"),
        };
        if left_out > 0 {
            table += &format!("  ({left_out} left out: did not complete)");
        }
        table += "\n";
    }
    write_named(&dir.join("ensemble.csv"), csv.as_bytes())?;
    Ok(Some(table))
}

/// Quote a word for a POSIX shell.
fn sh_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=+:@".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// A SLURM job-array script (`sbatch --array`): task k runs line k of `DIR/cases.txt` with
/// `rbcflow run`, exactly as the sweep would. Run one task by hand with
/// `SLURM_ARRAY_TASK_ID=1 bash DIR/sweep.slurm`; gather with `rbcflow sweep ... --collect DIR`.
pub fn slurm_script(exe: &Path, points: &[Point], dir: &Path, threads: usize) -> (String, String) {
    let mut list = String::new();
    for p in points {
        list += &format!("{}\t{}\n", p.case_file(dir).display(), p.name);
    }
    let script = format!(
        "#!/bin/bash\n\
         # Written by `rbcflow sweep --emit`: one array task per line of cases.txt.\n\
         # Submit with: sbatch {dir}/sweep.slurm   (or run one task: SLURM_ARRAY_TASK_ID=1 bash {dir}/sweep.slurm)\n\
         # Gather with: rbcflow sweep <the same inputs> --collect {dir}\n\
         #SBATCH --job-name=rbcflow-sweep\n\
         #SBATCH --array=1-{n}\n\
         #SBATCH --cpus-per-task={threads}\n\
         #SBATCH --output={dir}/logs/%a.log\n\
         set -euo pipefail\n\
         mkdir -p {dir}/logs\n\
         line=$(sed -n \"${{SLURM_ARRAY_TASK_ID}}p\" {list})\n\
         case_file=$(printf '%s' \"$line\" | cut -f1)\n\
         name=$(printf '%s' \"$line\" | cut -f2)\n\
         exec {exe} run \"$case_file\" --out {dir}/\"$name\" --quiet --force --threads {threads}\n",
        dir = sh_quote(&dir.display().to_string()),
        n = points.len(),
        list = sh_quote(&dir.join("cases.txt").display().to_string()),
        exe = sh_quote(&exe.display().to_string()),
    );
    (script, list)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_are_told_from_cases_and_quoting_is_safe() {
        assert!(is_spec("// a sweep\n\nSweep(base: \"x.ron\")"));
        // A byte-order mark first, as some editors write.
        assert!(is_spec("\u{feff}Sweep(base: \"x.ron\")"));
        assert!(parse_spec("\u{feff}Sweep(base: \"b.ron\")", "t").is_ok());
        assert!(!is_spec("Case(name: \"x\")"));
        assert_eq!(sh_quote("a b'c"), r"'a b'\''c'");
        assert_eq!(sh_quote("--dx"), "--dx");
        let s = parse_spec(
            "Sweep(base: \"b.ron\", vary: (dx_m: [1e-6, 5e-7], collision: [Bgk, Trt]))",
            "t",
        )
        .unwrap();
        assert_eq!(s.vary.dx_m.len(), 2);
        assert!(parse_spec("Sweep(base: \"b.ron\", vary: (dxm: [1e-6]))", "t").is_err());
    }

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
            crate::stiffness::Stiffness::PerDepth(3e-11)
        );
    }

    /// Only a divergence that one of the case's own checks found is reused: not one found on
    /// an interruption or before a checkpoint, nor one whose summary predates the flag.
    #[test]
    fn only_scheduled_divergences_are_finished() {
        let v = |t: &str| serde_json::from_str::<serde_json::Value>(t).unwrap();
        assert!(finished(&v(r#"{"status": "completed"}"#)));
        assert!(finished(&v(
            r#"{"status": "diverged", "divergence": {"step": 9, "scheduled": true}}"#
        )));
        assert!(!finished(&v(
            r#"{"status": "diverged", "divergence": {"step": 9, "scheduled": false}}"#
        )));
        assert!(!finished(&v(
            r#"{"status": "diverged", "divergence": {"step": 9}}"#
        )));
        assert!(!finished(&v(r#"{"status": "interrupted"}"#)));
        assert!(!finished(&v(r#"{}"#)));
    }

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
            case: Case::parse(include_str!("../cases/poiseuille.ron"), "t").unwrap(),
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
            case: Case::parse(include_str!("../cases/poiseuille.ron"), "t").unwrap(),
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

    /// An ensemble with no completed member gets empty fields in ensemble.csv, not NaN, and
    /// "no completed member" in the table; both say how many members were left out.
    #[test]
    fn an_ensemble_without_a_completed_member_has_no_nan() {
        let dir = std::env::temp_dir().join(format!("rbcflow_ens_nan_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let member = |base: &str, k: u32, status: &str, counts: Option<(u64, u64, u64)>| SweepRow {
            case: format!("{base}_e{k}"),
            params: vec![("member".into(), k.to_string())],
            status: status.into(),
            upper: counts.map(|c| c.0),
            lower: counts.map(|c| c.1),
            pending: counts.map(|c| c.2),
            ..Default::default()
        };
        let rows = [
            member("none", 1, "missing", None),
            member("none", 2, "diverged", Some((0, 0, 1))),
            member("some", 1, "completed", Some((1, 0, 0))),
            member("some", 2, "completed", Some((0, 1, 0))),
            member("some", 3, "interrupted", None),
        ];
        let table = write_ensemble(&rows, &dir).unwrap().unwrap();
        let csv = std::fs::read_to_string(dir.join("ensemble.csv")).unwrap();
        assert!(!csv.to_lowercase().contains("nan"), "{csv}");
        assert!(!table.to_lowercase().contains("nan"), "{table}");
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].ends_with(",pending_mean,left_out"), "{csv}");
        assert_eq!(lines[1], "none,2,0,,,,,,2", "{csv}");
        assert!(lines[2].starts_with("some,3,2,0.5,"), "{csv}");
        assert!(lines[2].ends_with(",0,1"), "{csv}");
        let none = table.lines().find(|l| l.starts_with("none")).unwrap();
        assert!(none.contains("no completed member"), "{table}");
        assert!(none.contains("2 left out: did not complete"), "{table}");
        let some = table.lines().find(|l| l.starts_with("some")).unwrap();
        assert!(some.contains("0.50 +-"), "{table}");
        assert!(some.contains("1 left out: did not complete"), "{table}");
        std::fs::remove_dir_all(&dir).unwrap();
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

    /// A spec is told by its top-level struct's name, whatever RON comments and attributes
    /// come before it.
    #[test]
    fn specs_after_comments_and_attributes_are_specs() {
        let spec = "Sweep(base: \"b.ron\", vary: (dx_m: [1e-6]))";
        for head in [
            "",
            "// a sweep\n\n",
            "#![enable(implicit_some)]\n",
            "#![enable(implicit_some, unwrap_newtypes)]\n// and a note\n",
            "/* a block\n   comment */\n",
            "/* nested /* block */ comment */ ",
            "// one\n// two\n/* three */\n#![enable(implicit_some)]\n\n",
            "  \t\r\n",
        ] {
            let text = format!("{head}{spec}");
            assert!(is_spec(&text), "{text:?}");
            assert_eq!(
                parse_spec(&text, "t").map(|s| s.vary.dx_m).ok(),
                Some(vec![1e-6]),
                "{text:?}"
            );
            let case = format!("{head}Case(name: \"x\")");
            assert!(!is_spec(&case), "{case:?}");
        }
        for not in [
            "",
            "// Sweep(",
            "/* Sweep( */ Case(",
            "/* unclosed Sweep(",
            "#![enable(implicit_some)",
            "Sweeping(base: \"b.ron\")",
            "(base: \"b.ron\")",
            "// no newline Sweep",
        ] {
            assert!(!is_spec(not), "{not:?}");
        }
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
