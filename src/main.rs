//! The `rbcflow` command line.

use clap::{Args, Parser, Subcommand, ValueEnum};
use rbcflow::case::{Estimate, InputError, Overrides, Scene, StopSpec};
use rbcflow::lattice::{CollisionKind, Precision};
use rbcflow::output::summary::Status;
use rbcflow::sim::{self, RunOptions};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exit code for bad input (case file or arguments).
const EXIT_INPUT: u8 = 2;
/// Exit code for a run that went unstable.
const EXIT_DIVERGED: u8 = 3;
/// Exit code for a run stopped because a membrane spring went past `monitor.max_stretch`: the
/// membrane left the range its model holds in, though nothing blew up.
const EXIT_OVER_STRETCHED: u8 = 4;
/// Exit code for a run stopped by SIGINT or SIGTERM (128 + SIGINT, the shell's convention).
const EXIT_INTERRUPTED: u8 = 130;

/// A flag that SIGINT and SIGTERM set; the run loop finishes its step, checkpoints and stops.
fn interrupt_flag() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>, String> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, flag.clone())
            .map_err(|e| format!("cannot install the signal handler: {e}"))?;
    }
    Ok(flag)
}

fn check_checkpoint_every(v: Option<f64>) -> Result<(), String> {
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
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case and write summary.json, profiles.csv and VTK snapshots into DIR.
    Run(RunArgs),
    /// Show the derived lattice parameters and the cost of a case without running it.
    Info(InfoArgs),
    /// Time fixed scenes and report median MLUPS.
    Bench(BenchArgs),
    /// Relax a cell to its equilibrium shape (paper eq. 13) and write its nodes as CSV.
    Shape(ShapeArgs),
    /// Compare run B against reference run A: velocity profiles at the stations and fluxes.
    Compare(CompareArgs),
    /// Continue an interrupted or finished run from DIR/checkpoint.bin, appending to its outputs.
    Resume(ResumeArgs),
    /// Run many cases, JOBS at a time as separate processes, and tabulate their summaries.
    Sweep(SweepArgs),
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("mode").required(true).args(["out", "emit", "collect"])))]
struct SweepArgs {
    /// Case files (one point each) and/or sweep specs (`Sweep(base: .., vary: (..))`, the
    /// cartesian product of the values listed). See `src/sweep.rs`.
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

#[derive(Args)]
struct ShapeArgs {
    /// Reduced area s* = s_e / (pi r0^2), in (0.05, 1].
    #[arg(long, allow_negative_numbers = true, value_name = "S")]
    reduced_area: f64,
    /// Membrane nodes.
    #[arg(long, default_value_t = 76)]
    nodes: usize,
    /// Radius of the starting circle (m).
    #[arg(
        long,
        allow_negative_numbers = true,
        value_name = "M",
        default_value_t = 2.8e-6
    )]
    radius: f64,
    /// Output CSV (columns x_m,y_m).
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
}

