//! The simulation: state, the time step, stop conditions and the run loop.
//!
//! One step, in one place ([`Simulation::advance`]):
//! 1. collide and stream with Guo forcing (the uniform drive), half-way bounce-back at walls.
//!
//! Later stages (membrane forces, spreading, interpolation, moving nodes) slot in before and
//! after 1; scenes without cells skip them entirely.
//!
//! Observers and checks run between steps, when due: [`run`] advances straight to the next
//! step at which something is due, so nothing is computed on the other steps.

use crate::case::{Scene, StopSpec};
use crate::lattice::{Bgk, CollisionKind, Fluid, Moments, Precision, Storage, Trt, UniformForce};
use crate::observe::{self, Divergence, FlowField, SteadyMonitor};
use crate::output::csv::ProfileCsv;
use crate::output::summary::{DivergenceSummary, LatticeSummary, Status, Summary};
use crate::output::vtk::VtkSeries;
use crate::units;
use indicatif::{ProgressBar, ProgressStyle};
use std::io;
use std::path::PathBuf;
use std::time::Instant;

/// The state of one run: the scene, the populations and the step counter.
pub struct Simulation<T: Storage> {
    scene: Scene,
    fluid: Fluid<T>,
    force: UniformForce,
    step: u64,
    moments: Moments,
    mass0: f64,
}

impl<T: Storage> Simulation<T> {
    /// Fluid at rest with unit density.
    pub fn new(scene: Scene) -> Self {
        let plan = crate::lattice::StreamPlan::new(
            scene.geometry.solid_slice(),
            scene.grid().nx,
            scene.grid().ny,
        );
        let fluid = Fluid::<T>::at_rest(plan);
        let force = UniformForce {
            fx: scene.force_lat,
            fy: 0.0,
        };
        let n = scene.grid().nodes();
        let mass0 = fluid.total_mass();
        Simulation {
            scene,
            fluid,
            force,
            step: 0,
            moments: Moments::zeros(n),
            mass0,
        }
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn fluid(&self) -> &Fluid<T> {
        &self.fluid
    }
    pub fn fluid_mut(&mut self) -> &mut Fluid<T> {
        &mut self.fluid
    }
    pub fn force(&self) -> UniformForce {
        self.force
    }
    pub fn steps(&self) -> u64 {
        self.step
    }
    pub fn time_s(&self) -> f64 {
        self.step as f64 * self.scene.units.dt_s
    }

    /// Advance `n` steps. The collision model is chosen here, once, not per node.
    pub fn advance(&mut self, n: u64) {
        let lat = &self.scene.case.lattice;
        match lat.collision {
            CollisionKind::Bgk => {
                let c = Bgk::new(lat.tau);
                for _ in 0..n {
                    self.fluid.step(&c, &self.force);
                }
            }
            CollisionKind::Trt => {
                let c = Trt::new(lat.tau, lat.trt_magic);
                for _ in 0..n {
                    self.fluid.step(&c, &self.force);
                }
            }
        }
        self.step += n;
    }

    /// Recompute and return the moments (lattice units) of the current state.
    pub fn moments(&mut self) -> &Moments {
        self.update_moments();
        &self.moments
    }

    /// Recompute the moments of the current state; read them with [`Self::last_moments`].
    pub fn update_moments(&mut self) {
        self.fluid.moments(&self.force, &mut self.moments);
    }

    /// The moments as last computed.
    pub fn last_moments(&self) -> &Moments {
        &self.moments
    }

    /// The current flow in SI units.
    pub fn flow_field(&mut self) -> FlowField {
        let t = self.time_s();
        self.fluid.moments(&self.force, &mut self.moments);
        FlowField::new(&self.moments, &self.scene.units, &self.scene.geometry, t)
    }

    pub fn mass(&self) -> f64 {
        self.fluid.total_mass()
    }

    pub fn mass_drift_rel(&self) -> f64 {
        (self.mass() - self.mass0) / self.mass0
    }

    /// Run until the relative velocity change per unit time drops below `tol_per_s`, checking
    /// every `interval_s`; gives up after `max_s`. Returns the last residual.
    pub fn run_to_steady(&mut self, tol_per_s: f64, interval_s: f64, max_s: f64) -> f64 {
        let every = self.scene.units.steps_for(interval_s).max(1);
        let end = self.scene.units.steps_for(max_s);
        let mut mon = SteadyMonitor::default();
        let mut r = f64::INFINITY;
        while self.step < end {
            self.advance(every);
            let t = self.time_s();
            self.fluid.moments(&self.force, &mut self.moments);
            if let Some(v) = mon.update(&self.moments, t) {
                r = v;
                if r < tol_per_s {
                    break;
                }
            }
        }
        r
    }
}

/// How to run: where to write and what to show.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub progress: bool,
    /// Threads of the pool the run executes in (recorded in the summary).
    pub threads: usize,
}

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

