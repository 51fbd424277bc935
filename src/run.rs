//! The run loop: a scene to its stop condition, with the observers and writers called between
//! steps when due. [`run`] advances straight to the next step at which something is due
//! (a monitor sample, a profile row, a snapshot, a checkpoint), so nothing is computed on the
//! other steps.

use crate::case::units;
use crate::case::{Scene, StopSpec};
use crate::cells::CellSystem;
use crate::io::animation::{self, Animation};
use crate::io::checkpoint::{self, Checkpoint};
use crate::io::csv::ProfileCsv;
use crate::io::summary::{DivergenceSummary, LatticeSummary, Status, Summary, write_summary};
use crate::io::vtk::VtkSeries;
use crate::lattice::{Precision, Storage};
use crate::observe::partition::{self, PartitionAccumulator};
use crate::observe::shape::ShapeAccumulator;
use crate::observe::{self, Divergence, SteadyMonitor};
use crate::sim::Simulation;
use indicatif::{ProgressBar, ProgressStyle};
use std::io;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How to run: where to write and what to show.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub progress: bool,
    /// Threads of the pool the run executes in (recorded in the summary).
    pub threads: usize,
    /// Write `DIR/checkpoint.bin` every this much physical time, and at the end.
    pub checkpoint_every_s: Option<f64>,
    /// Set (by a signal handler) to stop after the current step, checkpoint and report
    /// `interrupted`.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Continue from this checkpoint (of the same scene) instead of starting at rest.
    pub resume: Option<Box<checkpoint::Checkpoint>>,
    /// Also draw a frame every this much physical time (s) and write `DIR/animation.gif`
    /// ([`crate::io::animation`]); not with `resume`.
    pub animate_every_s: Option<f64>,
}

/// Steps advanced between looks at the interrupt flag, at most: a signal is answered within
/// this many steps (well under a second on any lattice that fits in memory here).
const MAX_CHUNK_STEPS: u64 = 256;

/// How long each frame of `--animate` shows (s of wall time): ten frames a second.
const ANIMATION_FRAME_S: f64 = 0.1;

/// Run a scene to its stop condition, writing all outputs into `opts.out_dir` (which must
/// exist). Returns the summary, which has also been written.
pub fn run(scene: Scene, opts: &RunOptions) -> io::Result<Summary> {
    match scene.case.lattice.precision {
        Precision::F32 => run_with::<f32>(scene, opts),
        Precision::F64 => run_with::<f64>(scene, opts),
    }
}

/// Steps at which the listed times fall (nearest step), sorted and unique.
fn steps_at(times: &[f64], dt: f64) -> Vec<u64> {
    let mut v: Vec<u64> = times.iter().map(|t| (t / dt).round() as u64).collect();
    v.sort_unstable();
    v.dedup();
    v
}

fn next_in(list: &[u64], after: u64) -> Option<u64> {
    list.iter().copied().find(|&s| s > after)
}

/// What ends a run, besides divergence.
#[derive(Clone, Copy, Debug)]
enum Goal {
    EndTime,
    Steady(f64),
    AllCellsPassed,
    AllCellsTransited,
    /// This many passages measured after the warm-up lap ([`partition::measured_count`]).
    MeasuredPassages(usize),
}

