//! The `rbcflow` command line: the argument types shared by the subcommands, exit codes and
//! helpers. One file per subcommand; `main.rs` only parses and dispatches.

pub(crate) mod bench;
pub(crate) mod compare;
pub(crate) mod info;
pub(crate) mod resume;
pub(crate) mod run;
pub(crate) mod shape;
pub(crate) mod sweep;

use clap::{Args, Parser, Subcommand, ValueEnum};
use rbcflow::case::{InputError, Overrides};
use rbcflow::lattice::{CollisionKind, Precision};
use std::process::ExitCode;

/// Exit code for bad input (case file or arguments).
pub(crate) const EXIT_INPUT: u8 = 2;

/// Exit code for a run that went unstable.
pub(crate) const EXIT_DIVERGED: u8 = 3;

/// Exit code for a run stopped because a membrane spring went past `monitor.max_stretch`: the
/// membrane left the range its model holds in, though nothing blew up.
pub(crate) const EXIT_OVER_STRETCHED: u8 = 4;

/// Exit code for a run stopped by SIGINT or SIGTERM (128 + SIGINT, the shell's convention).
pub(crate) const EXIT_INTERRUPTED: u8 = 130;

/// A flag that SIGINT and SIGTERM set; the run loop finishes its step, checkpoints and stops.
pub(crate) fn interrupt_flag() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>, String> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, flag.clone())
            .map_err(|e| format!("cannot install the signal handler: {e}"))?;
    }
    Ok(flag)
}

pub(crate) fn check_checkpoint_every(v: Option<f64>) -> Result<(), String> {
    match v {
        Some(s) if !(s.is_finite() && s > 0.0) => Err(format!(
            "--checkpoint-every must be a positive time in seconds, got {s}"
        )),
        _ => Ok(()),
    }
}

#[derive(Parser)]
#[command(
    name = "rbcflow",
    version = concat!(env!("CARGO_PKG_VERSION"), " (source ", env!("RBCFLOW_SOURCE_DIGEST"), ")"),
    about = "Red blood cells through microvessel bifurcations on a D2Q9 lattice Boltzmann fluid"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Run a case and write summary.json, profiles.csv and VTK snapshots into DIR.
    Run(run::RunArgs),
    /// Show the derived lattice parameters and the cost of a case without running it.
    Info(info::InfoArgs),
    /// Time fixed scenes and report median MLUPS.
    Bench(bench::BenchArgs),
    /// Relax a cell to its equilibrium shape (paper eq. 13) and write its nodes as CSV.
    Shape(shape::ShapeArgs),
    /// Compare run B against reference run A: velocity profiles at the stations and fluxes.
    Compare(compare::CompareArgs),
    /// Continue an interrupted or finished run from DIR/checkpoint.bin, appending to its outputs.
    Resume(resume::ResumeArgs),
    /// Run many cases, JOBS at a time as separate processes, and tabulate their summaries.
    Sweep(sweep::SweepArgs),
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum CollisionArg {
    Bgk,
    Trt,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum KernelArg {
    Cosine,
    Peskin4,
    Roma3,
    Linear2,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum BoundaryArg {
    Halfway,
    Bouzidi,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum PrecisionArg {
    F32,
    F64,
}

/// Values that override the case file.
#[derive(Args, Clone)]
pub(crate) struct OverrideArgs {
    /// Lattice spacing (m).
    #[arg(long, allow_negative_numbers = true, value_name = "M")]
    dx: Option<f64>,
    /// Relaxation time (> 0.5).
    #[arg(long, allow_negative_numbers = true, value_name = "T")]
    tau: Option<f64>,
    #[arg(long)]
    collision: Option<CollisionArg>,
    #[arg(long)]
    precision: Option<PrecisionArg>,
    /// Immersed-boundary kernel for spreading and interpolation (cells only).
    #[arg(long)]
    kernel: Option<KernelArg>,
    /// Wall treatment: half-way bounce-back or Bouzidi's interpolated bounce-back.
    #[arg(long)]
    boundary: Option<BoundaryArg>,
    /// Stop at this physical time (s) instead of the case's stop rule.
    #[arg(long, allow_negative_numbers = true, value_name = "SECONDS")]
    until: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
}

impl OverrideArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            dx_m: self.dx,
            tau: self.tau,
            collision: self.collision.map(|c| match c {
                CollisionArg::Bgk => CollisionKind::Bgk,
                CollisionArg::Trt => CollisionKind::Trt,
            }),
            precision: self.precision.map(|p| match p {
                PrecisionArg::F32 => Precision::F32,
                PrecisionArg::F64 => Precision::F64,
            }),
            until_s: self.until,
            kernel: self.kernel.map(|k| match k {
                KernelArg::Cosine => rbcflow::cells::ib::Kernel::Cosine,
                KernelArg::Peskin4 => rbcflow::cells::ib::Kernel::Peskin4,
                KernelArg::Roma3 => rbcflow::cells::ib::Kernel::Roma3,
                KernelArg::Linear2 => rbcflow::cells::ib::Kernel::Linear2,
            }),
            boundary: self.boundary.map(|b| match b {
                BoundaryArg::Halfway => rbcflow::case::WallRule::HalfWay,
                BoundaryArg::Bouzidi => rbcflow::case::WallRule::Bouzidi,
            }),
        }
    }
}

pub(crate) fn input_error(e: &InputError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(EXIT_INPUT)
}

pub(crate) fn usage_error(msg: &str) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(EXIT_INPUT)
}

pub(crate) fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, String> {
    let n = match threads {
        Some(0) => return Err("--threads must be at least 1".into()),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| format!("could not start {n} threads: {e}"))
}
