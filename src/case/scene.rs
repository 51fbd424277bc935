//! The [`Scene`]: a case checked value by value, its geometry sampled and its lattice derived,
//! and the limits those checks hold the cells to.

use super::estimate::{available_memory_bytes, memory_estimate_bytes};
use super::overrides::Overrides;
use super::parse::InputError;
use super::schema::{Case, StopSpec};
use super::units::{self, Units};
use crate::geometry::{Geometry, Grid, Region};
use crate::lattice::CollisionKind;
use std::path::Path;

/// A checked case: every value in range, the geometry sampled, the lattice derived.
#[derive(Clone, Debug)]
pub struct Scene {
    pub case: Case,
    pub geometry: Geometry,
    pub units: Units,
    /// Lattice viscosity.
    pub nu_lat: f64,
    /// Driving force density in lattice units (along +x).
    pub force_lat: f64,
    /// Warnings to show the user before running (Mach, tau).
    pub warnings: Vec<String>,
    /// The placed cells, if the case has any.
    pub cells: Option<crate::cells::CellSystem>,
    /// The case's suspension as it was packed (its cells are now `case.cells.files`).
    pub suspension: Option<PackedSuspension>,
}

/// A suspension of the case as packed: what was asked and what was reached.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PackedSuspension {
    pub spec: crate::cells::SuspensionSpec,
    pub cells: usize,
    /// The cells' area over the fluid's (2D) reached.
    pub hematocrit: f64,
    pub fluid_area_m2: f64,
    pub cell_area_m2: f64,
}

