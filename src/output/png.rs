//! PNG snapshots in the style of the seed paper's figures: the flow speed |u| (cm/s) as a
//! colour map with a labelled colour bar, the walls in dark grey, and the cell outlines, on
//! axes in micrometres under a title line.
//!
//! The axes, ticks and text are drawn with `plotters` on its bitmap backend. Text uses the
//! DejaVu Sans font embedded in the binary (`assets/DejaVuSans.ttf`, licence next to it), so
//! nothing depends on the fonts of the machine. The speed raster and the anti-aliased cell
//! outlines are drawn straight into the pixel buffer, and the buffer is encoded with `png`.
//!
//! The speed is interpolated bilinearly between fluid nodes, and a pixel is wall where the
//! bilinear weight of its fluid neighbours is below one half: the wall edge is drawn halfway
//! between the last fluid node and the first wall node, where bounce-back puts it.

use crate::cells::CellSystem;
use crate::observe::FlowField;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};
use std::io;
use std::sync::OnceLock;

/// DejaVu Sans (Bitstream Vera licence, see `assets/DejaVuSans-LICENSE.txt`).
const FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// Name the font is registered under; private to this crate's pictures.
const FONT: &str = "rbcflow-dejavu-sans";

/// Target image width (px) for a box wider than tall.
const TARGET_WIDTH: u32 = 1200;
/// Height of the band holding the title line.
const TITLE_H: u32 = 42;
/// Space above the plot area, below the title band.
const PAD_TOP: u32 = 8;
/// Left margin of the image.
const PAD_LEFT: u32 = 8;
/// x label area (tick labels and "x (um)") and the margin under it.
const X_LABELS: u32 = 46;
const PAD_BOTTOM: u32 = 6;
/// Gap between the plot area and the colour bar.
const GAP: u32 = 24;
/// Width of the colour bar and the right margin of the image.
const BAR_W: u32 = 22;
const PAD_RIGHT: u32 = 8;
/// Tick marks, and the distance plotters puts tick labels from the axis (twice the mark).
const TICK: u32 = 5;
const LABEL_DIST: u32 = 2 * TICK;
/// Font sizes (px): title, axis descriptions, tick labels.
const TITLE_PX: u32 = 21;
const DESC_PX: u32 = 16;
const TICK_PX: u32 = 14;
/// Space between the widest tick label and the rotated axis description.
const DESC_GAP: u32 = 8;
/// Plot-area height limits (px). Inside them the plot keeps the box's aspect ratio; a box
/// too tall or too flat for them is stretched.
const MIN_PLOT_H: u32 = 180;
const MAX_PLOT_H: u32 = 620;
/// Narrowest plot area (px), for boxes much taller than wide.
const MIN_PLOT_W: u32 = 320;
/// Most ticks per axis; on x, also at least this many pixels per tick.
const MAX_X_TICKS: usize = 12;
const X_TICK_PX: usize = 80;
const Y_TICKS: usize = 8;
const BAR_TICKS: usize = 8;

const WALL: [u8; 3] = [72, 72, 72];
const BACKGROUND: RGBColor = WHITE;
const TEXT: RGBColor = RGBColor(20, 20, 20);
/// Cell outlines: a white core on a black edge, visible on every colour of the map.
const OUTLINE_EDGE: ([u8; 3], f64) = ([0, 0, 0], 2.1);
const OUTLINE_CORE: ([u8; 3], f64) = ([255, 255, 255], 0.95);

/// Render the flow speed (cm/s, colour map with a labelled colour bar), the walls, and the
/// cell outlines, with axes in micrometres and a title line (case name and time in ms).
///
/// `title` is drawn first on the title line, followed by `t = ... ms` from `field.time_s`.
/// The colour range is 0 to the largest speed over the fluid; non-finite velocities are
/// drawn as 0. Cells are drawn shifted by whole box lengths so that their centroid lies in
/// the box, and a cell across the periodic seam a second time, one box length over, so both
/// halves show. Returns the PNG file's bytes.
pub fn render_snapshot(
    field: &FlowField,
    cells: Option<&CellSystem>,
    title: &str,
) -> io::Result<Vec<u8>> {
    let outlines: Vec<Vec<[f64; 2]>> = cells
        .map(|cs| {
            cs.cells
                .iter()
                .flat_map(|c| wrapped_copies(&c.pos, c.centroid()[0], cs.x0_m, cs.box_length_m))
                .collect()
        })
        .unwrap_or_default();
    render_with_outlines(field, &outlines, title)
}

