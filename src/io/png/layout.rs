//! The picture's geometry: the pixel sizes of its parts (margins, label areas, font sizes,
//! plot-area limits), the [`Layout`] computed from the box and the colour range, and the tick
//! spacing and labels that plotters will draw.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Target image width (px) for a box wider than tall.
pub(super) const TARGET_WIDTH: u32 = 1200;
/// Height of the band holding the title line.
pub(super) const TITLE_H: u32 = 42;
/// Space above the plot area, below the title band.
pub(super) const PAD_TOP: u32 = 8;
/// Left margin of the image.
pub(super) const PAD_LEFT: u32 = 8;
/// x label area (tick labels and "x (um)") and the margin under it.
pub(super) const X_LABELS: u32 = 46;
pub(super) const PAD_BOTTOM: u32 = 6;
/// Gap between the plot area and the colour bar.
pub(super) const GAP: u32 = 24;
/// Width of the colour bar and the right margin of the image.
const BAR_W: u32 = 22;
pub(super) const PAD_RIGHT: u32 = 8;
/// Tick marks, and the distance plotters puts tick labels from the axis (twice the mark).
pub(super) const TICK: u32 = 5;
pub(super) const LABEL_DIST: u32 = 2 * TICK;
/// Font sizes (px): title, axis descriptions, tick labels.
pub(super) const TITLE_PX: u32 = 21;
pub(super) const DESC_PX: u32 = 16;
pub(super) const TICK_PX: u32 = 14;
/// Space between the widest tick label and the rotated axis description.
pub(super) const DESC_GAP: u32 = 8;
/// Plot-area height limits (px). Inside them the plot keeps the box's aspect ratio; a box
/// too tall or too flat for them is stretched.
const MIN_PLOT_H: u32 = 180;
const MAX_PLOT_H: u32 = 620;
/// Narrowest plot area (px), for boxes much taller than wide.
const MIN_PLOT_W: u32 = 320;
/// Most ticks per axis; on x, also at least this many pixels per tick.
pub(super) const MAX_X_TICKS: usize = 12;
pub(super) const X_TICK_PX: usize = 80;
pub(super) const Y_TICKS: usize = 8;
pub(super) const BAR_TICKS: usize = 8;

/// Pixel sizes of the picture's parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Layout {
    /// Box extent (um): x from, x to, y from, y to.
    pub(super) extent: (f64, f64, f64, f64),
    /// Top of the colour range (cm/s).
    pub(super) vmax: f64,
    /// Left label area (tick labels and "y (um)") and the colour bar's right one.
    pub(super) y_labels: u32,
    pub(super) bar_labels: u32,
    pub(super) plot_w: u32,
    pub(super) plot_h: u32,
    pub(super) width: u32,
    pub(super) height: u32,
}

impl Layout {
    /// About [`TARGET_WIDTH`] wide; the plot area keeps the box's aspect ratio while its
    /// height stays in [`MIN_PLOT_H`, `MAX_PLOT_H`]. A box taller than that allows gets a
    /// narrower plot (and picture), down to [`MIN_PLOT_W`]; beyond the limits it is stretched.
    pub(super) fn new(extent: (f64, f64, f64, f64), vmax: f64) -> Self {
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

/// Tick labels for ticks `step` apart: as many decimals as the step needs.
pub(super) fn tick_formatter(step: f64) -> impl Fn(&f64) -> String {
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
pub(super) fn tick_step(range: std::ops::Range<f64>, max_ticks: usize) -> f64 {
    let span = range.end - range.start;
    let points = RangedCoordf64::from(range).key_points(max_ticks);
    points
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min)
        .min(span.abs())
}
