//! Conservation and determinism of the fluid kernel.

mod common;

use common::poiseuille;
use rbcflow::case::Overrides;
use rbcflow::lattice::simd::Simd;
use rbcflow::lattice::{CollisionKind, Storage};
use rbcflow::sim::Simulation;

/// Deterministic pseudo-random numbers in [-1, 1) (a 64-bit LCG; no RNG crate needed here).
fn noise(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// Fill every fluid node with a random density and velocity perturbation.
fn perturb<T: Storage>(sim: &mut Simulation<T>, seed: u64) {
    let mut s = seed;
    let f = sim.force();
    let solid = sim.scene().geometry.solid_slice().to_vec();
    for (idx, _) in solid.iter().enumerate().filter(|(_, s)| !**s) {
        let (d, ux, uy) = (
            1e-3 * noise(&mut s),
            1e-2 * noise(&mut s),
            1e-2 * noise(&mut s),
        );
        sim.fluid_mut().set_node(idx, d, ux, uy, f.fx, f.fy);
    }
}

#[test]
fn mass_is_conserved_in_a_periodic_box_with_walls() {
    for c in [CollisionKind::Bgk, CollisionKind::Trt] {
        let mut sim = Simulation::<f64>::new(poiseuille(0.5e-6, 0.7, c));
        perturb(&mut sim, 7);
        let m0 = sim.mass();
        sim.advance(5000);
        let drift = (sim.mass() - m0) / m0;
        assert!(drift.abs() < 1e-13, "{c:?}: mass drift {drift:e}");
    }
}

#[test]
fn mass_is_conserved_in_the_bifurcation() {
    let sc = common::scene(
        "empty_asymmetric.ron",
        Overrides {
            dx_m: Some(1e-6),
            boundary: Some(rbcflow::case::WallRule::HalfWay),
            ..Default::default()
        },
    );
    let mut sim = Simulation::<f64>::new(sc);
    perturb(&mut sim, 11);
    let m0 = sim.mass();
    sim.advance(3000);
    let drift = (sim.mass() - m0) / m0;
    assert!(drift.abs() < 1e-13, "mass drift {drift:e}");
}

/// Cell-free runs fuse steps (temporal blocking) with the bits of single steps: the empty
/// asymmetric bifurcation with its Bouzidi walls, perturbed, advanced in uneven chunks (as
/// the run loop's observers do) at depths 1 (none), 2, 4 and 8, in f64 and f32, ends in the
/// same state at every depth. (The mass tests above run through the fused path too.)
#[test]
fn fused_steps_change_no_bit_of_a_run() {
    fn run<T: Storage>(depth: usize) -> Vec<u64> {
        let sc = common::scene_at("empty_asymmetric.ron", 0.5e-6);
        let mut sim = Simulation::<T>::new(sc);
        sim.fluid_mut().set_fused_steps(Some(depth));
        perturb(&mut sim, 5);
        for n in [1, 7, 2, 13, 4, 30, 3] {
            sim.advance(n);
        }
        assert_eq!(sim.steps(), 60);
        sim.fluid()
            .populations()
            .iter()
            .map(|x| x.to_f64().to_bits())
            .collect()
    }
    let one = run::<f64>(1);
    for depth in [2, 4, 8] {
        assert!(run::<f64>(depth) == one, "depth {depth}");
    }
    assert!(run::<f32>(4) == run::<f32>(1), "f32");
}

/// The moments reproduce what `set_node` put in, force correction included.
#[test]
fn set_node_round_trips_through_the_moments() {
    let mut sim = Simulation::<f64>::new(poiseuille(1e-6, 1.0, CollisionKind::Trt));
    let f = sim.force();
    let idx = 5 * sim.scene().grid().nx;
    sim.fluid_mut().set_node(idx, 2e-3, 0.01, -0.02, f.fx, f.fy);
    let m = sim.moments();
    assert!((m.drho[idx] - 2e-3).abs() < 1e-15);
    assert!((m.ux[idx] - 0.01).abs() < 1e-15);
    assert!((m.uy[idx] + 0.02).abs() < 1e-15);
}

fn state_after<T: Storage>(threads: usize, steps: u64) -> Vec<T> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let sc = common::scene_at("empty_symmetric.ron", 1e-6);
        let mut sim = Simulation::<T>::new(sc);
        perturb(&mut sim, 3);
        sim.advance(steps);
        sim.fluid().populations()
    })
}