/// The copies of one outline (m) to draw in the periodic box `[x0, x0 + l)`: shifted by whole
/// box lengths so that `centroid_x` lands in the box, plus a copy one box length over for each
/// seam the shifted outline crosses. Non-finite outlines give nothing.
fn wrapped_copies(pos: &[[f64; 2]], centroid_x: f64, x0: f64, l: f64) -> Vec<Vec<[f64; 2]>> {
    if pos.len() < 2 || !pos.iter().all(|p| p[0].is_finite() && p[1].is_finite()) {
        return Vec::new();
    }
    let shift = if l > 0.0 && l.is_finite() && centroid_x.is_finite() {
        ((centroid_x - x0) / l).floor() * l
    } else {
        0.0
    };
    let moved = |dx: f64| -> Vec<[f64; 2]> { pos.iter().map(|p| [p[0] + dx, p[1]]).collect() };
    let base = moved(-shift);
    let mut out = Vec::with_capacity(2);
    if l > 0.0 && l.is_finite() {
        if base.iter().any(|p| p[0] >= x0 + l) {
            out.push(moved(-shift - l));
        }
        if base.iter().any(|p| p[0] < x0) {
            out.push(moved(-shift + l));
        }
    }
    out.insert(0, base);
    out
}

/// [`render_snapshot`] with the outlines (m, already wrapped into the box) given directly.
fn render_with_outlines(
    field: &FlowField,
    outlines: &[Vec<[f64; 2]>],
    title: &str,
) -> io::Result<Vec<u8>> {
    let g = field.grid;
    let n = g.nodes();
    if g.nx == 0 || g.ny == 0 || !(g.dx_m > 0.0 && g.dx_m.is_finite()) {
        return Err(invalid("the grid has no nodes or no positive spacing"));
    }
    if field.ux_m_s.len() != n || field.uy_m_s.len() != n || field.solid.len() != n {
        return Err(invalid("the flow field's arrays do not match its grid"));
    }
    ensure_font()?;

    // Speed in cm/s, non-finite as 0, and its range over the fluid.
    let speed: Vec<f32> = (0..n)
        .map(|k| {
            let s = 100.0 * field.ux_m_s[k].hypot(field.uy_m_s[k]);
            if s.is_finite() && !field.solid[k] {
                s as f32
            } else {
                0.0
            }
        })
        .collect();
    let vmax = speed.iter().fold(0.0f32, |a, &b| a.max(b)) as f64;
    let vmax = if vmax > 0.0 && vmax.is_finite() {
        vmax
    } else {
        1.0
    };

    // Box extent (um).
    let um = 1e6;
    let (xa, ya) = (g.origin_m.0 * um, g.origin_m.1 * um);
    let (xb, yb) = (
        xa + g.nx as f64 * g.dx_m * um,
        ya + g.ny as f64 * g.dx_m * um,
    );
    if ![xa, xb, ya, yb].iter().all(|v| v.is_finite()) || xb <= xa || yb <= ya {
        return Err(invalid("the box extent is not finite"));
    }
    let lay = Layout::new((xa, xb, ya, yb), vmax);

    let mut buf = vec![255u8; lay.width as usize * lay.height as usize * 3];
    let raster = speed_raster(field, &speed, vmax, lay.plot_w, lay.plot_h, lay.extent);
    let time_title = format!("{title}    t = {:.3} ms", field.time_s * 1e3);
    let (px0, py0) = {
        let root =
            BitMapBackend::with_buffer(&mut buf, (lay.width, lay.height)).into_drawing_area();
        let corner = draw_frame(&root, &lay, raster, &time_title).map_err(io::Error::other)?;
        root.present()
            .map_err(|e| io::Error::other(e.to_string()))?;
        corner
    };

    // Cell outlines, anti-aliased, clipped to the plot area (the frame lies outside it).
    let (pw, ph) = (lay.plot_w as i32, lay.plot_h as i32);
    let clip = (px0, py0, px0 + pw, py0 + ph);
    let sx = (pw as f64 - 1.0) / (xb - xa);
    let sy = (ph as f64 - 1.0) / (yb - ya);
    let mut img = Image {
        buf: &mut buf,
        width: lay.width as usize,
    };
    for outline in outlines {
        let pts: Vec<(f64, f64)> = outline
            .iter()
            .map(|p| {
                (
                    px0 as f64 + (p[0] * um - xa) * sx,
                    py0 as f64 + (yb - p[1] * um) * sy,
                )
            })
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        for (colour, half_width) in [OUTLINE_EDGE, OUTLINE_CORE] {
            img.stroke_closed(&pts, half_width, colour, clip);
        }
    }
    encode_png(&buf, lay.width, lay.height)
}

