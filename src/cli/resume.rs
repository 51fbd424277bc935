//! `rbcflow resume`: continue a run from its checkpoint.

use super::run::report_result;
use super::{check_checkpoint_every, input_error, interrupt_flag, thread_pool, usage_error};
use clap::Args;
use rbcflow::case::{Overrides, Scene};
use rbcflow::run::RunOptions;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub(crate) struct ResumeArgs {
    /// Directory of an earlier run, holding checkpoint.bin.
    dir: PathBuf,
    /// Continue to this physical time (s) instead of the case's stop rule.
    #[arg(long, allow_negative_numbers = true, value_name = "SECONDS")]
    until: Option<f64>,
    /// Also write checkpoints every this much physical time (s). A resumed run that completes
    /// always writes one at its end.
    #[arg(long, allow_negative_numbers = true, value_name = "SECONDS")]
    checkpoint_every: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// No progress bar and no parameter listing.
    #[arg(long)]
    quiet: bool,
}

pub(crate) fn cmd_resume(a: ResumeArgs) -> ExitCode {
    let path = a.dir.join(rbcflow::io::checkpoint::FILE_NAME);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) => return usage_error(&format!("cannot read {}: {e}", path.display())),
    };
    let ck = match rbcflow::io::checkpoint::decode(&bytes) {
        Ok(c) => c,
        Err(e) => return usage_error(&format!("{}: {e}", path.display())),
    };
    if let Some(t) = a.until
        && !(t.is_finite() && t > 0.0)
    {
        return usage_error(&format!(
            "--until must be a positive time in seconds, got {t}"
        ));
    }
    if let Err(e) = check_checkpoint_every(a.checkpoint_every) {
        return usage_error(&e);
    }
    let origin = format!("{} (the case stored in it)", path.display());
    let mut case = match rbcflow::case::Case::parse(&ck.case_ron, &origin) {
        Ok(c) => c,
        Err(e) => return input_error(&e),
    };
    Overrides {
        until_s: a.until,
        ..Default::default()
    }
    .apply(&mut case);
    let scene = match Scene::new(case, &origin) {
        Ok(s) => s,
        Err(e) => return input_error(&e),
    };
    let dt = scene.units.dt_s;
    let ck_time_s = ck.state.step as f64 * dt;
    if let Some(t) = a.until
        && t < ck_time_s - 0.5 * dt
    {
        return usage_error(&format!(
            "--until {t:e} s is before the checkpoint's time ({ck_time_s:.6e} s): a resume only goes forward"
        ));
    }
    // A checkpoint older than the directory's outputs (a run that diverged after it, or one
    // resumed without --checkpoint-every by a build before this one, which wrote no end
    // checkpoint): going on from it replaces what was written after it.
    let summary_time_s = std::fs::read_to_string(a.dir.join(rbcflow::io::summary::SUMMARY_FILE))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["time_s"].as_f64());
    if let Some(t) = summary_time_s.filter(|&t| t > ck_time_s + 0.5 * dt) {
        eprintln!(
            "warning: the checkpoint (t = {ck_time_s:.6e} s) is older than this directory's \
             summary (t = {t:.6e} s); the outputs written after the checkpoint are replaced \
             by this run's"
        );
    }
    let pool = match thread_pool(a.threads) {
        Ok(p) => p,
        Err(e) => return usage_error(&e),
    };
    let sources = rbcflow::io::checkpoint::continue_sources(&ck.run.source_digest);
    if sources != rbcflow::SOURCE_DIGEST {
        eprintln!(
            "warning: this checkpoint was written by a build from other source ({}); this \
             build ({}) continues it, and summary.json will say `source_digest: \"{sources}\"`",
            ck.run.source_digest,
            rbcflow::SOURCE_DIGEST
        );
    }
    if !a.quiet {
        eprintln!(
            "resume      {} from step {} (t = {:.6e} s)",
            a.dir.display(),
            ck.state.step,
            ck.state.step as f64 * scene.units.dt_s
        );
    }
    let interrupt = match interrupt_flag() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let opts = RunOptions {
        out_dir: a.dir.clone(),
        progress: !a.quiet,
        threads: pool.current_num_threads(),
        checkpoint_every_s: a.checkpoint_every,
        interrupt: Some(interrupt),
        resume: Some(Box::new(ck)),
        animate_every_s: None,
    };
    let result = pool.install(|| rbcflow::run::run(scene, &opts));
    report_result(result, &a.dir, a.quiet)
}
