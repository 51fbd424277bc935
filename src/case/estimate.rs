//! Estimates made before a run: its peak memory, the memory available, its wall time on one
//! thread of the benchmark machine, and the [`Estimate`] of a scene (velocity, Mach and
//! Reynolds numbers, steps).

use super::scene::Scene;
use super::schema::{StopSpec, WallRule};
use super::units;
use crate::lattice::Precision;
use serde::Serialize;

impl Scene {
    /// Estimates made before running.
    pub fn estimate(&self) -> Estimate {
        let w = self.geometry.widest_cross_section_m();
        let mu = self.case.fluid.viscosity_pa_s;
        let nu = mu / self.case.fluid.density_kg_m3;
        let g = self.case.drive.pressure_gradient_pa_m.abs();
        // Plane Poiseuille peak in the widest cross-section, plus the faster moving wall (the
        // Couette part never exceeds it): an upper bound for these scenes.
        let walls = &self.case.walls;
        let wall_m_s = walls
            .top_velocity_m_s
            .0
            .abs()
            .max(walls.bottom_velocity_m_s.0.abs());
        let u_max_m_s = g * w * w / (8.0 * mu) + wall_m_s;
        let u_lat = self.units.velocity_to_lat(u_max_m_s);
        let end_s = match self.case.stop {
            StopSpec::Time { end_s } => end_s,
            StopSpec::AllCellsPassed { max_time_s }
            | StopSpec::AllCellsTransited { max_time_s }
            | StopSpec::MeasuredPassages { max_time_s, .. } => max_time_s,
            StopSpec::SteadyState {
                tolerance_per_s,
                max_time_s,
            } => {
                // The slowest viscous mode of the typical channel section decays at rate
                // lambda = nu pi^2 / w^2; from rest the relative change rate is about
                // lambda exp(-lambda t), which reaches the tolerance at ln(lambda/tol)/lambda.
                let wt = self.geometry.typical_cross_section_m();
                let lambda = nu * std::f64::consts::PI.powi(2) / (wt * wt);
                let t = (lambda / tolerance_per_s).max(1.0).ln() / lambda;
                t.min(max_time_s)
            }
        };
        let steps = self.units.steps_for(end_s);
        let fluid = self.geometry.fluid_nodes();
        let nodes = self.grid().nodes();
        let bytes = memory_estimate_bytes(nodes as f64, self.case.lattice.precision) as usize;
        Estimate {
            u_max_m_s,
            u_max_lat: u_lat,
            mach: units::mach(u_lat),
            reynolds: u_max_m_s * w / nu,
            end_s,
            steps,
            fluid_nodes: fluid,
            box_nodes: nodes,
            fluid_updates: steps as f64 * fluid as f64,
            memory_bytes: bytes,
            wall_s_one_thread: one_thread_wall_s(
                steps,
                fluid,
                self.cells.as_ref().map_or(0, |c| c.node_count()),
                self.case.lattice.precision,
                self.case.lattice.boundary,
            ),
        }
    }
}

/// Peak memory of a run on `nodes` lattice nodes, in bytes (an upper estimate): two population
/// grids (the two-grid kernel's pair, or the in-place kernel's one array and the copy a
/// checkpoint or digest makes), the moments (3 f64), the IB force and velocity fields and the wall distance (5 f64),
/// and an output snapshot in flight (SI fields and the serialised VTK text, about 12 f64),
/// plus the mask and plan.
pub fn memory_estimate_bytes(nodes: f64, precision: Precision) -> f64 {
    nodes * (2.0 * 9.0 * precision.bytes() as f64 + (3.0 + 5.0 + 12.0) * 8.0 + 2.0)
}

