//! Helpers shared by the integration tests.
#![allow(dead_code)]

use rbcflow::case::{Case, Overrides, Scene};
use rbcflow::lattice::{CollisionKind, Storage};
use rbcflow::sim::Simulation;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn case_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("cases")
        .join(name)
}

/// A shipped case with overrides, validated.
pub fn scene(name: &str, over: Overrides) -> Scene {
    Scene::load(&case_path(name), &over).expect("shipped case is valid")
}

/// A case given as text, with overrides, validated (no file needed).
pub fn scene_from_text(text: &str, over: &Overrides) -> Scene {
    let mut case = Case::parse(text, "test case").expect("case parses");
    over.check(&case).expect("overrides apply");
    over.apply(&mut case);
    Scene::new(case, "test case").expect("valid case")
}

/// A shipped case at lattice spacing `dx_m`, nothing else overridden.
pub fn scene_at(name: &str, dx_m: f64) -> Scene {
    scene(
        name,
        Overrides {
            dx_m: Some(dx_m),
            ..Default::default()
        },
    )
}

pub fn case(name: &str) -> Case {
    Case::load(&case_path(name)).expect("shipped case parses")
}

/// The Poiseuille case at spacing `dx_m`, relaxation time `tau` and collision `c`.
pub fn poiseuille(dx_m: f64, tau: f64, c: CollisionKind) -> Scene {
    scene(
        "poiseuille.ron",
        Overrides {
            dx_m: Some(dx_m),
            tau: Some(tau),
            collision: Some(c),
            ..Default::default()
        },
    )
}

/// Advance until no velocity component changes by more than `tol` (relative to the largest
/// speed) over `chunk` steps, or `max_steps` pass. Returns the steps taken.
pub fn settle<T: Storage>(sim: &mut Simulation<T>, chunk: u64, tol: f64, max_steps: u64) -> u64 {
    let mut prev = sim.moments().ux.clone();
    let mut taken = 0;
    while taken < max_steps {
        sim.advance(chunk);
        taken += chunk;
        let m = sim.moments();
        let umax = m.ux.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        let change =
            m.ux.iter()
                .zip(&prev)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        prev.clone_from(&m.ux);
        if change <= tol * umax {
            break;
        }
    }
    taken
}

/// Lattice-unit Poiseuille solution at the fluid nodes of column 0: `(y_lat, u_lat)` pairs
/// with y measured from the lower wall, and the numerical `u_lat` alongside.
pub fn column_profile<T: Storage>(sim: &mut Simulation<T>) -> Vec<(f64, f64, f64)> {
    let scene = sim.scene().clone();
    let g = scene.grid();
    let y_wall = 10e-6;
    let h_lat = 20e-6 / g.dx_m;
    let f = scene.force_lat;
    let nu = scene.nu_lat;
    let m = sim.moments();
    (0..g.ny)
        .filter(|&j| !scene.geometry.solid[[j, 0]])
        .map(|j| {
            let y = (g.y_m(j) - y_wall) / g.dx_m;
            let exact = f / (2.0 * nu) * y * (h_lat - y);
            (y, exact, m.ux[j * g.nx])
        })
        .collect()
}

/// Run the rbcflow binary with `args`.
pub fn rbcflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rbcflow"))
        .args(args)
        .output()
        .expect("binary runs")
}

/// `rbcflow run CASE --out OUT --quiet EXTRA...`.
pub fn run_case(case: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    rbcflow(&args)
}

/// A run directory's `summary.json`.
pub fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// A process's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh (removed) temporary path for test `tag`/`name` of this process.
/// Write `text` to `dir/name` (creating `dir`) and return the path.
pub fn write_case(dir: &Path, name: &str, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

pub fn fresh_tmp(tag: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rbcflow_{tag}_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The text of a shipped case file.
pub fn shipped_text(name: &str) -> String {
    std::fs::read_to_string(case_path(name)).unwrap()
}

/// The Poiseuille case with a drive far too strong for the lattice: the Mach check stops it.
pub fn blow_up_text() -> String {
    shipped_text("poiseuille.ron").replace(
        "pressure_gradient_pa_m: 1.2e6",
        "pressure_gradient_pa_m: 1.0e10",
    )
}
