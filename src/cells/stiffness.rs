//! The membrane's stiffness as a case gives it, and what it means per unit depth.
//!
//! The paper's equations are two-dimensional, so a 2D membrane needs energies per unit depth
//! (J/m): node forces are N/m and spread as force densities N/m^3. The paper's Table 1 gives
//! `k_l = k_b` as 3.0e-13, 1.0e-12 and 3.0e-12 "N m", a total energy, and quotes its other
//! quantities in CGS (1.0 g/cm^3, 1.2 cP, m = 2.0e-4 g); a CGS two-dimensional computation has
//! a unit depth of 1 cm. rbcflow therefore reads the paper's energies as those of a slab 1 cm
//! deep: per unit depth, `k = k_paper / 0.01 m` (3e-11, 1e-10 and 3e-10 J/m). A case writes
//! this as `k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2)`, so that a reader sees the paper's
//! number and the depth that converts it, and the conversion happens here, once. A case may
//! instead give J/m directly, as a bare number (`k_b: 3.0e-11`).
//!
//! Taking the printed number as J/m (a 1 m depth, `depth_m: 1.0`) gives a stretching
//! capillary number of about 13 in the parent channel: the Hookean ring tears before the
//! bifurcation. That reading stays reachable, as one extreme of the stability study.

use serde::de::{self, Deserializer, EnumAccess, MapAccess, VariantAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The bending constant `k_b` of a file of cells (and `k_l = k_b`, `k_s = 1e4 k_b`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stiffness {
    /// Energy per unit depth (J/m), given directly: a bare number in a case.
    PerDepth(f64),
    /// An energy (J, the paper's "N m") of a slab `depth_m` deep.
    Slab { energy_j: f64, depth_m: f64 },
}

impl Stiffness {
    /// The paper's reading: `energy_j` of a 1 cm slab.
    pub fn paper(energy_j: f64) -> Stiffness {
        Stiffness::Slab {
            energy_j,
            depth_m: PAPER_DEPTH_M,
        }
    }

    /// The energy per unit depth (J/m) the membrane uses.
    pub fn j_per_m(&self) -> f64 {
        match *self {
            Stiffness::PerDepth(v) => v,
            Stiffness::Slab { energy_j, depth_m } => energy_j / depth_m,
        }
    }

    /// The first field that is not a positive finite number, and its value.
    pub fn invalid(&self) -> Option<(&'static str, f64)> {
        let bad = |v: f64| !(v.is_finite() && v > 0.0);
        match *self {
            Stiffness::PerDepth(v) if bad(v) => Some(("", v)),
            Stiffness::Slab { energy_j, .. } if bad(energy_j) => Some((".energy_j", energy_j)),
            Stiffness::Slab { depth_m, .. } if bad(depth_m) => Some((".depth_m", depth_m)),
            _ => None,
        }
    }

    /// How the case gave it, in words: "3e-11 J/m" or "3e-13 J over a 0.01 m depth".
    pub fn source(&self) -> String {
        match *self {
            Stiffness::PerDepth(v) => format!("{v:e} J/m"),
            Stiffness::Slab { energy_j, depth_m } => {
                format!("{energy_j:e} J over a {depth_m} m depth")
            }
        }
    }
}

/// The depth of a CGS two-dimensional computation (1 cm): the paper's reading.
pub const PAPER_DEPTH_M: f64 = 0.01;

/// The membrane's capillary numbers in a flow of shear rate `shear_rate_per_s` (1/s) and
/// viscosity `viscosity_pa_s`, for a ring of `nodes` nodes from a circle of radius `radius_m`:
/// stretching `mu gammadot r0 / (k_l / l0)` and bending `mu gammadot r0^3 / (k_b l0 / 4)`,
/// with `l0` the rest spring length and `k_l = k_b = k_b_j_m` (J/m). Their ratio is
/// `4 r0^2 / l0^2`, about 590 for the paper's cell: its perimeter barely stretches while it
/// bends freely.
pub fn capillary_numbers(
    k_b_j_m: f64,
    viscosity_pa_s: f64,
    shear_rate_per_s: f64,
    radius_m: f64,
    nodes: usize,
) -> CapillaryNumbers {
    let l0 = 2.0 * radius_m * (std::f64::consts::PI / nodes as f64).sin();
    let viscous = viscosity_pa_s * shear_rate_per_s;
    CapillaryNumbers {
        shear_rate_per_s,
        stretching: viscous * radius_m / (k_b_j_m / l0),
        bending: viscous * radius_m.powi(3) / (k_b_j_m * l0 / 4.0),
    }
}

/// See [`capillary_numbers`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CapillaryNumbers {
    /// The shear rate they are taken at (1/s).
    pub shear_rate_per_s: f64,
    pub stretching: f64,
    pub bending: f64,
}

/// One file's membrane constant: per unit depth, as the case gave it, and its capillary
/// numbers in the parent channel.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FileStiffness {
    pub file: usize,
    /// k_l = k_b per unit depth (J/m).
    pub k_b_j_m: f64,
    /// How the case gave it: "3e-13 J over a 0.01 m depth" or "3e-11 J/m".
    pub given_as: String,
    pub capillary_numbers: CapillaryNumbers,
}

