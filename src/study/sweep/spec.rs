//! Sweep specs: the RON `Sweep(..)` file that names a base case, the values to vary and an
//! optional ensemble, and how such a file is told from a case file.

use crate::case::InputError;
use crate::cells::ib::Kernel;
use crate::lattice::{CollisionKind, Precision};
use serde::Deserialize;
use std::path::PathBuf;

/// The values a spec varies; an empty list keeps the base case's value.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Vary {
    pub dx_m: Vec<f64>,
    pub tau: Vec<f64>,
    pub collision: Vec<CollisionKind>,
    pub precision: Vec<Precision>,
    /// IB kernel (cells only).
    pub kernel: Vec<Kernel>,
    pub until_s: Vec<f64>,
    /// Membrane stiffness of every cell file (J/m; cells only).
    pub k_b: Vec<f64>,
    pub boundary: Vec<crate::case::WallRule>,
    /// Any numeric field of the case by its path, with its values, in order
    /// (`paths: [("geometry[2].centre_m[1]", [2.0e-5, 2.3e-5])]`; [`super::path`]).
    pub paths: Vec<(String, Vec<f64>)>,
}

impl Vary {
    /// The non-empty axes that set only the cells (`kernel`, `k_b`): a base case without
    /// cells is refused with them, as its points would all be the same.
    pub fn cells_only_axes(&self) -> Vec<&'static str> {
        let Vary {
            dx_m: _,
            tau: _,
            collision: _,
            precision: _,
            kernel,
            until_s: _,
            k_b,
            boundary: _,
            paths: _,
        } = self;
        [("kernel", kernel.is_empty()), ("k_b", k_b.is_empty())]
            .into_iter()
            .filter(|(_, empty)| !empty)
            .map(|(name, _)| name)
            .collect()
    }
}

/// Seeded perturbations of every point (cell cases only).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EnsembleSpec {
    pub members: usize,
    pub max_shift_m: f64,
}

/// A sweep spec file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(rename = "Sweep", deny_unknown_fields)]
pub struct SweepSpec {
    pub base: PathBuf,
    #[serde(default)]
    pub vary: Vary,
    #[serde(default)]
    pub ensemble: Option<EnsembleSpec>,
}

/// The name of the top-level struct of a RON text (`Sweep` in `Sweep(base: ..)`), after
/// whitespace, `//` and (nested) `/* */` comments and `#![..]` attributes;
/// empty when it has none (`(base: ..)`) or the text ends first.
fn top_level_name(text: &str) -> &str {
    let mut s = text.strip_prefix('\u{feff}').unwrap_or(text);
    loop {
        s = s.trim_start();
        if let Some(rest) = s.strip_prefix("//") {
            s = rest.find('\n').map_or("", |i| &rest[i + 1..]);
        } else if s.starts_with("/*") {
            // RON block comments nest.
            let mut depth = 0usize;
            let mut i = 0;
            let b = s.as_bytes();
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            s = if depth == 0 { &s[i..] } else { "" };
        } else if s.starts_with("#![") || s.starts_with("#[") {
            // An attribute, `#![enable(implicit_some)]`: up to its closing bracket.
            let mut depth = 0usize;
            let end = s.char_indices().find_map(|(i, c)| match c {
                '[' => {
                    depth += 1;
                    None
                }
                ']' => {
                    depth -= 1;
                    (depth == 0).then_some(i + 1)
                }
                _ => None,
            });
            s = end.map_or("", |i| &s[i..]);
        } else {
            break;
        }
    }
    let end = s
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// Whether a RON text is a sweep spec: its top-level struct is `Sweep` (a case's is `Case`).
pub(super) fn is_spec(text: &str) -> bool {
    top_level_name(text) == "Sweep"
}

pub(super) fn spec_error(origin: &str, location: &str, message: String) -> InputError {
    InputError {
        origin: origin.into(),
        location: location.into(),
        message,
    }
}

/// Parse a sweep spec (see the module documentation).
pub fn parse_spec(text: &str, origin: &str) -> Result<SweepSpec, InputError> {
    let options =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    options
        .from_str(text.strip_prefix('\u{feff}').unwrap_or(text))
        .map_err(|e: ron::error::SpannedError| {
            spec_error(
                origin,
                &format!("line {}, column {}", e.span.start.line, e.span.start.col),
                e.code.to_string(),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A spec is told by its top-level struct's name, whatever RON comments and attributes
    /// come before it.
    #[test]
    fn specs_after_comments_and_attributes_are_specs() {
        let spec = "Sweep(base: \"b.ron\", vary: (dx_m: [1e-6]))";
        for head in [
            "",
            "// a sweep\n\n",
            "#![enable(implicit_some)]\n",
            "#![enable(implicit_some, unwrap_newtypes)]\n// and a note\n",
            "/* a block\n   comment */\n",
            "/* nested /* block */ comment */ ",
            "// one\n// two\n/* three */\n#![enable(implicit_some)]\n\n",
            "  \t\r\n",
        ] {
            let text = format!("{head}{spec}");
            assert!(is_spec(&text), "{text:?}");
            assert_eq!(
                parse_spec(&text, "t").map(|s| s.vary.dx_m).ok(),
                Some(vec![1e-6]),
                "{text:?}"
            );
            let case = format!("{head}Case(name: \"x\")");
            assert!(!is_spec(&case), "{case:?}");
        }
        for not in [
            "",
            "// Sweep(",
            "/* Sweep( */ Case(",
            "/* unclosed Sweep(",
            "#![enable(implicit_some)",
            "Sweeping(base: \"b.ron\")",
            "(base: \"b.ron\")",
            "// no newline Sweep",
        ] {
            assert!(!is_spec(not), "{not:?}");
        }
    }
}
