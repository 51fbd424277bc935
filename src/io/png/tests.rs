//! Unit tests of the snapshots as a whole: pictures of synthetic channels rendered and decoded
//! again, the wrapping of outlines into the box, the colour map and the tick labels, and an
//! ignored demo that renders the paper's case for a person to look at.

use super::colour::{VIRIDIS, WALL, colour_map};
use super::layout::{TARGET_WIDTH, tick_formatter, tick_step};
use super::*;
use crate::geometry::Grid;

/// A straight channel with walls of `wall` rows at top and bottom and a parabolic ux.
fn channel(nx: usize, ny: usize, dx: f64, wall: usize, umax: f64) -> FlowField {
    let grid = Grid {
        nx,
        ny,
        dx_m: dx,
        origin_m: (0.0, 0.0),
    };
    let n = grid.nodes();
    let mut ux = vec![0.0; n];
    let mut solid = vec![false; n];
    let (lo, hi) = (wall as f64 * dx, (ny - wall) as f64 * dx);
    for j in 0..ny {
        for i in 0..nx {
            let k = j * nx + i;
            if j < wall || j >= ny - wall {
                solid[k] = true;
            } else {
                let y = grid.y_m(j);
                ux[k] = 4.0 * umax * (y - lo) * (hi - y) / ((hi - lo) * (hi - lo));
            }
        }
    }
    FlowField {
        grid,
        time_s: 1.25e-3,
        ux_m_s: ux,
        uy_m_s: vec![0.0; n],
        pressure_pa: vec![0.0; n],
        solid,
    }
}

/// A closed ellipse outline (m).
fn ellipse(cx: f64, cy: f64, a: f64, b: f64, nodes: usize) -> Vec<[f64; 2]> {
    (0..nodes)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / nodes as f64;
            [cx + a * t.cos(), cy + b * t.sin()]
        })
        .collect()
}

/// Width and height from the IHDR chunk, after checking the signature.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
    (be(16), be(20))
}

/// Decode to RGB(A) and return (width, height, bytes per pixel, pixels).
fn decode(bytes: &[u8]) -> (u32, u32, usize, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().expect("PNG header");
    let mut data = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut data).expect("PNG data");
    data.truncate(info.buffer_size());
    (info.width, info.height, info.color_type.samples(), data)
}

/// The picture size for `f`, from its box and largest speed.
fn expected_size(f: &FlowField) -> (u32, u32) {
    let g = f.grid;
    let (lx, ly) = (g.nx as f64 * g.dx_m * 1e6, g.ny as f64 * g.dx_m * 1e6);
    let vmax = f
        .ux_m_s
        .iter()
        .zip(&f.uy_m_s)
        .map(|(x, y)| 100.0 * x.hypot(*y))
        .filter(|s| s.is_finite())
        .fold(0.0f64, f64::max);
    let vmax = if vmax > 0.0 { vmax } else { 1.0 };
    let lay = Layout::new((0.0, lx, 0.0, ly), vmax as f32 as f64);
    (lay.width, lay.height)
}

#[test]
fn png_renders_channel_without_cells() {
    let f = channel(80, 24, 0.5e-6, 3, 0.004);
    let bytes = render_with_outlines(&f, &[], "channel").unwrap();
    let size = png_size(&bytes);
    assert_eq!(size, expected_size(&f));
    let (w, h, spp, data) = decode(&bytes);
    assert_eq!((w, h), size);
    assert_eq!(spp, 3);
    assert_eq!(data.len(), (w * h) as usize * 3);
    assert!((1100..=1300).contains(&w), "about 1200 px wide, got {w}");
    // The plot area holds the colour map's top colour (centre line) and the wall grey.
    let mut has_top = false;
    let mut has_wall = false;
    for px in data.chunks_exact(3) {
        has_top |= px == colour_map(1.0);
        has_wall |= px == WALL;
    }
    assert!(has_top && has_wall);
}