fn cmd_shape(a: ShapeArgs) -> ExitCode {
    if !(a.reduced_area > 0.05 && a.reduced_area <= 1.0) {
        return usage_error(&format!(
            "--reduced-area must lie in (0.05, 1], got {}",
            a.reduced_area
        ));
    }
    if a.nodes < 8 {
        return usage_error("--nodes must be at least 8");
    }
    if !(a.radius.is_finite() && a.radius > 0.0) {
        return usage_error("--radius must be a positive length in metres");
    }
    let t0 = std::time::Instant::now();
    let s = rbcflow::membrane::equilibrium_shape(
        a.nodes,
        a.radius,
        a.reduced_area,
        3e-13,
        &rbcflow::membrane::RelaxOptions::default(),
    );
    if !s.converged {
        eprintln!(
            "error: the relaxation did not converge in {} steps; nothing written",
            s.steps
        );
        return ExitCode::from(EXIT_DIVERGED);
    }
    let mut text = String::from("x_m,y_m\n");
    for p in &s.nodes {
        text += &format!("{:e},{:e}\n", p[0], p[1]);
    }
    if let Err(e) = rbcflow::output::atomic_write(&a.out, text.as_bytes()) {
        eprintln!("error: writing {}: {e}", a.out.display());
        return ExitCode::from(1);
    }
    println!(
        "reduced area  {} (target), {:.6} (reached: area / (pi r0^2))",
        a.reduced_area, s.area_ratio
    );
    println!("length        {:.4} um", s.length_m * 1e6);
    println!("thickness     {:.4} um", s.thickness_m * 1e6);
    println!(
        "perimeter     {:.4} um ({:+.3} % from the {}-gon of radius {} um)",
        s.perimeter_m * 1e6,
        100.0
            * (s.perimeter_m
                / rbcflow::membrane::perimeter(&rbcflow::membrane::circle(a.nodes, a.radius))
                - 1.0),
        a.nodes,
        a.radius * 1e6
    );
    println!(
        "relaxation    {} steps, {:.2} s; wrote {}",
        s.steps,
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    ExitCode::SUCCESS
}

#[derive(Args)]
struct BenchArgs {
    /// Print a JSON array of records instead of a table.
    #[arg(long)]
    json: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Run only the scenes with this name.
    #[arg(long, value_name = "NAME")]
    only: Option<String>,
    /// Repetitions per scene (the median is reported).
    #[arg(long, default_value_t = 5)]
    reps: usize,
}

fn cmd_bench(a: BenchArgs) -> ExitCode {
    let pool = match thread_pool(a.threads) {
        Ok(p) => p,
        Err(e) => return usage_error(&e),
    };
    let (scenes, others): (Vec<_>, Vec<_>) = rbcflow::bench::scenes()
        .into_iter()
        .partition(|s| a.only.as_deref().is_none_or(|n| n == s.name));
    if scenes.is_empty() {
        let mut names: Vec<&str> = Vec::new();
        for s in &others {
            if !names.contains(&s.name) {
                names.push(s.name);
            }
        }
        let names = names.join(", ");
        return usage_error(&format!("--only names no benchmark scene ({names})"));
    }
    if a.reps == 0 {
        return usage_error("--reps must be at least 1");
    }
    let mut records = Vec::new();
    if !a.json {
        println!(
            "lattice and IB kernels: {} (cap with RBCFLOW_SIMD=generic|avx2|avx512)",
            rbcflow::lattice::simd::Simd::active().name()
        );
        println!(
            "{:<18} {:>10} {:>5} {:>7} {:>6} {:>10} {:>8} {:>11} {:>11} {:>5}",
            "scene",
            "size",
            "prec",
            "threads",
            "steps",
            "median_s",
            "MLUPS",
            "fluid_MLUPS",
            "ib_fraction",
            "fused"
        );
    }
    for s in &scenes {
        let r = pool.install(|| rbcflow::bench::run_scene(s, a.reps));
        if !a.json {
            println!(
                "{:<18} {:>10} {:>5} {:>7} {:>6} {:>10.4} {:>8.1} {:>11.1} {:>11.3} {:>5}",
                r.name,
                format!("{}x{}", r.nx, r.ny),
                r.precision,
                r.threads,
                r.steps,
                r.seconds,
                r.mlups,
                r.fluid_mlups,
                r.ib_fraction,
                r.fused_steps
            );
            if let Some(p) = &r.ib_phases_ns_per_node {
                println!(
                    "{:<18} ns per membrane node and step: membrane {:.1}, contact {:.1}, \
                     stencils {:.1}, spread {:.1}, add patches {:.1}, interpolate and move {:.1}",
                    "",
                    p.membrane,
                    p.contact,
                    p.stencils,
                    p.spread,
                    p.add_patches,
                    p.interpolate_move
                );
            }
        }
        records.push(r);
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&records).expect("serialisable")
        );
    }
    ExitCode::SUCCESS
}

