//! `rbcflow compare A B`: how far two runs' flows are apart.
//!
//! Each side is a run directory: `profiles.csv` (`time_s,station,x_m,y_m,ux_m_s,uy_m_s`; the
//! `time_s` column may be absent, as in an external reference) and, optionally, `summary.json`
//! with `flux_m2_s {parent, upper, lower}` (or those three keys at the top level). The last
//! time in each profile file is compared. A is the reference: B's profile at each station is
//! interpolated linearly onto A's y positions, using only neighbouring B points at most 1.5 of
//! B's spacings apart (so nothing is interpolated across a wall), and differences are scaled
//! by A's largest speed over all stations.

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// One side's profiles: station -> (y, ux, uy), sorted by y.
pub type Profiles = BTreeMap<String, Vec<(f64, f64, f64)>>;

#[derive(Clone, Debug, Serialize, Default, PartialEq)]
pub struct Fluxes {
    pub parent: f64,
    pub upper: f64,
    pub lower: f64,
}

impl Fluxes {
    /// Parent flux over the smaller branch flux (the paper's flow ratio).
    pub fn flow_ratio(&self) -> f64 {
        self.parent / self.upper.abs().min(self.lower.abs())
    }
}

/// A run as the comparison sees it.
#[derive(Clone, Debug, Default)]
pub struct Side {
    pub profiles: Profiles,
    /// Each station's x (m), where the file has an `x_m` column.
    pub station_x_m: BTreeMap<String, f64>,
    pub fluxes: Option<Fluxes>,
    /// The time the profiles are from, when the file has one.
    pub time_s: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct StationDiff {
    pub station: String,
    /// Points of A that B covers.
    pub points: usize,
    /// RMS of |u_A - u_B| over those points, over A's largest speed.
    pub l2_rel: f64,
    /// Largest |u_A - u_B|, over A's largest speed.
    pub max_rel: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct FluxDiff {
    pub a: Fluxes,
    pub b: Fluxes,
    /// (B - A) / A for each flux and for the flow ratio.
    pub parent_rel: f64,
    pub upper_rel: f64,
    pub lower_rel: f64,
    pub flow_ratio_a: f64,
    pub flow_ratio_b: f64,
    pub flow_ratio_rel: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub time_a_s: Option<f64>,
    pub time_b_s: Option<f64>,
    /// A's largest speed over all its stations (m/s): the scale of the profile differences.
    pub u_scale_m_s: f64,
    pub stations: Vec<StationDiff>,
    /// Stations in only one of the two.
    pub unmatched_stations: Vec<String>,
    /// What makes the two sides unlike: a station of one name at other x (more than 1 um
    /// apart: more than two runs' nearest columns differ at any dx up to 2 um). The times
    /// are in `time_a_s` and `time_b_s`.
    pub warnings: Vec<String>,
    pub fluxes: Option<FluxDiff>,
}

/// A profiles CSV as read: the rows of the last time, that time, and each station's x.
pub struct ParsedProfiles {
    pub profiles: Profiles,
    pub time_s: Option<f64>,
    pub station_x_m: BTreeMap<String, f64>,
}

/// Parse a profiles CSV (header names the columns; `time_s` and `x_m` optional), keeping the
/// last time.
pub fn parse_profiles(text: &str, origin: &str) -> Result<ParsedProfiles, String> {
    let mut lines = text.lines();
    let header = lines.next().ok_or(format!("{origin}: empty file"))?;
    let cols: Vec<&str> = header.split(',').map(|c| c.trim()).collect();
    let find = |name: &str| cols.iter().position(|c| *c == name);
    let need = |name: &str| find(name).ok_or(format!("{origin}: no `{name}` column"));
    let (ist, iy, iux, iuy) = (
        need("station")?,
        need("y_m")?,
        need("ux_m_s")?,
        need("uy_m_s")?,
    );
    let it = find("time_s");
    let ix = find("x_m");
    let mut station_x_m = BTreeMap::new();
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(|c| c.trim()).collect();
        let num = |i: usize| -> Result<f64, String> {
            let s = f
                .get(i)
                .ok_or(format!("{origin}: line {}: too few columns", n + 2))?;
            s.parse::<f64>()
                .map_err(|e| format!("{origin}: line {}: `{s}`: {e}", n + 2))
        };
        let t = match it {
            Some(i) => Some(num(i)?),
            None => None,
        };
        let station = f
            .get(ist)
            .ok_or(format!("{origin}: line {}: too few columns", n + 2))?
            .to_string();
        if let Some(i) = ix {
            station_x_m.insert(station.clone(), num(i)?);
        }
        rows.push((t, station, num(iy)?, num(iux)?, num(iuy)?));
    }
    let last = rows
        .iter()
        .filter_map(|r| r.0)
        .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.max(t))));
    let mut out = Profiles::new();
    for (t, st, y, ux, uy) in rows {
        if last.is_some() && t != last {
            continue;
        }
        out.entry(st).or_default().push((y, ux, uy));
    }
    for v in out.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    if out.is_empty() {
        return Err(format!("{origin}: no profile rows"));
    }
    Ok(ParsedProfiles {
        profiles: out,
        time_s: last,
        station_x_m,
    })
}