/// Rows are updated independently and reductions run in row order, so the state is
/// bit-for-bit the same for any thread count.
#[test]
fn results_do_not_depend_on_the_thread_count() {
    let a = state_after::<f64>(1, 400);
    let b = state_after::<f64>(2, 400);
    let c = state_after::<f64>(3, 400);
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(a.iter().zip(&c).all(|(x, y)| x.to_bits() == y.to_bits()));
    let a = state_after::<f32>(1, 400);
    let b = state_after::<f32>(2, 400);
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
}

/// The velocity the kernel hands out during a step is the one the moments of the stored
/// post-collision state give afterwards (both force-corrected with the same force).
#[test]
fn kernel_velocity_matches_the_moments() {
    use rbcflow::lattice::{Fluid, StreamPlan, Trt, UniformForce, VelocityField};
    let sc = common::scene_at("empty_asymmetric.ron", 1e-6);
    let g = sc.grid();
    let plan = StreamPlan::new(sc.geometry.solid_slice(), g.nx, g.ny);
    let mut fluid = Fluid::<f64>::at_rest(plan);
    let force = UniformForce {
        fx: sc.force_lat,
        fy: 0.0,
    };
    let coll = Trt::new(1.0, 3.0 / 16.0);
    for _ in 0..200 {
        fluid.step(&coll, &force);
    }
    let n = g.nodes();
    let (mut ux, mut uy) = (vec![0.0; n], vec![0.0; n]);
    fluid.step_with(&coll, &force, &VelocityField::new(&mut ux, &mut uy));
    let mut m = rbcflow::lattice::Moments::zeros(n);
    fluid.moments(&force, &mut m);
    let umax = m.ux.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    for k in 0..n {
        assert!((ux[k] - m.ux[k]).abs() <= 1e-14 * umax, "node {k}");
        assert!((uy[k] - m.uy[k]).abs() <= 1e-14 * umax, "node {k}");
    }
}

/// Run `steps` steps of a perturbed asymmetric bifurcation with a uniform force (no
/// velocity kept) or with a per-node force field and the velocity written out (the IB path),
/// under the given streaming scheme, with half-way or (`bouzidi`) interpolated walls.
/// Returns the populations, moments and last velocities.
fn streamed<T: Storage>(
    streaming: rbcflow::lattice::Streaming,
    field: bool,
    steps: usize,
    bouzidi: bool,
) -> (Vec<T>, Vec<f64>, Vec<f64>) {
    streamed_band::<T>(streaming, field, None, steps, Simd::active(), bouzidi)
}

/// The lattice [`streamed_band`] runs on: the asymmetric bifurcation at dx = 1 um.
fn streamed_scene() -> rbcflow::case::Scene {
    common::scene_at("empty_asymmetric.ron", 1e-6)
}