fn run_with<T: Storage>(scene: Scene, opts: &RunOptions) -> io::Result<Summary> {
    let units = scene.units;
    let dt = units.dt_s;
    let monitor_every = units.steps_for(scene.case.monitor.interval_s).max(1);
    let (end_step, goal) = match scene.case.stop {
        StopSpec::Time { end_s } => (units.steps_for(end_s).max(1), Goal::EndTime),
        StopSpec::SteadyState {
            tolerance_per_s,
            max_time_s,
        } => (
            units.steps_for(max_time_s).max(1),
            Goal::Steady(tolerance_per_s),
        ),
        StopSpec::AllCellsPassed { max_time_s } => {
            (units.steps_for(max_time_s).max(1), Goal::AllCellsPassed)
        }
        StopSpec::AllCellsTransited { max_time_s } => {
            (units.steps_for(max_time_s).max(1), Goal::AllCellsTransited)
        }
        StopSpec::MeasuredPassages { count, max_time_s } => (
            units.steps_for(max_time_s).max(1),
            Goal::MeasuredPassages(count),
        ),
    };
    let profile_steps = steps_at(&scene.case.output.profile_times_s, dt);
    let mut vtk_steps = steps_at(&scene.case.output.vtk_times_s, dt);
    if let Some(every) = scene.case.output.vtk_every_s {
        let k = units.steps_for(every).max(1);
        vtk_steps.extend((1..=end_step / k).map(|m| m * k));
        vtk_steps.sort_unstable();
        vtk_steps.dedup();
    }

    let snapshot_steps = steps_at(&scene.case.output.snapshot_times_s, dt);
    if opts.animate_every_s.is_some() && opts.resume.is_some() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "an animation is drawn by a run from its start, not by a resume",
        ));
    }
    let frame_every = opts.animate_every_s.map(|s| units.steps_for(s).max(1));
    let mut animation = opts
        .animate_every_s
        .map(|_| Animation::new(&opts.out_dir.join(animation::FILE_NAME), ANIMATION_FRAME_S));
    let picture_decimals = picture_decimals(&snapshot_steps, dt);
    let checkpoint_every = opts.checkpoint_every_s.map(|s| units.steps_for(s).max(1));
    let title = scene.case.name.clone();
    let cfl_section =
        observe::StraightSection::find(&scene.geometry, scene.case.observe.flux.parent_x_m);
    let flux_spec = scene.case.observe.flux.clone();
    let sections = partition::Sections::new(&scene.geometry, &flux_spec);
    let mut sim = Simulation::<T>::new(scene);
    // Only a scene with cells has a partition to measure, and shapes to record.
    let sections = sim.cells().map(|_| sections);
    let record_shapes = sim.cells().is_some_and(|c| {
        (sim.scene().case.output.cell_shapes)
            .unwrap_or(c.cells.len() <= crate::observe::shape::AUTO_MAX_CELLS)
    });
    // One monitor sample at time `t`, from the moments just computed: the steady-state
    // residual, the cells' shapes, a sample of the cell-free layer and one of the partition.
    let monitor_sample = |sim: &mut Simulation<T>,
                          monitor: &mut SteadyMonitor,
                          cfl: &mut observe::CflAccumulator,
                          part: &mut Option<PartitionAccumulator>,
                          shapes: &mut Option<ShapeAccumulator>,
                          residual: &mut Option<f64>,
                          t: f64| {
        *residual = monitor.update(sim.last_moments(), t).or(*residual);
        sim.observe_shapes();
        if let (Some(cells), Some(sec)) = (sim.cells(), &cfl_section) {
            cfl.sample(t, cells, sec);
        }
        if let (Some(cells), Some(acc)) = (sim.cells(), part.as_mut()) {
            let sc = sim.scene();
            let q = partition::fluxes_from_moments(
                sim.last_moments(),
                &sc.units,
                &sc.geometry,
                &flux_spec,
            );
            acc.sample(t, q, cells);
        }
        if let (Some(cells), Some(acc)) = (sim.cells(), shapes.as_mut()) {
            acc.sample(t, cells);
        }
    };
    let profiles_path = opts.out_dir.join("profiles.csv");
    let (mut profiles, mut vtk, mut cfl, mut monitor, mut residual, wall_before);
    let mut part: Option<PartitionAccumulator>;
    let mut shapes: Option<ShapeAccumulator>;
    let (mut last_vtk_step, mut last_profile_step);
    let source_digest: String;
    match &opts.resume {
        None => {
            profiles = ProfileCsv::new(&profiles_path);
            vtk = VtkSeries::new(&opts.out_dir)?;
            cfl = observe::CflAccumulator::default();
            part = sections.map(|s| PartitionAccumulator::new(s, vec![]));
            shapes = record_shapes.then(ShapeAccumulator::default);
            monitor = SteadyMonitor::default();
            residual = None;
            wall_before = 0.0;
            last_vtk_step = None;
            last_profile_step = None;
            source_digest = crate::SOURCE_DIGEST.into();
        }
        Some(ck) => {
            sim.restore(&ck.state)
                .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
            let r = &ck.run;
            profiles = ProfileCsv::resume(&profiles_path, r.profiles_text.clone())?;
            vtk = VtkSeries::resume(&opts.out_dir, r.vtk_entries.clone(), r.vtk_snapshots)?;
            // The pictures of steps past the checkpoint, which this run draws again if it
            // gets there.
            for &s in snapshot_steps.iter().filter(|&&s| s > ck.state.step) {
                let p = opts
                    .out_dir
                    .join("snapshots")
                    .join(picture_name(s as f64 * dt, picture_decimals));
                if p.exists() {
                    std::fs::remove_file(p)?;
                }
            }
            cfl = observe::CflAccumulator::from_samples(r.cfl_samples.clone());
            part = sections.map(|s| PartitionAccumulator::new(s, r.partition_samples.clone()));
            shapes = record_shapes.then(|| ShapeAccumulator::from_samples(r.shape_samples.clone()));
            monitor = SteadyMonitor::from_state(r.monitor_prev.clone());
            residual = r.residual;
            wall_before = r.wall_s;
            last_vtk_step = r.last_vtk_step;
            last_profile_step = r.last_profile_step;
            source_digest = checkpoint::continue_sources(&r.source_digest);
        }
    }

    let bar = if opts.progress {
        let b = ProgressBar::new(end_step);
        b.set_style(
            ProgressStyle::with_template("{spinner} [{bar:30}] {percent:>3}% {msg} ETA {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b
    } else {
        ProgressBar::hidden()
    };

    let box_nodes = sim.scene().grid().nodes() as f64;
    let fluid_nodes = sim.scene().geometry.fluid_nodes() as f64;
    let start = Instant::now();
    let mut status = Status::Completed;
    let mut reason: String;
    // The divergence (or the over-stretched spring), its step and time, and whether one of the
    // case's own checks found it.
    let mut divergence: Option<(Divergence, u64, f64, bool)> = None;
    let interrupted = || {
        opts.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
    };
    macro_rules! loop_state {
        () => {
            checkpoint::LoopState {
                monitor_prev: monitor.state(),
                residual,
                cfl_samples: cfl.samples().to_vec(),
                partition_samples: part
                    .as_ref()
                    .map(|p| p.samples().to_vec())
                    .unwrap_or_default(),
                shape_samples: shapes
                    .as_ref()
                    .map(|p| p.samples().to_vec())
                    .unwrap_or_default(),
                wall_s: wall_before + start.elapsed().as_secs_f64(),
                profiles_text: profiles.text().to_string(),
                vtk_entries: vtk.entries().to_vec(),
                vtk_snapshots: vtk.len(),
                last_vtk_step,
                last_profile_step,
                source_digest: source_digest.clone(),
            }
        };
    }
    let write_checkpoint = |ck: checkpoint::Checkpoint| -> io::Result<()> {
        crate::io::atomic_write(
            &opts.out_dir.join(checkpoint::FILE_NAME),
            &checkpoint::encode(&ck),
        )
    };

    // A run resumed at a monitor step where its goal was met (its checkpoint at a steady-state
    // stop, or an interruption at that very step) ends there, as the straight run did.
    let mut resumed = opts.resume.is_some();
    loop {
        let now = sim.steps();
        if std::mem::take(&mut resumed)
            && now.is_multiple_of(monitor_every)
            && let Some(r) = goal_reached(goal, residual, sim.cells())
        {
            reason = r.into();
            break;
        }
        if now >= end_step {
            // Resumed at (or past) the end: nothing left to do.
            reason = match goal {
                Goal::EndTime => "end_time".into(),
                _ => "max_time".into(),
            };
            break;
        }
        let mut next = end_step
            .min((now / monitor_every + 1) * monitor_every)
            .min(now + MAX_CHUNK_STEPS);
        if let Some(k) = checkpoint_every {
            next = next.min((now / k + 1) * k);
        }
        if let Some(s) = next_in(&profile_steps, now) {
            next = next.min(s);
        }
        if let Some(s) = next_in(&vtk_steps, now) {
            next = next.min(s);
        }
        if let Some(s) = next_in(&snapshot_steps, now) {
            next = next.min(s);
        }
        if let Some(k) = frame_every {
            next = next.min((now / k + 1) * k);
        }
        sim.advance(next - now);
        let at = sim.steps();

        // The last step is checked like a monitor step; its own monitor sample, when it falls
        // between the monitor's, waits until after the final checkpoint (below).
        let is_monitor = at.is_multiple_of(monitor_every);
        let is_last = at == end_step;
        let is_profile = profile_steps.binary_search(&at).is_ok();
        let is_vtk = vtk_steps.binary_search(&at).is_ok();
        let is_picture = snapshot_steps.binary_search(&at).is_ok();
        let is_frame = frame_every.is_some_and(|k| at.is_multiple_of(k));
        // A picture is drawn this step, for the snapshots, the animation or both.
        let is_snapshot = is_picture || is_frame;
        let mut done = false;
        if is_monitor || is_last || is_profile || is_vtk || is_snapshot {
            let t = sim.time_s();
            if let Some((d, st)) = stop_check(&mut sim) {
                status = st;
                reason = d.reason.clone();
                divergence = Some((d, at, t, true));
                break;
            }
            if is_monitor {
                monitor_sample(
                    &mut sim,
                    &mut monitor,
                    &mut cfl,
                    &mut part,
                    &mut shapes,
                    &mut residual,
                    t,
                );
                done = goal_reached(goal, residual, sim.cells()).is_some();
            }
            if is_profile || is_vtk || is_snapshot {
                // check() above has just computed the moments of this step.
                let field = sim.last_flow_field();
                if is_snapshot {
                    // Drawn once, for both.
                    let png = crate::io::png::render_snapshot(&field, sim.cells(), &title)?;
                    if is_picture {
                        write_picture(&opts.out_dir, field.time_s, &png, picture_decimals)?;
                    }
                    if let Some(a) = animation.as_mut().filter(|_| is_frame) {
                        a.push_png(&png)?;
                    }
                }
                if is_profile {
                    profiles.append(&field.profiles(&sim.scene().case.observe.stations))?;
                    last_profile_step = Some(at);
                }
                if is_vtk {
                    vtk.write_snapshot(&field, sim.cells(), &title)?;
                    last_vtk_step = Some(at);
                }
            }
        }
        if checkpoint_every.is_some_and(|k| at.is_multiple_of(k)) || interrupted() {
            // A diverged state never reaches here (the check above breaks first), but the
            // state between monitor checks has not been checked: check it before saving. A
            // divergence found here is found at a step that only this run's checkpoints or
            // its interruption chose: a run without them finds it later, or not at all.
            if !(is_monitor || is_last || is_profile || is_vtk || is_snapshot)
                && let Some((d, st)) = stop_check(&mut sim)
            {
                status = st;
                reason = d.reason.clone();
                divergence = Some((d, at, sim.time_s(), false));
                break;
            }
            write_checkpoint(Checkpoint::of(&sim, loop_state!()))?;
            if interrupted() {
                status = Status::Interrupted;
                reason = "interrupted".into();
                break;
            }
        }
        let wall = start.elapsed().as_secs_f64().max(1e-9);
        bar.set_position(at);
        let extra = match (goal, sim.cells()) {
            (Goal::AllCellsPassed, Some(c)) => format!(
                " | {}/{} cells through",
                c.cells.iter().filter(|c| c.first_branch.is_some()).count(),
                c.cells.len()
            ),
            (Goal::MeasuredPassages(n), Some(c)) => {
                format!(" | {}/{n} passages measured", partition::measured_count(c))
            }
            _ => residual
                .map(|r| format!(" | change {r:.2e}/s"))
                .unwrap_or_default(),
        };
        bar.set_message(format!(
            "t = {:.4} ms | {:.0} steps/s | {:.1} MLUPS{extra}",
            sim.time_s() * 1e3,
            at as f64 / wall,
            at as f64 * fluid_nodes / wall / 1e6,
        ));
        if done {
            reason = goal_reached(goal, residual, sim.cells())
                .expect("done")
                .into();
            break;
        }
        if at >= end_step {
            reason = match goal {
                Goal::EndTime => "end_time".into(),
                _ => "max_time".into(),
            };
            break;
        }
    }
    if status == Status::Completed && (opts.checkpoint_every_s.is_some() || opts.resume.is_some()) {
        // Saved before the end-of-run extras below, so that a resumed run's outputs are the
        // straight run's, row for row. A resumed run always saves one: the directory's
        // checkpoint then matches its outputs, and the next resume goes on from here.
        write_checkpoint(Checkpoint::of(&sim, loop_state!()))?;
    }
    let at = sim.steps();
    if status == Status::Completed && at == end_step && !at.is_multiple_of(monitor_every) {
        // The end's own monitor sample, between two of the monitor's: after the checkpoint,
        // so a run resumed from it goes on as a straight run, which takes no sample here.
        // (A run resumed at its end takes it again, as the straight run to this end did.)
        let t = sim.time_s();
        sim.update_moments();
        monitor_sample(
            &mut sim,
            &mut monitor,
            &mut cfl,
            &mut part,
            &mut shapes,
            &mut residual,
            t,
        );
        // A goal this sample reaches names the stop, as a monitor step's would.
        if let Some(r) = goal_reached(goal, residual, sim.cells()) {
            reason = r.into();
        }
    }
    let wall_s = wall_before + start.elapsed().as_secs_f64();
    let wall_here_s = start.elapsed().as_secs_f64();
    let steps_here = sim.steps() - opts.resume.as_ref().map_or(0, |c| c.state.step);
    bar.finish_and_clear();

    let field = if status == Status::Diverged {
        None
    } else {
        let f = sim.flow_field();
        if last_profile_step != Some(at) {
            profiles.append(&f.profiles(&sim.scene().case.observe.stations))?;
        }
        if last_vtk_step != Some(at) {
            vtk.write_snapshot(&f, sim.cells(), &title)?;
        }
        Some(f)
    };
    // A diverged state is not a flow to measure: no speed, no fluxes, nothing derived from
    // them (`null` in summary.json), rather than zeros that read as a measurement.
    let (u_max_lat, fluxes) = match &field {
        Some(f) => {
            sim.update_moments();
            (
                finite(observe::max_speed_lat(
                    sim.last_moments(),
                    &sim.scene().geometry,
                )),
                Some(f.fluxes(&sim.scene().case.observe.flux)),
            )
        }
        None => (None, None),
    };
    let scene = sim.scene();
    let w = scene.geometry.widest_cross_section_m();
    let nu = scene.case.fluid.viscosity_pa_s / scene.case.fluid.density_kg_m3;
    let time_s = sim.time_s();
    let cells_summary = sim.cells().map(|c| {
        let rows = crate::io::cells::rows(c);
        let cfl_m = cfl.mean_over_second_half(time_s);
        (crate::io::cells::summarize(c, &rows, scene, cfl_m), rows)
    });
    if let Some((_, rows)) = &cells_summary {
        crate::io::cells::write_csv(&opts.out_dir.join("cells.csv"), rows)?;
    }
    let mut cells_summary = cells_summary;
    if let (Some((cs, _)), Some(acc), Some(c)) = (cells_summary.as_mut(), &shapes, sim.cells()) {
        crate::io::atomic_write(&opts.out_dir.join("cells_shape.csv"), acc.csv().as_bytes())?;
        cs.shape = acc.summarize(time_s, c.cells.len());
    }
    let partition =
        (sim.cells().zip(part.as_ref())).map(|(c, acc)| partition::summarize(acc, c, time_s));
    if let Some(c) = sim.cells() {
        crate::io::cells::write_passages_csv(&opts.out_dir.join("passages.csv"), c)?;
    }
    let ratios = match (&cells_summary, &fluxes) {
        (Some((cs, _)), Some(f)) => crate::io::cells::partition_ratios(f, cs),
        _ => Default::default(),
    };
    let summary = Summary {
        status,
        reason,
        case: scene.case.name.clone(),
        time_s,
        steps: at,
        wall_s,
        mlups: steps_here as f64 * box_nodes / wall_here_s.max(1e-9) / 1e6,
        fluid_mlups: steps_here as f64 * fluid_nodes / wall_here_s.max(1e-9) / 1e6,
        threads: opts.threads,
        lattice: LatticeSummary {
            nx: scene.grid().nx,
            ny: scene.grid().ny,
            dx_m: units.dx_m,
            dt_s: units.dt_s,
            tau: scene.case.lattice.tau,
            collision: scene.case.lattice.collision.name().into(),
            trt_magic: scene.case.lattice.trt_magic,
            precision: scene.case.lattice.precision.name().into(),
            boundary: scene.case.lattice.boundary.name().into(),
            u_max_lat,
            mach: u_max_lat.map(units::mach),
            reynolds: u_max_lat.map(|u| units.velocity_to_si(u) * w / nu),
        },
        flux_m2_s: fluxes,
        mass_drift_rel: finite(sim.mass_drift_rel()),
        steady_residual_per_s: residual.filter(|r| r.is_finite()),
        divergence: divergence.map(|(d, step, time_s, scheduled)| DivergenceSummary {
            step,
            time_s,
            scheduled,
            x_m: d.at_m.map(|p| p.0),
            y_m: d.at_m.map(|p| p.1),
        }),
        max_stretch_limit: sim.cells().map(|_| sim.scene().case.monitor.max_stretch),
        flow_ratio: ratios.flow_ratio,
        separation_efficiency: ratios.separation_efficiency,
        separation_efficiency_passed: ratios.separation_efficiency_passed,
        cells: cells_summary.map(|(c, _)| c),
        partition,
        state_digest: sim.state_digest(),
        case_digest: scene.case.digest(),
        rbcflow_version: crate::VERSION.into(),
        source_digest: source_digest.clone(),
    };
    if let Some(a) = animation {
        a.finish()?;
    }
    write_summary(&opts.out_dir, &summary)?;
    Ok(summary)
}

/// What stops a run at a check: a blow-up ([`Simulation::check`]: [`Status::Diverged`]), else
/// a spring past the guard ([`Simulation::over_stretched`]: [`Status::OverStretched`]).
fn stop_check<T: Storage>(sim: &mut Simulation<T>) -> Option<(Divergence, Status)> {
    sim.check()
        .map(|d| (d, Status::Diverged))
        .or_else(|| sim.over_stretched().map(|d| (d, Status::OverStretched)))
}

/// The stop reason of `goal` if the state (the steady monitor's last `residual`, the cells)
/// meets it at a monitor step; `None` for a fixed end time or a goal not met.
fn goal_reached(
    goal: Goal,
    residual: Option<f64>,
    cells: Option<&CellSystem>,
) -> Option<&'static str> {
    match goal {
        Goal::EndTime => None,
        Goal::Steady(tol) => residual.is_some_and(|r| r < tol).then_some("steady_state"),
        Goal::AllCellsPassed => cells
            .is_some_and(|c| c.all_passed())
            .then_some("all_cells_passed"),
        Goal::AllCellsTransited => cells
            .is_some_and(|c| c.cells.iter().all(|c| c.transit_s.is_some()))
            .then_some("all_cells_transited"),
        Goal::MeasuredPassages(n) => cells
            .is_some_and(|c| partition::measured_count(c) >= n)
            .then_some("passages_measured"),
    }
}

