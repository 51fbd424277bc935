//! Observables computed from the fluid state: SI flow fields, fluxes, station profiles, and
//! the checks that decide whether a run is steady or has gone unstable.
//!
//! Observers read the state; they never change it.

pub mod partition;
pub mod shape;

use crate::case::units::Units;
use crate::case::{FluxSpec, Station};
use crate::geometry::{Geometry, Grid};
use crate::lattice::{Moments, stencil::CS2};
use serde::Serialize;

/// The flow at one instant, in SI units, row-major (`j * nx + i`), zero on walls.
#[derive(Clone, Debug)]
pub struct FlowField {
    pub grid: Grid,
    pub time_s: f64,
    pub ux_m_s: Vec<f64>,
    pub uy_m_s: Vec<f64>,
    /// Pressure relative to the mean over the fluid (Pa).
    pub pressure_pa: Vec<f64>,
    pub solid: Vec<bool>,
}

impl FlowField {
    pub fn new(m: &Moments, units: &Units, geometry: &Geometry, time_s: f64) -> Self {
        let solid = geometry.solid_slice().to_vec();
        let v = units.velocity_scale();
        let (mut sum, mut count) = (0.0, 0usize);
        for (k, &s) in solid.iter().enumerate() {
            if !s {
                sum += m.drho[k];
                count += 1;
            }
        }
        let mean = sum / count.max(1) as f64;
        let pressure_pa = m
            .drho
            .iter()
            .zip(&solid)
            .map(|(&d, &s)| {
                if s {
                    0.0
                } else {
                    units.drho_to_pressure_si(d - mean)
                }
            })
            .collect();
        FlowField {
            grid: geometry.grid,
            time_s,
            ux_m_s: m.ux.iter().map(|u| u * v).collect(),
            uy_m_s: m.uy.iter().map(|u| u * v).collect(),
            pressure_pa,
            solid,
        }
    }

    /// Flow rates per unit depth at the case's flux stations.
    pub fn fluxes(&self, spec: &FluxSpec) -> Fluxes {
        station_fluxes(&self.grid, &self.solid, &self.ux_m_s, 1.0, spec)
    }

    /// One row per fluid node on the column nearest each station.
    pub fn profiles(&self, stations: &[Station]) -> Vec<ProfileRow> {
        let g = &self.grid;
        let mut rows = Vec::new();
        for s in stations {
            let i = g.column_nearest(s.x_m);
            for j in 0..g.ny {
                let k = j * g.nx + i;
                if !self.solid[k] {
                    rows.push(ProfileRow {
                        time_s: self.time_s,
                        station: s.name.clone(),
                        x_m: g.x_m(i),
                        y_m: g.y_m(j),
                        ux_m_s: self.ux_m_s[k],
                        uy_m_s: self.uy_m_s[k],
                    });
                }
            }
        }
        rows
    }
}

/// Flow rates per unit depth (m^2/s).
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Fluxes {
    pub parent: f64,
    pub upper: f64,
    pub lower: f64,
}

/// One line of `profiles.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileRow {
    pub time_s: f64,
    pub station: String,
    pub x_m: f64,
    pub y_m: f64,
    pub ux_m_s: f64,
    pub uy_m_s: f64,
}

/// Why a run was judged unstable, and where.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    pub reason: String,
    /// Where it was found (m): the lattice node, or for a cell check the membrane node, the
    /// middle of the spring or the node inside another cell (the cell's place when the fluid
    /// failed too; the reason names the cell first).
    pub at_m: Option<(f64, f64)>,
}

/// `v` with 3 decimals, or as many more as it takes to show that it exceeds `limit`
/// (0.3004 against 0.3 reads "0.3004", not "0.300").
fn digits_above(v: f64, limit: f64) -> String {
    (3..=15)
        .map(|d| format!("{v:.d$}"))
        .find(|s| s.parse::<f64>().is_ok_and(|x| x > limit))
        .unwrap_or_else(|| format!("{v:e}"))
}

