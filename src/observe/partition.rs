//! The steady partition of a suspension, measured over many passages: how the cells and the
//! blood divide between the two branches (FQE against FQB), and the discharge and tube
//! hematocrits (HD, HT) of the parent and each branch.
//!
//! The box is periodic, so cells go round and pass the branch station again and again.
//!
//! - **Warm-up.** The first lap of every cell: the window opens at the time the last cell
//!   has travelled one box length from where it started ([`window_start_s`]), and closes at
//!   the end of the run. A cell that never completes a lap keeps the window shut.
//! - **FQE.** The passages through the branch station (the centroid crossing
//!   `observe.flux.branch_x_m`) inside the window, by branch: `fqe_upper = upper / passages`.
//! - **FQB.** The time-averaged flow rates of the branch columns at the monitor samples inside
//!   the window: `fqb_upper = <Q_upper> / (<Q_upper> + <Q_lower>)`.
//! - **HD.** Cell area carried through the station over blood carried through it:
//!   `sum of the passing cells' areas / (window length <Q>)`. In a branch, the branch's
//!   passages and flow; in the parent, all passages (each cell through a branch came through
//!   the parent) and the parent's flow.
//! - **HT.** The time-averaged cell area over the fluid area of a section: the straight
//!   parent channel around `parent_x_m` (all its columns), and a slab [`BRANCH_SLAB_M`] long
//!   centred on `branch_x_m`, split at `split_y_m`, for each branch. A cell's area is clipped
//!   exactly to the section (its polygon against the section's rectangles).
//! - **Interval for FQE.** Batch means: the window is cut into as many batches of equal
//!   length as it holds mean laps (passages over cells, at least 2), one FQE per batch, and
//!   `fqe +- t(0.975, B - 1) sd / sqrt(B)`. One batch of one mean lap holds every cell about
//!   once, so the correlation between the cells of one lap stays inside a batch.

use super::Fluxes;
use crate::case::FluxSpec;
use crate::case::units::Units;
use crate::cells::{Branch, CellSystem};
use crate::geometry::Geometry;
use crate::lattice::Moments;
use serde::{Deserialize, Serialize};

/// Length (m) of each branch's section for the tube hematocrit, centred on the branch
/// station: a little over three cell radii, short enough that the branch's width changes
/// little along it in the paper's geometry.
pub const BRANCH_SLAB_M: f64 = 10e-6;

/// What the warm-up is, as summary.json says it.
pub const WARMUP: &str = "the first lap of every cell";

/// How the interval for FQE is made, as summary.json says it.
pub const CI_METHOD: &str = "batch means: the window cut into batches of one mean lap each \
                             (passages over cells), 95 % t interval over the batches' FQE";

/// One monitor sample: the flow rates and the cell area in each section.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct PartitionSample {
    pub t_s: f64,
    /// Flow rates per unit depth (m^2/s) at the flux stations.
    pub q_m2_s: [f64; 3],
    /// Cell area (m^2) inside the parent section and the upper and lower branch sections.
    pub cell_area_m2: [f64; 3],
}

/// A region of the box: x intervals (m, within the box) times one y interval.
#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    pub x_ranges_m: Vec<[f64; 2]>,
    pub y_range_m: [f64; 2],
    /// Area (m^2) of the fluid nodes whose centres lie inside.
    pub fluid_area_m2: f64,
}

impl Section {
    fn new(geometry: &Geometry, x_ranges_m: Vec<[f64; 2]>, y_range_m: [f64; 2]) -> Self {
        let g = geometry.grid;
        let solid = geometry.solid_slice();
        let mut n = 0usize;
        for j in 0..g.ny {
            let y = g.y_m(j);
            if y <= y_range_m[0] || y >= y_range_m[1] {
                continue;
            }
            for i in 0..g.nx {
                let x = g.x_m(i);
                if !solid[j * g.nx + i] && x_ranges_m.iter().any(|r| x > r[0] && x < r[1]) {
                    n += 1;
                }
            }
        }
        Section {
            x_ranges_m,
            y_range_m,
            fluid_area_m2: n as f64 * g.dx_m * g.dx_m,
        }
    }

