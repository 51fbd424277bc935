//! `rbcflow sweep`: many cases, each an independent `rbcflow run` process, and one table of
//! what they gave.
//!
//! Layout of a sweep directory `DIR`:
//! - `DIR/<case stem>/`: the run's own output (summary.json, profiles.csv, vtk/, ...);
//! - `DIR/logs/<case stem>.log`: the run's standard error;
//! - `DIR/sweep.csv` and `DIR/sweep.json`: one row per case, written by [`collect`];
//! - `DIR/sweep.slurm` and `DIR/cases.txt`: a SLURM job array for the same runs (`--emit slurm`).
//!
//! Running cases as separate processes keeps them independent (a blow-up in one cannot take
//! the others down) and lets the same directory be filled by a cluster instead.

use serde::Serialize;
use std::path::{Path, PathBuf};

/// One case of a sweep.
#[derive(Clone, Debug)]
pub struct SweepCase {
    pub case: PathBuf,
    /// Output sub-directory name: the case file's stem.
    pub stem: String,
}

impl SweepCase {
    pub fn new(case: &Path) -> SweepCase {
        let stem = case
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "case".into());
        SweepCase {
            case: case.to_path_buf(),
            stem,
        }
    }
    pub fn out_dir(&self, dir: &Path) -> PathBuf {
        dir.join(&self.stem)
    }
    pub fn log_file(&self, dir: &Path) -> PathBuf {
        dir.join("logs").join(format!("{}.log", self.stem))
    }
}

/// Two cases with the same stem would write into the same directory.
pub fn duplicate_stem(cases: &[SweepCase]) -> Option<(&Path, &Path)> {
    for (i, a) in cases.iter().enumerate() {
        if let Some(b) = cases[i + 1..].iter().find(|b| b.stem == a.stem) {
            return Some((&a.case, &b.case));
        }
    }
    None
}

/// One row of `sweep.csv`.
#[derive(Clone, Debug, Serialize, Default)]
pub struct SweepRow {
    pub case: String,
    /// `completed`, `diverged`, `interrupted`, or `missing` when there is no summary.json.
    pub status: String,
    pub reason: String,
    /// The process exit code, when this sweep ran the case.
    pub exit_code: Option<i32>,
    pub time_s: Option<f64>,
    pub steps: Option<u64>,
    pub wall_s: Option<f64>,
    pub fluid_mlups: Option<f64>,
    pub cells: Option<u64>,
    pub upper: Option<u64>,
    pub lower: Option<u64>,
    pub pending: Option<u64>,
    pub flow_ratio: Option<f64>,
    pub separation_efficiency: Option<f64>,
    pub mean_transit_velocity_m_s: Option<f64>,
    pub cfl_thickness_m: Option<f64>,
    pub area_drift_max_rel: Option<f64>,
}

fn num(v: &serde_json::Value, path: &[&str]) -> Option<f64> {
    let mut v = v;
    for p in path {
        v = v.get(p)?;
    }
    v.as_f64()
}

fn int(v: &serde_json::Value, path: &[&str]) -> Option<u64> {
    let mut v = v;
    for p in path {
        v = v.get(p)?;
    }
    v.as_u64()
}

/// Read one case's summary.json into a row (status `missing` if it is absent or unreadable).
pub fn read_row(case: &SweepCase, dir: &Path, exit_code: Option<i32>) -> SweepRow {
    let path = case.out_dir(dir).join("summary.json");
    let parsed = std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let Some(v) = parsed else {
        return SweepRow {
            case: case.stem.clone(),
            status: "missing".into(),
            reason: format!("no readable {}", path.display()),
            exit_code,
            ..Default::default()
        };
    };
    let s = |k: &str| v.get(k).and_then(|x| x.as_str()).unwrap_or("").to_string();
    SweepRow {
        case: case.stem.clone(),
        status: s("status"),
        reason: s("reason"),
        exit_code,
        time_s: num(&v, &["time_s"]),
        steps: int(&v, &["steps"]),
        wall_s: num(&v, &["wall_s"]),
        fluid_mlups: num(&v, &["fluid_mlups"]),
        cells: int(&v, &["cells", "count"]),
        upper: int(&v, &["cells", "upper"]),
        lower: int(&v, &["cells", "lower"]),
        pending: int(&v, &["cells", "pending"]),
        flow_ratio: num(&v, &["flow_ratio"]),
        separation_efficiency: num(&v, &["separation_efficiency"]),
        mean_transit_velocity_m_s: num(&v, &["cells", "mean_transit_velocity_m_s"]),
        cfl_thickness_m: num(&v, &["cells", "cfl_thickness_m"]),
        area_drift_max_rel: num(&v, &["cells", "area_drift_max_rel"]),
    }
}

