//! Cell shapes in a flow, as the capsule-in-shear benchmark reads them: the Taylor
//! deformation and the inclination from the membrane polygon's inertia tensor, the membrane's
//! tank-treading from one node's angle about the centroid, and the tumbling or swinging of the
//! long axis. Sampled at the monitor's times into `cells_shape.csv`; summarised over the
//! second half of the run in summary.json's `cells.shape`.

use crate::cells::CellSystem;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Runs with at most this many cells record their shapes unless the case says otherwise
/// (`output.cell_shapes`); a suspension of dozens would fill memory and checkpoints.
pub const AUTO_MAX_CELLS: usize = 16;

/// The polygon's area moments about its centroid, `(Ixx, Iyy, Ixy)` with `Ixx = int x^2 dA`
/// (m^4), exact for the polygon (Green's theorem), for either orientation.
pub fn second_moments(pos: &[[f64; 2]]) -> (f64, f64, f64) {
    let n = pos.len();
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    // About the first node, for round-off.
    let o = pos[0];
    for k in 0..n {
        let p = [pos[k][0] - o[0], pos[k][1] - o[1]];
        let q = [pos[(k + 1) % n][0] - o[0], pos[(k + 1) % n][1] - o[1]];
        let c = p[0] * q[1] - q[0] * p[1];
        a += c;
        cx += (p[0] + q[0]) * c;
        cy += (p[1] + q[1]) * c;
        sxx += (p[0] * p[0] + p[0] * q[0] + q[0] * q[0]) * c;
        syy += (p[1] * p[1] + p[1] * q[1] + q[1] * q[1]) * c;
        sxy += (p[0] * q[1] + 2.0 * p[0] * p[1] + 2.0 * q[0] * q[1] + q[0] * p[1]) * c;
    }
    let area = a / 2.0;
    let (cx, cy) = (cx / (6.0 * area), cy / (6.0 * area));
    let (sxx, syy, sxy) = (sxx / 12.0, syy / 12.0, sxy / 24.0);
    // Signed by the orientation, as the area is: the ratios below do not care.
    (
        sxx - area * cx * cx,
        syy - area * cy * cy,
        sxy - area * cx * cy,
    )
}

/// The Taylor deformation `D = (L - B)/(L + B)` and the inclination of the long axis to +x
/// (radians, in (-pi/2, pi/2]) of the ellipse with the polygon's inertia tensor: its
/// semi-axes go as the square roots of the tensor's eigenvalues.
pub fn taylor_and_inclination(pos: &[[f64; 2]]) -> (f64, f64) {
    let (ixx, iyy, ixy) = second_moments(pos);
    let (ixx, iyy, ixy) = if ixx + iyy < 0.0 {
        (-ixx, -iyy, -ixy)
    } else {
        (ixx, iyy, ixy)
    };
    let mean = 0.5 * (ixx + iyy);
    let half = (0.25 * (ixx - iyy).powi(2) + ixy * ixy).sqrt();
    let (l1, l2) = (mean + half, (mean - half).max(0.0));
    let (a, b) = (l1.sqrt(), l2.sqrt());
    let d = (a - b) / (a + b);
    let mut angle = 0.5 * (2.0 * ixy).atan2(ixx - iyy);
    if angle <= -PI / 2.0 {
        angle += PI;
    }
    (d, angle)
}

/// One cell's shape at one monitor time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeSample {
    pub t_s: f64,
    pub cell: usize,
    pub taylor_deformation: f64,
    /// The long axis to +x, continued across +-90 degrees from the cell's last sample (so a
    /// tumbling cell's angle keeps turning), degrees.
    pub inclination_deg: f64,
    /// Node 0's angle about the centroid, continued across +-180 degrees, degrees.
    pub node_angle_deg: f64,
}

/// The shape series of a run so far.
#[derive(Clone, Debug, Default)]
pub struct ShapeAccumulator {
    samples: Vec<ShapeSample>,
}

/// `value` plus the multiple of `period` that brings it nearest `previous`.
fn continue_angle(value: f64, previous: Option<f64>, period: f64) -> f64 {
    match previous {
        None => value,
        Some(p) => value + period * ((p - value) / period).round(),
    }
}

impl ShapeAccumulator {
    pub fn from_samples(samples: Vec<ShapeSample>) -> Self {
        ShapeAccumulator { samples }
    }
    pub fn samples(&self) -> &[ShapeSample] {
        &self.samples
    }

