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
            // Half-way walls: their exact mass conservation is part of what is checked.
            boundary: Some(rbcflow::case::WallRule::HalfWay),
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

/// The asymmetric bifurcation at dx = 0.5 um against the committed finite-element solution
/// (validation/ns_reference, Taylor-Hood, h = 0.25 um): half-way bounce-back within its
/// first-order staircase error, Bouzidi several times closer.
#[test]
fn asymmetric_bifurcation_matches_the_fem_reference() {
    use rbcflow::case::WallRule;
    use rbcflow::study::compare;
    let reference = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("validation/ns_reference/asym_h0.25_profiles.csv");
    let fem = compare::load_reference(&reference, None).expect("the FEM reference is committed");
    assert!(
        fem.fluxes.is_some(),
        "the FEM fluxes are committed beside the profiles"
    );
    let run = |rule: WallRule| {
        let sc = scene(
            "empty_asymmetric.ron",
            Overrides {
                dx_m: Some(0.5e-6),
                boundary: Some(rule),
                ..Default::default()
            },
        );
        let dir = std::env::temp_dir().join(format!(
            "rbcflow_fem_{}_{}",
            std::process::id(),
            rule.name()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let opts = rbcflow::run::RunOptions {
            out_dir: dir.clone(),
            ..Default::default()
        };
        let s = rbcflow::run::run(sc, &opts).unwrap();
        assert_eq!(s.reason, "steady_state");
        let c = compare::compare(&fem, &compare::load_side(&dir).unwrap(), "fem", "lbm");
        let f = c.fluxes.clone().unwrap();
        let parent_l2 = c
            .stations
            .iter()
            .find(|s| s.station == "parent")
            .unwrap()
            .l2_rel;
        println!(
            "{}: parent flux {:+.3e}, flow ratio {:+.3e}, parent profile L2 {:.2e}",
            rule.name(),
            f.parent_rel,
            f.flow_ratio_rel,
            parent_l2
        );
        (f.parent_rel.abs(), f.flow_ratio_rel.abs(), parent_l2)
    };
    let (hw_q, hw_r, hw_p) = run(WallRule::HalfWay);
    let (bz_q, bz_r, bz_p) = run(WallRule::Bouzidi);
    // Measured: half-way -1.26 % / +1.18 % / 7.8e-3, Bouzidi +0.11 % / -0.15 % / 1.7e-4.
    assert!(hw_q < 0.02 && hw_r < 0.02 && hw_p < 0.015);
    assert!(bz_q < 0.003 && bz_r < 0.004 && bz_p < 1e-3);
    assert!(bz_q < hw_q / 3.0 && bz_r < hw_r / 3.0 && bz_p < hw_p / 3.0);
}
