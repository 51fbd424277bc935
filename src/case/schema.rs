//! The case file's schema: the serde structs a case file is read into (SI units, unknown
//! fields denied) and the defaults of the fields it may leave out.

use crate::geometry::Region;
use crate::lattice::{CollisionKind, Precision};
use serde::{Deserialize, Serialize};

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
    /// Velocities of the box's two y edges (plane Couette flow); still by default, and then
    /// left out of the case as written (so that the digests of older cases stay).
    #[serde(default, skip_serializing_if = "WallsSpec::is_still")]
    pub walls: WallsSpec,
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

/// The tangential velocities of the box's two y edges, which are walls (m/s, `(u_x, u_y)`).
/// Only the x component may be non-zero: a wall moves along itself. Moving-wall bounce-back
/// (Ladd's momentum correction) carries the velocity into the fluid, with either wall rule
/// ([`crate::lattice::bouzidi`]). Walls inside the box (the geometry's) stay still.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WallsSpec {
    /// The edge at y = origin + size (the top of the box).
    pub top_velocity_m_s: (f64, f64),
    /// The edge at y = origin (the bottom of the box).
    pub bottom_velocity_m_s: (f64, f64),
}

impl WallsSpec {
    /// Whether neither edge moves.
    pub fn is_still(&self) -> bool {
        self.top_velocity_m_s == (0.0, 0.0) && self.bottom_velocity_m_s == (0.0, 0.0)
    }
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
    /// Stop once `count` passages through the branch station have been measured after the
    /// warm-up (the first lap of every cell; [`crate::observe::partition`]), or at
    /// `max_time_s`.
    MeasuredPassages { count: usize, max_time_s: f64 },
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
    /// Record every cell's shape at the monitor's times (`cells_shape.csv`, summary.json's
    /// `cells.shape`); left out, on for runs of at most
    /// [`crate::observe::shape::AUTO_MAX_CELLS`] cells.
    pub cell_shapes: Option<bool>,
}