/// The shear rate the capillary numbers use: the mean of |du/dy| over a plane Poiseuille
/// channel of width `width_m` driven by `pressure_gradient_pa_m`, `G w / (4 mu)` (half the
/// wall rate; 5000 /s in the paper's 20 um parent channel).
pub fn mean_poiseuille_shear_rate(
    pressure_gradient_pa_m: f64,
    width_m: f64,
    viscosity_pa_s: f64,
) -> f64 {
    pressure_gradient_pa_m * width_m / (4.0 * viscosity_pa_s)
}

/// The mean of |du/dy| across a channel of width `width_m` whose walls differ in velocity by
/// `wall_du_m_s` (top minus bottom) and whose flow is driven by `pressure_gradient_pa_m`:
/// `u = dU y/w + G y (w - y)/(2 mu)`, so `du/dy = a + b s` with `a = dU/w`, `b = G w/(2 mu)`
/// and `s` uniform in [-1, 1]: `|a|` where `|a| >= |b|`, else `(a^2 + b^2)/(2 |b|)`. Plane
/// Poiseuille gives [`mean_poiseuille_shear_rate`], plane Couette its shear rate `dU/w`.
pub fn mean_shear_rate(
    pressure_gradient_pa_m: f64,
    wall_du_m_s: f64,
    width_m: f64,
    viscosity_pa_s: f64,
) -> f64 {
    let a = (wall_du_m_s / width_m).abs();
    let b = (pressure_gradient_pa_m * width_m / (2.0 * viscosity_pa_s)).abs();
    if a >= b {
        a
    } else {
        (a * a + b * b) / (2.0 * b)
    }
}

