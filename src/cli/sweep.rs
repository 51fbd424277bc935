//! `rbcflow sweep`: many runs, as separate processes, and their table.

use super::{EXIT_DIVERGED, EXIT_OVER_STRETCHED, OverrideArgs, input_error, usage_error};
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args)]
#[command(group(clap::ArgGroup::new("mode").required(true).args(["out", "emit", "collect"])))]
pub(crate) struct SweepArgs {
    /// Case files (one point each) and/or sweep specs (`Sweep(base: .., vary: (..))`, the
    /// cartesian product of the values listed). See docs/cli.md, "Sweep specs".
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Run the points into DIR (finished points, completed or diverged, are skipped, so a
    /// sweep can be resumed).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write DIR/cases/*.ron and a SLURM job-array script DIR/sweep.slurm; run nothing.
    #[arg(long, value_name = "DIR")]
    emit: Option<PathBuf>,
    /// Only tabulate what DIR holds (after a cluster run, say), and exit as the sweep would.
    #[arg(long, value_name = "DIR")]
    collect: Option<PathBuf>,
    /// Points run at the same time.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Run finished points (completed or diverged) again too.
    #[arg(long)]
    force: bool,
    /// Run N members of each point, member k with its cells shifted by the seeded
    /// perturbation (cells.perturb: seed k, at most --perturb metres in x and y); the spread
    /// of the partitions goes to DIR/ensemble.csv.
    #[arg(long, value_name = "N")]
    ensemble: Option<usize>,
    /// Largest shift of each cell's start position for --ensemble (m).
    #[arg(
        long,
        allow_negative_numbers = true,
        value_name = "M",
        default_value_t = 0.05e-6
    )]
    perturb: f64,
    /// Everything `run` accepts, applied to every point; `--threads` is the total, shared
    /// out as threads / jobs per point (at least 1; default: all cores).
    #[command(flatten)]
    over: OverrideArgs,
}

pub(crate) fn cmd_sweep(a: SweepArgs) -> ExitCode {
    use rbcflow::study::sweep;
    if a.jobs == 0 {
        return usage_error("--jobs must be at least 1");
    }
    let total = match a.over.threads {
        Some(0) => return usage_error("--threads must be at least 1"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let threads = (total / a.jobs).max(1);
    let ensemble = a.ensemble.map(|members| sweep::EnsembleSpec {
        members,
        max_shift_m: a.perturb,
    });
    // Every point is built and validated before anything is written or started.
    let points = match sweep::points(&a.inputs, &a.over.overrides(), ensemble) {
        Ok(p) => p,
        Err(e) => return input_error(&e),
    };
    if let Some(dir) = &a.collect {
        // Only a sweep directory that is there can be gathered; nothing is created.
        if !dir.is_dir() {
            let what = if dir.exists() {
                "is not a directory"
            } else {
                "does not exist"
            };
            return usage_error(&format!("--collect {}: {what}", dir.display()));
        }
        let codes = vec![None; points.len()];
        return match sweep_table(&points, dir, &codes) {
            Ok(rows) => sweep_exit(&rows, &codes),
            Err(code) => code,
        };
    }
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: cannot find the rbcflow executable: {e}");
            return ExitCode::from(1);
        }
    };
    let dir = a
        .out
        .as_ref()
        .or(a.emit.as_ref())
        .expect("clap requires one mode");
    let prepared =
        std::fs::create_dir_all(dir.join("logs")).and_then(|_| sweep::write_cases(&points, dir));
    if let Err(e) = prepared {
        eprintln!("error: writing the case files into {}: {e}", dir.display());
        return ExitCode::from(1);
    }
    if a.emit.is_some() {
        // Absolute paths, so the script runs from wherever `sbatch` is called.
        let abs = match std::fs::canonicalize(dir) {
            Ok(d) => d,
            Err(e) => {
                eprintln!("error: resolving {}: {e}", dir.display());
                return ExitCode::from(1);
            }
        };
        let (script, list) = sweep::slurm_script(&exe, &points, &abs, threads);
        for (name, text) in [("sweep.slurm", script), ("cases.txt", list)] {
            if let Err(e) = rbcflow::io::atomic_write(&dir.join(name), text.as_bytes()) {
                eprintln!("error: writing {}/{name}: {e}", dir.display());
                return ExitCode::from(1);
            }
        }
        println!(
            "wrote {0}/cases/ ({1} points), {0}/cases.txt and {0}/sweep.slurm; submit with \
             `sbatch {0}/sweep.slurm`, then gather with `rbcflow sweep <same inputs> --collect {0}`",
            dir.display(),
            points.len()
        );
        return ExitCode::SUCCESS;
    }
    let plan = sweep::RunPlan {
        exe: &exe,
        jobs: a.jobs,
        threads,
        force: a.force,
    };
    let ran = match sweep::run_points(&points, dir, &plan) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let codes = ran.codes;
    let rows = match sweep_table(&points, dir, &codes) {
        Ok(r) => r,
        Err(code) => return code,
    };
    eprintln!(
        "sweep       {} points, {} at a time, {} thread(s) each: {:.1} s wall",
        ran.ran, a.jobs, threads, ran.wall_s
    );
    sweep_exit(&rows, &codes)
}