/// Read fluxes from a summary-like JSON (`flux_m2_s {..}` or top-level keys).
pub fn parse_fluxes(v: &serde_json::Value) -> Option<Fluxes> {
    let o = v.get("flux_m2_s").unwrap_or(v);
    Some(Fluxes {
        parent: o.get("parent")?.as_f64()?,
        upper: o.get("upper")?.as_f64()?,
        lower: o.get("lower")?.as_f64()?,
    })
}

/// Load one side from a run directory.
pub fn load_side(dir: &Path) -> Result<Side, String> {
    if !dir.is_dir() {
        return Err(format!("{}: not a directory", dir.display()));
    }
    let p = dir.join("profiles.csv");
    let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    let ParsedProfiles {
        profiles,
        time_s,
        station_x_m,
    } = parse_profiles(&text, &p.display().to_string())?;
    let s = dir.join(crate::io::summary::SUMMARY_FILE);
    let fluxes = match std::fs::read_to_string(&s) {
        Ok(t) => {
            let v: serde_json::Value =
                serde_json::from_str(&t).map_err(|e| format!("{}: {e}", s.display()))?;
            parse_fluxes(&v)
        }
        Err(_) => None,
    };
    Ok(Side {
        profiles,
        station_x_m,
        fluxes,
        time_s,
    })
}

/// Load an external reference: a profiles CSV, and its fluxes from `fluxes` or, failing
/// that, from a JSON beside it (`X.json` for `X.csv`, or `X.json` for `X_profiles.csv`).
pub fn load_reference(csv: &Path, fluxes: Option<&Path>) -> Result<Side, String> {
    let text = std::fs::read_to_string(csv).map_err(|e| format!("{}: {e}", csv.display()))?;
    let ParsedProfiles {
        profiles,
        time_s,
        station_x_m,
    } = parse_profiles(&text, &csv.display().to_string())?;
    let guesses: Vec<std::path::PathBuf> = match fluxes {
        Some(f) => vec![f.to_path_buf()],
        None => {
            let stem = csv
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let mut v = vec![csv.with_extension("json")];
            if let Some(base) = stem.strip_suffix("_profiles") {
                v.push(csv.with_file_name(format!("{base}.json")));
            }
            v
        }
    };
    let mut found = None;
    for g in &guesses {
        if let Ok(t) = std::fs::read_to_string(g) {
            let v: serde_json::Value =
                serde_json::from_str(&t).map_err(|e| format!("{}: {e}", g.display()))?;
            found = Some(
                parse_fluxes(&v).ok_or(format!("{}: no parent/upper/lower fluxes", g.display()))?,
            );
            break;
        }
    }
    if fluxes.is_some() && found.is_none() {
        return Err(format!("{}: cannot be read", guesses[0].display()));
    }
    Ok(Side {
        profiles,
        station_x_m,
        fluxes: found,
        time_s,
    })
}