/// Largest lattice speed over the fluid.
pub fn max_speed_lat(m: &Moments, geometry: &Geometry) -> f64 {
    let solid = geometry.solid_slice();
    let mut best = 0.0f64;
    for (k, _) in solid.iter().enumerate().filter(|(_, s)| !**s) {
        best = best.max((m.ux[k] * m.ux[k] + m.uy[k] * m.uy[k]).sqrt());
    }
    best
}

/// Check the moments for NaN or infinite values, non-positive density and excessive Mach.
/// Returns the first problem found, scanning rows from the bottom.
pub fn check_stability(m: &Moments, geometry: &Geometry, max_mach: f64) -> Option<Divergence> {
    let solid = geometry.solid_slice();
    let g = geometry.grid;
    let cs = CS2.sqrt();
    for (k, _) in solid.iter().enumerate().filter(|(_, s)| !**s) {
        let at_m = Some((g.x_m(k % g.nx), g.y_m(k / g.nx)));
        let (d, ux, uy) = (m.drho[k], m.ux[k], m.uy[k]);
        if !(d.is_finite() && ux.is_finite() && uy.is_finite()) {
            return Some(Divergence {
                reason: "NaN or infinite value in the density or velocity".into(),
                at_m,
            });
        }
        if 1.0 + d <= 0.0 {
            return Some(Divergence {
                // Scientific notation: a blown-up state reaches densities of 1e90 and more,
                // which `{:.4}` would print as a hundred digits.
                reason: format!("non-positive density (rho_lat = {:.4e})", 1.0 + d),
                at_m,
            });
        }
        let ma = (ux * ux + uy * uy).sqrt() / cs;
        if ma > max_mach {
            return Some(Divergence {
                reason: format!(
                    "Mach number {} above the limit {max_mach}",
                    digits_above(ma, max_mach)
                ),
                at_m,
            });
        }
    }
    None
}

/// Tracks the relative velocity change per unit physical time between two checks.
#[derive(Clone, Debug, Default)]
pub struct SteadyMonitor {
    prev: Option<(Vec<f64>, Vec<f64>, f64)>,
}

impl SteadyMonitor {
    /// The last record (for checkpoints).
    pub fn state(&self) -> Option<(Vec<f64>, Vec<f64>, f64)> {
        self.prev.clone()
    }
    pub fn from_state(prev: Option<(Vec<f64>, Vec<f64>, f64)>) -> Self {
        SteadyMonitor { prev }
    }

    /// Record the velocity at `time_s`; returns `|u - u_prev| / (|u| dt)` (1/s) once there is
    /// a previous record.
    pub fn update(&mut self, m: &Moments, time_s: f64) -> Option<f64> {
        let r = self.prev.as_ref().map(|(px, py, pt)| {
            let (mut num, mut den) = (0.0, 0.0);
            for k in 0..m.ux.len() {
                let (dx, dy) = (m.ux[k] - px[k], m.uy[k] - py[k]);
                num += dx * dx + dy * dy;
                den += m.ux[k] * m.ux[k] + m.uy[k] * m.uy[k];
            }
            let dt = time_s - pt;
            if den == 0.0 || dt <= 0.0 {
                f64::INFINITY
            } else {
                (num / den).sqrt() / dt
            }
        });
        self.prev = Some((m.ux.clone(), m.uy.clone(), time_s));
        r
    }
}

/// The straight parent channel: the columns whose fluid is one run with the same extent as
/// the column at the parent station, and that run's wall positions.
#[derive(Clone, Debug)]
pub struct StraightSection {
    /// Is column i straight parent channel?
    pub columns: Vec<bool>,
    /// Wall positions (m), half-way between the last fluid node and the first wall node.
    pub y_low_m: f64,
    pub y_high_m: f64,
    pub grid: Grid,
}

impl StraightSection {
    pub fn find(geometry: &Geometry, parent_x_m: f64) -> Option<Self> {
        let g = geometry.grid;
        let runs = |i: usize| -> Vec<(usize, usize)> {
            let mut v = vec![];
            let mut start = None;
            for j in 0..g.ny {
                match (geometry.solid[[j, i]], start) {
                    (false, None) => start = Some(j),
                    (true, Some(s)) => {
                        v.push((s, j));
                        start = None;
                    }
                    _ => {}
                }
            }
            if let Some(s) = start {
                v.push((s, g.ny));
            }
            v
        };
        let reference = runs(g.column_nearest(parent_x_m));
        if reference.len() != 1 {
            return None;
        }
        let columns = (0..g.nx).map(|i| runs(i) == reference).collect();
        let (a, b) = reference[0];
        Some(StraightSection {
            columns,
            y_low_m: g.origin_m.1 + a as f64 * g.dx_m,
            y_high_m: g.origin_m.1 + b as f64 * g.dx_m,
            grid: g,
        })
    }
}