/// A snapshot's file name, `t_<time in ms>ms.png`, the time with `decimals` decimals.
fn picture_name(time_s: f64, decimals: usize) -> String {
    format!("t_{:0w$.decimals$}ms.png", time_s * 1e3, w = decimals + 4)
}

/// The fewest decimals (4 at least) that give the snapshots at `steps` distinct file names,
/// so that no picture overwrites another.
fn picture_decimals(steps: &[u64], dt_s: f64) -> usize {
    (4..=12)
        .find(|&d| {
            let names: std::collections::BTreeSet<String> = steps
                .iter()
                .map(|&s| picture_name(s as f64 * dt_s, d))
                .collect();
            names.len() == steps.len()
        })
        .unwrap_or(12)
}

/// `DIR/snapshots/t_<time in ms>ms.png`: speed, walls and cell outlines.
fn write_picture(
    dir: &std::path::Path,
    time_s: f64,
    png: &[u8],
    decimals: usize,
) -> io::Result<()> {
    let sub = dir.join("snapshots");
    std::fs::create_dir_all(&sub)?;
    crate::io::atomic_write(&sub.join(picture_name(time_s, decimals)), png)
}

/// JSON has no NaN: a value that is not finite is written as `null`.
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshot_names_keep_four_decimals_and_never_collide() {
        let dt = 8.6806e-9;
        assert_eq!(picture_name(0.5e-3, 4), "t_000.5000ms.png");
        let usual = steps_at(&[0.5e-3, 1e-3, 2e-3], dt);
        assert_eq!(picture_decimals(&usual, dt), 4);
        // 1e-5 and 1.002e-5 s are two steps apart, and both read 0.0100 ms at four decimals.
        let close = steps_at(&[1.0e-5, 1.002e-5], dt);
        assert_eq!(close.len(), 2);
        let d = picture_decimals(&close, dt);
        assert!(d > 4);
        let names: Vec<String> = close
            .iter()
            .map(|&s| picture_name(s as f64 * dt, d))
            .collect();
        assert_ne!(names[0], names[1]);
    }
}