    /// One sample of every cell at time `t_s`.
    pub fn sample(&mut self, t_s: f64, cells: &CellSystem) {
        let n = cells.cells.len();
        let last: Vec<Option<ShapeSample>> = (0..n)
            .map(|k| {
                self.samples
                    .len()
                    .checked_sub(n - k)
                    .map(|i| self.samples[i])
                    .filter(|s| s.cell == k)
            })
            .collect();
        for (k, c) in cells.cells.iter().enumerate() {
            let (d, incl) = taylor_and_inclination(&c.pos);
            let cen = crate::cells::membrane::centroid(&c.pos);
            let node = (c.pos[0][1] - cen[1])
                .atan2(c.pos[0][0] - cen[0])
                .to_degrees();
            self.samples.push(ShapeSample {
                t_s,
                cell: k,
                taylor_deformation: d,
                inclination_deg: continue_angle(
                    incl.to_degrees(),
                    last[k].map(|s| s.inclination_deg),
                    180.0,
                ),
                node_angle_deg: continue_angle(node, last[k].map(|s| s.node_angle_deg), 360.0),
            });
        }
    }

    /// `cells_shape.csv`.
    pub fn csv(&self) -> String {
        let mut s = String::from(CSV_HEADER);
        s.push('\n');
        for p in &self.samples {
            s += &format!(
                "{:e},{},{:e},{:e},{:e}\n",
                p.t_s, p.cell, p.taylor_deformation, p.inclination_deg, p.node_angle_deg
            );
        }
        s
    }

