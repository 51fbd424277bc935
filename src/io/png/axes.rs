//! Everything plotters draws: the background, the title line, the main panel's axes, ticks and
//! descriptions around the speed raster, and the colour bar with its own ticks.

use super::FONT;
use super::colour::{BACKGROUND, LUT_SIZE, TEXT, colour_lut};
use super::layout::{
    BAR_TICKS, DESC_GAP, DESC_PX, GAP, LABEL_DIST, Layout, MAX_X_TICKS, PAD_BOTTOM, PAD_LEFT,
    PAD_RIGHT, PAD_TOP, TICK, TICK_PX, TITLE_H, TITLE_PX, X_LABELS, X_TICK_PX, Y_TICKS,
    tick_formatter, tick_step,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Everything plotters draws: background, title, the raster inside its axes, the colour bar.
/// Returns the plot area's top-left pixel.
pub(super) fn draw_frame(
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