/// [`streamed`], with `band = Some(flag)`: the force field is zero outside the middle third of
/// the rows, and with `flag` the kernel is told so (the rows outside are flagged as feeling
/// the drive alone, and their velocities as not wanted), as the IB step tells it. With
/// `bouzidi` the walls are interpolated (Bouzidi) instead of half-way.
fn streamed_band<T: Storage>(
    streaming: rbcflow::lattice::Streaming,
    field: bool,
    band: Option<bool>,
    steps: usize,
    simd: Simd,
    bouzidi: bool,
) -> (Vec<T>, Vec<f64>, Vec<f64>) {
    use rbcflow::lattice::{FieldForce, Fluid, StreamPlan, Trt, UniformForce, VelocityField};
    let sc = streamed_scene();
    let g = sc.grid();
    let solid = sc.geometry.solid_slice();
    let plan = StreamPlan::new(solid, g.nx, g.ny);
    let mut fluid = Fluid::<T>::with_streaming(plan, streaming);
    fluid.set_simd(simd);
    if bouzidi {
        let f = rbcflow::lattice::bouzidi::link_fractions(fluid.plan(), &g, &sc.case.geometry);
        fluid.set_link_fractions(f);
    }
    let n = g.nodes();
    let mut s = 5;
    for idx in (0..n).filter(|&k| !solid[k]) {
        let (d, ux, uy) = (
            1e-3 * noise(&mut s),
            1e-2 * noise(&mut s),
            1e-2 * noise(&mut s),
        );
        fluid.set_node(idx, d, ux, uy, sc.force_lat, 0.0);
    }
    let uniform = UniformForce {
        fx: sc.force_lat,
        fy: 0.0,
    };
    let mut fx: Vec<f64> = (0..n).map(|_| 1e-5 * noise(&mut s)).collect();
    let mut fy: Vec<f64> = (0..n).map(|_| 1e-5 * noise(&mut s)).collect();
    let in_band: Vec<bool> = (0..g.ny)
        .map(|j| 3 * j >= g.ny && 3 * j < 2 * g.ny)
        .collect();
    if band.is_some() {
        for k in 0..n {
            if !in_band[k / g.nx] {
                fx[k] = 0.0;
                fy[k] = 0.0;
            }
        }
    }
    let flags = (band == Some(true)).then_some(&in_band[..]);
    let coll = Trt::new(0.9, 3.0 / 16.0);
    let (mut ux, mut uy) = (vec![0.0; n], vec![0.0; n]);
    for _ in 0..steps {
        if field {
            let f = FieldForce {
                uniform,
                fx: &fx,
                fy: &fy,
                base: 0,
                rows: flags,
                cols: None,
            };
            let mut vel = VelocityField::new(&mut ux, &mut uy);
            if let Some(rows) = flags {
                vel = vel.only_rows(rows);
            }
            fluid.step_with(&coll, &f, &vel);
        } else {
            fluid.step(&coll, &uniform);
        }
    }
    let mut m = rbcflow::lattice::Moments::zeros(n);
    fluid.moments(&uniform, &mut m);
    m.ux.extend_from_slice(&ux);
    m.uy.extend_from_slice(&uy);
    (fluid.populations(), m.ux, m.uy)
}

/// The in-place (AA) kernel computes the same numbers as the two-grid kernel, to the last
/// bit, after odd and even step counts, with a uniform force and with the IB force field,
/// with half-way and with Bouzidi walls, in both precisions; and it conserves mass as
/// exactly.
#[test]
fn in_place_streaming_equals_two_grid_streaming() {
    use rbcflow::lattice::Streaming::{InPlace, TwoGrid};
    fn same<T: Storage>(a: &[T], b: &[T]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| x.to_f64().to_bits() == y.to_f64().to_bits())
    }
    for bz in [false, true] {
        for field in [false, true] {
            for steps in [1, 2, 7, 40] {
                let what = format!("field {field}, {steps} steps, Bouzidi {bz}");
                let (pa, ua, va) = streamed::<f64>(InPlace, field, steps, bz);
                let (pb, ub, vb) = streamed::<f64>(TwoGrid, field, steps, bz);
                assert!(same(&pa, &pb), "f64 populations, {what}");
                assert!(same(&ua, &ub) && same(&va, &vb), "f64 velocity, {what}");
                let (pa, ua, _) = streamed::<f32>(InPlace, field, steps, bz);
                let (pb, ub, _) = streamed::<f32>(TwoGrid, field, steps, bz);
                assert!(same(&pa, &pb), "f32 populations, {what}");
                assert!(same(&ua, &ub), "f32 velocity, {what}");
            }
        }
    }
    // And the comparison can fail: one step more is a different state, and Bouzidi walls
    // are not half-way ones.
    let (pa, _, _) = streamed::<f64>(InPlace, false, 7, false);
    let (pb, _, _) = streamed::<f64>(TwoGrid, false, 8, false);
    assert!(!same(&pa, &pb));
    let (pb, _, _) = streamed::<f64>(InPlace, false, 7, true);
    assert!(!same(&pa, &pb));
}

