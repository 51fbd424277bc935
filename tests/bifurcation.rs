//! The empty bifurcations at dx = 0.5 um: symmetry, the flux ratio, and mass conservation.

mod common;

use common::scene;
use rbcflow::case::Overrides;
use rbcflow::sim::Simulation;

fn steady_fluxes(case: &str) -> (rbcflow::observe::Fluxes, f64) {
    let sc = scene(
        case,
        Overrides {
            dx_m: Some(0.5e-6),
            ..Default::default()
        },
    );
    let mut sim = Simulation::<f64>::new(sc);
    let r = sim.run_to_steady(0.1, 1e-5, 5e-3);
    assert!(r < 0.1, "{case} did not reach steady state: change {r:e}/s");
    let f = sim.flow_field();
    (
        f.fluxes(&sim.scene().case.observe.flux),
        sim.mass_drift_rel(),
    )
}

#[test]
fn symmetric_branches_carry_equal_flux() {
    let (f, drift) = steady_fluxes("empty_symmetric.ron");
    let rel = (f.upper - f.lower).abs() / f.upper.abs();
    assert!(
        rel < 1e-10,
        "upper {:e} lower {:e}: {rel:e}",
        f.upper,
        f.lower
    );
    // The two halves carry the parent flux (to the quadrature error of two different columns).
    assert!(((f.upper + f.lower) / f.parent - 1.0).abs() < 2e-3);
    assert!(drift.abs() < 1e-12, "mass drift {drift:e}");
}

#[test]
fn asymmetric_flux_ratio_is_the_papers() {
    let (f, drift) = steady_fluxes("empty_asymmetric.ron");
    // The paper: "about 4:1 to 8:1" (parent over the smaller, upper branch).
    let ratio = f.parent / f.upper;
    println!("parent / upper = {ratio}");
    assert!((4.0..=8.0).contains(&ratio), "flux ratio {ratio}");
    assert!(f.lower > f.upper);
    assert!(drift.abs() < 1e-12, "mass drift {drift:e}");
}