    /// The shapes over the second half of the run (`t > t_end / 2`), cell by cell.
    pub fn summarize(&self, t_end_s: f64, cells: usize) -> Option<ShapeSummary> {
        let per: Vec<CellShape> = (0..cells)
            .filter_map(|k| {
                let s: Vec<&ShapeSample> = (self.samples.iter())
                    .filter(|p| p.cell == k && p.t_s > 0.5 * t_end_s)
                    .collect();
                cell_shape(&s)
            })
            .collect();
        if per.is_empty() {
            return None;
        }
        let mean = |f: &dyn Fn(&CellShape) -> Option<f64>| -> Option<f64> {
            let v: Vec<f64> = per.iter().filter_map(f).collect();
            (v.len() == per.len()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let motion = if per.iter().all(|c| c.motion == per[0].motion) {
            per[0].motion
        } else {
            "mixed"
        };
        Some(ShapeSummary {
            cells: per.len(),
            samples: per.iter().map(|c| c.samples).sum(),
            motion,
            taylor_deformation: mean(&|c| Some(c.taylor_deformation)).unwrap_or(f64::NAN),
            inclination_deg: mean(&|c| Some(c.inclination_deg)).unwrap_or(f64::NAN),
            inclination_range_deg: [
                per.iter()
                    .map(|c| c.inclination_range_deg[0])
                    .fold(f64::INFINITY, f64::min),
                per.iter()
                    .map(|c| c.inclination_range_deg[1])
                    .fold(f64::NEG_INFINITY, f64::max),
            ],
            tank_treading_period_s: mean(&|c| c.tank_treading_period_s),
            tumbling_period_s: mean(&|c| c.tumbling_period_s),
            swinging_period_s: mean(&|c| c.swinging_period_s),
        })
    }
}

pub const CSV_HEADER: &str = "time_s,cell_id,taylor_deformation,inclination_deg,node_angle_deg";

/// One cell's shape over a window.
#[derive(Clone, Debug, PartialEq)]
struct CellShape {
    samples: usize,
    motion: &'static str,
    taylor_deformation: f64,
    inclination_deg: f64,
    inclination_range_deg: [f64; 2],
    tank_treading_period_s: Option<f64>,
    tumbling_period_s: Option<f64>,
    swinging_period_s: Option<f64>,
}

/// The least-squares slope of `y` against `t`.
fn slope(t: &[f64], y: &[f64]) -> f64 {
    let n = t.len() as f64;
    let (mt, my) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let num: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let den: f64 = t.iter().map(|a| (a - mt).powi(2)).sum();
    num / den
}

/// The period of an angle series (degrees) that turns steadily on average but not at a
/// uniform rate (a node on an elongated membrane runs fast round the tips and slowly along the
/// flanks): twice the mean time between its crossings of multiples of 180 degrees, the
/// shape's own symmetry. `None` with fewer than two crossings: less than half a turn is no
/// measure of a period.
fn half_turns_period(t: &[f64], a: &[f64]) -> Option<f64> {
    let mut cross = vec![];
    for k in 1..t.len() {
        let (m0, m1) = ((a[k - 1] / 180.0).floor(), (a[k] / 180.0).floor());
        if m0 != m1 {
            // The multiple of 180 between the two samples (one per step at these rates).
            let level = 180.0 * m0.max(m1);
            let f = (level - a[k - 1]) / (a[k] - a[k - 1]);
            cross.push(t[k - 1] + f * (t[k] - t[k - 1]));
        }
    }
    (cross.len() >= 2).then(|| 2.0 * (cross[cross.len() - 1] - cross[0]) / (cross.len() - 1) as f64)
}

/// Swinging below this range of the inclination over the window is taken as steady.
const STEADY_RANGE_DEG: f64 = 2.0;

fn cell_shape(s: &[&ShapeSample]) -> Option<CellShape> {
    if s.len() < 3 {
        return None;
    }
    let t: Vec<f64> = s.iter().map(|p| p.t_s).collect();
    let incl: Vec<f64> = s.iter().map(|p| p.inclination_deg).collect();
    let n = s.len() as f64;
    let (lo, hi) = incl
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let incl_rate = slope(&t, &incl);
    let span = t[t.len() - 1] - t[0];
    // The membrane's turning relative to the long axis: for a steady shape, a node's own
    // period round the centroid; a tumbling body, which turns with its membrane, has none.
    let rel: Vec<f64> = s
        .iter()
        .map(|p| p.node_angle_deg - p.inclination_deg)
        .collect();
    let tank = half_turns_period(&t, &rel);
    let mean_incl = incl.iter().sum::<f64>() / n;
    let (motion, tumbling, swinging) = if (incl_rate * span).abs() >= 180.0 {
        ("tumbling", Some(180.0 / incl_rate.abs()), None)
    } else if hi - lo > STEADY_RANGE_DEG {
        // The mean interval between upward crossings of the mean angle.
        let ups: Vec<f64> = (1..s.len())
            .filter(|&k| incl[k - 1] < mean_incl && incl[k] >= mean_incl)
            .map(|k| {
                let f = (mean_incl - incl[k - 1]) / (incl[k] - incl[k - 1]);
                t[k - 1] + f * (t[k] - t[k - 1])
            })
            .collect();
        let period =
            (ups.len() >= 2).then(|| (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64);
        ("swinging", None, period)
    } else if tank.is_some() {
        ("tank_treading", None, None)
    } else {
        ("steady", None, None)
    };
    // The continued angle may have picked up whole half turns (a tumbling cell's, or a
    // near-circle's ill-defined early axis): the mean goes back into (-90, 90], the range
    // with it.
    let shift = if motion == "tumbling" {
        180.0 * (mean_incl / 180.0).round()
    } else {
        180.0 * ((mean_incl - 1e-12) / 180.0).round()
    };
    let inclination_deg = mean_incl - shift;
    let (lo, hi) = (lo - shift, hi - shift);
    Some(CellShape {
        samples: s.len(),
        motion,
        taylor_deformation: s.iter().map(|p| p.taylor_deformation).sum::<f64>() / n,
        inclination_deg,
        inclination_range_deg: [lo, hi],
        tank_treading_period_s: tank,
        tumbling_period_s: tumbling,
        swinging_period_s: swinging,
    })
}

/// summary.json's `cells.shape`: the cells' shapes over the second half of the run, averaged
/// over the cells.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ShapeSummary {
    pub cells: usize,
    /// Monitor samples in the window, all cells together.
    pub samples: usize,
    /// `tank_treading` (steady shape and angle, the membrane turning round it), `swinging`
    /// (the angle oscillates by more than 2 degrees), `tumbling` (the long axis turns over),
    /// `steady` (neither turns), or `mixed` when the cells differ.
    pub motion: &'static str,
    pub taylor_deformation: f64,
    pub inclination_deg: f64,
    pub inclination_range_deg: [f64; 2],
    /// The time the membrane takes to go once round the cell, relative to its long axis:
    /// twice the mean time between a node's crossings of its half turns; `null` with fewer
    /// than two crossings in the window (run longer).
    pub tank_treading_period_s: Option<f64>,
    /// The time the long axis takes to turn half a turn (the shape's period).
    pub tumbling_period_s: Option<f64>,
    /// The mean interval between the angle's upward crossings of its mean.
    pub swinging_period_s: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ellipse(a: f64, b: f64, tilt: f64, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let t = 2.0 * PI * k as f64 / n as f64;
                let (x, y) = (a * t.cos(), b * t.sin());
                let (c, s) = (tilt.cos(), tilt.sin());
                [3.0 + c * x - s * y, -2.0 + s * x + c * y]
            })
            .collect()
    }