/// The rows an IB step flags as free of cells (no field force, no velocity wanted) take the
/// cell-free path of the in-place kernel, with the same populations to the last bit as when
/// every row takes the field path, and the same velocities in the rows that want them; the
/// other rows' velocities are left untouched, which shows that the plain path ran.
#[test]
fn rows_without_cells_take_the_cell_free_path_with_the_same_bits() {
    use rbcflow::lattice::Streaming::InPlace;
    fn check<T: Storage>(steps: usize) {
        let bits = |v: &[T]| v.iter().map(|x| x.to_f64().to_bits()).collect::<Vec<_>>();
        let run =
            |flag| streamed_band::<T>(InPlace, true, Some(flag), steps, Simd::active(), false);
        let ((pa, ua, va), (pb, ub, vb)) = (run(true), run(false));
        assert_eq!(bits(&pa), bits(&pb), "populations, {steps} steps");
        let sc = streamed_scene();
        let g = sc.grid();
        let solid = sc.geometry.solid_slice();
        let n = g.nodes();
        // `streamed` appends the kernel's velocities after the moments' n entries.
        let (mut wanted, mut skipped) = (0, 0);
        for k in (0..n).filter(|&k| !solid[k]) {
            let j = k / g.nx;
            let (a, b) = ((ua[n + k], va[n + k]), (ub[n + k], vb[n + k]));
            if 3 * j >= g.ny && 3 * j < 2 * g.ny {
                assert_eq!(a, b, "velocity at node {k}, {steps} steps");
                wanted += 1;
            } else {
                assert_eq!(a, (0.0, 0.0), "node {k} outside the band was written");
                assert_ne!(b, (0.0, 0.0));
                skipped += 1;
            }
        }
        assert!(wanted > 0 && skipped > 0);
    }
    for steps in [1, 2, 7] {
        check::<f64>(steps);
        check::<f32>(steps);
    }
}

/// The kernels compiled for each instruction set this CPU has (none, AVX2, AVX-512) compute
/// the same bits: both streaming schemes, without the IB force field, with it everywhere and
/// with it in a band of flagged rows, both precisions, after odd and even step counts.
#[test]
fn every_instruction_set_computes_the_same_bits() {
    use rbcflow::lattice::Streaming::{InPlace, TwoGrid};
    fn bits<T: Storage>(r: &(Vec<T>, Vec<f64>, Vec<f64>)) -> Vec<u64> {
        let p = r.0.iter().map(|x| x.to_f64().to_bits());
        p.chain(r.1.iter().chain(&r.2).map(|x| x.to_bits()))
            .collect()
    }
    let levels: Vec<Simd> = [Simd::Avx2, Simd::Avx512]
        .into_iter()
        .filter(|&s| s <= Simd::detected())
        .collect();
    println!("compared with generic code: {levels:?}");
    // No force field; the field everywhere; the field in a band of rows, the others flagged
    // as the IB step flags them (the cell-free path).
    let forces = [(false, None), (true, None), (true, Some(true))];
    for streaming in [InPlace, TwoGrid] {
        for (field, band) in forces {
            for steps in [1, 2, 7] {
                for bz in [false, true] {
                    let run64 =
                        |p| bits(&streamed_band::<f64>(streaming, field, band, steps, p, bz));
                    let run32 =
                        |p| bits(&streamed_band::<f32>(streaming, field, band, steps, p, bz));
                    let (f64_ref, f32_ref) = (run64(Simd::Generic), run32(Simd::Generic));
                    for &simd in &levels {
                        let what = format!(
                            "{streaming:?}, field {field} {band:?}, {steps} steps, Bouzidi {bz}"
                        );
                        assert!(run64(simd) == f64_ref, "f64, {what}, {simd:?}");
                        assert!(run32(simd) == f32_ref, "f32, {what}, {simd:?}");
                    }
                }
            }
        }
    }
}