/// Memory this process may use: `RBCFLOW_MEMORY_LIMIT_BYTES` if set, else the kernel's
/// `MemAvailable`; `None` where neither is known (then nothing is refused).
pub fn available_memory_bytes() -> Option<u64> {
    if let Some(v) = std::env::var_os("RBCFLOW_MEMORY_LIMIT_BYTES") {
        return v.to_str().and_then(|s| s.trim().parse().ok());
    }
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Fluid-node updates per second (millions) of one thread on this project's 2-core benchmark
/// machine, for the wall-time estimate before a run, by wall rule and precision: `[half-way
/// f64, half-way f32, Bouzidi f64, Bouzidi f32]`. Scenes without cells:
/// `rbcflow bench --threads 1 --only bifurcation_asym` and `--only bifurcation_asym_bouzidi`,
/// the steps fused at the default depth (medians of 3 rounds, at commit 1c8aab4). Larger
/// lattices fuse more steps per sweep and can run faster than this.
pub const ONE_THREAD_FLUID_MLUPS: [f64; 4] = [271.0, 421.0, 254.0, 379.0];
/// The same with cells: one step per sweep, the lattice also reading the spread forces and
/// writing the velocity the cells interpolate. The half-way figures are the lattice part of
/// `rbcflow bench --threads 1 --only hct32_asym` (its step time times 1 - ib_fraction, over
/// its fluid nodes; medians of the same 3 rounds), the Bouzidi ones those times the
/// Bouzidi / half-way ratio of the cell-free scenes run one step per sweep
/// (`RBCFLOW_FUSED_STEPS=1`: 0.945 in f64, 0.918 in f32).
pub const ONE_THREAD_FLUID_MLUPS_WITH_CELLS: [f64; 4] = [185.0, 227.0, 175.0, 208.0];
/// Immersed-boundary work per membrane node and step on one thread (membrane and contact
/// forces, weights, spreading, interpolation, moving): hct32_asym's IB share in the same runs
/// (ib_fraction times the step time over its 6080 nodes: 70 ns in f64, 68 in f32).
pub const ONE_THREAD_IB_NS_PER_NODE: f64 = 70.0;

/// One thread's wall time for `steps` steps of `fluid` fluid nodes and `membrane_nodes`
/// membrane nodes, with the given kernel: the cell-free rates without membrane nodes, the
/// rates with cells plus the IB work with them.
pub fn one_thread_wall_s(
    steps: u64,
    fluid: usize,
    membrane_nodes: usize,
    precision: Precision,
    boundary: WallRule,
) -> f64 {
    let k = match (boundary, precision) {
        (WallRule::HalfWay, Precision::F64) => 0,
        (WallRule::HalfWay, Precision::F32) => 1,
        (WallRule::Bouzidi, Precision::F64) => 2,
        (WallRule::Bouzidi, Precision::F32) => 3,
    };
    let mlups = if membrane_nodes == 0 {
        ONE_THREAD_FLUID_MLUPS[k]
    } else {
        ONE_THREAD_FLUID_MLUPS_WITH_CELLS[k]
    };
    steps as f64
        * (fluid as f64 / (mlups * 1e6) + membrane_nodes as f64 * ONE_THREAD_IB_NS_PER_NODE * 1e-9)
}

/// What a run is expected to cost and reach, before it starts.
#[derive(Clone, Debug, Serialize)]
pub struct Estimate {
    /// Plane-Poiseuille peak velocity of the widest cross-section.
    pub u_max_m_s: f64,
    pub u_max_lat: f64,
    pub mach: f64,
    /// `u_max w / nu` with `w` the widest cross-section.
    pub reynolds: f64,
    /// Physical time the run is expected to reach (steady state: an estimate).
    pub end_s: f64,
    pub steps: u64,
    pub fluid_nodes: usize,
    pub box_nodes: usize,
    pub fluid_updates: f64,
    pub memory_bytes: usize,
    /// Expected wall time on one thread of the benchmark machine ([`one_thread_wall_s`]).
    pub wall_s_one_thread: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_time_estimate_follows_the_kernel_and_the_cells() {
        let t = |m, p, b| one_thread_wall_s(1000, 50_000, m, p, b);
        let base = t(0, Precision::F64, WallRule::HalfWay);
        // 1000 steps of 50 000 nodes at the cell-free half-way f64 rate.
        assert!((base - 1000.0 * 50_000.0 / (ONE_THREAD_FLUID_MLUPS[0] * 1e6)).abs() < 1e-12);
        assert!(t(0, Precision::F32, WallRule::HalfWay) < base);
        assert!(t(0, Precision::F64, WallRule::Bouzidi) > base);
        // With 608 membrane nodes the lattice runs at the rate with cells, and the nodes add
        // 1000 x 608 x the IB cost per node.
        let with_cells = t(608, Precision::F64, WallRule::HalfWay);
        let lattice = 1000.0 * 50_000.0 / (ONE_THREAD_FLUID_MLUPS_WITH_CELLS[0] * 1e6);
        let cells = with_cells - lattice;
        assert!((cells - 1000.0 * 608.0 * ONE_THREAD_IB_NS_PER_NODE * 1e-9).abs() < 1e-12);
        assert!(lattice > base, "the lattice costs more per step with cells");
        for k in 0..4 {
            assert!(ONE_THREAD_FLUID_MLUPS_WITH_CELLS[k] < ONE_THREAD_FLUID_MLUPS[k]);
        }
    }
}