#[test]
fn png_renders_cells_and_draws_outlines() {
    let f = channel(80, 24, 0.5e-6, 3, 0.004);
    let outline = ellipse(20e-6, 6e-6, 3e-6, 1.5e-6, 64);
    let plain = render_with_outlines(&f, &[], "cells").unwrap();
    let with = render_with_outlines(&f, std::slice::from_ref(&outline), "cells").unwrap();
    assert_eq!(png_size(&with), png_size(&plain));
    let (_, _, _, a) = decode(&plain);
    let (_, _, _, b) = decode(&with);
    let changed = a
        .chunks_exact(3)
        .zip(b.chunks_exact(3))
        .filter(|(p, q)| p != q)
        .count();
    // The outline is about 2 pi 2.3 um long, ~ 24 px/um wide here, ~ 4 px thick.
    assert!(changed > 500, "only {changed} pixels changed");
    let white = b.chunks_exact(3).filter(|p| *p == [255, 255, 255]).count();
    let white0 = a.chunks_exact(3).filter(|p| *p == [255, 255, 255]).count();
    assert!(white > white0 + 100, "white outline core missing");
}

#[test]
fn png_wraps_cells_into_the_box() {
    let l = 40e-6;
    // A cell two boxes round, well inside: one copy, shifted back by 2 L.
    let c = ellipse(2.0 * l + 20e-6, 6e-6, 3e-6, 1.5e-6, 32);
    let copies = wrapped_copies(&c, 2.0 * l + 20e-6, 0.0, l);
    assert_eq!(copies.len(), 1);
    assert!((copies[0][0][0] - 23e-6).abs() < 1e-12);
    // Across the right seam: the base copy and one shifted left by L.
    let c = ellipse(l - 1e-6, 6e-6, 3e-6, 1.5e-6, 32);
    let copies = wrapped_copies(&c, l - 1e-6, 0.0, l);
    assert_eq!(copies.len(), 2);
    assert!(copies[1].iter().any(|p| p[0] >= 0.0 && p[0] < 3e-6));
    // Centroid just over the seam: shifted into [0, L), second copy on the right.
    let c = ellipse(l + 1e-6, 6e-6, 3e-6, 1.5e-6, 32);
    let copies = wrapped_copies(&c, l + 1e-6, 0.0, l);
    assert_eq!(copies.len(), 2);
    assert!(copies[0].iter().all(|p| p[0] < 4.01e-6));
    assert!(copies[1].iter().any(|p| p[0] > l - 3e-6));
    // Non-finite outlines are skipped.
    let mut c = ellipse(10e-6, 6e-6, 3e-6, 1.5e-6, 8);
    c[3][0] = f64::NAN;
    assert!(wrapped_copies(&c, 10e-6, 0.0, l).is_empty());
}

#[test]
fn png_survives_zero_and_non_finite_fields() {
    let mut f = channel(40, 22, 1e-6, 2, 0.0);
    let bytes = render_with_outlines(&f, &[], "still").unwrap();
    assert_eq!(png_size(&bytes), expected_size(&f));
    f.ux_m_s[100] = f64::NAN;
    f.uy_m_s[101] = f64::INFINITY;
    let seam = ellipse(39e-6, 11e-6, 3e-6, 1.5e-6, 32);
    let mut bad = seam.clone();
    bad[0][1] = f64::NAN;
    let bytes = render_with_outlines(&f, &[seam, bad], "nan").unwrap();
    let (w, h, _, _) = decode(&bytes);
    assert_eq!((w, h), (1200, expected_size(&f).1));
    // A mismatched field is an error, not a panic.
    f.solid.pop();
    assert!(render_with_outlines(&f, &[], "bad").is_err());
}

#[test]
fn png_sizes_are_sensible_for_other_boxes() {
    // The paper's box, a square-ish box and a one-column box.
    for (nx, ny, dx) in [(560, 160, 0.25e-6), (160, 88, 0.25e-6), (4, 88, 0.25e-6)] {
        let f = channel(nx, ny, dx, 4, 0.003);
        let bytes = render_with_outlines(&f, &[], "box").unwrap();
        let (w, h) = png_size(&bytes);
        assert_eq!((w, h), expected_size(&f));
        assert!((400..=1300).contains(&w), "{nx}x{ny}: width {w}");
        assert!((280..=800).contains(&h), "{nx}x{ny}: height {h}");
    }
    // The paper's box keeps its aspect ratio.
    let lay = Layout::new((0.0, 140.0, 0.0, 40.0), 0.5);
    assert_eq!(lay.width, TARGET_WIDTH);
    assert!((lay.plot_w as f64 / lay.plot_h as f64 - 3.5).abs() < 0.02);
}

