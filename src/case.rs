//! Case files: the RON schema (SI units, unknown fields denied) and its validation into a
//! [`Scene`], the checked description that the rest of the program consumes.
//!
//! Nothing downstream reads the case file; it reads the `Scene`.

use crate::geometry::{Geometry, Grid, Region};
use crate::lattice::{CollisionKind, Precision};
use crate::units::{self, Units};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

/// The TRT magic parameter that makes half-way bounce-back exact for Poiseuille flow.
pub const MAGIC_POISEUILLE: f64 = 3.0 / 16.0;

/// A case file, as written by the user.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// A short name, copied into the outputs.
    pub name: String,
    pub fluid: FluidSpec,
    pub lattice: LatticeSpec,
    pub drive: DriveSpec,
    pub domain: DomainSpec,
    /// Applied in order to a box that starts all wall.
    pub geometry: Vec<Region>,
    pub stop: StopSpec,
    #[serde(default)]
    pub monitor: MonitorSpec,
    #[serde(default)]
    pub observe: ObserveSpec,
    #[serde(default)]
    pub output: OutputSpec,
    /// Red blood cells; absent for a cell-free scene.
    #[serde(default)]
    pub cells: Option<crate::cells::CellsSpec>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    pub density_kg_m3: f64,
    /// Dynamic viscosity.
    pub viscosity_pa_s: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeSpec {
    /// Lattice spacing.
    pub dx_m: f64,
    /// Relaxation time (lattice units, > 1/2); sets dt through the viscosity.
    pub tau: f64,
    pub collision: CollisionKind,
    /// TRT magic parameter Lambda (ignored by BGK).
    #[serde(default = "default_magic")]
    pub trt_magic: f64,
    #[serde(default = "default_precision")]
    pub precision: Precision,
    /// How walls reflect: `HalfWay` bounce-back (the default; exact for walls half-way
    /// between nodes, mass-conserving) or `Bouzidi` interpolated bounce-back (uses the
    /// shapes' true position on curved walls).
    #[serde(default)]
    pub boundary: WallRule,
}

/// The wall boundary treatment (see `lattice::boundary` and `lattice::bouzidi`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum WallRule {
    #[default]
    HalfWay,
    Bouzidi,
}

impl WallRule {
    pub fn name(self) -> &'static str {
        match self {
            WallRule::HalfWay => "halfway",
            WallRule::Bouzidi => "bouzidi",
        }
    }
}

fn default_magic() -> f64 {
    MAGIC_POISEUILLE
}
fn default_precision() -> Precision {
    Precision::F64
}

/// The flow is driven by a uniform body force along +x, equivalent to a pressure gradient.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    /// Body force density G = -dp/dx (Pa/m).
    pub pressure_gradient_pa_m: f64,
}

/// The lattice box. Periodic in x; its two y edges are walls.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Lower-left corner of the box.
    #[serde(default)]
    pub origin_m: (f64, f64),
    /// Width and height; both must be whole multiples of dx.
    pub size_m: (f64, f64),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum StopSpec {
    /// Stop at a fixed physical time.
    Time { end_s: f64 },
    /// Stop when the relative velocity change per unit physical time,
    /// `|u(t) - u(t - T)| / (|u(t)| T)` with `T` the monitor interval, falls below the
    /// tolerance (1/s); or at `max_time_s`, whichever comes first.
    SteadyState {
        tolerance_per_s: f64,
        max_time_s: f64,
    },
    /// Stop when every cell has made its first passage through the branch station, or at
    /// `max_time_s`.
    AllCellsPassed { max_time_s: f64 },
    /// Stop when every cell has travelled one box length (its transit velocity, the paper's
    /// Fig. 5, is then known), or at `max_time_s`.
    AllCellsTransited { max_time_s: f64 },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MonitorSpec {
    /// How often (physical time) the steady-state and stability checks run.
    pub interval_s: f64,
    /// The run stops as diverged when the largest velocity exceeds this Mach number.
    pub max_mach: f64,
    /// The run stops as `over_stretched` (exit code 4, not a divergence) when a membrane
    /// spring exceeds this many rest lengths: the Hookean spring has left the range in which it
    /// models a membrane. The default is set from the largest stretch of the validated paper
    /// runs (validation/stretch.md) with a margin, so that no shipped case trips it.
    pub max_stretch: f64,
}

impl Default for MonitorSpec {
    fn default() -> Self {
        MonitorSpec {
            interval_s: 1e-5,
            max_mach: 0.3,
            max_stretch: 7.0,
        }
    }
}

/// A vertical line where velocity profiles are recorded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Station {
    pub name: String,
    pub x_m: f64,
}

