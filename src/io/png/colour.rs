//! The picture's colours (walls, background, text, cell outlines), the viridis colour map of
//! the speed with its lookup table, and the speed raster: the flow speed interpolated
//! bilinearly to the plot area's pixels, with the walls where bounce-back puts them.

use crate::observe::FlowField;
use plotters::prelude::*;
use std::sync::OnceLock;

pub(super) const WALL: [u8; 3] = [72, 72, 72];
pub(super) const BACKGROUND: RGBColor = WHITE;
pub(super) const TEXT: RGBColor = RGBColor(20, 20, 20);
/// Cell outlines: a white core on a black edge, visible on every colour of the map.
pub(super) const OUTLINE_EDGE: ([u8; 3], f64) = ([0, 0, 0], 2.1);
pub(super) const OUTLINE_CORE: ([u8; 3], f64) = ([255, 255, 255], 0.95);

/// The speed and walls as RGB pixels, `w` by `h`, row 0 at the top. Pixel column `c` shows
/// x = xa + c (xb - xa) / (w - 1), as plotters maps its coordinates; rows likewise for y.
pub(super) fn speed_raster(
    field: &FlowField,
    speed: &[f32],
    vmax: f64,
    w: u32,
    h: u32,
    (xa, xb, ya, yb): (f64, f64, f64, f64),
) -> Vec<u8> {
    let g = field.grid;
    let (w, h) = (w as usize, h as usize);
    let dx_um = g.dx_m * 1e6;
    let (ox, oy) = (g.origin_m.0 * 1e6, g.origin_m.1 * 1e6);
    // Per column and per row: the two neighbouring nodes and the weight of the second.
    let taps = |count: usize, len: usize, v: &dyn Fn(usize) -> f64, o: f64| {
        (0..count)
            .map(|c| {
                let f = (v(c) - o) / dx_um - 0.5;
                let i0 = f.floor();
                let t = (f - i0) as f32;
                let last = len as f64 - 1.0;
                let a = i0.clamp(0.0, last) as usize;
                let b = (i0 + 1.0).clamp(0.0, last) as usize;
                (a, b, t)
            })
            .collect::<Vec<_>>()
    };
    let span = |n: usize| if n > 1 { (n - 1) as f64 } else { 1.0 };
    let cols = taps(w, g.nx, &|c| xa + c as f64 * (xb - xa) / span(w), ox);
    let rows = taps(h, g.ny, &|r| yb - r as f64 * (yb - ya) / span(h), oy);
    let lut = colour_lut();
    let scale = (LUT_SIZE - 1) as f32 / vmax as f32;
    let fluid = |k: usize| if field.solid[k] { 0.0f32 } else { 1.0 };
    let mut out = vec![0u8; w * h * 3];
    for (r, &(j0, j1, ty)) in rows.iter().enumerate() {
        let (r0, r1) = (j0 * g.nx, j1 * g.nx);
        let line = &mut out[r * w * 3..(r + 1) * w * 3];
        for (px, &(i0, i1, tx)) in line.chunks_exact_mut(3).zip(&cols) {
            let ws = [
                (1.0 - tx) * (1.0 - ty),
                tx * (1.0 - ty),
                (1.0 - tx) * ty,
                tx * ty,
            ];
            let ks = [r0 + i0, r0 + i1, r1 + i0, r1 + i1];
            let (mut wf, mut ws_sum) = (0.0f32, 0.0f32);
            for (&wk, &k) in ws.iter().zip(&ks) {
                let f = wk * fluid(k);
                wf += f;
                ws_sum += f * speed[k];
            }
            let rgb = if wf < 0.5 {
                WALL
            } else {
                let idx = (ws_sum / wf * scale).clamp(0.0, (LUT_SIZE - 1) as f32);
                lut[idx.round() as usize]
            };
            px.copy_from_slice(&rgb);
        }
    }
    out
}

/// Viridis (matplotlib's), sampled at 17 points; linear in between.
pub(super) const VIRIDIS: [[u8; 3]; 17] = [
    [68, 1, 84],
    [72, 24, 106],
    [71, 45, 123],
    [66, 64, 134],
    [59, 82, 139],
    [51, 99, 141],
    [44, 114, 142],
    [38, 130, 142],
    [33, 145, 140],
    [31, 160, 136],
    [40, 174, 128],
    [63, 188, 115],
    [94, 201, 98],
    [132, 212, 75],
    [173, 220, 48],
    [216, 226, 25],
    [253, 231, 37],
];
pub(super) const LUT_SIZE: usize = 256;

/// The colour map at `LUT_SIZE` evenly spaced values in [0, 1].
pub(super) fn colour_lut() -> &'static [[u8; 3]; LUT_SIZE] {
    static LUT: OnceLock<[[u8; 3]; LUT_SIZE]> = OnceLock::new();
    LUT.get_or_init(|| {
        let mut lut = [[0u8; 3]; LUT_SIZE];
        for (i, c) in lut.iter_mut().enumerate() {
            *c = colour_map(i as f64 / (LUT_SIZE - 1) as f64);
        }
        lut
    })
}

/// Viridis at `t` in [0, 1] (clamped; NaN gives the bottom colour).
pub(super) fn colour_map(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let f = t * (VIRIDIS.len() - 1) as f64;
    let i = (f.floor() as usize).min(VIRIDIS.len() - 2);
    let s = f - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    std::array::from_fn(|c| (a[c] as f64 + s * (b[c] as f64 - a[c] as f64)).round() as u8)
}
