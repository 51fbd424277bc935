//! The simulation: its state, the time step and the checks between steps.
//!
//! One step, in one place (`Simulation::advance_with`, which calls the three parts
//! [`Simulation::spread_cell_forces`], [`Simulation::stream_collide`] and
//! [`Simulation::move_cells`] in order), at time `t`:
//! 1. membrane forces (stretch, bending, area penalty) and contact forces from the node
//!    positions `X(t)`;
//! 2. spread the node forces (IB kernel, converted to lattice units) onto each cell's patch of
//!    the lattice;
//! 3. stream and collide with Guo forcing (uniform drive + IB field, each row's field summed
//!    from the patches just before the row is updated: `ib::PatchForce`), half-way
//!    bounce-back at walls; the kernel hands out the force-corrected velocity `u(t)` of every
//!    fluid node the cells can reach;
//! 4. interpolate `u(t)` at `X(t)` with the same kernel and move the nodes by explicit Euler,
//!    `X(t + dt) = X(t) + dt U` (eq. 8); record branch passages.
//!
//! A scene without cells runs step 3 alone, with a uniform force and no velocity output.
//!
//! Observers and checks run between steps, when due ([`crate::run`]). Nothing here reads a
//! clock: the benchmark times the parts of the step from outside
//! ([`crate::study::bench::advance_timed`]).

mod state;

pub use state::{Populations, SimState, state_digest};

use crate::case::Scene;
use crate::cells::CellSystem;
use crate::cells::ib::PatchForce;
use crate::lattice::{
    Bgk, Collision, CollisionKind, Fluid, Moments, Precision, Storage, Trt, UniformForce,
    VelocityField,
};
use crate::observe::{self, Divergence, FlowField, SteadyMonitor};
use std::sync::atomic::AtomicU64;

/// The state of one run: the scene, the populations and the step counter.
pub struct Simulation<T: Storage> {
    scene: Scene,
    fluid: Fluid<T>,
    force: UniformForce,
    step: u64,
    moments: Moments,
    mass0: f64,
    /// Cells and the lattice fields the coupling needs; `None` for a cell-free scene.
    ib: Option<IbState>,
}

/// Immersed-boundary state: the cells (whose patches hold the force they spread) and the
/// velocity field the kernel writes for interpolation (lattice units).
struct IbState {
    cells: CellSystem,
    ux: Vec<f64>,
    uy: Vec<f64>,
    /// N/m^3 to lattice force density.
    force_scale: f64,
    /// The rows the cells' patches cover: the rows whose force has a field, and whose
    /// velocity the interpolation reads.
    rows: Vec<bool>,
}

impl<T: Storage> Simulation<T> {
    /// Fluid at rest with unit density.
    pub fn new(scene: Scene) -> Self {
        let plan = crate::lattice::StreamPlan::new(
            scene.geometry.solid_slice(),
            scene.grid().nx,
            scene.grid().ny,
        );
        let mut fluid = Fluid::<T>::at_rest(plan);
        let fractions =
            (scene.case.lattice.boundary == crate::case::WallRule::Bouzidi).then(|| {
                crate::lattice::bouzidi::link_fractions(
                    fluid.plan(),
                    &scene.geometry.grid,
                    &scene.case.geometry,
                )
            });
        let walls = &scene.case.walls;
        let velocities = (!walls.is_still()).then(|| {
            let lat = |v: (f64, f64)| {
                [
                    scene.units.velocity_to_lat(v.0),
                    scene.units.velocity_to_lat(v.1),
                ]
            };
            crate::lattice::bouzidi::edge_velocities(
                fluid.plan(),
                lat(walls.top_velocity_m_s),
                lat(walls.bottom_velocity_m_s),
            )
        });
        if fractions.is_some() || velocities.is_some() {
            fluid.set_wall_links(fractions, velocities);
        }
        let force = UniformForce {
            fx: scene.force_lat,
            fy: 0.0,
        };
        let n = scene.grid().nodes();
        let mass0 = fluid.total_mass();
        let ib = scene.cells.clone().map(|cells| IbState {
            cells,
            ux: vec![0.0; n],
            uy: vec![0.0; n],
            force_scale: scene.units.force_density_to_lat(1.0),
            rows: vec![false; scene.grid().ny],
        });
        Simulation {
            scene,
            fluid,
            force,
            step: 0,
            moments: Moments::zeros(n),
            mass0,
            ib,
        }
    }

    /// The cells, if the scene has any.
    pub fn cells(&self) -> Option<&CellSystem> {
        self.ib.as_ref().map(|s| &s.cells)
    }