fn run_with<T: Storage>(scene: Scene, opts: &RunOptions) -> io::Result<Summary> {
    let units = scene.units;
    let dt = units.dt_s;
    let monitor_every = units.steps_for(scene.case.monitor.interval_s).max(1);
    let (end_step, tolerance) = match scene.case.stop {
        StopSpec::Time { end_s } => (units.steps_for(end_s).max(1), None),
        StopSpec::SteadyState {
            tolerance_per_s,
            max_time_s,
        } => (units.steps_for(max_time_s).max(1), Some(tolerance_per_s)),
    };
    let profile_steps = steps_at(&scene.case.output.profile_times_s, dt);
    let mut vtk_steps = steps_at(&scene.case.output.vtk_times_s, dt);
    if let Some(every) = scene.case.output.vtk_every_s {
        let k = units.steps_for(every).max(1);
        vtk_steps.extend((1..=end_step / k).map(|m| m * k));
        vtk_steps.sort_unstable();
        vtk_steps.dedup();
    }

    let mut profiles = ProfileCsv::new(&opts.out_dir.join("profiles.csv"));
    let mut vtk = VtkSeries::new(&opts.out_dir)?;
    let title = scene.case.name.clone();
    let max_mach = scene.case.monitor.max_mach;
    let mut sim = Simulation::<T>::new(scene);
    let mut monitor = SteadyMonitor::default();
    let mut residual: Option<f64> = None;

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

    let box_nodes = sim.scene.grid().nodes() as f64;
    let fluid_nodes = sim.scene.geometry.fluid_nodes() as f64;
    let start = Instant::now();
    let mut status = Status::Completed;
    let reason: String;
    let mut divergence: Option<(Divergence, u64, f64)> = None;
    let mut last_vtk_step = None;
    let mut last_profile_step = None;

    loop {
        let now = sim.steps();
        let mut next = end_step.min((now / monitor_every + 1) * monitor_every);
        if let Some(s) = next_in(&profile_steps, now) {
            next = next.min(s);
        }
        if let Some(s) = next_in(&vtk_steps, now) {
            next = next.min(s);
        }
        sim.advance(next - now);
        let at = sim.steps();

        let is_monitor = at.is_multiple_of(monitor_every) || at == end_step;
        let is_profile = profile_steps.binary_search(&at).is_ok();
        let is_vtk = vtk_steps.binary_search(&at).is_ok();
        let mut converged = false;
        if is_monitor || is_profile || is_vtk {
            let t = sim.time_s();
            sim.update_moments();
            let m = sim.last_moments();
            if let Some(d) = observe::check_stability(m, &sim.scene.geometry, max_mach) {
                status = Status::Diverged;
                reason = d.reason.clone();
                divergence = Some((d, at, t));
                break;
            }
            if is_monitor {
                residual = monitor.update(m, t).or(residual);
                if let (Some(tol), Some(r)) = (tolerance, residual) {
                    converged = r < tol;
                }
            }
            if is_profile || is_vtk {
                let field = sim.flow_field();
                if is_profile {
                    profiles.append(&field.profiles(&sim.scene.case.observe.stations))?;
                    last_profile_step = Some(at);
                }
                if is_vtk {
                    vtk.write_fluid(&field, &title)?;
                    last_vtk_step = Some(at);
                }
            }
        }
        let wall = start.elapsed().as_secs_f64().max(1e-9);
        bar.set_position(at);
        bar.set_message(format!(
            "t = {:.4} ms | {:.0} steps/s | {:.1} MLUPS{}",
            sim.time_s() * 1e3,
            at as f64 / wall,
            at as f64 * fluid_nodes / wall / 1e6,
            residual
                .map(|r| format!(" | change {r:.2e}/s"))
                .unwrap_or_default()
        ));
        if converged {
            reason = "steady_state".into();
            break;
        }
        if at >= end_step {
            reason = if tolerance.is_some() {
                "max_time".into()
            } else {
                "end_time".into()
            };
            break;
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    bar.finish_and_clear();

    let at = sim.steps();
    let field = if status == Status::Diverged {
        None
    } else {
        let f = sim.flow_field();
        if last_profile_step != Some(at) {
            profiles.append(&f.profiles(&sim.scene.case.observe.stations))?;
        }
        if last_vtk_step != Some(at) {
            vtk.write_fluid(&f, &title)?;
        }
        Some(f)
    };
    let (u_max_lat, fluxes) = match &field {
        Some(f) => {
            sim.update_moments();
            (
                observe::max_speed_lat(sim.last_moments(), &sim.scene.geometry),
                f.fluxes(&sim.scene.case.observe.flux),
            )
        }
        None => (f64::NAN, Default::default()),
    };
    let scene = sim.scene();
    let w = scene.geometry.widest_cross_section_m();
    let nu = scene.case.fluid.viscosity_pa_s / scene.case.fluid.density_kg_m3;
    let summary = Summary {
        status,
        reason,
        case: scene.case.name.clone(),
        time_s: sim.time_s(),
        steps: at,
        wall_s,
        mlups: at as f64 * box_nodes / wall_s.max(1e-9) / 1e6,
        fluid_mlups: at as f64 * fluid_nodes / wall_s.max(1e-9) / 1e6,
        threads: opts.threads,
        lattice: LatticeSummary {
            nx: scene.grid().nx,
            ny: scene.grid().ny,
            dx_m: units.dx_m,
            dt_s: units.dt_s,
            tau: scene.case.lattice.tau,
            collision: scene.case.lattice.collision.name().into(),
            precision: scene.case.lattice.precision.name().into(),
            u_max_lat: finite_or_none(u_max_lat),
            mach: finite_or_none(units::mach(u_max_lat)),
            reynolds: finite_or_none(units.velocity_to_si(u_max_lat) * w / nu),
        },
        flux_m2_s: fluxes,
        mass_drift_rel: finite_or_none(sim.mass_drift_rel()),
        steady_residual_per_s: residual.filter(|r| r.is_finite()),
        divergence: divergence.map(|(d, step, time_s)| DivergenceSummary {
            step,
            time_s,
            x_m: d.at_m.0,
            y_m: d.at_m.1,
        }),
    };
    write_summary(&opts.out_dir, &summary)?;
    Ok(summary)
}

/// JSON has no NaN: values that are not finite are written as 0 and flagged by the status.
fn finite_or_none(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

pub fn write_summary(dir: &std::path::Path, s: &Summary) -> io::Result<()> {
    let text = serde_json::to_string_pretty(s).map_err(io::Error::other)?;
    crate::output::atomic_write(&dir.join("summary.json"), text.as_bytes())
}