fn opt<T: std::fmt::Display>(v: &Option<T>) -> String {
    v.as_ref().map(|x| x.to_string()).unwrap_or_default()
}

/// `sweep.csv`: a header and one row per case, SI units.
pub fn to_csv(rows: &[SweepRow]) -> String {
    let mut t = String::from(
        "case,status,reason,exit_code,time_s,steps,wall_s,fluid_mlups,cells,upper,lower,pending,\
         flow_ratio,separation_efficiency,mean_transit_velocity_m_s,cfl_thickness_m,\
         area_drift_max_rel\n",
    );
    for r in rows {
        let reason = r.reason.replace(['"', ','], ";");
        t += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.case,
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
            opt(&r.flow_ratio),
            opt(&r.separation_efficiency),
            opt(&r.mean_transit_velocity_m_s),
            opt(&r.cfl_thickness_m),
            opt(&r.area_drift_max_rel),
        );
    }
    t
}

/// Write `sweep.csv` and `sweep.json` for `cases` from what is in `dir` now.
pub fn collect(
    cases: &[SweepCase],
    dir: &Path,
    exit_codes: &[Option<i32>],
) -> std::io::Result<Vec<SweepRow>> {
    let rows: Vec<SweepRow> = cases
        .iter()
        .zip(exit_codes)
        .map(|(c, e)| read_row(c, dir, *e))
        .collect();
    crate::output::atomic_write(&dir.join("sweep.csv"), to_csv(&rows).as_bytes())?;
    let json = serde_json::to_string_pretty(&rows).expect("rows serialise");
    crate::output::atomic_write(&dir.join("sweep.json"), json.as_bytes())?;
    Ok(rows)
}

/// Write the members of an ensemble: for each case, `n` copies whose cells start shifted by
/// the seeded perturbation (`cells.perturb`, seeds 1..=n, at most `max_shift_m` in x and y),
/// as `DIR/cases/<stem>_e<k>.ron`. Every member is validated (with `over`) before any file is
/// written, so a case without cells or a shift that puts a cell into a wall is refused first.
pub fn ensemble_members(
    cases: &[PathBuf],
    n: usize,
    max_shift_m: f64,
    dir: &Path,
    over: &crate::case::Overrides,
) -> Result<Vec<PathBuf>, crate::case::InputError> {
    use crate::case::{Case, InputError, Scene};
    let arg_err = |m: String| InputError {
        origin: "command line".into(),
        location: "--ensemble".into(),
        message: m,
    };
    if n == 0 {
        return Err(arg_err("must be at least 1".into()));
    }
    if !(max_shift_m.is_finite() && max_shift_m > 0.0) {
        return Err(InputError {
            origin: "command line".into(),
            location: "--perturb".into(),
            message: format!("must be a positive length in metres, got {max_shift_m}"),
        });
    }
    let mut members = Vec::new();
    for path in cases {
        let base = Case::load(path)?;
        let stem = SweepCase::new(path).stem;
        if base.cells.is_none() {
            return Err(InputError {
                origin: path.display().to_string(),
                location: "cells".into(),
                message: "an ensemble perturbs the cells, and this case has none".into(),
            });
        }
        for k in 1..=n {
            let mut c = base.clone();
            let cells = c.cells.as_mut().expect("checked above");
            cells.perturb.seed = k as u64;
            cells.perturb.max_shift_m = max_shift_m;
            c.name = format!("{}_e{k}", base.name);
            let name = format!("{stem}_e{k}.ron");
            let mut checked = c.clone();
            over.apply(&mut checked);
            Scene::new(
                checked,
                &format!("{} (ensemble member {k})", path.display()),
            )?;
            members.push((dir.join("cases").join(name), c));
        }
    }
    std::fs::create_dir_all(dir.join("cases")).map_err(|e| arg_err(e.to_string()))?;
    let mut files = Vec::new();
    for (file, c) in members {
        let text = ron::ser::to_string_pretty(&c, ron::ser::PrettyConfig::default())
            .expect("a case serialises");
        crate::output::atomic_write(&file, text.as_bytes()).map_err(|e| arg_err(e.to_string()))?;
        files.push(file);
    }
    Ok(files)
}