    /// Update the cells' shape observables ([`CellSystem::observe_shapes`]), which read the
    /// positions and change none: unlike [`Simulation::cells_mut`], this keeps what the cell
    /// system derived from them.
    pub fn observe_shapes(&mut self) {
        if let Some(ib) = self.ib.as_mut() {
            ib.cells.observe_shapes();
        }
    }

    /// The cells, to change. What the cell system derived from their positions is dropped
    /// (see [`CellSystem::positions_changed`]), whatever the caller then changes.
    pub fn cells_mut(&mut self) -> Option<&mut CellSystem> {
        self.ib.as_mut().map(|s| {
            s.cells.positions_changed();
            &mut s.cells
        })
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

    /// How many steps one sweep over the lattice advances in [`Simulation::advance`]: the
    /// fluid's fused depth without cells ([`Fluid::fused_depth`]), 1 with them (each step
    /// needs the cells moved by the one before).
    pub fn fused_depth(&self) -> usize {
        if self.ib.is_some() {
            1
        } else {
            self.fluid.fused_depth()
        }
    }

    /// Advance `n` steps. The collision model is chosen here, once, not per node.
    pub fn advance(&mut self, n: u64) {
        let lat = &self.scene.case.lattice;
        match lat.collision {
            CollisionKind::Bgk => self.advance_with(&Bgk::new(lat.tau), n),
            CollisionKind::Trt => self.advance_with(&Trt::new(lat.tau, lat.trt_magic), n),
        }
    }

    /// The time step (see the module docs for the order), `n` times.
    fn advance_with<C: Collision>(&mut self, coll: &C, n: u64) {
        if self.ib.is_none() {
            self.fluid.advance(coll, &self.force, n);
            self.step += n;
            return;
        }
        for _ in 0..n {
            self.spread_cell_forces();
            self.stream_collide(coll, None);
            self.move_cells();
        }
    }

    /// Steps 1 and 2 of a step with cells: membrane and contact forces at `X(t)`, spread
    /// onto each cell's patch in one pass over the cells. [`Simulation::advance`] runs the
    /// three parts of a step in order; they are public so that `rbcflow bench` can time each
    /// ([`crate::study::bench::advance_timed`]). A cell-free scene does nothing here.
    pub fn spread_cell_forces(&mut self) {
        if let Some(ib) = self.ib.as_mut() {
            let grid = self.scene.geometry.grid;
            ib.cells
                .forces_and_spread(&grid, ib.force_scale, &mut ib.rows);
        }
    }

    /// Step 3 with cells: stream and collide; `u(t)` comes back in the velocity field. Rows
    /// no patch covers feel the drive alone, and step 4 reads no velocity there (it reads the
    /// rows of the stencils that spreading used, which the patches cover): the kernel updates
    /// them as in a cell-free step. `row_clock`, when given (one counter per lattice row),
    /// receives each covered row's nanoseconds in summing its force from the patches: the
    /// benchmark's instrumentation, which changes no result. Without cells, one plain step.
    pub fn stream_collide<C: Collision>(&mut self, coll: &C, row_clock: Option<&[AtomicU64]>) {
        let Some(ib) = self.ib.as_mut() else {
            self.fluid.advance(coll, &self.force, 1);
            return;
        };
        let patches = ib.cells.patches();
        let force = PatchForce {
            uniform: self.force,
            patches: &patches,
            rows: &ib.rows,
            nx: self.scene.geometry.grid.nx,
            clock: row_clock,
        };
        let vel = VelocityField::new(&mut ib.ux, &mut ib.uy).only_rows(&ib.rows);
        self.fluid.step_with(coll, &force, &vel);
    }

    /// Step 4 with cells: interpolate `u(t)` at `X(t)` and move the nodes; the step counter
    /// moves on to `t + dt`. Without cells, only the counter.
    pub fn move_cells(&mut self) {
        self.step += 1;
        let Some(ib) = self.ib.as_mut() else {
            return;
        };
        let units = self.scene.units;
        let t = self.step as f64 * units.dt_s;
        ib.cells.interpolate_and_move(
            &self.scene.geometry.grid,
            &ib.ux,
            &ib.uy,
            units.velocity_scale(),
            units.dt_s,
            t,
        );
    }

    /// The lattice rows the cells' patches cover in the current step (empty without cells).
    pub fn covered_rows(&self) -> &[bool] {
        self.ib.as_ref().map_or(&[], |ib| &ib.rows)
    }

    /// The state a checkpoint keeps: step, initial mass, populations in their storage
    /// precision, and every membrane.
    pub fn state(&self) -> SimState {
        let pops = self.fluid.populations();
        let populations = match T::PRECISION {
            // f32 -> f64 -> f32 is exact.
            Precision::F32 => Populations::F32(pops.iter().map(|p| p.to_f64() as f32).collect()),
            Precision::F64 => Populations::F64(pops.iter().map(|p| p.to_f64()).collect()),
        };
        SimState {
            step: self.step,
            mass0: self.mass0,
            populations,
            cells: self
                .cells()
                .map(|c| c.cells.iter().map(|c| c.state()).collect())
                .unwrap_or_default(),
        }
    }

    /// Continue from a state of the same scene ([`Simulation::state`]).
    pub fn restore(&mut self, st: &SimState) -> Result<(), String> {
        let pops: Vec<T> = match (&st.populations, T::PRECISION) {
            (Populations::F32(v), Precision::F32) => {
                v.iter().map(|&x| T::from_f64(x as f64)).collect()
            }
            (Populations::F64(v), Precision::F64) => v.iter().map(|&x| T::from_f64(x)).collect(),
            _ => return Err("the checkpoint's precision differs from the case's".into()),
        };
        self.fluid.restore(&pops)?;
        let n_cells = self.cells().map_or(0, |c| c.cells.len());
        if st.cells.len() != n_cells {
            return Err(format!(
                "the checkpoint has {} cells, the case {n_cells}",
                st.cells.len()
            ));
        }
        if let Some(cs) = self.cells_mut() {
            for (c, s) in cs.cells.iter_mut().zip(&st.cells) {
                c.restore(s)?;
            }
        }
        self.step = st.step;
        self.mass0 = st.mass0;
        Ok(())
    }

    /// Hex digest of the bits of every population and membrane node position
    /// ([`state_digest`]).
    pub fn state_digest(&self) -> String {
        state_digest(&self.fluid.populations(), self.cells())
    }

    /// Recompute and return the moments (lattice units) of the current state.
    pub fn moments(&mut self) -> &Moments {
        self.update_moments();
        &self.moments
    }

    /// Recompute the moments of the current state; read them with [`Self::last_moments`].
    /// The velocity is force-corrected with the force of the last step, IB field included.
    pub fn update_moments(&mut self) {
        match &self.ib {
            None => self.fluid.moments(&self.force, &mut self.moments),
            Some(ib) => {
                let patches = ib.cells.patches();
                let force = PatchForce {
                    uniform: self.force,
                    patches: &patches,
                    rows: &ib.rows,
                    nx: self.scene.grid().nx,
                    clock: None,
                };
                self.fluid.moments(&force, &mut self.moments)
            }
        }
    }

    /// The moments as last computed.
    pub fn last_moments(&self) -> &Moments {
        &self.moments
    }

    /// The current flow in SI units.
    pub fn flow_field(&mut self) -> FlowField {
        self.update_moments();
        self.last_flow_field()
    }

    /// The flow in SI units from the moments as last computed (by [`Self::check`] or
    /// [`Self::update_moments`]), without another pass over the populations.
    pub fn last_flow_field(&self) -> FlowField {
        FlowField::new(
            &self.moments,
            &self.scene.units,
            &self.scene.geometry,
            self.time_s(),
        )
    }

    /// Stability checks on the current state: the fluid (NaN, density, Mach) and the cells
    /// (non-finite or in-wall nodes, overlapping cells). Recomputes the moments.
    pub fn check(&mut self) -> Option<Divergence> {
        self.update_moments();
        let max_mach = self.scene.case.monitor.max_mach;
        let fluid = observe::check_stability(&self.moments, &self.scene.geometry, max_mach);
        let cell = self
            .cells()
            .and_then(|cells| cells.check_walls().or_else(|| cells.check_overlap()));
        match (fluid, cell) {
            (f, None) => f,
            (None, Some(c)) => Some(Divergence {
                reason: c.reason,
                at_m: c.at_m.map(|p| (p[0], p[1])),
            }),
            // A membrane that blew up between two checks drags the fluid with it: name the
            // cells first, and keep where the fluid failed.
            (Some(f), Some(c)) => Some(Divergence {
                reason: format!("{}; the fluid too: {}", c.reason, f.reason),
                at_m: c.at_m.map(|p| (p[0], p[1])).or(f.at_m),
            }),
        }
    }

    /// A spring stretched beyond `monitor.max_stretch` rest lengths: the membrane has left the
    /// range its Hookean springs model, though nothing has blown up. Checked after
    /// [`Simulation::check`], whose failures come first.
    pub fn over_stretched(&self) -> Option<Divergence> {
        let cells = self.cells()?;
        let f = cells.check_stretch(self.scene.case.monitor.max_stretch)?;
        Some(Divergence {
            reason: f.reason,
            at_m: f.at_m.map(|p| (p[0], p[1])),
        })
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
            self.update_moments();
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