#[derive(Clone, Copy, ValueEnum)]
enum CollisionArg {
    Bgk,
    Trt,
}

#[derive(Clone, Copy, ValueEnum)]
enum KernelArg {
    Cosine,
    Peskin4,
    Roma3,
    Linear2,
}

#[derive(Clone, Copy, ValueEnum)]
enum BoundaryArg {
    Halfway,
    Bouzidi,
}

#[derive(Clone, Copy, ValueEnum)]
enum PrecisionArg {
    F32,
    F64,
}

/// Values that override the case file.
#[derive(Args, Clone)]
struct OverrideArgs {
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
                KernelArg::Cosine => rbcflow::ib::Kernel::Cosine,
                KernelArg::Peskin4 => rbcflow::ib::Kernel::Peskin4,
                KernelArg::Roma3 => rbcflow::ib::Kernel::Roma3,
                KernelArg::Linear2 => rbcflow::ib::Kernel::Linear2,
            }),
            boundary: self.boundary.map(|b| match b {
                BoundaryArg::Halfway => rbcflow::case::WallRule::HalfWay,
                BoundaryArg::Bouzidi => rbcflow::case::WallRule::Bouzidi,
            }),
        }
    }
}

#[derive(Args)]
struct RunArgs {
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
    #[command(flatten)]
    over: OverrideArgs,
}

