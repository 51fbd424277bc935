//! Any numeric field of a case, named by its path: `drive.pressure_gradient_pa_m`,
//! `cells.files[0].y_m`, `geometry[2].centre_m[1]` (the island's centre y), `stop.end_s`.
//!
//! A path is field names joined by `.`, each followed by any number of list or tuple indices
//! `[k]` (from 0). The names are those of the case file. An enum's variant name may be given
//! (`geometry[2].Difference.Ellipse.centre_m[1]`) or left out: where a name is not a field of
//! the value reached and that value is a variant (`Difference(..)`, `Time(end_s: ..)`), the path
//! goes into the variant. The path must end on a number the base case has; an integer field
//! (`cells.files[0].count`) takes only whole values.
//!
//! The case goes through `serde_json::Value` (the case's own serde names, numbers kept as
//! exact `f64` or integers, no text in between), so a path reaches every field a case file
//! can write, and an unchanged case comes back equal.

use crate::case::Case;
use serde_json::Value;

/// One step of a path.
#[derive(Clone, Debug, PartialEq)]
enum Step {
    Field(String),
    Index(usize),
}

/// The steps of `path`, or why it is not one.
fn parse(path: &str) -> Result<Vec<Step>, String> {
    if path.is_empty() {
        return Err("the path is empty".into());
    }
    let mut steps = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        let ok = |c: char| c.is_ascii_alphanumeric() || c == '_';
        if name.is_empty() || !name.chars().all(ok) {
            return Err(format!(
                "`{part}` is not a field name (letters, digits and `_`, then any `[k]`)"
            ));
        }
        steps.push(Step::Field(name.into()));
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .filter(|_| rest.starts_with('['))
                .ok_or_else(|| format!("`{part}`: an index is written `[k]`"))?;
            let k = rest[1..close]
                .parse::<usize>()
                .map_err(|_| format!("`{part}`: `{}` is not an index", &rest[1..close]))?;
            steps.push(Step::Index(k));
            rest = &rest[close + 1..];
        }
    }
    Ok(steps)
}

/// What a JSON value is, for messages.
fn kind(v: &Value) -> String {
    match v {
        Value::Null => "not set (none) in the base case".into(),
        Value::Bool(b) => format!("a yes/no value ({b})"),
        Value::Number(n) => format!("a number ({n})"),
        Value::String(s) => format!("a name ({s})"),
        Value::Array(a) => format!("a list of {}", a.len()),
        Value::Object(m) if m.len() == 1 && is_variant(m.keys().next().unwrap()) => {
            format!("a {}(..)", m.keys().next().unwrap())
        }
        Value::Object(m) => format!(
            "a group of fields ({})",
            m.keys().cloned().collect::<Vec<_>>().join(", ")
        ),
    }
}

/// A serde enum variant's name (the case's variants are capitalised, its fields are not).
fn is_variant(key: &str) -> bool {
    key.starts_with(|c: char| c.is_ascii_uppercase())
}

/// The number at `steps` in `v`, to be replaced.
fn number_at<'v>(
    mut v: &'v mut Value,
    steps: &[Step],
    path: &str,
) -> Result<&'v mut Value, String> {
    let mut done = String::new();
    for s in steps {
        match s {
            Step::Field(name) => {
                // Into a variant the path does not name, as many levels as there are.
                while let Value::Object(m) = &*v {
                    let key = match m.keys().next() {
                        Some(k) if m.len() == 1 && !m.contains_key(name) && is_variant(k) => {
                            k.clone()
                        }
                        _ => break,
                    };
                    v = v.get_mut(&key).unwrap();
                }
                let here = if done.is_empty() { "the case" } else { &done };
                let what = kind(v);
                v = match v {
                    Value::Object(m) => m
                        .get_mut(name)
                        .ok_or_else(|| format!("`{here}` has no field `{name}`: it is {what}"))?,
                    _ => return Err(format!("`{here}` has no field `{name}`: it is {what}")),
                };
                if !done.is_empty() {
                    done.push('.');
                }
                done += name;
            }
            Step::Index(k) => {
                let what = kind(v);
                v = match v {
                    Value::Array(a) => {
                        let n = a.len();
                        a.get_mut(*k).ok_or_else(|| {
                            format!("`{done}` has {n} entries, so no `[{k}]` (indices start at 0)")
                        })?
                    }
                    _ => return Err(format!("`{done}` is {what}, not a list, so no `[{k}]`")),
                };
                done += &format!("[{k}]");
            }
        }
    }
    match v {
        Value::Number(_) => Ok(v),
        other => Err(format!("`{path}` is {}, not a number", kind(other))),
    }
}

/// `case` with the number at `path` set to `value`, or why not. The value must be finite,
/// and whole where the field is an integer; the case's own checks ([`crate::case::Scene`])
/// come after.
pub fn set(case: &Case, path: &str, value: f64) -> Result<Case, String> {
    let steps = parse(path)?;
    let mut v = serde_json::to_value(case).map_err(|e| e.to_string())?;
    let slot = number_at(&mut v, &steps, path)?;
    if !value.is_finite() {
        return Err(format!("`{path}`: {value} is not a finite number"));
    }
    let old = slot.as_number().expect("checked").clone();
    *slot = if old.is_f64() {
        Value::from(value)
    } else if value.fract() == 0.0 && value >= 0.0 && value <= u64::MAX as f64 && old.is_u64() {
        Value::from(value as u64)
    } else if value.fract() == 0.0 && value.abs() <= i64::MAX as f64 && old.is_i64() {
        Value::from(value as i64)
    } else {
        return Err(format!(
            "`{path}` is a whole number (now {old}), and {value} is not one"
        ));
    };
    serde_json::from_value(v).map_err(|e| format!("`{path}` = {value}: {e}"))
}

