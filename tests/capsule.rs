//! The capsule in shear, CI-sized: a ring without membrane forces is a material curve of the
//! Couette flow, and the capsule at Ca = 0.1 on the coarse lattice deforms as the independent
//! boundary-integral solution of the same membrane says (validation/capsule_bim.py).

mod common;

use common::*;
use rbcflow::case::{Overrides, Scene};
use rbcflow::observe::shape::taylor_and_inclination;
use rbcflow::sim::Simulation;

/// The shipped capsule case at `dx`, until `end_s`.
fn capsule(dx: f64, end_s: f64) -> Scene {
    let text = shipped_text("capsule_shear.ron")
        .replace("end_s: 16.0e-3", &format!("end_s: {end_s:e}"))
        .replace("output: (vtk_every_s: 2.0e-3)", "output: ()");
    scene_from_text(
        &text,
        &Overrides {
            dx_m: Some(dx),
            ..Default::default()
        },
    )
}

/// With its forces off the membrane is a material curve: the exact Couette flow maps the
/// circle affinely, `x -> x + gammadot t (y - y_c)`, so its area stays and its centroid moves
/// with the flow at its height. With Peskin's 4-point kernel, whose first moment vanishes,
/// interpolation is exact for a linear field and every node follows the map to round-off; the
/// paper's cosine kernel has a small first moment that depends on a node's place between the
/// lattice nodes, so its nodes stray (by 0.75 % of r0 over 2 / gammadot here) while the area
/// and the centroid's speed, in which those errors average out, hold to 1e-8.
#[test]
fn a_force_free_ring_is_carried_by_the_shear_as_a_material_curve() {
    use rbcflow::cells::ib::Kernel;
    use rbcflow::cells::membrane::{area, centroid};
    for (kernel, node_tol_m) in [(Kernel::Peskin4, 1e-15), (Kernel::Cosine, 0.01 * 2.8e-6)] {
        let mut scene = capsule(0.5e-6, 1.0e-3);
        scene.cells.as_mut().unwrap().kernel = kernel;
        // 3 um above the centreline, where the flow runs at gammadot * 3 um = 7.5 mm/s.
        for c in &mut scene.cells.as_mut().unwrap().cells {
            c.params.k_l = 0.0;
            c.params.k_b = 0.0;
            c.params.k_s = 0.0;
            for p in &mut c.pos {
                p[1] += 3e-6;
            }
        }
        let units = scene.units;
        let gamma = 2500.0;
        let mut sim = Simulation::<f64>::new(scene);
        let y0 = centroid(&sim.cells().unwrap().cells[0].pos)[1];
        // The flow starts at rest: let it settle to the Couette profile first (the ring
        // rides along meanwhile), then follow the ring over 2 / gammadot.
        settle(&mut sim, 200, 1e-13, 200_000);
        let start = sim.cells().unwrap().cells[0].pos.clone();
        let (cs, a0) = (centroid(&start), area(&start));
        let steps = units.steps_for(2.0 / gamma);
        sim.advance(steps);
        let t = steps as f64 * units.dt_s;
        let pos = &sim.cells().unwrap().cells[0].pos;
        let want: Vec<[f64; 2]> = (start.iter())
            .map(|p| [p[0] + gamma * t * (p[1] - 28e-6), p[1]])
            .collect();
        let worst = (pos.iter().zip(&want))
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .fold(0.0, f64::max);
        assert!(
            worst < node_tol_m,
            "{kernel:?}: a node is {worst:e} m off the map"
        );
        let drift = area(pos) / a0 - 1.0;
        assert!(drift.abs() < 1e-7, "{kernel:?}: area drift {drift:e}");
        let c1 = centroid(pos);
        let vx = (c1[0] - cs[0]) / t;
        let u = gamma * (cs[1] - 28e-6);
        assert!(
            (vx / u - 1.0).abs() < 1e-8,
            "{kernel:?}: centroid at {vx}, flow {u} m/s"
        );
        assert!(
            (c1[1] - y0).abs() < 1e-12,
            "{kernel:?}: the centroid left its line"
        );
        let (d, _) = taylor_and_inclination(pos);
        assert!(d > 0.3, "the ring was sheared: D {d}");
    }
}

/// The boundary-integral solution of the same membrane in unbounded Stokes shear, Ca = 0.1,
/// s* = 1 (`python3 validation/capsule_bim.py --ca 0.1`: D = 0.4641, inclination 22.16
/// degrees). On the coarse lattice (dx = 0.5 um, the capsule 11 spacings across) the LBM
/// capsule's D is about 3 % low (validation/capsule.md measures it, and the shipped dx =
/// 0.25 um); this holds it within 4 % and the inclination within 1 degree over the second
/// half of 40 / gammadot.
#[test]
fn the_capsule_at_ca_0_1_deforms_as_the_stokes_reference_on_the_coarse_lattice() {
    const D_BIM: f64 = 0.4641;
    const INCL_BIM_DEG: f64 = 22.16;
    let out = fresh_tmp("capsule", "coarse");
    std::fs::create_dir_all(&out).unwrap();
    let s = rbcflow::run::run(
        capsule(0.5e-6, 16.0e-3),
        &rbcflow::run::RunOptions {
            out_dir: out.clone(),
            threads: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let c = s.cells.as_ref().unwrap();
    assert!((c.capillary_number.unwrap() - 0.1).abs() < 1e-3);
    let shape = c.shape.as_ref().expect("one cell records its shape");
    assert_eq!(shape.motion, "tank_treading");
    let d = shape.taylor_deformation;
    assert!((d / D_BIM - 1.0).abs() < 0.04, "D {d} against {D_BIM}");
    let incl = shape.inclination_deg;
    assert!((incl - INCL_BIM_DEG).abs() < 1.0, "{incl} degrees");
    assert!(
        c.area_drift_max_rel < 2e-3,
        "area drift {}",
        c.area_drift_max_rel
    );
    assert!(out.join("cells_shape.csv").is_file());
    std::fs::remove_dir_all(&out).unwrap();
}

/// Moving walls and a recorded shape change nothing between thread counts: the same bits,
/// the same shape series.
#[test]
fn the_capsule_run_does_not_depend_on_the_thread_count() {
    let dir = fresh_tmp("capsule", "threads");
    let text = shipped_text("capsule_shear.ron")
        .replace("end_s: 16.0e-3", "end_s: 4.0e-4")
        .replace("output: (vtk_every_s: 2.0e-3)", "output: ()");
    let case = write_case(&dir, "capsule.ron", &text);
    let (a, b) = (dir.join("t1"), dir.join("t2"));
    for (out, t) in [(&a, "1"), (&b, "2")] {
        let o = run_case(&case, out, &["--dx", "0.5e-6", "--threads", t]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(summary(&a)["state_digest"], summary(&b)["state_digest"]);
    let read = |d: &std::path::Path| std::fs::read_to_string(d.join("cells_shape.csv")).unwrap();
    assert_eq!(read(&a), read(&b));
    std::fs::remove_dir_all(&dir).unwrap();
}
