//! Fixed benchmark scenes for `rbcflow bench`: a fixed number of steps after a warm-up,
//! repeated, reporting the median.
//!
//! MLUPS counts box nodes (lbmpy's convention); `fluid_mlups` counts fluid nodes only.

use crate::case::{
    Case, DomainSpec, DriveSpec, FluidSpec, LatticeSpec, MAGIC_POISEUILLE, MonitorSpec,
    ObserveSpec, OutputSpec, Scene, StopSpec, WallRule,
};
use crate::cells::IbPhases;
use crate::geometry::{Region, Shape};
use crate::lattice::{Bgk, Collision, CollisionKind, Precision, Storage, Streaming, Trt};
use crate::sim::Simulation;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// One benchmark result.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRecord {
    pub name: String,
    pub nx: usize,
    pub ny: usize,
    pub precision: String,
    pub threads: usize,
    pub steps: u64,
    /// Median wall time of one repetition of `steps` steps.
    pub seconds: f64,
    pub mlups: f64,
    pub fluid_mlups: f64,
    /// Share of step time in membrane and IB work (0 for cell-free scenes).
    pub ib_fraction: f64,
    /// How many steps one sweep over the lattice advanced (1 unless the scene has no cells
    /// and its steps were fused: [`crate::sim::Simulation::fused_depth`]).
    pub fused_steps: usize,
    /// The instruction set the lattice and IB kernels ran (`crate::lattice::simd`).
    pub simd: String,
    /// Scenes with cells: where the IB share goes, in ns per membrane node and step, from one
    /// more repetition with the phases timed ([`crate::cells::IbPhases`]: the per-cell
    /// phases add up the threads' times, adding the patches is elapsed time, so on several
    /// threads they do not sum to the IB share).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ib_phases_ns_per_node: Option<IbPhases>,
}

/// A benchmark scene.
pub struct BenchScene {
    pub name: &'static str,
    pub case: Case,
    pub steps: u64,
    /// The streaming kernel, if not the default (in place).
    pub streaming: Option<Streaming>,
    /// How many cell-free steps one sweep fuses, if not the default
    /// ([`crate::lattice::Fluid::set_fused_steps`]).
    pub fused_steps: Option<usize>,
}

fn base_case(name: &str, dx_m: f64, size_m: (f64, f64), geometry: Vec<Region>) -> Case {
    Case {
        name: name.into(),
        fluid: FluidSpec {
            density_kg_m3: 1000.0,
            viscosity_pa_s: 1.2e-3,
        },
        lattice: LatticeSpec {
            dx_m,
            tau: 1.0,
            collision: CollisionKind::Bgk,
            trt_magic: MAGIC_POISEUILLE,
            precision: Precision::F64,
            boundary: Default::default(),
        },
        drive: DriveSpec {
            pressure_gradient_pa_m: 1.2e6,
        },
        walls: Default::default(),
        domain: DomainSpec {
            origin_m: (0.0, 0.0),
            size_m,
        },
        geometry,
        stop: StopSpec::Time { end_s: 1.0 },
        monitor: MonitorSpec::default(),
        observe: ObserveSpec {
            stations: vec![],
            flux: Default::default(),
        },
        output: OutputSpec::default(),
        cells: None,
    }
}

