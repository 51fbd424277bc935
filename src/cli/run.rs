//! `rbcflow run`: run a case into a directory.

use super::info::describe;
use super::{
    EXIT_DIVERGED, EXIT_INTERRUPTED, EXIT_OVER_STRETCHED, OverrideArgs, check_checkpoint_every,
    input_error, interrupt_flag, thread_pool, usage_error,
};
use clap::Args;
use rbcflow::case::Scene;
use rbcflow::io::summary::Status;
use rbcflow::run::RunOptions;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args)]
pub(crate) struct RunArgs {
    /// Case file (RON).
    case: PathBuf,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Write into a non-empty output directory.
    #[arg(long)]
    force: bool,
    /// No progress bar and no parameter listing.
    #[arg(long)]
    quiet: bool,
    /// Write DIR/checkpoint.bin every this much physical time (s), and at the end.
    #[arg(long, allow_negative_numbers = true, value_name = "SECONDS")]
    checkpoint_every: Option<f64>,
    /// Also draw a frame every this much physical time (s) and write DIR/animation.gif, a
    /// looping GIF of the speed and the cells (ten frames a second)
    #[arg(long, allow_negative_numbers = true, value_name = "SECONDS")]
    animate: Option<f64>,
    #[command(flatten)]
    over: OverrideArgs,
}

/// An output directory is usable if it does not exist, is empty, or `force` is given.
pub(crate) fn prepare_out_dir(dir: &Path, force: bool) -> Result<(), String> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(format!("{} exists and is not a directory", dir.display()));
        }
        let non_empty = std::fs::read_dir(dir)
            .map_err(|e| format!("cannot read {}: {e}", dir.display()))?
            .next()
            .is_some();
        if non_empty && !force {
            return Err(format!(
                "{} is not empty; pass --force to write into it",
                dir.display()
            ));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))
}

pub(crate) fn cmd_run(a: RunArgs) -> ExitCode {
    let scene = match Scene::load(&a.case, &a.over.overrides()) {
        Ok(s) => s,
        Err(e) => return input_error(&e),
    };
    let pool = match thread_pool(a.over.threads) {
        Ok(p) => p,
        Err(e) => return usage_error(&e),
    };
    let est = scene.estimate();
    if !a.quiet {
        eprint!("{}", describe(&scene, &est));
        eprintln!("threads     {}", pool.current_num_threads());
    } else {
        for w in &scene.warnings {
            eprintln!("warning: {w}");
        }
    }
    if let Err(e) = check_checkpoint_every(a.checkpoint_every) {
        return usage_error(&e);
    }
    if let Some(s) = a.animate.filter(|s| !(s.is_finite() && *s > 0.0)) {
        return usage_error(&format!(
            "--animate must be a positive time in seconds, got {s}"
        ));
    }
    // The handler goes in before the output directory exists, so a signal that arrives once
    // the directory is there is always answered with a checkpoint.
    let interrupt = match interrupt_flag() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = prepare_out_dir(&a.out, a.force) {
        return usage_error(&e);
    }
    // An earlier run's files would sit beside this run's (a checkpoint that `resume` would
    // take for this run's, pictures of another case): they go, other files stay. Failing
    // to remove them is an output error (exit 1), not bad input.
    if a.force
        && let Err(e) = rbcflow::io::clear_run_outputs(&a.out)
    {
        eprintln!(
            "error: cannot clear the earlier run's files in {}: {e}",
            a.out.display()
        );
        return ExitCode::from(1);
    }
    let opts = RunOptions {
        out_dir: a.out.clone(),
        progress: !a.quiet,
        threads: pool.current_num_threads(),
        checkpoint_every_s: a.checkpoint_every,
        interrupt: Some(interrupt),
        resume: None,
        animate_every_s: a.animate,
    };
    let result = pool.install(|| rbcflow::run::run(scene, &opts));
    report_result(result, &a.out, a.quiet)
}