/// B's velocity at `y`, interpolated between neighbours at most 1.5 spacings apart.
fn sample(b: &[(f64, f64, f64)], y: f64) -> Option<(f64, f64)> {
    if b.len() < 2 {
        return b
            .first()
            .filter(|p| (p.0 - y).abs() < 1e-12)
            .map(|p| (p.1, p.2));
    }
    // The typical spacing: the median gap.
    let mut gaps: Vec<f64> = b.windows(2).map(|w| w[1].0 - w[0].0).collect();
    gaps.sort_by(|x, z| x.total_cmp(z));
    let h = gaps[gaps.len() / 2];
    let k = b.partition_point(|p| p.0 < y);
    // A node of B at y (to rounding) is taken as it is, whichever side of y it rounded to:
    // the one below matters at the top of a run of nodes, where there is nothing above to
    // interpolate towards (the node next to a wall).
    let tol = 1e-9 * h.max(1e-30);
    for i in [k, k.wrapping_sub(1)] {
        if let Some(p) = b.get(i).filter(|p| (p.0 - y).abs() <= tol) {
            return Some((p.1, p.2));
        }
    }
    if k == 0 || k == b.len() {
        return None;
    }
    let (lo, hi) = (b[k - 1], b[k]);
    if hi.0 - lo.0 > 1.5 * h {
        return None;
    }
    let t = (y - lo.0) / (hi.0 - lo.0);
    Some((lo.1 + t * (hi.1 - lo.1), lo.2 + t * (hi.2 - lo.2)))
}

fn rel(a: f64, b: f64) -> f64 {
    (b - a) / a
}