/// The fixed scenes, both precisions each.
pub fn scenes() -> Vec<BenchScene> {
    let mut v = Vec::new();
    for p in [Precision::F64, Precision::F32] {
        // 2048 x 2048, every node fluid; the box's y edges are bounce-back walls.
        let dx = 0.25e-6;
        let side = 2048.0 * dx;
        let mut c = base_case(
            "channel_2048",
            dx,
            (side, side),
            vec![Region::Union(Shape::Strip {
                y_min_m: -1.0,
                y_max_m: 1.0,
            })],
        );
        c.lattice.precision = p;
        v.push(BenchScene {
            name: "channel_2048",
            case: c.clone(),
            steps: 20,
            streaming: None,
            fused_steps: None,
        });
        // The same one step per sweep (the in-place kernel unfused, like lbmpy's).
        v.push(BenchScene {
            name: "channel_2048_onestep",
            case: c.clone(),
            steps: 20,
            streaming: None,
            fused_steps: Some(1),
        });
        // The same with the two-grid pull kernel, for the ratio in one run.
        v.push(BenchScene {
            name: "channel_2048_twogrid",
            case: c,
            steps: 20,
            streaming: Some(Streaming::TwoGrid),
            fused_steps: None,
        });
        let mut c = base_case(
            "bifurcation_asym",
            0.25e-6,
            (140e-6, 40e-6),
            crate::geometry::paper_bifurcation(23e-6),
        );
        c.lattice.precision = p;
        v.push(BenchScene {
            name: "bifurcation_asym",
            case: c.clone(),
            steps: 400,
            streaming: None,
            fused_steps: None,
        });
        // The same with interpolated (Bouzidi) walls, the empty cases' default, in place and
        // on two grids.
        c.lattice.boundary = WallRule::Bouzidi;
        v.push(BenchScene {
            name: "bifurcation_asym_bouzidi",
            case: c.clone(),
            steps: 400,
            streaming: None,
            fused_steps: None,
        });
        v.push(BenchScene {
            name: "bifurcation_asym_bouzidi_twogrid",
            case: c,
            steps: 400,
            streaming: Some(Streaming::TwoGrid),
            fused_steps: None,
        });
        // 560 x 160 box, all fluid: the populations fit in cache.
        let mut c = base_case(
            "box_560x160",
            0.25e-6,
            (140e-6, 40e-6),
            vec![Region::Union(Shape::Strip {
                y_min_m: -1.0,
                y_max_m: 1.0,
            })],
        );
        c.lattice.precision = p;
        v.push(BenchScene {
            name: "box_560x160",
            case: c,
            steps: 400,
            streaming: None,
            fused_steps: None,
        });
        // The hematocrit-32 % asymmetric case (80 cells) as shipped, at its default dx.
        let mut c = Case::parse(
            include_str!("../../cases/paper/asym_hct80.ron"),
            "asym_hct80",
        )
        .expect("the shipped asym_hct80 case parses");
        c.name = "hct32_asym".into();
        c.lattice.precision = p;
        c.output = OutputSpec::default();
        v.push(BenchScene {
            name: "hct32_asym",
            case: c,
            steps: 200,
            streaming: None,
            fused_steps: None,
        });
    }
    v
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Wall-clock instrumentation of the step with cells, kept here, where the benchmark asks
/// for it, so that [`Simulation::advance`] reads as the method and reads no clock.
pub struct StepClock {
    /// One counter per lattice row: the nanoseconds each covered row spent summing its force
    /// from the patches in the last step ([`crate::cells::ib::PatchForce`]).
    row_ns: Vec<AtomicU64>,
    /// Wall time in the cells' part of the step (membrane and contact forces, spreading,
    /// interpolation, moving, and the rows' assembly as its threads' time over their number).
    pub ib_seconds: f64,
    /// The rows' assembly from the patches, the threads' time added up (s).
    pub assembly_seconds: f64,
}

impl StepClock {
    /// A clock for a lattice of `ny` rows, at zero.
    pub fn new(ny: usize) -> StepClock {
        StepClock {
            row_ns: (0..ny).map(|_| AtomicU64::new(0)).collect(),
            ib_seconds: 0.0,
            assembly_seconds: 0.0,
        }
    }
}

/// [`Simulation::advance`] by `n` steps, timing each part of a step with cells into
/// `clock`; the same arithmetic in the same order, so the same result to the bit. A cell-free
/// scene is advanced as it is (its steps fused), untimed.
pub fn advance_timed<T: Storage>(sim: &mut Simulation<T>, n: u64, clock: &mut StepClock) {
    if sim.cells().is_none() {
        sim.advance(n);
        return;
    }
    let lat = &sim.scene().case.lattice;
    match lat.collision {
        CollisionKind::Bgk => timed_steps(sim, &Bgk::new(lat.tau), n, clock),
        CollisionKind::Trt => timed_steps(sim, &Trt::new(lat.tau, lat.trt_magic), n, clock),
    }
}

fn timed_steps<T: Storage, C: Collision>(
    sim: &mut Simulation<T>,
    coll: &C,
    n: u64,
    clock: &mut StepClock,
) {
    for _ in 0..n {
        let t0 = Instant::now();
        sim.spread_cell_forces();
        let t1 = Instant::now();
        sim.stream_collide(coll, Some(&clock.row_ns));
        let ns = (clock.row_ns.iter().zip(sim.covered_rows()))
            .filter(|(_, covered)| **covered)
            .map(|(t, _)| t.load(Ordering::Relaxed))
            .sum::<u64>();
        let assembly_s = 1e-9 * ns as f64;
        let t2 = Instant::now();
        sim.move_cells();
        clock.assembly_seconds += assembly_s;
        // The threads' time over their number: the assembly's share of the pass's wall time,
        // if the rows' work is spread evenly.
        clock.ib_seconds += (t1 - t0).as_secs_f64()
            + t2.elapsed().as_secs_f64()
            + assembly_s / rayon::current_num_threads() as f64;
    }
}

/// The cells' phases over `steps` timed steps ([`IbPhases`], seconds summed over the cells
/// or rows, the threads' times added up); `None` for a cell-free scene. Timing reads clocks
/// and changes no result.
pub fn time_ib_phases<T: Storage>(sim: &mut Simulation<T>, steps: u64) -> Option<IbPhases> {
    sim.cells_mut()?.time_phases(true);
    let mut clock = StepClock::new(sim.scene().grid().ny);
    advance_timed(sim, steps, &mut clock);
    let cells = sim.cells_mut().expect("checked");
    let p = IbPhases {
        add_patches: clock.assembly_seconds,
        ..cells.phases()
    };
    cells.time_phases(false);
    Some(p)
}

/// Median wall time of `reps` repetitions of `steps` steps, the median IB share, and for a
/// scene with cells, its IB phases (ns per membrane node and step) over one more repetition.
fn time_scene<T: Storage>(
    scene: Scene,
    b: &BenchScene,
    reps: usize,
) -> (usize, usize, f64, f64, usize, Option<IbPhases>) {
    let steps = b.steps;
    let (nx, ny) = (scene.grid().nx, scene.grid().ny);
    let mut sim = Simulation::<T>::new(scene);
    if let Some(s) = b.streaming {
        sim.fluid_mut().set_streaming(s);
    }
    sim.fluid_mut().set_fused_steps(b.fused_steps);
    let fused = sim.fused_depth();
    let mut clock = StepClock::new(ny);
    advance_timed(&mut sim, (steps / 4).max(2), &mut clock);
    let runs: Vec<(f64, f64)> = (0..reps)
        .map(|_| {
            let ib0 = clock.ib_seconds;
            let t0 = Instant::now();
            advance_timed(&mut sim, steps, &mut clock);
            let t = t0.elapsed().as_secs_f64();
            (t, (clock.ib_seconds - ib0) / t)
        })
        .collect();
    let seconds = median(runs.iter().map(|r| r.0).collect());
    let ib_fraction = median(runs.iter().map(|r| r.1).collect());
    let phases = time_ib_phases(&mut sim, steps).map(|p| {
        let nodes = sim.cells().expect("timed").node_count();
        p.scaled(1e9 / (nodes as f64 * steps as f64))
    });
    (nx, ny, seconds, ib_fraction, fused, phases)
}

/// Run one scene `reps` times in the current rayon pool.
pub fn run_scene(b: &BenchScene, reps: usize) -> BenchRecord {
    let scene = Scene::new(b.case.clone(), "bench").expect("benchmark scenes are valid");
    let fluid = scene.geometry.fluid_nodes() as f64;
    let precision = scene.case.lattice.precision;
    let (nx, ny, seconds, ib_fraction, fused_steps, ib_phases_ns_per_node) = match precision {
        Precision::F32 => time_scene::<f32>(scene, b, reps),
        Precision::F64 => time_scene::<f64>(scene, b, reps),
    };
    let updates = b.steps as f64 / seconds / 1e6;
    BenchRecord {
        name: b.name.into(),
        nx,
        ny,
        precision: precision.name().into(),
        threads: rayon::current_num_threads(),
        steps: b.steps,
        seconds,
        mlups: updates * (nx * ny) as f64,
        fluid_mlups: updates * fluid,
        ib_fraction,
        fused_steps,
        simd: crate::lattice::simd::Simd::active().name().into(),
        ib_phases_ns_per_node,
    }
}