    /// Area (m^2) of the closed polygon `pos` (x unwrapped) inside this section, the box
    /// periodic in x with length `l` from `x0`.
    pub fn polygon_area_m2(&self, pos: &[[f64; 2]], x0: f64, l: f64) -> f64 {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in pos {
            lo = lo.min(p[0]);
            hi = hi.max(p[0]);
            ylo = ylo.min(p[1]);
            yhi = yhi.max(p[1]);
        }
        if !(lo.is_finite() && hi.is_finite())
            || yhi <= self.y_range_m[0]
            || ylo >= self.y_range_m[1]
        {
            return 0.0;
        }
        // Shift the polygon by whole box lengths so that its left edge lies in the box; it
        // can then reach into the next image only.
        let k = ((lo - x0) / l).floor();
        let mut total = 0.0;
        for m in [0.0, 1.0] {
            let shift = (k + m) * l;
            for r in &self.x_ranges_m {
                let (a, b) = (r[0] + shift, r[1] + shift);
                if hi <= a || lo >= b {
                    continue;
                }
                total += clipped_area(pos, [a, b], self.y_range_m);
            }
        }
        total
    }
}

/// The three sections of a scene: the parent's, the upper branch's, the lower branch's.
#[derive(Clone, Debug)]
pub struct Sections {
    pub parent: Section,
    pub upper: Section,
    pub lower: Section,
}

impl Sections {
    /// The parent section is every column of the straight parent channel through
    /// `parent_x_m` ([`super::StraightSection`]), between its walls; where there is none (the
    /// parent column crosses more than one channel), a slab [`BRANCH_SLAB_M`] long around it.
    pub fn new(geometry: &Geometry, spec: &FluxSpec) -> Self {
        let g = geometry.grid;
        let (y0, y1) = (g.origin_m.1, g.origin_m.1 + g.ny as f64 * g.dx_m);
        let slab = |x: f64| {
            let i0 = g.column_nearest(x - 0.5 * BRANCH_SLAB_M);
            let i1 = g.column_nearest(x + 0.5 * BRANCH_SLAB_M);
            vec![[g.x_m(i0) - 0.5 * g.dx_m, g.x_m(i1) + 0.5 * g.dx_m]]
        };
        let parent = match super::StraightSection::find(geometry, spec.parent_x_m) {
            Some(s) => {
                let mut ranges = Vec::new();
                let mut start = None;
                for i in 0..=g.nx {
                    let on = i < g.nx && s.columns[i];
                    match (on, start) {
                        (true, None) => start = Some(i),
                        (false, Some(a)) => {
                            ranges.push([g.x_m(a) - 0.5 * g.dx_m, g.x_m(i - 1) + 0.5 * g.dx_m]);
                            start = None;
                        }
                        _ => {}
                    }
                }
                Section::new(geometry, ranges, [s.y_low_m, s.y_high_m])
            }
            None => Section::new(geometry, slab(spec.parent_x_m), [y0, y1]),
        };
        Sections {
            parent,
            upper: Section::new(geometry, slab(spec.branch_x_m), [spec.split_y_m, y1]),
            lower: Section::new(geometry, slab(spec.branch_x_m), [y0, spec.split_y_m]),
        }
    }
}

/// Area (m^2) of the polygon `pos` inside the rectangle `[x] x [y]`: Sutherland-Hodgman
/// clipping against the four sides, which gives the exact area for any simple polygon (a
/// non-convex one may leave zero-width slivers along the sides, which have no area).
pub fn clipped_area(pos: &[[f64; 2]], x: [f64; 2], y: [f64; 2]) -> f64 {
    let mut poly: Vec<[f64; 2]> = pos.to_vec();
    let mut next = Vec::with_capacity(pos.len() + 8);
    // (axis, bound, keep the side above the bound)
    for (axis, bound, above) in [
        (0, x[0], true),
        (0, x[1], false),
        (1, y[0], true),
        (1, y[1], false),
    ] {
        next.clear();
        let inside = |p: &[f64; 2]| {
            if above {
                p[axis] >= bound
            } else {
                p[axis] <= bound
            }
        };
        let n = poly.len();
        for k in 0..n {
            let (a, b) = (poly[k], poly[(k + 1) % n]);
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                next.push(a);
            }
            if ia != ib {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                let mut p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                p[axis] = bound;
                next.push(p);
            }
        }
        std::mem::swap(&mut poly, &mut next);
        if poly.len() < 3 {
            return 0.0;
        }
    }
    crate::cells::membrane::area(&poly).abs()
}

/// The flow rates per unit depth (m^2/s) at the case's flux stations, from the lattice's
/// moments: the same columns and split as [`super::FlowField::fluxes`].
pub fn fluxes_from_moments(
    m: &Moments,
    units: &Units,
    geometry: &Geometry,
    spec: &FluxSpec,
) -> Fluxes {
    super::station_fluxes(
        &geometry.grid,
        geometry.solid_slice(),
        &m.ux,
        units.velocity_scale(),
        spec,
    )
}