/// `DIR/ensemble.csv`: per base case (member names `<base>_e<k>`), the members, how many
/// completed, and the mean and standard deviation of the upper, lower and pending counts.
/// Returns the same as a text table.
pub fn write_ensemble(rows: &[SweepRow], dir: &Path) -> std::io::Result<String> {
    let mut groups: std::collections::BTreeMap<String, Vec<&SweepRow>> = Default::default();
    for r in rows {
        let base = match r.case.rfind("_e") {
            Some(i) if r.case[i + 2..].chars().all(|c| c.is_ascii_digit()) => &r.case[..i],
            _ => &r.case,
        };
        groups.entry(base.to_string()).or_default().push(r);
    }
    let stats = |v: &[f64]| -> (f64, f64) {
        if v.is_empty() {
            return (f64::NAN, f64::NAN);
        }
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = if v.len() > 1 {
            v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64
        } else {
            0.0
        };
        (m, var.sqrt())
    };
    let mut csv = String::from(
        "case,members,completed,upper_mean,upper_sd,lower_mean,lower_sd,pending_mean\n",
    );
    let mut table = format!(
        "{:<24} {:>7} {:>9} {:>13} {:>13} {:>8}\n",
        "ensemble", "members", "completed", "upper", "lower", "pending"
    );
    for (base, rs) in &groups {
        let done: Vec<&&SweepRow> = rs.iter().filter(|r| r.status == "completed").collect();
        let get = |f: fn(&SweepRow) -> Option<u64>| -> Vec<f64> {
            done.iter().filter_map(|r| f(r).map(|x| x as f64)).collect()
        };
        let (um, us) = stats(&get(|r| r.upper));
        let (lm, ls) = stats(&get(|r| r.lower));
        let (pm, _) = stats(&get(|r| r.pending));
        csv += &format!(
            "{base},{},{},{um},{us},{lm},{ls},{pm}\n",
            rs.len(),
            done.len()
        );
        table += &format!(
            "{:<24} {:>7} {:>9} {:>6.2} +- {:<4.2} {:>6.2} +- {:<4.2} {:>8.2}\n",
            base,
            rs.len(),
            done.len(),
            um,
            us,
            lm,
            ls,
            pm
        );
    }
    crate::output::atomic_write(&dir.join("ensemble.csv"), csv.as_bytes())?;
    Ok(table)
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

/// A SLURM job-array script that runs each case with `rbcflow run` (the same arguments this
/// sweep would use), one array task per line of `cases.txt`. Collect afterwards with
/// `rbcflow sweep --collect`.
pub fn slurm_script(
    exe: &Path,
    cases: &[SweepCase],
    dir: &Path,
    threads: usize,
    run_args: &[String],
) -> (String, String) {
    let mut list = String::new();
    for c in cases {
        list += &format!("{}\t{}\n", c.case.display(), c.stem);
    }
    let extra: Vec<String> = run_args.iter().map(|a| sh_quote(a)).collect();
    let script = format!(
        "#!/bin/bash\n\
         # Written by `rbcflow sweep --emit slurm`: one array task per line of cases.txt.\n\
         # Submit with: sbatch {dir}/sweep.slurm   then collect with: rbcflow sweep --collect --out {dir} CASES...\n\
         #SBATCH --job-name=rbcflow-sweep\n\
         #SBATCH --array=1-{n}\n\
         #SBATCH --cpus-per-task={threads}\n\
         #SBATCH --output={dir}/logs/%a.log\n\
         set -euo pipefail\n\
         line=$(sed -n \"${{SLURM_ARRAY_TASK_ID}}p\" {list})\n\
         case_file=$(printf '%s' \"$line\" | cut -f1)\n\
         stem=$(printf '%s' \"$line\" | cut -f2)\n\
         exec {exe} run \"$case_file\" --out {dir}/\"$stem\" --quiet --threads {threads} {extra}\n",
        dir = sh_quote(&dir.display().to_string()),
        n = cases.len(),
        list = sh_quote(&dir.join("cases.txt").display().to_string()),
        exe = sh_quote(&exe.display().to_string()),
        extra = extra.join(" "),
    );
    (script, list)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_and_quoting() {
        let a = SweepCase::new(Path::new("cases/paper/sym_s0.481_h0.ron"));
        assert_eq!(a.stem, "sym_s0.481_h0");
        let b = SweepCase::new(Path::new("other/sym_s0.481_h0.ron"));
        assert!(duplicate_stem(&[a.clone(), b]).is_some());
        assert!(duplicate_stem(&[a]).is_none());
        assert_eq!(sh_quote("a b'c"), r"'a b'\''c'");
        assert_eq!(sh_quote("--dx"), "--dx");
    }

    #[test]
    fn a_missing_summary_is_a_missing_row() {
        let c = SweepCase::new(Path::new("nope.ron"));
        let r = read_row(&c, Path::new("/nonexistent-rbcflow-dir"), Some(1));
        assert_eq!(r.status, "missing");
        let csv = to_csv(&[r]);
        assert_eq!(csv.lines().count(), 2);
        assert_eq!(
            csv.lines().next().unwrap().split(',').count(),
            csv.lines().nth(1).unwrap().split(',').count()
        );
    }
}