/// Check that `path` names a number of `case` (without changing it); whether that number is
/// an integer field.
pub fn check(case: &Case, path: &str) -> Result<bool, String> {
    let steps = parse(path)?;
    let mut v = serde_json::to_value(case).map_err(|e| e.to_string())?;
    number_at(&mut v, &steps, path).map(|n| !n.as_number().expect("a number").is_f64())
}

/// A path as it goes into a point's file name: letters, digits and `_` (`cells.files[0].y_m`
/// gives `cells_files0_y_m`).
pub fn file_tag(path: &str) -> String {
    path.chars()
        .filter_map(|c| match c {
            '.' => Some('_'),
            '[' | ']' => None,
            c => Some(c),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> Case {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("cases")
            .join(name);
        Case::load(&p).unwrap()
    }

    /// Every shipped case survives the trip through `serde_json::Value` unchanged, so a path
    /// changes the one number it names and nothing else.
    #[test]
    fn an_unchanged_case_comes_back_equal() {
        for name in [
            "poiseuille.ron",
            "empty_asymmetric.ron",
            "single_cell_channel.ron",
            "paper/asym_s0.481_h5.ron",
            "paper/sym_hct44.ron",
        ] {
            let c = shipped(name);
            let back: Case = serde_json::from_value(serde_json::to_value(&c).unwrap()).unwrap();
            assert_eq!(back, c, "{name}");
        }
    }

    #[test]
    fn paths_reach_fields_lists_tuples_and_variants() {
        let c = shipped("paper/asym_s0.481_h5.ron");
        let island = |c: &Case| match &c.geometry[2] {
            crate::geometry::Region::Difference(crate::geometry::Shape::Ellipse {
                centre_m,
                ..
            }) => centre_m.1,
            other => panic!("{other:?}"),
        };
        assert_eq!(island(&c), 23e-6);
        for path in [
            "geometry[2].centre_m[1]",
            "geometry[2].Difference.centre_m[1]",
            "geometry[2].Difference.Ellipse.centre_m[1]",
        ] {
            let d = set(&c, path, 24e-6).unwrap();
            assert_eq!(island(&d), 24e-6, "{path}");
            let mut back = d.clone();
            back.geometry = c.geometry.clone();
            assert_eq!(back, c, "{path} changed something else");
        }
        let d = set(&c, "cells.files[0].y_m", 21e-6).unwrap();
        assert_eq!(d.cells.as_ref().unwrap().files[0].y_m, 21e-6);
        let d = set(&c, "cells.files[0].count", 4.0).unwrap();
        assert_eq!(d.cells.as_ref().unwrap().files[0].count, 4);
        let d = set(&c, "drive.pressure_gradient_pa_m", 6e5).unwrap();
        assert_eq!(d.drive.pressure_gradient_pa_m, 6e5);
        // Into the stop rule's variant, and into the Slab form of k_b.
        let d = set(&c, "stop.max_time_s", 1e-3).unwrap();
        assert_eq!(
            d.stop,
            crate::case::StopSpec::AllCellsPassed { max_time_s: 1e-3 }
        );
        let d = set(&c, "cells.files[0].k_b.depth_m", 3e-3).unwrap();
        assert_eq!(
            d.cells.as_ref().unwrap().files[0].k_b,
            crate::cells::stiffness::Stiffness::Slab {
                energy_j: 3e-13,
                depth_m: 3e-3
            }
        );
    }

    #[test]
    fn bad_paths_and_values_say_what_is_there() {
        let c = shipped("paper/asym_s0.481_h5.ron");
        let err = |path: &str, v: f64| set(&c, path, v).unwrap_err();
        let e = err("cells.files[0].y_mm", 1e-6);
        assert!(e.contains("no field `y_mm`") && e.contains("y_m"), "{e}");
        let e = err("cells.files[3].y_m", 1e-6);
        assert!(e.contains("1 entries") && e.contains("[3]"), "{e}");
        let e = err("cells.kernel", 1.0);
        assert!(
            e.contains("a name (Cosine)") && e.contains("not a number"),
            "{e}"
        );
        let e = err("cells.files[0]", 1.0);
        assert!(e.contains("not a number"), "{e}");
        let e = err("lattice.dx_m[0]", 1.0);
        assert!(e.contains("not a list"), "{e}");
        let e = err("cells.files[0].count", 2.5);
        assert!(e.contains("whole number"), "{e}");
        let e = err("cells.files[0].y_m", f64::NAN);
        assert!(e.contains("finite"), "{e}");
        for bad in ["", "cells..y_m", "cells.files[x]", "cells.files[0", "a-b"] {
            assert!(set(&c, bad, 1.0).is_err(), "{bad:?}");
        }
        let none = shipped("poiseuille.ron");
        let e = set(&none, "cells.files[0].y_m", 1e-6).unwrap_err();
        assert!(e.contains("not set"), "{e}");
        assert_eq!(check(&c, "geometry[2].centre_m[1]"), Ok(false));
        assert_eq!(check(&c, "cells.files[0].count"), Ok(true));
        assert_eq!(file_tag("cells.files[0].y_m"), "cells_files0_y_m");
    }
}