#[derive(Args)]
#[command(
    after_help = "Either `rbcflow compare A B` (two run directories, A the reference) or \
                  `rbcflow compare --reference FILE.csv DIR` (an external reference: a profiles \
                  CSV with columns station,x_m,y_m,ux_m_s,uy_m_s; its fluxes are read from \
                  --reference-fluxes, or from FILE.json / the FILE without `_profiles` .json \
                  beside it, with keys parent, upper, lower in m^2/s)."
)]
struct CompareArgs {
    /// Run directories: the reference A and the run B, or only the run with --reference.
    #[arg(required = true, num_args = 1..=2)]
    dirs: Vec<PathBuf>,
    /// An external reference profile CSV (an FEM solution, say) instead of a run directory.
    #[arg(long, value_name = "FILE.csv")]
    reference: Option<PathBuf>,
    /// JSON with the reference fluxes (parent, upper, lower).
    #[arg(long, value_name = "FILE.json", requires = "reference")]
    reference_fluxes: Option<PathBuf>,
    /// Also write the comparison as JSON to this file.
    #[arg(long, value_name = "FILE.json")]
    write: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct ResumeArgs {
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

#[derive(Args)]
struct InfoArgs {
    /// Case file (RON).
    case: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    over: OverrideArgs,
}

fn input_error(e: &InputError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(EXIT_INPUT)
}

fn usage_error(msg: &str) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(EXIT_INPUT)
}

fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, String> {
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

/// The parameter listing shown before a run and by `info`.
fn describe(scene: &Scene, est: &Estimate) -> String {
    let g = scene.grid();
    let u = scene.units;
    let lat = &scene.case.lattice;
    let stop = match scene.case.stop {
        StopSpec::Time { end_s } => format!("at t = {end_s:e} s"),
        StopSpec::AllCellsPassed { max_time_s } => format!(
            "when every cell has passed x = {:e} m, at most t = {max_time_s:e} s",
            scene.case.observe.flux.branch_x_m
        ),
        StopSpec::AllCellsTransited { max_time_s } => {
            format!("when every cell has travelled one box length, at most t = {max_time_s:e} s")
        }
        StopSpec::SteadyState {
            tolerance_per_s,
            max_time_s,
        } => format!(
            "at steady state (change < {tolerance_per_s:e} /s), at most t = {max_time_s:e} s; expected near t = {:.3e} s",
            est.end_s
        ),
    };
    let mut s = String::new();
    s += &format!("case        {}\n", scene.case.name);
    s += &format!(
        "lattice     {} x {} nodes ({} fluid, {:.1} %), dx = {:e} m\n",
        g.nx,
        g.ny,
        est.fluid_nodes,
        100.0 * est.fluid_nodes as f64 / est.box_nodes as f64,
        u.dx_m
    );
    s += &format!(
        "collision   {}{}, tau = {}, nu_lat = {:.5}, precision {}\n",
        lat.collision.name(),
        if lat.collision == CollisionKind::Trt {
            format!(" (Lambda = {})", lat.trt_magic)
        } else {
            String::new()
        },
        lat.tau,
        scene.nu_lat,
        lat.precision.name()
    );
    s += &format!("time step   dt = {:.4e} s\n", u.dt_s);
    s += &format!(
        "drive       G = {:e} Pa/m = {:.4e} (lattice force density)\n",
        scene.case.drive.pressure_gradient_pa_m, scene.force_lat
    );
    s += &format!(
        "estimate    u_max <= {:.4} m/s = {:.3e} lattice, Mach <= {:.4}, Re <= {:.3} (plane Poiseuille \
         in the widest cross-section: an upper bound)\n",
        est.u_max_m_s, est.u_max_lat, est.mach, est.reynolds
    );
    s += &format!("stop        {stop}\n");
    s += &format!(
        "cost        {} steps, {:.3e} fluid-node updates, {:.1} MiB, about {:.0} s on one thread \
         of the benchmark machine (fluid and IB rates measured by rbcflow bench)\n",
        est.steps,
        est.fluid_updates,
        est.memory_bytes as f64 / (1 << 20) as f64,
        est.wall_s_one_thread,
    );
    if let Some(c) = &scene.cells {
        s += &format!(
            "cells       {} cells, {} membrane nodes, kernel {}, hematocrit {:.2} % (cell area / fluid area)\n",
            c.cells.len(),
            c.node_count(),
            c.kernel.name(),
            100.0 * c.cell_area_m2() / scene.geometry.fluid_area_m2()
        );
        for (f, st) in c_files(scene).iter().zip(scene.stiffness()) {
            let ca = st.capillary_numbers;
            s += &format!(
                "membrane    file {}: k_l = k_b = {:.3e} J/m ({}), capillary number {} \
                 (stretching) and {} (bending) at {:.0} /s, the parent channel's mean shear rate\n",
                st.file,
                st.k_b_j_m,
                if f.k_b.source().ends_with("J/m") {
                    "given per unit depth".to_string()
                } else {
                    f.k_b.source()
                },
                three_figures(ca.stretching),
                three_figures(ca.bending),
                ca.shear_rate_per_s
            );
        }
        for w in &c.widened_gaps {
            s += &format!(
                "gap         file {}: widened from {:.2} to {:.2} um, the smallest at which \
                 neighbours ({:.2} um across the file) clear the contact range; the cells stay on their line\n",
                w.file,
                w.asked_m * 1e6,
                w.used_m * 1e6,
                w.cell_extent_m * 1e6
            );
        }
        if !c.placement_moves_m.is_empty() {
            s += &format!(
                "placement   {} of {} cells moved from their spot on their file's line to clear a \
                 wall or another cell, by up to {:.2} um (README, \"Placement\")\n",
                c.placement_moves_m.len(),
                c.cells.len(),
                largest_move_m(c) * 1e6
            );
        }
    }
    s += &rbcflow::accuracy::describe(scene);
    for w in &scene.warnings {
        s += &format!("warning     {w}\n");
    }
    s
}

/// `x` to three significant figures, without an exponent for everyday sizes.
fn three_figures(x: f64) -> String {
    if !(x.is_finite() && (1e-3..1e6).contains(&x)) {
        return format!("{x:.3e}");
    }
    let decimals = (2 - x.log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

/// The case's files of cells (none for a cell-free case).
fn c_files(scene: &Scene) -> &[rbcflow::cells::CellFile] {
    scene.case.cells.as_ref().map_or(&[], |c| &c.files[..])
}

/// The longest of the placement's moves (m), 0 when none was moved.
fn largest_move_m(c: &rbcflow::cells::CellSystem) -> f64 {
    c.placement_moves_m
        .iter()
        .map(|(_, d)| d[0].hypot(d[1]))
        .fold(0.0, f64::max)
}

fn cmd_info(a: InfoArgs) -> ExitCode {
    let scene = match Scene::load(&a.case, &a.over.overrides()) {
        Ok(s) => s,
        Err(e) => return input_error(&e),
    };
    let est = scene.estimate();
    if a.json {
        let g = scene.grid();
        let v = serde_json::json!({
            "case": scene.case.name,
            "nx": g.nx, "ny": g.ny, "dx_m": scene.units.dx_m, "dt_s": scene.units.dt_s,
            "tau": scene.case.lattice.tau, "nu_lat": scene.nu_lat,
            "collision": scene.case.lattice.collision.name(),
            "trt_magic": scene.case.lattice.trt_magic,
            "precision": scene.case.lattice.precision.name(),
            "force_lat": scene.force_lat,
            "boundary": scene.case.lattice.boundary.name(),
            "stop": scene.case.stop,
            "cells": scene.cells.as_ref().map(|c| serde_json::json!({
                "count": c.cells.len(),
                "membrane_nodes": c.node_count(),
                "kernel": c.kernel.name(),
                "hematocrit": c.cell_area_m2() / scene.geometry.fluid_area_m2(),
                "moved_at_placement": c.placement_moves_m.len(),
                "largest_placement_move_m": largest_move_m(c),
                "widened_gaps": c.widened_gaps,
                "stiffness": scene.stiffness(),
                "max_stretch_limit": scene.case.monitor.max_stretch,
                "reference": scene.case.cells.as_ref().and_then(|s| s.reference.clone()),
            })),
            "estimate": est,
            "expected_error": rbcflow::accuracy::expected(&scene),
            "warnings": scene.warnings,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).expect("serialisable")
        );
    } else {
        print!("{}", describe(&scene, &est));
    }
    ExitCode::SUCCESS
}

/// An output directory is usable if it does not exist, is empty, or `force` is given.
fn prepare_out_dir(dir: &Path, force: bool) -> Result<(), String> {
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

fn cmd_run(a: RunArgs) -> ExitCode {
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
        && let Err(e) = rbcflow::output::clear_run_outputs(&a.out)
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
    };
    let result = pool.install(|| sim::run(scene, &opts));
    report_result(result, &a.out, a.quiet)
}

fn cmd_compare(a: CompareArgs) -> ExitCode {
    use rbcflow::compare;
    let (name_a, side_a, dir_b) = match (&a.reference, a.dirs.as_slice()) {
        (Some(r), [b]) => (
            r.display().to_string(),
            compare::load_reference(r, a.reference_fluxes.as_deref()),
            b,
        ),
        (None, [x, b]) => (x.display().to_string(), compare::load_side(x), b),
        (Some(_), _) => return usage_error("with --reference, give one run directory"),
        (None, _) => return usage_error("give two run directories (or --reference FILE.csv DIR)"),
    };
    let (sa, sb) = match (side_a, compare::load_side(dir_b)) {
        (Ok(x), Ok(y)) => (x, y),
        (Err(e), _) | (_, Err(e)) => return usage_error(&e),
    };
    let c = compare::compare(&sa, &sb, &name_a, &dir_b.display().to_string());
    if let Some(w) = &a.write {
        let text = serde_json::to_string_pretty(&c).expect("comparison serialises");
        if let Err(e) = rbcflow::output::atomic_write(w, text.as_bytes()) {
            eprintln!("error: writing {}: {e}", w.display());
            return ExitCode::from(1);
        }
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&c).expect("comparison serialises")
        );
        return ExitCode::SUCCESS;
    }
    println!("reference   {} (t = {})", c.a, fmt_time(c.time_a_s));
    println!("compared    {} (t = {})", c.b, fmt_time(c.time_b_s));
    println!(
        "profiles    differences over the reference's largest speed, {:.4e} m/s",
        c.u_scale_m_s
    );
    println!(
        "{:<18} {:>7} {:>12} {:>12}",
        "station", "points", "L2", "max"
    );
    for s in &c.stations {
        println!(
            "{:<18} {:>7} {:>12.3e} {:>12.3e}",
            s.station, s.points, s.l2_rel, s.max_rel
        );
    }
    if !c.unmatched_stations.is_empty() {
        println!("unmatched   {}", c.unmatched_stations.join(", "));
    }
    for w in &c.warnings {
        println!("warning     {w}");
    }
    match &c.fluxes {
        Some(f) => {
            println!(
                "fluxes      parent {:+.3e}, upper {:+.3e}, lower {:+.3e} (relative, B - A)",
                f.parent_rel, f.upper_rel, f.lower_rel
            );
            println!(
                "flow ratio  {:.5} -> {:.5} ({:+.3e})",
                f.flow_ratio_a, f.flow_ratio_b, f.flow_ratio_rel
            );
        }
        None => println!("fluxes      not compared (a side has no summary.json fluxes)"),
    }
    ExitCode::SUCCESS
}

fn fmt_time(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.6e} s"))
        .unwrap_or_else(|| "not given".into())
}

fn cmd_resume(a: ResumeArgs) -> ExitCode {
    let path = a.dir.join(rbcflow::checkpoint::FILE_NAME);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) => return usage_error(&format!("cannot read {}: {e}", path.display())),
    };
    let ck = match rbcflow::checkpoint::decode(&bytes) {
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
    let ck_time_s = ck.step as f64 * dt;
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
    let summary_time_s = std::fs::read_to_string(a.dir.join(sim::SUMMARY_FILE))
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
    let sources = rbcflow::checkpoint::continue_sources(&ck.run.source_digest);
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
            ck.step,
            ck.step as f64 * scene.units.dt_s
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
    };
    let result = pool.install(|| sim::run(scene, &opts));
    report_result(result, &a.dir, a.quiet)
}

