//! Cells coupled to the fluid: unit consistency, conservation of cell shape, migration.

mod common;

use rbcflow::case::{Case, Scene};
use rbcflow::sim::Simulation;

/// A box of fluid at rest holding one round cell, inflated 1 % in radius beyond its target area,
/// so the area penalty pushes outward with p = k_s (s - s_e) / s_e^2. The fluid pressure inside
/// must exceed the pressure outside by that much (Laplace's law for the penalty; the stretch
/// and bending contributions are a thousand times smaller here). This checks the chain of units
/// from the membrane energy (J/m) through spreading (N/m^3) to the lattice.
#[test]
fn penalty_pressure_appears_in_the_fluid() {
    let text = r#"Case(
        name: "laplace",
        fluid: (density_kg_m3: 1000.0, viscosity_pa_s: 1.2e-3),
        lattice: (dx_m: 0.25e-6, tau: 1.0, collision: Trt),
        drive: (pressure_gradient_pa_m: 0.0),
        domain: (size_m: (16.0e-6, 16.0e-6)),
        geometry: [Union(Box(min_m: (-1.0, -1.0), max_m: (1.0, 1.0)))],
        stop: Time(end_s: 1.0e-5),
        observe: (stations: [], flux: (parent_x_m: 8.0e-6, branch_x_m: 8.0e-6, split_y_m: 8.0e-6)),
        cells: (contact: (enabled: false), files: [(count: 1, gap_m: 1.0e-5, first_x_m: 8.0e-6,
                 y_m: 8.0e-6, reduced_area: 0.98, k_b: 3.0e-13)]),
    )"#;
    let case = Case::parse(text, "laplace").unwrap();
    let scene = Scene::new(case, "laplace").unwrap();
    let mut sim = Simulation::<f64>::new(scene);
    let (s_e, k_s) = {
        let c = &mut sim.cells_mut().unwrap().cells[0];
        let cen = c.centroid();
        for p in &mut c.pos {
            p[0] = cen[0] + 1.01 * (p[0] - cen[0]);
            p[1] = cen[1] + 1.01 * (p[1] - cen[1]);
        }
        (c.params.area_eq_m2, c.params.k_s)
    };
    // Let the acoustic waves die out (about 1/(nu k^2) = 600 steps for the box mode), then
    // compare with the penalty pressure of the area the cell has now.
    sim.advance(4000);
    let s = rbcflow::membrane::area(&sim.cells().unwrap().cells[0].pos);
    let expected = k_s * (s - s_e) / (s_e * s_e);
    let f = sim.flow_field();
    let g = f.grid;
    let p_at = |x: f64, y: f64| {
        let i = ((x / g.dx_m) - 0.5).round() as usize;
        let j = ((y / g.dx_m) - 0.5).round() as usize;
        f.pressure_pa[j * g.nx + i]
    };
    let inside = p_at(8e-6, 8e-6);
    let outside = p_at(1.5e-6, 1.5e-6);
    let jump = inside - outside;
    println!("expected {expected:.4} Pa, lattice jump {jump:.4} Pa");
    assert!(
        (jump / expected - 1.0).abs() < 0.02,
        "jump {jump} vs {expected}"
    );
}