impl Scene {
    /// Validate a case (with overrides already applied) and derive the lattice.
    pub fn new(case: Case, origin: &str) -> Result<Scene, InputError> {
        let err = |location: &str, message: String| InputError {
            origin: origin.into(),
            location: location.into(),
            message,
        };
        let positive = |location: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(
                    location,
                    format!("must be a finite number > 0, got {v}"),
                ))
            }
        };
        positive("fluid.density_kg_m3", case.fluid.density_kg_m3)?;
        positive("fluid.viscosity_pa_s", case.fluid.viscosity_pa_s)?;
        positive("lattice.dx_m", case.lattice.dx_m)?;
        let tau = case.lattice.tau;
        if !tau.is_finite() || tau <= 0.5 {
            return Err(err(
                "lattice.tau",
                format!(
                    "must be > 0.5 (the lattice viscosity (tau - 1/2)/3 must be positive), got {tau}"
                ),
            ));
        }
        if case.lattice.collision == CollisionKind::Trt {
            positive("lattice.trt_magic", case.lattice.trt_magic)?;
        }
        if !case.drive.pressure_gradient_pa_m.is_finite() {
            return Err(err("drive.pressure_gradient_pa_m", "must be finite".into()));
        }
        let (ox, oy) = case.domain.origin_m;
        if !ox.is_finite() || !oy.is_finite() {
            return Err(err("domain.origin_m", "must be finite".into()));
        }
        let dx = case.lattice.dx_m;
        let cells = |location: &str, len: f64| -> Result<usize, InputError> {
            positive(location, len)?;
            let n = len / dx;
            let r = n.round();
            if r < 1.0 || (n - r).abs() > 1e-6 * r.max(1.0) {
                return Err(err(
                    location,
                    format!(
                        "{len} m is not a whole number of lattice spacings ({dx} m): {n:.6} of them"
                    ),
                ));
            }
            Ok(r as usize)
        };
        let nx = cells("domain.size_m.0", case.domain.size_m.0)?;
        let ny = cells("domain.size_m.1", case.domain.size_m.1)?;
        // Refuse a lattice that cannot fit before allocating any of it.
        let need = memory_estimate_bytes(nx as f64 * ny as f64, case.lattice.precision);
        if let Some(avail) = available_memory_bytes()
            && need > avail as f64
        {
            return Err(err(
                "lattice.dx_m",
                format!(
                    "{nx} x {ny} nodes need about {:.1} GiB, more than the {:.1} GiB of memory \
                     available: use a larger dx_m or a smaller domain",
                    need / GIB,
                    avail as f64 / GIB
                ),
            ));
        }
        if case.geometry.is_empty() {
            return Err(err("geometry", "is empty: nothing is fluid".into()));
        }
        for (k, r) in case.geometry.iter().enumerate() {
            let s = match r {
                Region::Union(s) | Region::Difference(s) => s,
            };
            s.check().map_err(|m| err(&format!("geometry[{k}]"), m))?;
        }
        match case.stop {
            StopSpec::Time { end_s } => positive("stop.end_s", end_s)?,
            StopSpec::SteadyState {
                tolerance_per_s,
                max_time_s,
            } => {
                positive("stop.tolerance_per_s", tolerance_per_s)?;
                positive("stop.max_time_s", max_time_s)?;
            }
            StopSpec::AllCellsPassed { max_time_s }
            | StopSpec::AllCellsTransited { max_time_s }
            | StopSpec::MeasuredPassages { max_time_s, .. } => {
                positive("stop.max_time_s", max_time_s)?;
                if let StopSpec::MeasuredPassages { count: 0, .. } = case.stop {
                    return Err(err("stop.count", "must be at least 1".into()));
                }
                if case
                    .cells
                    .as_ref()
                    .is_none_or(|c| c.files.is_empty() && c.suspension.is_none())
                {
                    return Err(err(
                        "stop",
                        "AllCellsPassed, AllCellsTransited and MeasuredPassages need cells (a \
                         `cells` section with at least one file or a suspension)"
                            .into(),
                    ));
                }
            }
        }
        if let Some(cells) = &case.cells {
            let c = &cells.contact;
            if c.enabled {
                positive("cells.contact.range_m", c.range_m)?;
                positive("cells.contact.strength_n_m", c.strength_n_m)?;
                let smallest = (cells.files.iter().map(|f| f.radius_m))
                    .chain(cells.suspension.iter().map(|s| s.radius_m))
                    .fold(f64::INFINITY, f64::min);
                if c.range_m > MAX_CONTACT_SPACINGS * dx {
                    return Err(err(
                        "cells.contact.range_m",
                        format!(
                            "{} m is {:.1} lattice spacings; contact is short-range: at most \
                             {MAX_CONTACT_SPACINGS} spacings ({} m at this dx_m)",
                            c.range_m,
                            c.range_m / dx,
                            MAX_CONTACT_SPACINGS * dx
                        ),
                    ));
                }
                if c.range_m >= smallest {
                    return Err(err(
                        "cells.contact.range_m",
                        format!(
                            "{} m reaches across a whole cell (the smallest radius_m is {smallest} m): \
                             contact is a short-range repulsion",
                            c.range_m
                        ),
                    ));
                }
            }
            if !(cells.perturb.max_shift_m.is_finite() && cells.perturb.max_shift_m >= 0.0) {
                return Err(err(
                    "cells.perturb.max_shift_m",
                    "must be finite and >= 0".into(),
                ));
            }
            if let Some(s) = &cells.suspension {
                if !cells.files.is_empty() {
                    return Err(err(
                        "cells.suspension",
                        "a case gives files of cells or a suspension, not both".into(),
                    ));
                }
                if !(s.max_tilt_deg >= 0.0 && s.max_tilt_deg <= 90.0) {
                    return Err(err(
                        "cells.suspension.max_tilt_deg",
                        format!("must lie in [0, 90] degrees, got {}", s.max_tilt_deg),
                    ));
                }
                if !(s.hematocrit > 0.0 && s.hematocrit < 1.0) {
                    return Err(err(
                        "cells.suspension.hematocrit",
                        format!(
                            "must lie in (0, 1) (the cells' area over the fluid's), got {}",
                            s.hematocrit
                        ),
                    ));
                }
            }
            if let Some(r) = &cells.reference
                && cells.suspension.is_none()
            {
                let count: usize = cells.files.iter().map(|f| f.count).sum();
                if r.upper + r.lower != count {
                    return Err(err(
                        "cells.reference",
                        format!(
                            "upper + lower is {}, but the case has {count} cells",
                            r.upper + r.lower
                        ),
                    ));
                }
            }
            // A suspension's cells are checked as a file of them would be.
            let files = (cells.files.iter().enumerate())
                .map(|(k, f)| (format!("cells.files[{k}]"), f.clone()))
                .chain(
                    (cells.suspension.iter())
                        .map(|s| ("cells.suspension".to_string(), s.file_at(0.0, 0.0, 0.0))),
                );
            for (place, f) in files {
                let at = |field: &str| format!("{place}.{field}");
                positive(&at("gap_m"), f.gap_m)?;
                if let Some((part, v)) = f.k_b.invalid() {
                    return Err(err(
                        &at(&format!("k_b{part}")),
                        format!("must be a finite number > 0, got {v}"),
                    ));
                }
                positive(&at("radius_m"), f.radius_m)?;
                if f.radius_m < 2.0 * dx {
                    return Err(err(
                        &at("radius_m"),
                        format!(
                            "{} m is {:.3} lattice spacings: the immersed boundary needs a cell \
                             several spacings across (dx_m at most radius_m / 2)",
                            f.radius_m,
                            f.radius_m / dx
                        ),
                    ));
                }
                if !(f.reduced_area > 0.05 && f.reduced_area <= 1.0) {
                    return Err(err(
                        &at("reduced_area"),
                        format!("must lie in (0.05, 1], got {}", f.reduced_area),
                    ));
                }
                if !(8..=MAX_MEMBRANE_NODES).contains(&f.nodes) {
                    return Err(err(
                        &at("nodes"),
                        format!(
                            "must lie in 8..={MAX_MEMBRANE_NODES} (the paper uses 76), got {}",
                            f.nodes
                        ),
                    ));
                }
                if !(RADIUS_RANGE_M.0..=RADIUS_RANGE_M.1).contains(&f.radius_m) {
                    return Err(err(
                        &at("radius_m"),
                        format!(
                            "must lie in [{:e}, {:e}] m (a red cell is 2.8e-6), got {}",
                            RADIUS_RANGE_M.0, RADIUS_RANGE_M.1, f.radius_m
                        ),
                    ));
                }
                if cells.perturb.max_shift_m >= f.radius_m {
                    return Err(err(
                        "cells.perturb.max_shift_m",
                        format!(
                            "{} m is not a small shift: it must stay below the cell radius ({} m)",
                            cells.perturb.max_shift_m, f.radius_m
                        ),
                    ));
                }
                if f.count == 0 {
                    return Err(err(&at("count"), "must be at least 1".into()));
                }
                if !f.first_x_m.is_finite() || !f.y_m.is_finite() {
                    return Err(err(&at("first_x_m"), "positions must be finite".into()));
                }
            }
        }
        positive("monitor.interval_s", case.monitor.interval_s)?;
        positive("monitor.max_mach", case.monitor.max_mach)?;
        if !(case.monitor.max_stretch.is_finite() && case.monitor.max_stretch > 1.0) {
            return Err(err(
                "monitor.max_stretch",
                format!("must be a number > 1, got {}", case.monitor.max_stretch),
            ));
        }
        let in_x = |v: f64| v >= ox && v <= ox + case.domain.size_m.0;
        for (k, s) in case.observe.stations.iter().enumerate() {
            if !s.x_m.is_finite() || !in_x(s.x_m) {
                return Err(err(
                    &format!("observe.stations[{k}].x_m"),
                    format!("{} m lies outside the box in x", s.x_m),
                ));
            }
            // The name is a column of profiles.csv, which `compare` matches stations by.
            // compare trims the fields it reads: no blanks at either end either.
            let bad = |c: char| c == ',' || c == '"' || c.is_control();
            if s.name.trim().is_empty() || s.name.trim() != s.name || s.name.chars().any(bad) {
                return Err(err(
                    &format!("observe.stations[{k}].name"),
                    format!(
                        "{:?}: a station needs a name without commas, quotes, line breaks or \
                         blanks at either end",
                        s.name
                    ),
                ));
            }
            if case.observe.stations[..k].iter().any(|o| o.name == s.name) {
                return Err(err(
                    &format!("observe.stations[{k}].name"),
                    format!(
                        "{:?} names an earlier station too: names must differ",
                        s.name
                    ),
                ));
            }
        }
        for (loc, v) in [
            ("observe.flux.parent_x_m", case.observe.flux.parent_x_m),
            ("observe.flux.branch_x_m", case.observe.flux.branch_x_m),
        ] {
            if !v.is_finite() || !in_x(v) {
                return Err(err(loc, format!("{v} m lies outside the box in x")));
            }
        }
        for (k, t) in case.output.profile_times_s.iter().enumerate() {
            positive(&format!("output.profile_times_s[{k}]"), *t)?;
        }
        for (k, t) in case.output.vtk_times_s.iter().enumerate() {
            positive(&format!("output.vtk_times_s[{k}]"), *t)?;
        }
        for (k, t) in case.output.snapshot_times_s.iter().enumerate() {
            positive(&format!("output.snapshot_times_s[{k}]"), *t)?;
        }
        if let Some(v) = case.output.vtk_every_s {
            positive("output.vtk_every_s", v)?;
        }

        let grid = Grid {
            nx,
            ny,
            dx_m: dx,
            origin_m: (ox, oy),
        };
        let geometry = Geometry::sample(grid, &case.geometry);
        if geometry.fluid_nodes() == 0 {
            return Err(err("geometry", "leaves no fluid node in the box".into()));
        }
        if !geometry.has_through_path() {
            return Err(err(
                "geometry",
                "has no fluid path from x = min to x = max: the flow would be blocked".into(),
            ));
        }
        // A moving edge: tangential, finite, and where fluid meets it.
        for (name, v, row) in [
            (
                "walls.top_velocity_m_s",
                case.walls.top_velocity_m_s,
                ny - 1,
            ),
            (
                "walls.bottom_velocity_m_s",
                case.walls.bottom_velocity_m_s,
                0,
            ),
        ] {
            if !v.0.is_finite() || !v.1.is_finite() {
                return Err(err(name, format!("must be finite, got ({}, {})", v.0, v.1)));
            }
            if v.1 != 0.0 {
                return Err(err(
                    name,
                    format!(
                        "has a normal component {} m/s: a wall moves along itself only (the y \
                         component must be 0)",
                        v.1
                    ),
                ));
            }
            if v.0 != 0.0 && (0..nx).all(|i| geometry.solid[[row, i]]) {
                return Err(err(
                    name,
                    "no fluid meets this edge of the box (the geometry leaves its row of nodes \
                     solid), so there is no wall here to move: let the fluid reach the edge or \
                     leave the velocity at (0, 0)"
                        .into(),
                ));
            }
        }
        let nu = case.fluid.viscosity_pa_s / case.fluid.density_kg_m3;
        let units = Units::diffusive(dx, tau, nu, case.fluid.density_kg_m3);
        let nu_lat = units::lattice_viscosity(tau);
        let force_lat = units.force_density_to_lat(case.drive.pressure_gradient_pa_m);
        // A suspension becomes its packed cells, one file each, in the effective case.
        let mut case = case;
        let mut packed = None;
        if let Some(spec) = case.cells.as_mut()
            && let Some(s) = spec.suspension.take()
        {
            let mut shapes = crate::cells::ShapeCache::default();
            let p = crate::cells::pack(&s, &spec.contact, &geometry, &mut shapes)
                .map_err(|m| err("cells.suspension", m))?;
            spec.files = p.files.clone();
            if let Some(r) = &spec.reference
                && r.upper + r.lower != spec.files.len()
            {
                return Err(err(
                    "cells.reference",
                    format!(
                        "upper + lower is {}, but the suspension packs {} cells",
                        r.upper + r.lower,
                        spec.files.len()
                    ),
                ));
            }
            packed = Some(PackedSuspension {
                spec: s,
                cells: p.files.len(),
                hematocrit: p.hematocrit,
                fluid_area_m2: p.fluid_area_m2,
                cell_area_m2: p.cell_area_m2,
            });
        }
        let cells = match &case.cells {
            Some(spec) if !spec.files.is_empty() => {
                let station = crate::cells::BranchStation {
                    x_m: case.observe.flux.branch_x_m,
                    split_y_m: case.observe.flux.split_y_m,
                };
                let mut shapes = crate::cells::ShapeCache::default();
                Some(
                    crate::cells::CellSystem::place(spec, &geometry, station, &mut shapes)
                        .map_err(|m| err("cells", m))?,
                )
            }
            _ => None,
        };
        let mut scene = Scene {
            case,
            geometry,
            units,
            nu_lat,
            force_lat,
            warnings: vec![],
            cells,
            suspension: packed,
        };
        let est = scene.estimate();
        if est.mach > 0.1 {
            scene.warnings.push(format!(
                "estimated Mach number {:.3} > 0.1: compressibility errors grow as Ma^2; lower tau or dx",
                est.mach
            ));
        }
        if tau < 0.55 {
            scene.warnings.push(format!(
                "tau = {tau} < 0.55: close to the stability limit; expect noise or divergence"
            ));
        }
        Ok(scene)
    }

    /// Load, override and validate in one go.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Scene, InputError> {
        let mut case = Case::load(path)?;
        overrides.check(&case)?;
        overrides.apply(&mut case);
        Scene::new(case.clone(), &path.display().to_string()).map_err(|e| overrides.blame(e, &case))
    }

    pub fn grid(&self) -> Grid {
        self.geometry.grid
    }

    /// Every file's membrane constant per unit depth and its capillary numbers, at the mean
    /// shear rate across the channel at the parent flux station: of plane Poiseuille flow,
    /// plus the moving walls' shear where they move
    /// ([`crate::cells::stiffness::mean_shear_rate`]). Empty for a case without cells.
    pub fn stiffness(&self) -> Vec<crate::cells::stiffness::FileStiffness> {
        use crate::cells::stiffness::{FileStiffness, capillary_numbers, mean_shear_rate};
        let Some(cells) = &self.case.cells else {
            return vec![];
        };
        let mu = self.case.fluid.viscosity_pa_s;
        let width = self.geometry.width_at_m(self.case.observe.flux.parent_x_m);
        let walls = &self.case.walls;
        let rate = mean_shear_rate(
            self.case.drive.pressure_gradient_pa_m,
            walls.top_velocity_m_s.0 - walls.bottom_velocity_m_s.0,
            width,
            mu,
        );
        cells
            .files
            .iter()
            .enumerate()
            .map(|(file, f)| FileStiffness {
                file,
                k_b_j_m: f.k_b.j_per_m(),
                given_as: f.k_b.source(),
                capillary_numbers: capillary_numbers(
                    f.k_b.j_per_m(),
                    mu,
                    rate,
                    f.radius_m,
                    f.nodes,
                ),
            })
            .collect()
    }
}

const GIB: f64 = (1u64 << 30) as f64;

/// Membrane nodes per cell, at most (the paper uses 76).
pub const MAX_MEMBRANE_NODES: usize = 1000;
/// Cell radii accepted (m): well around a red cell's 2.8 um. The shape relaxation's mass and
/// friction (Table 1) are dimensional, so far outside this it takes millions of steps.
pub const RADIUS_RANGE_M: (f64, f64) = (0.5e-6, 20e-6);
/// Contact range, at most this many lattice spacings (the wall-distance field is computed
/// out to it).
pub const MAX_CONTACT_SPACINGS: f64 = 20.0;