fn report_result(
    result: std::io::Result<rbcflow::output::summary::Summary>,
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
                         range they model (README, \"The stretch guard\"). Nothing blew up: the \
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
fn print_partition(s: &rbcflow::output::summary::Summary) {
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
}

fn cmd_sweep(a: SweepArgs) -> ExitCode {
    use rbcflow::sweep;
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
            if let Err(e) = rbcflow::output::atomic_write(&dir.join(name), text.as_bytes()) {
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
fn sweep_table(
    points: &[rbcflow::sweep::Point],
    dir: &Path,
    codes: &[Option<i32>],
) -> Result<Vec<rbcflow::sweep::SweepRow>, ExitCode> {
    use rbcflow::sweep;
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
fn sweep_exit(rows: &[rbcflow::sweep::SweepRow], codes: &[Option<i32>]) -> ExitCode {
    use rbcflow::sweep::{Outcome, outcome};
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

fn print_sweep(rows: &[rbcflow::sweep::SweepRow], dir: &Path) {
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

fn main() -> ExitCode {
    // A closed pipe on stdout (`rbcflow bench | head -3`) ends the process quietly, as it
    // does any Unix filter, instead of a panic with a backtrace at the next print.
    #[cfg(target_os = "linux")]
    // SAFETY: set once, first thing, before any thread starts; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_INPUT } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Run(a) => cmd_run(a),
        Command::Info(a) => cmd_info(a),
        Command::Bench(a) => cmd_bench(a),
        Command::Shape(a) => cmd_shape(a),
        Command::Sweep(a) => cmd_sweep(a),
        Command::Resume(a) => cmd_resume(a),
        Command::Compare(a) => cmd_compare(a),
    }
}
