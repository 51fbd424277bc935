//! Fuzz target for the case parser and validator.
//!
//! Contract: for any text, `Case::parse` and `Scene::new` return (`Ok` or `Err(InputError)`)
//! without panicking and without hanging. A panic anywhere is reported by libFuzzer as a crash.
//!
//! `Scene::new` samples the whole lattice and relaxes every distinct cell shape, so it is only
//! called when the case it would build is small (see `small_enough`); larger cases are parsed
//! only. The limits keep the fuzzer's time on parsing and validation rather than on
//! allocating huge lattices; they are not limits of the program. Set `RBCFLOW_FUZZ_NO_LIMITS`
//! to call `Scene::new` on everything (for reproducing a slow input by hand), and
//! `RBCFLOW_FUZZ_PRINT` to print each input's outcome to stderr.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rbcflow::case::{Case, Scene};

/// Largest lattice (nodes) handed to `Scene::new`.
const MAX_NODES: f64 = 200_000.0;
/// Largest number of cells over all files.
const MAX_CELLS: usize = 16;
/// Largest number of membrane nodes of one cell (the relaxation costs ~1.5e5 steps x nodes).
const MAX_MEMBRANE_NODES: usize = 200;
/// Largest number of cell files (each may need its own shape relaxation).
const MAX_FILES: usize = 4;
/// Largest wall-distance band in lattice spacings (it costs (2 band + 1)^2 per node).
const MAX_CONTACT_BAND: usize = 20;

fn small_enough(case: &Case) -> bool {
    if std::env::var_os("RBCFLOW_FUZZ_NO_LIMITS").is_some() {
        return true;
    }
    let dx = case.lattice.dx_m;
    let (lx, ly) = case.domain.size_m;
    // NaN, infinite or non-positive values: Scene::new rejects them before sampling anything.
    if !(dx.is_finite() && dx > 0.0 && lx.is_finite() && ly.is_finite()) {
        return true;
    }
    let (nx, ny) = (lx / dx, ly / dx);
    if !(nx <= MAX_NODES && ny <= MAX_NODES && nx * ny <= MAX_NODES) {
        return false;
    }
    if let Some(cells) = &case.cells {
        let total: usize = cells
            .files
            .iter()
            .map(|f| f.count)
            .fold(0usize, |a, b| a.saturating_add(b));
        if total > MAX_CELLS || cells.files.len() > MAX_FILES {
            return false;
        }
        if cells.files.iter().any(|f| f.nodes > MAX_MEMBRANE_NODES) {
            return false;
        }
        // The band `CellSystem::place` will build, with its arithmetic (the contact range when
        // contact is on, at least 2 spacings, plus 3, at most the box's larger side). The
        // `as usize` saturates and the `+ 3` wraps here, so a saturated band is let through:
        // there the library's own `+ 3` overflows (a panic with overflow checks).
        let range = if cells.contact.enabled {
            cells.contact.range_m
        } else {
            0.0
        };
        let band = ((range.max(2.0 * dx) / dx).ceil() as usize)
            .wrapping_add(3)
            .min((nx.max(ny)).round() as usize);
        if band > MAX_CONTACT_BAND {
            return false;
        }
    }
    true
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let print = std::env::var_os("RBCFLOW_FUZZ_PRINT").is_some();
    let case = match Case::parse(text, "fuzz") {
        Ok(case) => case,
        Err(e) => {
            if print {
                eprintln!("parse error: {e}");
            }
            // The error must name where it is.
            assert_eq!(e.origin, "fuzz");
            return;
        }
    };
    if !small_enough(&case) {
        if print {
            eprintln!("parsed; too large for Scene::new under the fuzzing limits");
        }
        return;
    }
    let t0 = std::time::Instant::now();
    let result = Scene::new(case, "fuzz");
    if print {
        let dt = t0.elapsed().as_secs_f64();
        match &result {
            Ok(s) => eprintln!(
                "Scene::new ok in {dt:.3} s: {} x {} nodes, {} cells (first centroid {:?})",
                s.grid().nx,
                s.grid().ny,
                s.cells.as_ref().map_or(0, |c| c.cells.len()),
                s.cells
                    .as_ref()
                    .and_then(|c| c.cells.first())
                    .map(|c| c.centroid())
            ),
            Err(e) => eprintln!("Scene::new error in {dt:.3} s: {e}"),
        }
    }
    match result {
        Ok(scene) => {
            // A valid scene has fluid and a through path.
            assert!(scene.geometry.fluid_nodes() > 0);
            assert!(scene.geometry.has_through_path());
            let _ = scene.estimate();
        }
        Err(e) => assert_eq!(e.origin, "fuzz"),
    }
});
