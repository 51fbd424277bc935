//! Command-line overrides of case values: applying them, refusing those that make no sense for
//! a case, and blaming an error on the flag that set the value.

use super::parse::InputError;
use super::schema::{Case, StopSpec, WallRule};
use crate::lattice::{CollisionKind, Precision};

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
    pub kernel: Option<crate::cells::ib::Kernel>,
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