/// The samples of a run so far, one per monitor sample, and the sections they measure.
#[derive(Clone, Debug)]
pub struct PartitionAccumulator {
    sections: Sections,
    samples: Vec<PartitionSample>,
}

impl PartitionAccumulator {
    pub fn new(sections: Sections, samples: Vec<PartitionSample>) -> Self {
        PartitionAccumulator { sections, samples }
    }
    pub fn samples(&self) -> &[PartitionSample] {
        &self.samples
    }
    pub fn sections(&self) -> &Sections {
        &self.sections
    }

    /// Take one sample at time `t_s`: `fluxes` from this instant's moments, and the cells.
    pub fn sample(&mut self, t_s: f64, fluxes: Fluxes, cells: &CellSystem) {
        let (x0, l) = (cells.x0_m, cells.box_length_m);
        let mut area = [0.0; 3];
        for c in &cells.cells {
            for (a, s) in area.iter_mut().zip([
                &self.sections.parent,
                &self.sections.upper,
                &self.sections.lower,
            ]) {
                *a += s.polygon_area_m2(&c.pos, x0, l);
            }
        }
        self.samples.push(PartitionSample {
            t_s,
            q_m2_s: [fluxes.parent, fluxes.upper, fluxes.lower],
            cell_area_m2: area,
        });
    }
}

/// The time at which the last cell completed its first lap (travelled one box length), or
/// `None` while some cell has not.
pub fn window_start_s(cells: &CellSystem) -> Option<f64> {
    cells
        .cells
        .iter()
        .map(|c| c.transit_s)
        .try_fold(f64::NEG_INFINITY, |m, t| t.map(|t| m.max(t)))
}

/// Every passage after `t_w`: `(time, branch, the cell's equilibrium area)`, sorted by time.
pub fn measured_passages(cells: &CellSystem, t_w: f64) -> Vec<(f64, Branch, f64)> {
    let mut v: Vec<(f64, Branch, f64)> = cells
        .cells
        .iter()
        .flat_map(|c| {
            (c.passages_s.iter().zip(&c.passage_branches))
                .filter(move |(t, _)| **t > t_w)
                .map(move |(&t, &b)| (t, b, c.params.area_eq_m2))
        })
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

/// The number of passages measured so far (0 while the window is shut).
pub fn measured_count(cells: &CellSystem) -> usize {
    window_start_s(cells).map_or(0, |t_w| {
        (cells.cells.iter())
            .map(|c| c.passages_s.iter().filter(|&&t| t > t_w).count())
            .sum()
    })
}

/// A section's two hematocrits over the window.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Hematocrits {
    /// Tube hematocrit: the mean cell area over the section's fluid area.
    pub tube: f64,
    /// Discharge hematocrit: cell area through the station over blood through it; `null`
    /// without flow.
    pub discharge: Option<f64>,
    /// `tube / discharge`, the Fahraeus ratio.
    pub tube_over_discharge: Option<f64>,
    /// Fluid area of the section (m^2).
    pub section_area_m2: f64,
}

/// summary.json's `partition`: the steady partition over the measurement window.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PartitionSummary {
    pub warmup: &'static str,
    /// When the window opened (the last cell's first lap done); `null` if it never did.
    pub window_start_s: Option<f64>,
    pub window_end_s: f64,
    /// Passages through the branch station inside the window, and by branch.
    pub passages: usize,
    pub upper: usize,
    pub lower: usize,
    pub fqe_upper: Option<f64>,
    pub fqe_lower: Option<f64>,
    /// 95 % interval for `fqe_upper` (that of `fqe_lower` is `1 -` it, reversed); `null`
    /// with fewer than 2 batches.
    pub fqe_upper_ci95: Option<[f64; 2]>,
    pub ci_method: &'static str,
    pub batches: usize,
    /// Time-averaged share of the branch flow.
    pub fqb_upper: Option<f64>,
    pub fqb_lower: Option<f64>,
    /// Time-averaged flow rates (m^2/s) at the flux stations: parent, upper, lower.
    pub mean_flux_m2_s: Option<[f64; 3]>,
    /// Monitor samples inside the window.
    pub samples: usize,
    pub parent: Option<Hematocrits>,
    pub upper_branch: Option<Hematocrits>,
    pub lower_branch: Option<Hematocrits>,
    /// Why something is `null`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom.
pub fn t975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => TABLE[df - 1],
        _ => {
            // Cornish-Fisher expansion about the normal quantile; within 1e-4 beyond 30.
            let z = 1.959_963_985_f64;
            let n = df as f64;
            z + (z.powi(3) + z) / (4.0 * n)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * n * n)
        }
    }
}