fn invalid(msg: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg.to_string())
}

/// Register the embedded font once per process.
fn ensure_font() -> io::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(io::Error::other("the embedded font could not be read"))
    }
}

/// Pixel sizes of the picture's parts.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Layout {
    /// Box extent (um): x from, x to, y from, y to.
    extent: (f64, f64, f64, f64),
    /// Top of the colour range (cm/s).
    vmax: f64,
    /// Left label area (tick labels and "y (um)") and the colour bar's right one.
    y_labels: u32,
    bar_labels: u32,
    plot_w: u32,
    plot_h: u32,
    width: u32,
    height: u32,
}

impl Layout {
    /// About [`TARGET_WIDTH`] wide; the plot area keeps the box's aspect ratio while its
    /// height stays in [`MIN_PLOT_H`, `MAX_PLOT_H`]. A box taller than that allows gets a
    /// narrower plot (and picture), down to [`MIN_PLOT_W`]; beyond the limits it is stretched.
    fn new(extent: (f64, f64, f64, f64), vmax: f64) -> Self {
        let (xa, xb, ya, yb) = extent;
        let label_area = |lo: f64, hi: f64, ticks: usize| {
            let f = tick_formatter(tick_step(lo..hi, ticks));
            let widest = [lo, hi, 0.5 * (lo + hi)]
                .iter()
                .map(|v| label_width_estimate(&f(v)))
                .max()
                .unwrap_or(0);
            LABEL_DIST + widest + DESC_GAP + DESC_PX + 4
        };
        let y_labels = label_area(ya, yb, Y_TICKS);
        let bar_labels = label_area(0.0, vmax, BAR_TICKS);
        let fixed = PAD_LEFT + y_labels + GAP + BAR_W + bar_labels + PAD_RIGHT;
        let w_full = TARGET_WIDTH.saturating_sub(fixed).max(MIN_PLOT_W);
        let aspect = (yb - ya) / (xb - xa);
        let aspect = if aspect > 0.0 && aspect.is_finite() {
            aspect
        } else {
            1.0
        };
        let h = (w_full as f64 * aspect).round();
        let (plot_w, plot_h) = if h > MAX_PLOT_H as f64 {
            let w = (MAX_PLOT_H as f64 / aspect).round() as u32;
            (w.clamp(MIN_PLOT_W, w_full), MAX_PLOT_H)
        } else {
            (w_full, (h as u32).max(MIN_PLOT_H))
        };
        Layout {
            extent,
            vmax,
            y_labels,
            bar_labels,
            plot_w,
            plot_h,
            width: fixed + plot_w,
            height: TITLE_H + PAD_TOP + plot_h + X_LABELS + PAD_BOTTOM,
        }
    }
}

