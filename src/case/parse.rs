//! Reading a case file: [`Case::load`], [`Case::parse`] and [`Case::digest`], and the
//! [`InputError`] that every check of the input returns, naming where the problem is.

use super::schema::Case;
use std::fmt;
use std::path::Path;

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
    /// Read and parse a case file. Does not validate values; see [`Scene::new`](super::Scene::new).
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_case_after_a_byte_order_mark_parses_as_without() {
        let text = include_str!("../../cases/poiseuille.ron");
        let plain = Case::parse(text, "p").unwrap();
        let marked = Case::parse(&format!("\u{feff}{text}"), "p").unwrap();
        assert_eq!(plain.digest(), marked.digest());
    }
}