/// Batch means: `(interval, batches)` for the share of upper passages among `passages`
/// (time, is upper) in `[t0, t1]`, cut into `batches` equal spans; empty spans are left out.
pub fn batch_interval(
    passages: &[(f64, bool)],
    t0: f64,
    t1: f64,
    batches: usize,
    centre: f64,
) -> Option<[f64; 2]> {
    if batches < 2 || t1 <= t0 {
        return None;
    }
    let mut n = vec![0usize; batches];
    let mut u = vec![0usize; batches];
    for &(t, up) in passages {
        let k = (((t - t0) / (t1 - t0)) * batches as f64).floor() as isize;
        let k = k.clamp(0, batches as isize - 1) as usize;
        n[k] += 1;
        u[k] += up as usize;
    }
    let shares: Vec<f64> = (n.iter().zip(&u))
        .filter(|(n, _)| **n > 0)
        .map(|(&n, &u)| u as f64 / n as f64)
        .collect();
    let b = shares.len();
    if b < 2 {
        return None;
    }
    let mean = shares.iter().sum::<f64>() / b as f64;
    let var = shares.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (b - 1) as f64;
    let half = t975(b - 1) * (var / b as f64).sqrt();
    Some([(centre - half).max(0.0), (centre + half).min(1.0)])
}