/// Width (px) of a tick label at [`TICK_PX`], from above: DejaVu Sans digits are 0.64 em.
fn label_width_estimate(s: &str) -> u32 {
    s.chars().count() as u32 * (TICK_PX * 5 / 9 + 1)
}

/// The speed and walls as RGB pixels, `w` by `h`, row 0 at the top. Pixel column `c` shows
/// x = xa + c (xb - xa) / (w - 1), as plotters maps its coordinates; rows likewise for y.
fn speed_raster(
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

/// Everything plotters draws: background, title, the raster inside its axes, the colour bar.
/// Returns the plot area's top-left pixel.
fn draw_frame(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    lay: &Layout,
    raster: Vec<u8>,
    title: &str,
) -> Result<(i32, i32), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let (xa, xb, ya, yb) = lay.extent;
    let (plot_w, plot_h) = (lay.plot_w, lay.plot_h);
    root.fill(&BACKGROUND).map_err(e)?;
    let (top, body) = root.split_vertically(TITLE_H);
    // The embedded font's glyphs sit about 0.2 em above where plotters centres them.
    let nudge = |px: u32| (px as f64 * 0.2).round() as i32;
    let centred = Pos::new(HPos::Center, VPos::Center);
    let title_style = TextStyle::from((FONT, TITLE_PX).into_font())
        .color(&TEXT)
        .pos(centred);
    let centre_x = (PAD_LEFT + lay.y_labels + plot_w / 2) as i32;
    let title_y = (TITLE_H / 2) as i32 + nudge(TITLE_PX) + 2;
    top.draw_text(title, &title_style, (centre_x, title_y))
        .map_err(e)?;

    let main_w = PAD_LEFT + lay.y_labels + plot_w + GAP;
    let (left, right) = body.split_horizontally(main_w);
    let tick_font = (FONT, TICK_PX).into_font().color(&TEXT);
    let desc_font = (FONT, DESC_PX).into_font().color(&TEXT);

    // Main panel.
    let mut chart = ChartBuilder::on(&left)
        .margin_top(PAD_TOP)
        .margin_bottom(PAD_BOTTOM)
        .margin_left(PAD_LEFT)
        .margin_right(GAP)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(lay.y_labels)
        .build_cartesian_2d(xa..xb, ya..yb)
        .map_err(e)?;
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let (px0, py0) = (xr.start, yr.start);
    if ((xr.end - xr.start) as u32, (yr.end - yr.start) as u32) != (plot_w, plot_h) {
        return Err(format!(
            "plot area is {:?} x {:?} px, expected {plot_w} x {plot_h}",
            xr, yr
        ));
    }
    let image = BitMapElement::with_owned_buffer((px0, py0), (plot_w, plot_h), raster)
        .ok_or("raster size mismatch")?;
    root.draw(&image).map_err(e)?;
    let x_ticks = (plot_w as usize / X_TICK_PX).clamp(3, MAX_X_TICKS);
    let x_fmt = tick_formatter(tick_step(xa..xb, x_ticks));
    let y_fmt = tick_formatter(tick_step(ya..yb, Y_TICKS));
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(x_ticks)
        .y_labels(Y_TICKS)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .y_label_offset(nudge(TICK_PX))
        .label_style(tick_font.clone())
        .axis_desc_style(desc_font.clone())
        .axis_style(TEXT)
        .set_all_tick_mark_size(TICK)
        .x_desc("x (um)")
        .draw()
        .map_err(e)?;
    frame(root, (px0, py0), (plot_w, plot_h))?;
    let widest = |labels: Vec<String>| {
        labels
            .iter()
            .filter_map(|s| root.estimate_text_size(s, &tick_font).ok())
            .map(|(w, _)| w as i32)
            .max()
            .unwrap_or(0)
    };
    let y_ticks = chart.as_coord_spec().y_spec().key_points(Y_TICKS);
    let y_w = widest(y_ticks.iter().map(&y_fmt).collect());
    let rotated = desc_font.transform(FontTransform::Rotate270).pos(centred);
    let desc_x = px0 - 1 - (LABEL_DIST + DESC_GAP + DESC_PX / 2) as i32 - y_w;
    let mid_y = py0 + plot_h as i32 / 2;
    root.draw_text("y (um)", &rotated, (desc_x.max(DESC_PX as i32 / 2), mid_y))
        .map_err(e)?;

    // Colour bar, its plot area level with the main one.
    let mut bar = ChartBuilder::on(&right)
        .margin_top(PAD_TOP)
        .margin_bottom(PAD_BOTTOM)
        .margin_right(PAD_RIGHT)
        .x_label_area_size(X_LABELS)
        .right_y_label_area_size(lay.bar_labels)
        .build_cartesian_2d(0.0..1.0, 0.0..lay.vmax)
        .map_err(e)?;
    let (bx, by) = bar.plotting_area().get_pixel_range();
    let (bw, bh) = ((bx.end - bx.start) as u32, (by.end - by.start) as u32);
    let lut = colour_lut();
    let mut strip = Vec::with_capacity(bw as usize * bh as usize * 3);
    for r in 0..bh {
        let frac = 1.0 - r as f64 / (bh.max(2) - 1) as f64;
        let rgb = lut[(frac * (LUT_SIZE - 1) as f64).round() as usize];
        for _ in 0..bw {
            strip.extend_from_slice(&rgb);
        }
    }
    let strip = BitMapElement::with_owned_buffer((bx.start, by.start), (bw, bh), strip)
        .ok_or("colour bar size mismatch")?;
    root.draw(&strip).map_err(e)?;
    let v_fmt = tick_formatter(tick_step(0.0..lay.vmax, BAR_TICKS));
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(BAR_TICKS)
        .y_label_formatter(&v_fmt)
        .y_label_offset(nudge(TICK_PX))
        .label_style(tick_font.clone())
        .axis_style(TEXT)
        .set_all_tick_mark_size(TICK)
        .draw()
        .map_err(e)?;
    frame(root, (bx.start, by.start), (bw, bh))?;
    let v_ticks = bar.as_coord_spec().y_spec().key_points(BAR_TICKS);
    let v_w = widest(v_ticks.iter().map(&v_fmt).collect());
    let desc_x = bx.end + (LABEL_DIST + DESC_GAP + DESC_PX / 2) as i32 + v_w;
    let desc_x = desc_x.min((lay.width - DESC_PX / 2) as i32);
    root.draw_text("speed (cm/s)", &rotated, (desc_x, mid_y))
        .map_err(e)?;
    Ok((px0, py0))
}