/// Compare B against the reference A.
pub fn compare(a: &Side, b: &Side, name_a: &str, name_b: &str) -> Comparison {
    let u_scale = a
        .profiles
        .values()
        .flatten()
        .map(|p| p.1.hypot(p.2))
        .fold(0.0, f64::max);
    let mut stations = Vec::new();
    let mut unmatched = Vec::new();
    for (st, pa) in &a.profiles {
        let Some(pb) = b.profiles.get(st) else {
            unmatched.push(st.clone());
            continue;
        };
        let (mut n, mut sum2, mut max) = (0usize, 0.0, 0.0f64);
        for &(y, ux, uy) in pa {
            if let Some((bx, by)) = sample(pb, y) {
                let d = (bx - ux).hypot(by - uy);
                n += 1;
                sum2 += d * d;
                max = max.max(d);
            }
        }
        let scale = if u_scale > 0.0 { u_scale } else { 1.0 };
        stations.push(StationDiff {
            station: st.clone(),
            points: n,
            l2_rel: if n > 0 {
                (sum2 / n as f64).sqrt() / scale
            } else {
                f64::NAN
            },
            max_rel: if n > 0 { max / scale } else { f64::NAN },
        });
    }
    unmatched.extend(
        b.profiles
            .keys()
            .filter(|k| !a.profiles.contains_key(*k))
            .cloned(),
    );
    let fluxes = match (&a.fluxes, &b.fluxes) {
        (Some(fa), Some(fb)) => Some(FluxDiff {
            parent_rel: rel(fa.parent, fb.parent),
            upper_rel: rel(fa.upper, fb.upper),
            lower_rel: rel(fa.lower, fb.lower),
            flow_ratio_a: fa.flow_ratio(),
            flow_ratio_b: fb.flow_ratio(),
            flow_ratio_rel: rel(fa.flow_ratio(), fb.flow_ratio()),
            a: fa.clone(),
            b: fb.clone(),
        }),
        _ => None,
    };
    let warnings: Vec<String> = a
        .station_x_m
        .iter()
        .filter_map(|(st, xa)| {
            let xb = b.station_x_m.get(st)?;
            ((xa - xb).abs() > 1e-6)
                .then(|| format!("station {st} is at x = {xa:.4e} m in A and {xb:.4e} m in B"))
        })
        .collect();
    Comparison {
        a: name_a.into(),
        b: name_b.into(),
        time_a_s: a.time_s,
        time_b_s: b.time_s,
        u_scale_m_s: u_scale,
        stations,
        unmatched_stations: unmatched,
        warnings,
        fluxes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn side(h: f64, f: impl Fn(f64) -> f64, gap: Option<(f64, f64)>) -> Side {
        let mut text = String::from("station,x_m,y_m,ux_m_s,uy_m_s\n");
        let n = (20.0 / h) as usize;
        for j in 0..n {
            let y = 10.0 + (j as f64 + 0.5) * h;
            if gap.is_some_and(|(lo, hi)| y > lo && y < hi) {
                continue;
            }
            text += &format!("mid,0,{y},{},0\n", f(y));
        }
        let p = parse_profiles(&text, "test").unwrap();
        Side {
            profiles: p.profiles,
            station_x_m: p.station_x_m,
            fluxes: None,
            time_s: p.time_s,
        }
    }

    #[test]
    fn identical_profiles_compare_equal_and_a_linear_field_interpolates_exactly() {
        let a = side(1.0, |y| 2.0 * y, None);
        let c = compare(&a, &a, "a", "a");
        assert_eq!(c.stations[0].points, 20);
        assert_eq!(c.stations[0].max_rel, 0.0);
        // B on a finer grid, linear field: interpolation is exact where B covers A.
        let b = side(0.25, |y| 2.0 * y, None);
        let c = compare(&a, &b, "a", "b");
        assert!(c.stations[0].max_rel < 1e-14, "{:?}", c.stations);
        assert!(c.stations[0].points >= 19);
    }

    #[test]
    fn nothing_is_interpolated_across_a_gap_and_differences_scale_with_u_max() {
        let a = side(0.5, |_| 1.0, None);
        let b = side(0.5, |_| 1.1, Some((14.0, 16.0)));
        let c = compare(&a, &b, "a", "b");
        // The 4 A points inside the gap are not covered.
        assert_eq!(c.stations[0].points, 36);
        assert!((c.stations[0].max_rel - 0.1).abs() < 1e-12);
        assert!((c.stations[0].l2_rel - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_node_at_the_same_y_to_rounding_is_matched_next_to_a_wall_too() {
        // A's nodes a rounding error above B's (as a reference written by another program
        // has them): the node at the top of each run of B, with a wall gap or the box edge
        // above it, must still be compared, not dropped.
        let b = side(0.5, |y| y, Some((14.0, 16.0)));
        let mut a = b.clone();
        for p in a.profiles.values_mut().flatten() {
            p.0 *= 1.0 + 4.0 * f64::EPSILON;
        }
        let c = compare(&a, &b, "a", "b");
        assert_eq!(c.stations[0].points, 36, "{:?}", c.stations);
        assert!(c.stations[0].max_rel < 1e-12);
        // And a rounding error below B's nodes, for the bottom of each run.
        for p in a.profiles.values_mut().flatten() {
            p.0 *= 1.0 - 8.0 * f64::EPSILON;
        }
        assert_eq!(compare(&a, &b, "a", "b").stations[0].points, 36);
    }

    #[test]
    fn the_last_time_is_the_one_compared() {
        let text = "time_s,station,x_m,y_m,ux_m_s,uy_m_s\n1,mid,0,1,5,0\n2,mid,0,1,7,0\n";
        let p = parse_profiles(text, "t").unwrap();
        assert_eq!(p.time_s, Some(2.0));
        assert_eq!(p.profiles["mid"], vec![(1.0, 7.0, 0.0)]);
        assert!(parse_profiles("time_s,station\n", "t").is_err());
    }

    #[test]
    fn a_station_at_other_x_is_warned_about() {
        let a = side(1.0, |y| y, None);
        let mut b = a.clone();
        assert!(compare(&a, &b, "a", "b").warnings.is_empty());
        // Half a micrometre: two runs' nearest columns can be that far apart.
        b.station_x_m.insert("mid".into(), 0.5e-6);
        assert!(compare(&a, &b, "a", "b").warnings.is_empty());
        b.station_x_m.insert("mid".into(), 20e-6);
        let w = compare(&a, &b, "a", "b").warnings;
        assert_eq!(w.len(), 1);
        assert!(w[0].contains("station mid"), "{w:?}");
    }
}
