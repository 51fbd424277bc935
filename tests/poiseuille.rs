//! Force-driven plane Poiseuille flow: the analytic checks of the fluid core.

mod common;

use common::{column_profile, poiseuille, settle};
use rbcflow::lattice::CollisionKind;
use rbcflow::sim::Simulation;

/// TRT with Lambda = 3/16 and half-way bounce-back is exact for Poiseuille flow at any tau:
/// the steady profile matches the parabola to round-off.
#[test]
fn trt_magic_is_exact_at_several_tau() {
    for tau in [0.55, 0.8, 1.0, 2.5, 5.0] {
        let mut sim = Simulation::<f64>::new(poiseuille(1e-6, tau, CollisionKind::Trt));
        settle(&mut sim, 500, 1e-15, 2_000_000);
        let prof = column_profile(&mut sim);
        let umax = prof.iter().fold(0.0f64, |a, p| a.max(p.1));
        let err = prof.iter().fold(0.0f64, |a, p| a.max((p.2 - p.1).abs())) / umax;
        assert!(err < 1e-11, "tau = {tau}: max relative error {err:e}");
    }
}

/// BGK puts the wall off by an amount that grows as (tau - 1/2)^2: the steady profile is the
/// parabola plus a uniform slip (F / 2 nu)(16 Lambda - 3)/12, Lambda = (tau - 1/2)^2.
#[test]
fn bgk_has_the_known_uniform_slip() {
    for tau in [0.6, 0.8, 1.0, 1.5, 3.0] {
        let scene = poiseuille(1e-6, tau, CollisionKind::Bgk);
        let (f, nu) = (scene.force_lat, scene.nu_lat);
        let mut sim = Simulation::<f64>::new(scene);
        settle(&mut sim, 500, 1e-15, 2_000_000);
        let lambda = (tau - 0.5) * (tau - 0.5);
        let slip = f / (2.0 * nu) * (16.0 * lambda - 3.0) / 12.0;
        let prof = column_profile(&mut sim);
        let umax = prof.iter().fold(0.0f64, |a, p| a.max(p.1));
        for (y, exact, num) in prof {
            let dev = (num - exact - slip).abs() / umax;
            assert!(
                dev < 1e-8,
                "tau = {tau}, y = {y}: u - u_exact = {:e}, predicted slip {slip:e}",
                num - exact
            );
        }
    }
}

/// At fixed tau, BGK converges at second order as dx shrinks (diffusive scaling).
#[test]
fn bgk_converges_at_second_order() {
    let tau = 0.8;
    let mut errors = vec![];
    for dx in [1e-6, 0.5e-6, 0.25e-6] {
        let mut sim = Simulation::<f64>::new(poiseuille(dx, tau, CollisionKind::Bgk));
        settle(&mut sim, 200, 1e-14, 5_000_000);
        let prof = column_profile(&mut sim);
        let num: f64 = prof.iter().map(|p| (p.2 - p.1).powi(2)).sum();
        let den: f64 = prof.iter().map(|p| p.1 * p.1).sum();
        errors.push((num / den).sqrt());
    }
    let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("BGK tau = {tau}: L2 errors {errors:?}, observed orders {orders:?}");
    for p in orders {
        assert!((p - 2.0).abs() < 0.05, "observed order {p}");
    }
}

/// f32 storage holds the velocity to a few parts in a million at this Mach number.
#[test]
fn f32_storage_tracks_f64() {
    let scene = poiseuille(0.5e-6, 1.0, CollisionKind::Trt);
    let mut a = Simulation::<f64>::new(scene.clone());
    let mut b = Simulation::<f32>::new(scene);
    settle(&mut a, 500, 1e-13, 1_000_000);
    b.advance(a.steps());
    let pa = column_profile(&mut a);
    let pb = column_profile(&mut b);
    let umax = pa.iter().fold(0.0f64, |m, p| m.max(p.1));
    let err = pa
        .iter()
        .zip(&pb)
        .fold(0.0f64, |m, (x, y)| m.max((x.2 - y.2).abs()))
        / umax;
    assert!(err < 1e-4, "f32 vs f64: {err:e}");
}

/// A channel whose walls are not half-way between nodes (y = 10.3 and 29.8 um): half-way
/// bounce-back puts them at the wrong place, Bouzidi's interpolated bounce-back at the right
/// one. Both converge; Bouzidi is far more accurate at every resolution and at least second
/// order.
#[test]
fn bouzidi_places_off_grid_walls_where_they_are() {
    use rbcflow::case::{Overrides, Scene, WallRule};
    use rbcflow::geometry::{Region, Shape};
    let (a, b) = (10.3e-6, 29.8e-6);
    let error = |dx: f64, rule: WallRule| -> f64 {
        let mut case = common::case("poiseuille.ron");
        case.geometry = vec![Region::Union(Shape::Strip {
            y_min_m: a,
            y_max_m: b,
        })];
        Overrides {
            dx_m: Some(dx),
            boundary: Some(rule),
            ..Default::default()
        }
        .apply(&mut case);
        let scene = Scene::new(case, "test").unwrap();
        let (g, f, nu) = (scene.grid(), scene.force_lat, scene.nu_lat);
        let solid = scene.geometry.solid.clone();
        let mut sim = Simulation::<f64>::new(scene);
        settle(&mut sim, 200, 1e-13, 2_000_000);
        let m = sim.moments();
        let (al, bl) = ((a - g.origin_m.1) / dx, (b - g.origin_m.1) / dx);
        let umax = f / (8.0 * nu) * (bl - al).powi(2);
        let e2: Vec<f64> = (0..g.ny)
            .filter(|&j| !solid[[j, 0]])
            .map(|j| {
                let y = j as f64 + 0.5;
                (m.ux[j * g.nx] - f / (2.0 * nu) * (y - al) * (bl - y)).powi(2)
            })
            .collect();
        (e2.iter().sum::<f64>() / e2.len() as f64).sqrt() / umax
    };
    let hw: Vec<f64> = [1e-6, 0.5e-6]
        .map(|dx| error(dx, WallRule::HalfWay))
        .to_vec();
    let bz: Vec<f64> = [1e-6, 0.5e-6]
        .map(|dx| error(dx, WallRule::Bouzidi))
        .to_vec();
    let order = (bz[0] / bz[1]).log2();
    println!("half-way {hw:?}, Bouzidi {bz:?} (order {order:.2})");
    for k in 0..2 {
        assert!(
            bz[k] < 0.2 * hw[k],
            "Bouzidi {} against half-way {}",
            bz[k],
            hw[k]
        );
    }
    assert!(order > 1.8, "Bouzidi order {order}");
}
