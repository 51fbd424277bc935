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
//!
//! The parts are in private submodules: `layout` (the pixel sizes of the picture and the tick
//! spacing), `colour` (the colours, the colour map and the speed raster), `axes` (everything
//! plotters draws) and `outline` (the wrapping of cell outlines into the periodic box and their
//! anti-aliased strokes). This module holds the entry point, the embedded font and the encoder.

mod axes;
mod colour;
mod layout;
mod outline;
#[cfg(test)]
mod tests;

use crate::cells::CellSystem;
use crate::observe::FlowField;
use axes::draw_frame;
use colour::{OUTLINE_CORE, OUTLINE_EDGE, speed_raster};
use layout::Layout;
use outline::{Image, wrapped_copies};
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::io;
use std::sync::OnceLock;

/// DejaVu Sans (Bitstream Vera licence, see `assets/DejaVuSans-LICENSE.txt`).
const FONT_BYTES: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
/// Name the font is registered under; private to this crate's pictures.
const FONT: &str = "rbcflow-dejavu-sans";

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