pub(crate) fn report_result(
    result: std::io::Result<rbcflow::io::summary::Summary>,
    out: &Path,
    quiet: bool,
) -> ExitCode {
    match result {
        Err(e) => {
            eprintln!("error: writing output in {}: {e}", out.display());
            ExitCode::from(1)
        }
        Ok(s) => {
            match s.status {
                Status::Interrupted => {
                    eprintln!(
                        "interrupted at step {} (t = {:.6e} s); checkpoint and summary written. \
                         Continue with: rbcflow resume {}",
                        s.steps,
                        s.time_s,
                        out.display()
                    );
                    return ExitCode::from(EXIT_INTERRUPTED);
                }
                Status::Diverged => {
                    let d = s.divergence.as_ref();
                    eprintln!(
                        "error: the run diverged at step {} (t = {:.6e} s){}: {}",
                        s.steps,
                        s.time_s,
                        match d.and_then(|d| d.x_m.zip(d.y_m)) {
                            Some((x, y)) => format!(" at (x, y) = ({x:.3e}, {y:.3e}) m"),
                            None => String::new(),
                        },
                        s.reason
                    );
                    eprintln!(
                        "       outputs written before this step are intact; see {}/summary.json",
                        out.display()
                    );
                    return ExitCode::from(EXIT_DIVERGED);
                }
                Status::OverStretched => {
                    eprintln!(
                        "stopped: at step {} (t = {:.6e} s) {}: the Hookean springs are past the \
                         range they model (docs/validation.md, \"The stretch guard\"). Nothing blew up: the \
                         flow and the cells at this time are written to {}",
                        s.steps,
                        s.time_s,
                        s.reason,
                        out.display()
                    );
                    print_partition(&s);
                    return ExitCode::from(EXIT_OVER_STRETCHED);
                }
                Status::Completed => {
                    if !quiet {
                        eprintln!(
                            "done        {} ({}), t = {:.4e} s, {} steps in {:.1} s ({:.1} MLUPS fluid)",
                            out.display(),
                            s.reason,
                            s.time_s,
                            s.steps,
                            s.wall_s,
                            s.fluid_mlups
                        );
                        if let Some(f) = &s.flux_m2_s {
                            eprintln!(
                                "flux        parent {:.4e}, upper {:.4e}, lower {:.4e} m^2/s; mass drift {:.2e}",
                                f.parent,
                                f.upper,
                                f.lower,
                                s.mass_drift_rel.unwrap_or(f64::NAN)
                            );
                        }
                    }
                    print_partition(&s);
                }
            }
            ExitCode::SUCCESS
        }
    }
}

/// The cells' branch counts, beside the case's reference partition if it gives one (printed
/// even with `--quiet`: it is the run's result).
pub(crate) fn print_partition(s: &rbcflow::io::summary::Summary) {
    let Some(c) = &s.cells else {
        return;
    };
    let mut line = format!(
        "partition   upper {}, lower {}{}",
        c.upper,
        c.lower,
        if c.pending > 0 {
            format!(", {} not through yet", c.pending)
        } else {
            String::new()
        }
    );
    if let Some(r) = &c.reference {
        let same = r.upper == c.upper && r.lower == c.lower;
        line += &format!(
            "; {}: upper {}, lower {} ({})",
            r.source,
            r.upper,
            r.lower,
            if same { "the same" } else { "different" }
        );
    }
    eprintln!("{line}");
    // The steady partition, once the warm-up lap is behind every cell.
    if let Some(p) = s.partition.as_ref().filter(|p| p.window_start_s.is_some()) {
        // `+ 0.0` turns a negative zero (no cells carried: -0 / Q) into 0.
        let f = |v: Option<f64>| v.map_or("-".into(), |v| format!("{:.3}", v + 0.0));
        let ci = p
            .fqe_upper_ci95
            .map_or(String::new(), |[a, b]| format!(" [{a:.3}, {b:.3}]"));
        let hd = |h: &Option<rbcflow::observe::partition::Hematocrits>| {
            h.as_ref().map_or("-".into(), |h| {
                format!("HD {} HT {:.3}", f(h.discharge), h.tube)
            })
        };
        eprintln!(
            "steady      {} passages measured: FQE upper {}{ci}, FQB upper {}; parent {}, \
             upper {}, lower {}",
            p.passages,
            f(p.fqe_upper),
            f(p.fqb_upper),
            hd(&p.parent),
            hd(&p.upper_branch),
            hd(&p.lower_branch),
        );
    }
}