/// A bare number for [`Stiffness::PerDepth`], `Slab(energy_j: .., depth_m: ..)` for the other.
impl Serialize for Stiffness {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStructVariant;
        match *self {
            Stiffness::PerDepth(v) => s.serialize_f64(v),
            Stiffness::Slab { energy_j, depth_m } => {
                let mut v = s.serialize_struct_variant("Stiffness", 1, "Slab", 2)?;
                v.serialize_field("energy_j", &energy_j)?;
                v.serialize_field("depth_m", &depth_m)?;
                v.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for Stiffness {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(StiffnessVisitor)
    }
}

struct StiffnessVisitor;

impl<'de> Visitor<'de> for StiffnessVisitor {
    type Value = Stiffness;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(
            "a number in J/m or Slab(energy_j: J, depth_m: m) \
             (the paper's k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2))",
        )
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Stiffness, E> {
        Ok(Stiffness::PerDepth(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Stiffness, E> {
        Ok(Stiffness::PerDepth(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Stiffness, E> {
        Ok(Stiffness::PerDepth(v as f64))
    }

    /// A format that keeps enum names (JSON's `{"Slab": {..}}`, say) hands the variant over.
    fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<Stiffness, A::Error> {
        let (name, v): (String, _) = data.variant()?;
        match name.as_str() {
            "Slab" => v.struct_variant(&["energy_j", "depth_m"], SlabVisitor),
            other => Err(de::Error::unknown_variant(other, &["Slab"])),
        }
    }

    /// RON reads a named struct `Slab(energy_j: .., depth_m: ..)` that it is not told to
    /// expect as a map of its fields (the name is not passed on): a map with exactly the fields
    /// of `Slab` is one.
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Stiffness, A::Error> {
        SlabVisitor.visit_map(map)
    }
}

struct SlabVisitor;

/// The fields of `Slab` alone, as a map.
struct SlabBody(Stiffness);

impl<'de> Deserialize<'de> for SlabBody {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(SlabVisitor).map(SlabBody)
    }
}

impl<'de> Visitor<'de> for SlabVisitor {
    type Value = Stiffness;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("Slab(energy_j: J, depth_m: m)")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Stiffness, A::Error> {
        let (mut energy_j, mut depth_m) = (None, None);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                // The externally tagged form as a map, `{"Slab": {..}}` (a JSON value read
                // without its enum hint: a sweep over a path goes through one).
                "Slab" if energy_j.is_none() && depth_m.is_none() => {
                    let SlabBody(k) = map.next_value()?;
                    return match map.next_key::<String>()? {
                        None => Ok(k),
                        Some(other) => Err(de::Error::unknown_field(&other, &["Slab"])),
                    };
                }
                "energy_j" if energy_j.is_none() => energy_j = Some(map.next_value()?),
                "depth_m" if depth_m.is_none() => depth_m = Some(map.next_value()?),
                "energy_j" | "depth_m" => return Err(de::Error::duplicate_field("energy_j")),
                other => return Err(de::Error::unknown_field(other, &["energy_j", "depth_m"])),
            }
        }
        Ok(Stiffness::Slab {
            energy_j: energy_j.ok_or_else(|| de::Error::missing_field("energy_j"))?,
            depth_m: depth_m.ok_or_else(|| de::Error::missing_field("depth_m"))?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_shear_rate_of_couette_poiseuille_flow() {
        let (g, w, mu) = (1.2e6, 20e-6, 1.2e-3);
        let p = mean_poiseuille_shear_rate(g, w, mu);
        assert!((mean_shear_rate(g, 0.0, w, mu) - p).abs() < 1e-9 * p);
        assert!((mean_shear_rate(0.0, 0.02, w, mu) - 1000.0).abs() < 1e-9);
        assert!((mean_shear_rate(0.0, -0.02, w, mu) - 1000.0).abs() < 1e-9);
        // Against a midpoint sum of |du/dy| across the channel.
        let du = 0.02;
        let n = 200_000;
        let sum: f64 = (0..n)
            .map(|k| {
                let y = (k as f64 + 0.5) / n as f64 * w;
                (du / w + g * (w - 2.0 * y) / (2.0 * mu)).abs()
            })
            .sum::<f64>()
            / n as f64;
        assert!((mean_shear_rate(g, du, w, mu) - sum).abs() < 1e-6 * sum);
    }

    #[derive(Deserialize, Serialize, Debug, PartialEq)]
    struct Holder {
        k_b: Stiffness,
    }

    fn parse(s: &str) -> Result<Stiffness, String> {
        ron::from_str::<Holder>(s)
            .map(|h| h.k_b)
            .map_err(|e| e.to_string())
    }

    /// Every form a case may use parses, and what rbcflow writes back parses to the same.
    #[test]
    fn the_forms_a_case_may_use() {
        assert_eq!(parse("(k_b: 3.0e-11)"), Ok(Stiffness::PerDepth(3.0e-11)));
        assert_eq!(parse("(k_b: 1)"), Ok(Stiffness::PerDepth(1.0)));
        assert!(parse("(k_b: (2e-10))").is_err());
        let slab = Stiffness::Slab {
            energy_j: 3.0e-13,
            depth_m: 1.0e-2,
        };
        assert_eq!(
            parse("(k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2))"),
            Ok(slab)
        );
        assert_eq!(
            parse("(k_b: Slab(depth_m: 1.0e-2, energy_j: 3.0e-13))"),
            Ok(slab)
        );
        for k in [slab, Stiffness::PerDepth(4e-11)] {
            let text = ron::to_string(&Holder { k_b: k }).unwrap();
            assert_eq!(parse(&text), Ok(k), "{text}");
        }
        let e = parse("(k_b: Slab(energy_j: 3.0e-13))").unwrap_err();
        assert!(e.contains("depth_m"), "{e}");
        let e = parse("(k_b: Slab(energy: 3.0e-13, depth_m: 1.0e-2))").unwrap_err();
        assert!(e.contains("energy"), "{e}");
        let e = parse("(k_b: \"soft\")").unwrap_err();
        assert!(e.contains("Slab(energy_j"), "{e}");
    }

    /// The paper's three constants over 1 cm are 3e-11, 1e-10 and 3e-10 J/m, with the
    /// capillary numbers docs/model.md quotes for the 20 um parent channel at G = 1.2e6 Pa/m.
    #[test]
    fn the_paper_reading_and_its_capillary_numbers() {
        let gd = mean_poiseuille_shear_rate(1.2e6, 20e-6, 1.2e-3);
        assert!((gd - 5000.0).abs() < 1e-9);
        let want = [(3.0e-13, 3.0e-11), (1.0e-12, 1.0e-10), (3.0e-12, 3.0e-10)];
        let mut last = f64::INFINITY;
        for (paper, per_depth) in want {
            let k = Stiffness::paper(paper).j_per_m();
            assert!((k - per_depth).abs() < 1e-12 * per_depth, "{k}");
            let ca = capillary_numbers(k, 1.2e-3, gd, 2.8e-6, 76);
            assert!(ca.stretching < last);
            last = ca.stretching;
            let ratio = ca.bending / ca.stretching;
            let l0 = 2.0 * 2.8e-6 * (std::f64::consts::PI / 76.0).sin();
            assert!((ratio - 4.0 * 2.8e-6f64.powi(2) / (l0 * l0)).abs() < 1e-9 * ratio);
        }
        let soft = capillary_numbers(3.0e-11, 1.2e-3, gd, 2.8e-6, 76);
        assert!((0.12..0.14).contains(&soft.stretching), "{soft:?}");
        assert!((70.0..80.0).contains(&soft.bending), "{soft:?}");
        // The literal reading is 100 times softer.
        let literal = Stiffness::Slab {
            energy_j: 3.0e-13,
            depth_m: 1.0,
        };
        assert!((literal.j_per_m() - 3.0e-13).abs() < 1e-25);
        assert_eq!(
            Stiffness::Slab {
                energy_j: 1.0,
                depth_m: 0.0
            }
            .invalid(),
            Some((".depth_m", 0.0))
        );
        assert_eq!(Stiffness::PerDepth(-1.0).invalid(), Some(("", -1.0)));
    }
}