/// Write a sweep's tables into `dir` (index.csv, sweep.json, ensemble.csv) and print them;
/// a file that cannot be written is an error, named, and exit code 1.
pub(crate) fn sweep_table(
    points: &[rbcflow::study::sweep::Point],
    dir: &Path,
    codes: &[Option<i32>],
) -> Result<Vec<rbcflow::study::sweep::SweepRow>, ExitCode> {
    use rbcflow::study::sweep;
    let fail = |e: std::io::Error| {
        eprintln!("error: writing {e}");
        ExitCode::from(1)
    };
    let rows = sweep::collect(points, dir, codes).map_err(fail)?;
    print_sweep(&rows, dir);
    if let Some(t) = sweep::write_ensemble(&rows, dir).map_err(fail)? {
        print!("{t}");
    }
    Ok(rows)
}

/// A sweep's exit code, run or `--collect`ed: it covers every point in the table, run now or
/// reused (`codes`: the exit codes of the points run now).
pub(crate) fn sweep_exit(
    rows: &[rbcflow::study::sweep::SweepRow],
    codes: &[Option<i32>],
) -> ExitCode {
    use rbcflow::study::sweep::{Outcome, outcome};
    match outcome(
        rows,
        codes,
        &[EXIT_DIVERGED as i32, EXIT_OVER_STRETCHED as i32],
    ) {
        Outcome::Completed => ExitCode::SUCCESS,
        Outcome::Diverged => ExitCode::from(EXIT_DIVERGED),
        Outcome::OverStretched => ExitCode::from(EXIT_OVER_STRETCHED),
        Outcome::Failed => ExitCode::from(1),
    }
}

pub(crate) fn print_sweep(rows: &[rbcflow::study::sweep::SweepRow], dir: &Path) {
    println!(
        "{:<24} {:>10} {:>10} {:>8} {:>6} {:>6} {:>7}",
        "case", "status", "time_s", "wall_s", "upper", "lower", "pending"
    );
    let o = |v: Option<u64>| v.map(|x| x.to_string()).unwrap_or_else(|| "-".into());
    for r in rows {
        println!(
            "{:<24} {:>10} {:>10} {:>8} {:>6} {:>6} {:>7}",
            r.case,
            r.status,
            r.time_s
                .map(|t| format!("{t:.3e}"))
                .unwrap_or_else(|| "-".into()),
            r.wall_s
                .map(|t| format!("{t:.1}"))
                .unwrap_or_else(|| "-".into()),
            o(r.upper),
            o(r.lower),
            o(r.pending)
        );
    }
    println!("table in {}/index.csv and sweep.json", dir.display());
}