/// A one-pixel frame just outside the `w` by `h` area at `corner`, on the axis lines.
fn frame(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    (x0, y0): (i32, i32),
    (w, h): (u32, u32),
) -> Result<(), String> {
    root.draw(&Rectangle::new(
        [(x0 - 1, y0 - 1), (x0 + w as i32, y0 + h as i32)],
        TEXT,
    ))
    .map_err(|e| e.to_string())
}

/// Tick labels for ticks `step` apart: as many decimals as the step needs.
fn tick_formatter(step: f64) -> impl Fn(&f64) -> String {
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10() - 1e-6).ceil().clamp(0.0, 9.0) as usize
    } else {
        0
    };
    let tiny = 0.5 * 10f64.powi(-(decimals as i32));
    move |v: &f64| {
        let v = if v.abs() < tiny { 0.0 } else { *v };
        format!("{v:.decimals$}")
    }
}

/// The spacing of the ticks plotters puts on `range` for at most `max_ticks` of them.
fn tick_step(range: std::ops::Range<f64>, max_ticks: usize) -> f64 {
    let span = range.end - range.start;
    let points = RangedCoordf64::from(range).key_points(max_ticks);
    points
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min)
        .min(span.abs())
}

/// Viridis (matplotlib's), sampled at 17 points; linear in between.
const VIRIDIS: [[u8; 3]; 17] = [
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
const LUT_SIZE: usize = 256;

/// The colour map at `LUT_SIZE` evenly spaced values in [0, 1].
fn colour_lut() -> &'static [[u8; 3]; LUT_SIZE] {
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
fn colour_map(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let f = t * (VIRIDIS.len() - 1) as f64;
    let i = (f.floor() as usize).min(VIRIDIS.len() - 2);
    let s = f - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    std::array::from_fn(|c| (a[c] as f64 + s * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// An RGB buffer to draw on.
struct Image<'a> {
    buf: &'a mut [u8],
    width: usize,
}

impl Image<'_> {
    /// Stroke the closed polyline `pts` (pixel coordinates, pixel centres at integers) with
    /// an anti-aliased line of half-width `hw`, touching only pixels in `clip` = (x0, y0, x1,
    /// y1), half-open. Coverage is the largest over the segments, so joints blend once.
    fn stroke_closed(
        &mut self,
        pts: &[(f64, f64)],
        hw: f64,
        rgb: [u8; 3],
        clip: (i32, i32, i32, i32),
    ) {
        if pts.len() < 2 {
            return;
        }
        let reach = hw + 1.0;
        let fold = |a: (f64, f64, f64, f64), p: &(f64, f64)| {
            (a.0.min(p.0), a.1.min(p.1), a.2.max(p.0), a.3.max(p.1))
        };
        let inf = f64::INFINITY;
        let (minx, miny, maxx, maxy) = pts.iter().fold((inf, inf, -inf, -inf), fold);
        let bx0 = ((minx - reach).floor() as i32).max(clip.0);
        let by0 = ((miny - reach).floor() as i32).max(clip.1);
        let bx1 = ((maxx + reach).ceil() as i32 + 1).min(clip.2);
        let by1 = ((maxy + reach).ceil() as i32 + 1).min(clip.3);
        if bx0 >= bx1 || by0 >= by1 {
            return;
        }
        let (bw, bh) = ((bx1 - bx0) as usize, (by1 - by0) as usize);
        let mut cov = vec![0.0f32; bw * bh];
        for s in 0..pts.len() {
            let (a, b) = (pts[s], pts[(s + 1) % pts.len()]);
            let x0 = ((a.0.min(b.0) - reach).floor() as i32).max(bx0);
            let x1 = ((a.0.max(b.0) + reach).ceil() as i32 + 1).min(bx1);
            let y0 = ((a.1.min(b.1) - reach).floor() as i32).max(by0);
            let y1 = ((a.1.max(b.1) + reach).ceil() as i32 + 1).min(by1);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let len2 = dx * dx + dy * dy;
            for y in y0..y1 {
                for x in x0..x1 {
                    let (px, py) = (x as f64 - a.0, y as f64 - a.1);
                    let t = if len2 > 0.0 {
                        ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let d = (px - t * dx).hypot(py - t * dy);
                    let c = (hw + 0.5 - d).clamp(0.0, 1.0) as f32;
                    let k = (y - by0) as usize * bw + (x - bx0) as usize;
                    if c > cov[k] {
                        cov[k] = c;
                    }
                }
            }
        }
        for (row, line) in cov.chunks_exact(bw).enumerate() {
            let y = by0 as usize + row;
            for (col, &c) in line.iter().enumerate() {
                if c <= 0.0 {
                    continue;
                }
                let k = (y * self.width + bx0 as usize + col) * 3;
                for (ch, &target) in self.buf[k..k + 3].iter_mut().zip(&rgb) {
                    *ch = (*ch as f32 + c * (target as f32 - *ch as f32)).round() as u8;
                }
            }
        }
    }
}

/// Encode an RGB buffer as PNG.
fn encode_png(rgb: &[u8], width: u32, height: u32) -> io::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut writer = enc.write_header().map_err(io::Error::other)?;
        writer.write_image_data(rgb).map_err(io::Error::other)?;
        writer.finish().map_err(io::Error::other)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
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
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/paper/asym_hct16.ron");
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
}