/// Where fluxes are measured: `parent` on the column nearest `parent_x_m`; `upper` and
/// `lower` on the column nearest `branch_x_m`, above and below `split_y_m`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluxSpec {
    pub parent_x_m: f64,
    pub branch_x_m: f64,
    pub split_y_m: f64,
}

impl Default for FluxSpec {
    /// The paper's: parent at x = 20 um, branches at x = 70 um split at the island centre of
    /// the symmetric geometry.
    fn default() -> Self {
        FluxSpec {
            parent_x_m: 20e-6,
            branch_x_m: 70e-6,
            split_y_m: 20e-6,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserveSpec {
    pub stations: Vec<Station>,
    pub flux: FluxSpec,
}

impl Default for ObserveSpec {
    /// The paper's stations (geometry.md) plus the parent channel at x = 20 um.
    fn default() -> Self {
        let st = |name: &str, x_um: f64| Station {
            name: name.into(),
            x_m: x_um * 1e-6,
        };
        ObserveSpec {
            stations: vec![
                st("parent", 20.0),
                st("diverging_apex", 50.0),
                st("mid", 70.0),
                st("converging_apex", 90.0),
                st("outlet", 138.0),
            ],
            flux: FluxSpec::default(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Times at which `profiles.csv` gets a block of rows (one is always written at the end).
    pub profile_times_s: Vec<f64>,
    /// Times at which a VTK snapshot is written (one is always written at the end).
    pub vtk_times_s: Vec<f64>,
    /// Also write a VTK snapshot every this much physical time.
    pub vtk_every_s: Option<f64>,
    /// Times at which a PNG picture goes into `snapshots/` (speed, walls, cell outlines).
    pub snapshot_times_s: Vec<f64>,
}

/// Command-line overrides of case values.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    pub dx_m: Option<f64>,
    pub tau: Option<f64>,
    pub collision: Option<CollisionKind>,
    pub precision: Option<Precision>,
    /// Replace the stop rule by a fixed end time.
    pub until_s: Option<f64>,
    /// IB kernel (cells only).
    pub kernel: Option<crate::ib::Kernel>,
    pub boundary: Option<WallRule>,
}

impl Overrides {
    pub fn apply(&self, case: &mut Case) {
        if let Some(v) = self.dx_m {
            case.lattice.dx_m = v;
        }
        if let Some(v) = self.tau {
            case.lattice.tau = v;
        }
        if let Some(v) = self.collision {
            case.lattice.collision = v;
        }
        if let Some(v) = self.precision {
            case.lattice.precision = v;
        }
        if let Some(v) = self.until_s {
            case.stop = StopSpec::Time { end_s: v };
        }
        if let (Some(k), Some(cells)) = (self.kernel, case.cells.as_mut()) {
            cells.kernel = k;
        }
        if let Some(b) = self.boundary {
            case.lattice.boundary = b;
        }
    }

    /// An override that makes no sense for `case` (a kernel for a case without cells), as an
    /// error naming the flag.
    pub fn check(&self, case: &Case) -> Result<(), InputError> {
        if self.kernel.is_some() && case.cells.is_none() {
            return Err(InputError {
                origin: "command line".into(),
                location: "--kernel".into(),
                message: "the case has no cells, so it has no IB kernel to set".into(),
            });
        }
        Ok(())
    }

    /// `e`, found in `case` (which these overrides changed), blamed on the flag that set the
    /// field it names, where the field still holds the flag's value (a sweep's axis may have
    /// set it since): the value came from the command line, not from the file.
    pub fn blame(&self, e: InputError, case: &Case) -> InputError {
        let end_s = match case.stop {
            StopSpec::Time { end_s } => Some(end_s),
            _ => None,
        };
        let flag = match e.location.as_str() {
            "lattice.dx_m" if self.dx_m == Some(case.lattice.dx_m) => "--dx",
            "lattice.tau" if self.tau == Some(case.lattice.tau) => "--tau",
            "stop.end_s" if self.until_s.is_some() && self.until_s == end_s => "--until",
            _ => return e,
        };
        InputError {
            origin: format!("command line (overriding {})", e.origin),
            location: flag.into(),
            message: e.message,
        }
    }
}

/// A problem with the input, naming where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct InputError {
    /// The file (or "command line").
    pub origin: String,
    /// The field path, for example `lattice.tau`, or a `line:column` position.
    pub location: String,
    pub message: String,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}: {}", self.origin, self.location, self.message)
    }
}

impl std::error::Error for InputError {}

impl Case {
    /// Read and parse a case file. Does not validate values; see [`Scene::new`].
    pub fn load(path: &Path) -> Result<Case, InputError> {
        let origin = path.display().to_string();
        let err = |location: &str, message: String| InputError {
            origin: origin.clone(),
            location: location.into(),
            message,
        };
        if path.is_dir() {
            return Err(err("path", "is a directory, not a case file".into()));
        }
        let text = std::fs::read_to_string(path).map_err(|e| err("path", e.to_string()))?;
        Case::parse(&text, &origin)
    }

    /// FNV-1a 64 (hex) of the case's compact RON form: equal digests mean equal cases, name
    /// and every value included. `summary.json` records the digest of the case a run ran (its
    /// command-line overrides applied), and `rbcflow sweep` compares it with the point's before
    /// it reuses a completed run.
    pub fn digest(&self) -> String {
        let text = ron::ser::to_string(self).expect("a case serialises");
        let mut h = crate::fnv::Fnv64::default();
        h.bytes(text.as_bytes());
        format!("{:016x}", h.finish())
    }

    /// Parse RON text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Case, InputError> {
        // implicit_some: optional fields are written as plain values (`vtk_every_s: 1e-4`).
        let options = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        // A byte-order mark (some Windows editors write one) is not RON; skip it.
        options
            .from_str(text.strip_prefix('\u{feff}').unwrap_or(text))
            .map_err(|e: ron::error::SpannedError| InputError {
                origin: origin.into(),
                location: format!("line {}, column {}", e.span.start.line, e.span.start.col),
                message: e.code.to_string(),
            })
    }
}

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
            | StopSpec::AllCellsTransited { max_time_s } => {
                positive("stop.max_time_s", max_time_s)?;
                if case.cells.as_ref().is_none_or(|c| c.files.is_empty()) {
                    return Err(err(
                        "stop",
                        "AllCellsPassed and AllCellsTransited need cells (a `cells` section \
                         with at least one file)"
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
                let smallest = cells
                    .files
                    .iter()
                    .map(|f| f.radius_m)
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
            if let Some(r) = &cells.reference {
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
            for (k, f) in cells.files.iter().enumerate() {
                let at = |field: &str| format!("cells.files[{k}].{field}");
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
        let nu = case.fluid.viscosity_pa_s / case.fluid.density_kg_m3;
        let units = Units::diffusive(dx, tau, nu, case.fluid.density_kg_m3);
        let nu_lat = units::lattice_viscosity(tau);
        let force_lat = units.force_density_to_lat(case.drive.pressure_gradient_pa_m);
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
    /// shear rate of plane Poiseuille flow across the channel at the parent flux station
    /// ([`crate::stiffness::mean_poiseuille_shear_rate`]). Empty for a case without cells.
    pub fn stiffness(&self) -> Vec<crate::stiffness::FileStiffness> {
        use crate::stiffness::{FileStiffness, capillary_numbers, mean_poiseuille_shear_rate};
        let Some(cells) = &self.case.cells else {
            return vec![];
        };
        let mu = self.case.fluid.viscosity_pa_s;
        let width = self.geometry.width_at_m(self.case.observe.flux.parent_x_m);
        let rate = mean_poiseuille_shear_rate(self.case.drive.pressure_gradient_pa_m, width, mu);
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

    /// Estimates made before running.
    pub fn estimate(&self) -> Estimate {
        let w = self.geometry.widest_cross_section_m();
        let mu = self.case.fluid.viscosity_pa_s;
        let nu = mu / self.case.fluid.density_kg_m3;
        let g = self.case.drive.pressure_gradient_pa_m.abs();
        // Plane Poiseuille peak in the widest cross-section: an upper bound for these scenes.
        let u_max_m_s = g * w * w / (8.0 * mu);
        let u_lat = self.units.velocity_to_lat(u_max_m_s);
        let end_s = match self.case.stop {
            StopSpec::Time { end_s } => end_s,
            StopSpec::AllCellsPassed { max_time_s }
            | StopSpec::AllCellsTransited { max_time_s } => max_time_s,
            StopSpec::SteadyState {
                tolerance_per_s,
                max_time_s,
            } => {
                // The slowest viscous mode of the typical channel section decays at rate
                // lambda = nu pi^2 / w^2; from rest the relative change rate is about
                // lambda exp(-lambda t), which reaches the tolerance at ln(lambda/tol)/lambda.
                let wt = self.geometry.typical_cross_section_m();
                let lambda = nu * std::f64::consts::PI.powi(2) / (wt * wt);
                let t = (lambda / tolerance_per_s).max(1.0).ln() / lambda;
                t.min(max_time_s)
            }
        };
        let steps = self.units.steps_for(end_s);
        let fluid = self.geometry.fluid_nodes();
        let nodes = self.grid().nodes();
        let bytes = memory_estimate_bytes(nodes as f64, self.case.lattice.precision) as usize;
        Estimate {
            u_max_m_s,
            u_max_lat: u_lat,
            mach: units::mach(u_lat),
            reynolds: u_max_m_s * w / nu,
            end_s,
            steps,
            fluid_nodes: fluid,
            box_nodes: nodes,
            fluid_updates: steps as f64 * fluid as f64,
            memory_bytes: bytes,
            wall_s_one_thread: one_thread_wall_s(
                steps,
                fluid,
                self.cells.as_ref().map_or(0, |c| c.node_count()),
                self.case.lattice.precision,
                self.case.lattice.boundary,
            ),
        }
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

/// Peak memory of a run on `nodes` lattice nodes, in bytes (an upper estimate): two population
/// grids (the two-grid kernel's pair, or the in-place kernel's one array and the copy a
/// checkpoint or digest makes), the moments (3 f64), the IB force and velocity fields and the wall distance (5 f64),
/// and an output snapshot in flight (SI fields and the serialised VTK text, about 12 f64),
/// plus the mask and plan.
pub fn memory_estimate_bytes(nodes: f64, precision: Precision) -> f64 {
    nodes * (2.0 * 9.0 * precision.bytes() as f64 + (3.0 + 5.0 + 12.0) * 8.0 + 2.0)
}

/// Memory this process may use: `RBCFLOW_MEMORY_LIMIT_BYTES` if set, else the kernel's
/// `MemAvailable`; `None` where neither is known (then nothing is refused).
pub fn available_memory_bytes() -> Option<u64> {
    if let Some(v) = std::env::var_os("RBCFLOW_MEMORY_LIMIT_BYTES") {
        return v.to_str().and_then(|s| s.trim().parse().ok());
    }
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Fluid-node updates per second (millions) of one thread on this project's 2-core benchmark
/// machine, for the wall-time estimate before a run, by wall rule and precision: `[half-way
/// f64, half-way f32, Bouzidi f64, Bouzidi f32]`. Scenes without cells:
/// `rbcflow bench --threads 1 --only bifurcation_asym` and `--only bifurcation_asym_bouzidi`,
/// the steps fused at the default depth (medians of 3 rounds, at commit 1c8aab4). Larger
/// lattices fuse more steps per sweep and can run faster than this.
pub const ONE_THREAD_FLUID_MLUPS: [f64; 4] = [271.0, 421.0, 254.0, 379.0];
/// The same with cells: one step per sweep, the lattice also reading the spread forces and
/// writing the velocity the cells interpolate. The half-way figures are the lattice part of
/// `rbcflow bench --threads 1 --only hct32_asym` (its step time times 1 - ib_fraction, over
/// its fluid nodes; medians of the same 3 rounds), the Bouzidi ones those times the
/// Bouzidi / half-way ratio of the cell-free scenes run one step per sweep
/// (`RBCFLOW_FUSED_STEPS=1`: 0.945 in f64, 0.918 in f32).
pub const ONE_THREAD_FLUID_MLUPS_WITH_CELLS: [f64; 4] = [185.0, 227.0, 175.0, 208.0];
/// Immersed-boundary work per membrane node and step on one thread (membrane and contact
/// forces, weights, spreading, interpolation, moving): hct32_asym's IB share in the same runs
/// (ib_fraction times the step time over its 6080 nodes: 70 ns in f64, 68 in f32).
pub const ONE_THREAD_IB_NS_PER_NODE: f64 = 70.0;

/// One thread's wall time for `steps` steps of `fluid` fluid nodes and `membrane_nodes`
/// membrane nodes, with the given kernel: the cell-free rates without membrane nodes, the
/// rates with cells plus the IB work with them.
pub fn one_thread_wall_s(
    steps: u64,
    fluid: usize,
    membrane_nodes: usize,
    precision: Precision,
    boundary: WallRule,
) -> f64 {
    let k = match (boundary, precision) {
        (WallRule::HalfWay, Precision::F64) => 0,
        (WallRule::HalfWay, Precision::F32) => 1,
        (WallRule::Bouzidi, Precision::F64) => 2,
        (WallRule::Bouzidi, Precision::F32) => 3,
    };
    let mlups = if membrane_nodes == 0 {
        ONE_THREAD_FLUID_MLUPS[k]
    } else {
        ONE_THREAD_FLUID_MLUPS_WITH_CELLS[k]
    };
    steps as f64
        * (fluid as f64 / (mlups * 1e6) + membrane_nodes as f64 * ONE_THREAD_IB_NS_PER_NODE * 1e-9)
}

/// What a run is expected to cost and reach, before it starts.
#[derive(Clone, Debug, Serialize)]
pub struct Estimate {
    /// Plane-Poiseuille peak velocity of the widest cross-section.
    pub u_max_m_s: f64,
    pub u_max_lat: f64,
    pub mach: f64,
    /// `u_max w / nu` with `w` the widest cross-section.
    pub reynolds: f64,
    /// Physical time the run is expected to reach (steady state: an estimate).
    pub end_s: f64,
    pub steps: u64,
    pub fluid_nodes: usize,
    pub box_nodes: usize,
    pub fluid_updates: f64,
    pub memory_bytes: usize,
    /// Expected wall time on one thread of the benchmark machine ([`one_thread_wall_s`]).
    pub wall_s_one_thread: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_case_after_a_byte_order_mark_parses_as_without() {
        let text = include_str!("../cases/poiseuille.ron");
        let plain = Case::parse(text, "p").unwrap();
        let marked = Case::parse(&format!("\u{feff}{text}"), "p").unwrap();
        assert_eq!(plain.digest(), marked.digest());
    }

    #[test]
    fn the_wall_time_estimate_follows_the_kernel_and_the_cells() {
        let t = |m, p, b| one_thread_wall_s(1000, 50_000, m, p, b);
        let base = t(0, Precision::F64, WallRule::HalfWay);
        // 1000 steps of 50 000 nodes at the cell-free half-way f64 rate.
        assert!((base - 1000.0 * 50_000.0 / (ONE_THREAD_FLUID_MLUPS[0] * 1e6)).abs() < 1e-12);
        assert!(t(0, Precision::F32, WallRule::HalfWay) < base);
        assert!(t(0, Precision::F64, WallRule::Bouzidi) > base);
        // With 608 membrane nodes the lattice runs at the rate with cells, and the nodes add
        // 1000 x 608 x the IB cost per node.
        let with_cells = t(608, Precision::F64, WallRule::HalfWay);
        let lattice = 1000.0 * 50_000.0 / (ONE_THREAD_FLUID_MLUPS_WITH_CELLS[0] * 1e6);
        let cells = with_cells - lattice;
        assert!((cells - 1000.0 * 608.0 * ONE_THREAD_IB_NS_PER_NODE * 1e-9).abs() < 1e-12);
        assert!(lattice > base, "the lattice costs more per step with cells");
        for k in 0..4 {
            assert!(ONE_THREAD_FLUID_MLUPS_WITH_CELLS[k] < ONE_THREAD_FLUID_MLUPS[k]);
        }
    }
}
