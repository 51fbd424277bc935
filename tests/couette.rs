//! Moving walls (Ladd's momentum correction on bounce-back): plane Couette flow, linear to
//! round-off; Couette-Poiseuille against its analytic profile, with the observed order of
//! BGK at two resolutions; mass conservation; and the bad inputs refused.

mod common;

use common::*;
use rbcflow::case::WallRule;
use rbcflow::case::{Overrides, Scene};
use rbcflow::lattice::CollisionKind;
use rbcflow::sim::Simulation;

const U_M_S: f64 = 0.01;
const H_M: f64 = 10e-6;

/// The shipped Couette case with a pressure gradient `g` (Pa/m), at `dx`, `tau`, `collision`.
fn couette(g: f64, dx: f64, tau: f64, c: CollisionKind, boundary: WallRule) -> Scene {
    let text = shipped_text("couette.ron").replace(
        "pressure_gradient_pa_m: 0.0",
        &format!("pressure_gradient_pa_m: {g:e}"),
    );
    scene_from_text(
        &text,
        &Overrides {
            dx_m: Some(dx),
            tau: Some(tau),
            collision: Some(c),
            boundary: Some(boundary),
            ..Default::default()
        },
    )
}

/// The analytic profile (m/s) at height y above the bottom wall: Couette plus Poiseuille.
fn exact(y: f64, g: f64) -> f64 {
    let mu = 1.2e-3;
    -U_M_S + 2.0 * U_M_S * y / H_M + g / (2.0 * mu) * y * (H_M - y)
}

/// Steady (to round-off) and the largest error of u_x on column 0 over the scale `U + u_P`.
fn steady_error(scene: Scene, g: f64) -> f64 {
    let mut sim = Simulation::<f64>::new(scene);
    settle(&mut sim, 500, 1e-15, 2_000_000);
    let scene = sim.scene().clone();
    let g_ = scene.grid();
    let vs = scene.units.velocity_scale();
    let m = sim.moments();
    let scale = U_M_S + g * H_M * H_M / (8.0 * 1.2e-3);
    (0..g_.ny)
        .map(|j| {
            let y = g_.y_m(j) - g_.origin_m.1;
            (m.ux[j * g_.nx] * vs - exact(y, g)).abs() / scale
        })
        .fold(0.0, f64::max)
}

#[test]
fn plane_couette_flow_is_linear_to_round_off_with_trt_at_any_tau() {
    for tau in [0.55, 0.8, 1.0, 2.0, 5.0] {
        for magic in [0.1875, 0.25] {
            let mut s = couette(0.0, 0.5e-6, tau, CollisionKind::Trt, WallRule::HalfWay);
            s.case.lattice.trt_magic = magic;
            let s = Scene::new(s.case, "couette").unwrap();
            let e = steady_error(s, 0.0);
            assert!(e < 1e-13, "tau {tau}, Lambda {magic}: error {e:e} of U");
        }
    }
    // BGK too: the profile's second derivative is zero, so the wall lies half-way at any tau.
    let e = steady_error(
        couette(0.0, 0.5e-6, 1.7, CollisionKind::Bgk, WallRule::HalfWay),
        0.0,
    );
    assert!(e < 1e-13, "BGK: {e:e}");
    // Bouzidi walls on the box's edges cut every link half-way: the same rule.
    let e = steady_error(
        couette(0.0, 0.5e-6, 1.0, CollisionKind::Trt, WallRule::Bouzidi),
        0.0,
    );
    assert!(e < 1e-13, "Bouzidi: {e:e}");
}

/// With a pressure gradient the profile is a parabola on the line: TRT at Lambda = 3/16 is
/// exact; BGK at tau = 1 converges at second order (observed between dx = 0.5 and 0.25 um).
#[test]
fn couette_poiseuille_flow_against_the_analytic_profile() {
    let g = 1.2e6;
    let e = steady_error(
        couette(g, 0.5e-6, 1.3, CollisionKind::Trt, WallRule::HalfWay),
        g,
    );
    assert!(e < 1e-13, "TRT: {e:e}");
    let coarse = steady_error(
        couette(g, 0.5e-6, 1.0, CollisionKind::Bgk, WallRule::HalfWay),
        g,
    );
    let fine = steady_error(
        couette(g, 0.25e-6, 1.0, CollisionKind::Bgk, WallRule::HalfWay),
        g,
    );
    let order = (coarse / fine).log2();
    assert!(coarse > 1e-6, "BGK has a wall error to measure: {coarse:e}");
    assert!(
        (order - 2.0).abs() < 0.1,
        "BGK order {order:.3} ({coarse:e} -> {fine:e})"
    );
}

#[test]
fn moving_walls_conserve_mass() {
    let mut sim = Simulation::<f64>::new(couette(
        1.2e6,
        0.5e-6,
        0.8,
        CollisionKind::Trt,
        WallRule::HalfWay,
    ));
    sim.advance(5000);
    let drift = sim.mass_drift_rel();
    assert!(drift.abs() < 1e-14, "mass drift {drift:e}");
}

#[test]
fn bad_wall_velocities_are_refused_naming_the_field() {
    let dir = fresh_tmp("couette", "bad");
    let base = shipped_text("couette.ron");
    let top = "top_velocity_m_s: (0.01, 0.0)";
    for (text, names, says) in [
        (
            base.replace(top, "top_velocity_m_s: (0.01, 0.001)"),
            "walls.top_velocity_m_s",
            "normal component",
        ),
        (
            base.replace(top, "top_velocity_m_s: (inf, 0.0)"),
            "walls.top_velocity_m_s",
            "finite",
        ),
        (
            base.replace(
                "Union(Strip(y_min_m: 0.0, y_max_m: 10.0e-6))",
                "Union(Strip(y_min_m: 1.0e-6, y_max_m: 9.0e-6))",
            ),
            "walls.top_velocity_m_s",
            "no fluid meets",
        ),
        (
            base.replace(
                "bottom_velocity_m_s: (-0.01, 0.0)",
                "bottom_velocity_m_s: (-0.01, 0.0), left_velocity_m_s: (0.0, 0.0)",
            ),
            "left_velocity_m_s",
            "",
        ),
    ] {
        let case = write_case(&dir, "bad.ron", &text);
        let out = dir.join("out");
        let o = run_case(&case, &out, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(e.contains(names) && e.contains(says), "{e}");
        assert!(!out.join("summary.json").exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The shipped case runs to its steady state through the command line, with zero net flux.
#[test]
fn the_shipped_couette_case_runs_to_a_steady_linear_profile() {
    let out = fresh_tmp("couette", "run");
    let o = run_case(&case_path("couette.ron"), &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["reason"], "steady_state");
    let q = s["flux_m2_s"]["parent"].as_f64().unwrap();
    assert!(q.abs() < 1e-9 * U_M_S * H_M, "net flux {q:e}");
    std::fs::remove_dir_all(&out).unwrap();
}