/// The partition over the window `[window_start_s(cells), t_end]`.
pub fn summarize(acc: &PartitionAccumulator, cells: &CellSystem, t_end: f64) -> PartitionSummary {
    let mut s = PartitionSummary {
        warmup: WARMUP,
        window_start_s: None,
        window_end_s: t_end,
        passages: 0,
        upper: 0,
        lower: 0,
        fqe_upper: None,
        fqe_lower: None,
        fqe_upper_ci95: None,
        ci_method: CI_METHOD,
        batches: 0,
        fqb_upper: None,
        fqb_lower: None,
        mean_flux_m2_s: None,
        samples: 0,
        parent: None,
        upper_branch: None,
        lower_branch: None,
        note: None,
    };
    let Some(t_w) = window_start_s(cells) else {
        let waiting = cells.cells.iter().filter(|c| c.transit_s.is_none()).count();
        s.note = Some(format!(
            "the window never opened: {waiting} of {} cells had not completed their first lap \
             (one box length) by the end",
            cells.cells.len()
        ));
        return s;
    };
    s.window_start_s = Some(t_w);
    let passages = measured_passages(cells, t_w);
    s.passages = passages.len();
    s.upper = passages.iter().filter(|p| p.1 == Branch::Upper).count();
    s.lower = s.passages - s.upper;
    if s.passages > 0 {
        let f = s.upper as f64 / s.passages as f64;
        s.fqe_upper = Some(f);
        s.fqe_lower = Some(1.0 - f);
        s.batches = s.passages / cells.cells.len().max(1);
        let flags: Vec<(f64, bool)> = passages
            .iter()
            .map(|p| (p.0, p.1 == Branch::Upper))
            .collect();
        s.fqe_upper_ci95 = batch_interval(&flags, t_w, t_end, s.batches, f);
    }
    let inside: Vec<&PartitionSample> = acc.samples.iter().filter(|p| p.t_s > t_w).collect();
    s.samples = inside.len();
    if inside.is_empty() {
        s.note = Some("no monitor sample inside the window".into());
        return s;
    }
    let mean = |f: &dyn Fn(&PartitionSample) -> f64| {
        inside.iter().map(|p| f(p)).sum::<f64>() / inside.len() as f64
    };
    let q = [0, 1, 2].map(|k| mean(&|p| p.q_m2_s[k]));
    let a = [0, 1, 2].map(|k| mean(&|p| p.cell_area_m2[k]));
    s.mean_flux_m2_s = Some(q);
    let branches = q[1] + q[2];
    if branches > 0.0 {
        s.fqb_upper = Some(q[1] / branches);
        s.fqb_lower = Some(q[2] / branches);
    }
    let duration = t_end - t_w;
    // `+ 0.0`: an empty sum is -0.0, which would print as a negative zero.
    let carried = |b: Option<Branch>| -> f64 {
        (passages.iter())
            .filter(|p| b.is_none_or(|b| p.1 == b))
            .map(|p| p.2)
            .sum::<f64>()
            + 0.0
    };
    let secs = &acc.sections;
    let pair = |k: usize, sec: &Section, b: Option<Branch>| {
        let tube = a[k] / sec.fluid_area_m2.max(f64::MIN_POSITIVE);
        let discharge = (q[k] > 0.0 && duration > 0.0).then(|| carried(b) / (duration * q[k]));
        Hematocrits {
            tube,
            discharge,
            tube_over_discharge: discharge.filter(|d| *d > 0.0).map(|d| tube / d),
            section_area_m2: sec.fluid_area_m2,
        }
    };
    s.parent = Some(pair(0, &secs.parent, None));
    s.upper_branch = Some(pair(1, &secs.upper, Some(Branch::Upper)));
    s.lower_branch = Some(pair(2, &secs.lower, Some(Branch::Lower)));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: [f64; 2], h: f64) -> Vec<[f64; 2]> {
        vec![
            [c[0] - h, c[1] - h],
            [c[0] + h, c[1] - h],
            [c[0] + h, c[1] + h],
            [c[0] - h, c[1] + h],
        ]
    }

    #[test]
    fn clipping_gives_the_exact_area_inside() {
        let s = square([0.0, 0.0], 1.0);
        assert_eq!(clipped_area(&s, [-5.0, 5.0], [-5.0, 5.0]), 4.0);
        assert_eq!(clipped_area(&s, [0.0, 5.0], [-5.0, 5.0]), 2.0);
        assert_eq!(clipped_area(&s, [0.5, 5.0], [0.0, 5.0]), 0.5);
        assert_eq!(clipped_area(&s, [2.0, 5.0], [-5.0, 5.0]), 0.0);
        // A circle of 400 nodes cut through its middle: half its polygon's area either side.
        let n = 400;
        let ring: Vec<[f64; 2]> = (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                [3.0 + a.cos(), 2.0 + a.sin()]
            })
            .collect();
        let whole = crate::cells::membrane::area(&ring);
        let left = clipped_area(&ring, [0.0, 3.0], [0.0, 4.0]);
        let right = clipped_area(&ring, [3.0, 9.0], [0.0, 4.0]);
        assert!((left + right - whole).abs() < 1e-12 * whole);
        assert!((left - 0.5 * whole).abs() < 1e-12 * whole);
        // A non-convex (L-shaped) polygon cut across both arms.
        let l = vec![
            [0.0, 0.0],
            [3.0, 0.0],
            [3.0, 1.0],
            [1.0, 1.0],
            [1.0, 3.0],
            [0.0, 3.0],
        ];
        assert!((clipped_area(&l, [0.5, 9.0], [0.5, 9.0]) - (2.5 * 0.5 + 0.5 * 2.0)).abs() < 1e-15);
    }

    #[test]
    fn a_section_counts_the_periodic_images() {
        let sec = Section {
            x_ranges_m: vec![[0.0, 1.0], [9.0, 10.0]],
            y_range_m: [-5.0, 5.0],
            fluid_area_m2: 20.0,
        };
        // A square astride the box's seam at x = 0 = 10, unwrapped two laps on.
        let s = square([20.0, 0.0], 0.5);
        assert!((sec.polygon_area_m2(&s, 0.0, 10.0) - 1.0).abs() < 1e-12);
        let s = square([25.0, 0.0], 0.5);
        assert_eq!(sec.polygon_area_m2(&s, 0.0, 10.0), 0.0);
    }

    #[test]
    fn student_quantiles() {
        assert_eq!(t975(1), 12.706);
        assert_eq!(t975(30), 2.042);
        assert!((t975(31) - 2.0395).abs() < 1e-3);
        assert!((t975(60) - 2.0003).abs() < 1e-3);
        assert!((t975(120) - 1.9799).abs() < 1e-3);
    }

    #[test]
    fn batch_means_of_alternating_and_of_mixed_batches() {
        // Every batch half upper: no spread, a zero-width interval.
        let p: Vec<(f64, bool)> = (0..40).map(|k| (k as f64 + 0.5, k % 2 == 0)).collect();
        assert_eq!(batch_interval(&p, 0.0, 40.0, 4, 0.5), Some([0.5, 0.5]));
        // Batches of 0 and 1: shares 0, 1, 0, 1 -> sd 0.577, half-width t(3) sd / 2.
        let p: Vec<(f64, bool)> = (0..40)
            .map(|k| (k as f64 + 0.5, (k / 10) % 2 == 1))
            .collect();
        let ci = batch_interval(&p, 0.0, 40.0, 4, 0.5).unwrap();
        let half = 3.182 * (1.0f64 / 3.0).sqrt() / 2.0;
        assert!((ci[1] - (0.5 + half).min(1.0)).abs() < 1e-12);
        assert_eq!(ci[0], (0.5 - half).max(0.0));
        assert_eq!(batch_interval(&p, 0.0, 40.0, 1, 0.5), None);
    }
}