#[test]
fn png_renders_paper_size_quickly() {
    let f = channel(560, 160, 0.25e-6, 40, 0.005);
    let outlines: Vec<_> = (0..16)
        .map(|k| ellipse((5.0 + 8.0 * k as f64) * 1e-6, 20e-6, 3e-6, 1.4e-6, 100))
        .collect();
    let t = std::time::Instant::now();
    let bytes = render_with_outlines(&f, &outlines, "timing").unwrap();
    let dt = t.elapsed().as_secs_f64();
    eprintln!("render 560x160 with 16 cells: {:.1} ms", dt * 1e3);
    assert_eq!(png_size(&bytes), expected_size(&f));
    assert!(dt < 2.0, "render took {dt} s");
}

#[test]
fn png_colour_map_ends_and_ticks() {
    assert_eq!(colour_map(0.0), VIRIDIS[0]);
    assert_eq!(colour_map(1.0), VIRIDIS[16]);
    assert_eq!(colour_map(f64::NAN), VIRIDIS[0]);
    assert_eq!(colour_map(2.0), VIRIDIS[16]);
    assert_eq!(tick_step(0.0..140.0, 12), 20.0);
    assert_eq!(tick_step(0.0..1.0, 4), 0.5);
    let f = tick_formatter(20.0);
    assert_eq!(f(&20.0), "20");
    let f = tick_formatter(tick_step(0.0..1.0, 8));
    assert_eq!(f(&0.2), "0.2");
    let f = tick_formatter(0.05);
    assert_eq!(f(&-1e-17), "0.00");
    assert_eq!(f(&0.35), "0.35");
}

/// The paper's asymmetric bifurcation with 16 cells after 0.3 ms at the paper's resolution,
/// written to /tmp/png_demo.png for a person to look at (plus two synthetic boxes, 40 x 22
/// and 1 x 22 um, next to it). About three minutes on two cores; `PNG_DEMO_DX_UM=0.5` takes
/// seconds. `PNG_DEMO_T_MS` sets the time and `PNG_DEMO_OUT` the file.
#[test]
#[ignore]
fn png_demo_picture() {
    use crate::case::{Overrides, Scene};
    use crate::sim::Simulation;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/paper/asym_hct16.ron");
    // PNG_DEMO_DX_UM and PNG_DEMO_T_MS change the resolution and the time shown.
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let overrides = Overrides {
        dx_m: Some(env("PNG_DEMO_DX_UM", 0.25) * 1e-6),
        ..Default::default()
    };
    let scene = Scene::load(&path, &overrides).expect("paper case");
    let name = scene.case.name.clone();
    let mut sim = Simulation::<f64>::new(scene);
    let steps = (env("PNG_DEMO_T_MS", 0.3) * 1e-3 / sim.scene().units.dt_s).round() as u64;
    sim.advance(steps);
    let field = sim.flow_field();
    let t = std::time::Instant::now();
    let bytes = render_snapshot(&field, sim.cells(), &name).unwrap();
    eprintln!("render: {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let out = std::env::var("PNG_DEMO_OUT").unwrap_or("/tmp/png_demo.png".into());
    std::fs::write(out, bytes).unwrap();
    // Other box shapes, synthetic, for a look at the layout.
    for (nx, ny, name) in [(160, 88, "40x22"), (4, 88, "1x22")] {
        let f = channel(nx, ny, 0.25e-6, 8, 0.004);
        let cell = ellipse(39.5e-6, 11e-6, 3e-6, 1.4e-6, 64);
        let copies = wrapped_copies(&cell, 39.5e-6, 0.0, nx as f64 * 0.25e-6);
        let bytes = render_with_outlines(&f, &copies, name).unwrap();
        std::fs::write(format!("/tmp/png_demo_{name}.png"), bytes).unwrap();
    }
}