/// Cell-free layer samples: at each monitor time, the mean wall-to-outermost-membrane
/// distance over 1 um bins of the straight parent channel that hold membrane nodes (both
/// walls of each bin count).
#[derive(Clone, Debug, Default)]
pub struct CflAccumulator {
    samples: Vec<(f64, f64)>,
}

impl CflAccumulator {
    /// The samples so far, `(time, thickness)` (for checkpoints).
    pub fn samples(&self) -> &[(f64, f64)] {
        &self.samples
    }
    pub fn from_samples(samples: Vec<(f64, f64)>) -> Self {
        CflAccumulator { samples }
    }

    pub const BIN_M: f64 = 1e-6;

    pub fn sample(&mut self, t_s: f64, cells: &crate::cells::CellSystem, sec: &StraightSection) {
        let g = &sec.grid;
        let l = g.nx as f64 * g.dx_m;
        let nbins = (l / Self::BIN_M).ceil() as usize;
        let mut lo = vec![f64::INFINITY; nbins];
        let mut hi = vec![f64::NEG_INFINITY; nbins];
        for c in &cells.cells {
            for p in &c.pos {
                let x = (p[0] - g.origin_m.0).rem_euclid(l);
                let i = ((x / g.dx_m) as usize).min(g.nx - 1);
                if !sec.columns[i] {
                    continue;
                }
                let b = ((x / Self::BIN_M) as usize).min(nbins - 1);
                lo[b] = lo[b].min(p[1]);
                hi[b] = hi[b].max(p[1]);
            }
        }
        let (mut sum, mut n) = (0.0, 0usize);
        for b in 0..nbins {
            if lo[b].is_finite() {
                sum += (lo[b] - sec.y_low_m) + (sec.y_high_m - hi[b]);
                n += 2;
            }
        }
        if n > 0 {
            self.samples.push((t_s, sum / n as f64));
        }
    }

    /// Mean over the samples taken in the second half of a run that ended at `t_end_s`.
    pub fn mean_over_second_half(&self, t_end_s: f64) -> Option<f64> {
        let v: Vec<f64> = self
            .samples
            .iter()
            .filter(|(t, _)| *t >= 0.5 * t_end_s)
            .map(|(_, d)| *d)
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// Flow rates per unit depth (m^2/s) at the case's flux stations: the sum of `u_x dx` over
/// the fluid on the column nearest `parent_x_m`, and on the column nearest `branch_x_m` above
/// and below `split_y_m`. `ux` times `scale_m_s` is in m/s (1 for an SI field, the velocity
/// scale for lattice moments).
pub fn station_fluxes(
    grid: &Grid,
    solid: &[bool],
    ux: &[f64],
    scale_m_s: f64,
    spec: &FluxSpec,
) -> Fluxes {
    let column = |i: usize, keep: &dyn Fn(f64) -> bool| -> f64 {
        (0..grid.ny)
            .filter(|&j| !solid[j * grid.nx + i] && keep(grid.y_m(j)))
            .map(|j| ux[j * grid.nx + i] * scale_m_s * grid.dx_m)
            .sum()
    };
    let ip = grid.column_nearest(spec.parent_x_m);
    let ib = grid.column_nearest(spec.branch_x_m);
    Fluxes {
        parent: column(ip, &|_| true),
        upper: column(ib, &|y| y > spec.split_y_m),
        lower: column(ib, &|y| y < spec.split_y_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exceeded_limit_reads_as_exceeded() {
        assert_eq!(digits_above(0.3004, 0.3), "0.3004");
        assert_eq!(digits_above(0.35, 0.3), "0.350");
        assert_eq!(digits_above(0.30000002, 0.3), "0.30000002");
    }
}