    #[test]
    fn an_ellipse_gives_its_taylor_deformation_and_tilt() {
        for (a, b, tilt) in [
            (2.0, 1.0, 0.3),
            (1.5, 1.0, -1.2),
            (1.0, 1.0, 0.0),
            (3.0, 1.0, 1.5),
        ] {
            let p = ellipse(a, b, tilt, 2000);
            let (d, ang) = taylor_and_inclination(&p);
            assert!((d - (a - b) / (a + b)).abs() < 1e-5, "{a} {b}: D {d}");
            if a != b {
                assert!((ang - tilt).abs() < 1e-6, "{ang} against {tilt}");
            }
            // Clockwise order: the same.
            let mut r = p.clone();
            r.reverse();
            let (d2, ang2) = taylor_and_inclination(&r);
            assert!((d2 - d).abs() < 1e-12);
            assert!(a == b || (ang2 - ang).abs() < 1e-12);
        }
    }

    #[test]
    fn angles_continue_across_their_period() {
        assert_eq!(continue_angle(-89.0, Some(89.0), 180.0), 91.0);
        assert_eq!(continue_angle(179.0, Some(-179.0), 360.0), -181.0);
        assert_eq!(continue_angle(10.0, None, 180.0), 10.0);
    }

    fn series(f: impl Fn(f64) -> (f64, f64, f64)) -> Vec<ShapeSample> {
        (0..=400)
            .map(|k| {
                let t = k as f64 * 1e-5;
                let (d, incl, node) = f(t);
                ShapeSample {
                    t_s: t,
                    cell: 0,
                    taylor_deformation: d,
                    inclination_deg: incl,
                    node_angle_deg: node,
                }
            })
            .collect()
    }

    #[test]
    fn tank_treading_tumbling_and_swinging_are_told_apart() {
        // Steady at 30 degrees, the membrane turning clockwise once per 1 ms.
        let acc = ShapeAccumulator::from_samples(series(|t| (0.1, 30.0, -360.0 * t / 1e-3)));
        let s = acc.summarize(4e-3, 1).unwrap();
        assert_eq!(s.motion, "tank_treading");
        assert!((s.tank_treading_period_s.unwrap() - 1e-3).abs() < 1e-12);
        assert!((s.inclination_deg - 30.0).abs() < 1e-12);
        // A node that runs fast round the tips and slowly along the flanks: the period is
        // still that of its whole turns, where a slope over part of a turn is not.
        let acc = ShapeAccumulator::from_samples(series(|t| {
            let phase = 2.0 * PI * t / 1.3e-3;
            (
                0.4,
                20.0,
                20.0 - (phase + 0.6 * (2.0 * phase).sin()).to_degrees(),
            )
        }));
        let s = acc.summarize(4e-3, 1).unwrap();
        assert!(
            (s.tank_treading_period_s.unwrap() - 1.3e-3).abs() < 2e-6,
            "{s:?}"
        );
        // The same steady cell whose continued angle picked up a half turn early on.
        let acc = ShapeAccumulator::from_samples(series(|t| (0.1, -150.0, -360.0 * t / 1e-3)));
        let s = acc.summarize(4e-3, 1).unwrap();
        assert!((s.inclination_deg - 30.0).abs() < 1e-12, "{s:?}");
        assert!((s.inclination_range_deg[0] - 30.0).abs() < 1e-12);
        // Tumbling: the axis turns half a turn per 0.5 ms, the membrane with it.
        let acc =
            ShapeAccumulator::from_samples(series(|t| (0.3, -180.0 * t / 5e-4, -180.0 * t / 5e-4)));
        let s = acc.summarize(4e-3, 1).unwrap();
        assert_eq!(s.motion, "tumbling");
        assert!((s.tumbling_period_s.unwrap() - 5e-4).abs() < 1e-12);
        assert_eq!(s.tank_treading_period_s, None);
        // Swinging by +-10 degrees every 0.4 ms about 20 degrees, tank-treading meanwhile.
        let acc = ShapeAccumulator::from_samples(series(|t| {
            let a = 20.0 + 10.0 * (2.0 * PI * t / 4e-4).sin();
            (0.2, a, a - 360.0 * t / 1e-3)
        }));
        let s = acc.summarize(4e-3, 1).unwrap();
        assert_eq!(s.motion, "swinging");
        assert!((s.swinging_period_s.unwrap() - 4e-4).abs() < 2e-6, "{s:?}");
        assert!((s.inclination_range_deg[0] - 10.0).abs() < 0.1);
        assert!((s.tank_treading_period_s.unwrap() - 1e-3).abs() < 2e-5);
    }
}
