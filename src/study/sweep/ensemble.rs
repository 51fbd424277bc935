//! Ensembles: per group of points that differ only in their member, the spread of the
//! partition counts over the completed members (`ensemble.csv` and a text table).

use super::table::{SweepRow, write_named};
use std::path::Path;

/// `DIR/ensemble.csv`: per ensemble (points that differ only in `member`), the members, how
/// many completed, the mean and standard deviation over the completed members of the upper,
/// lower and pending counts, and how many members were left out of those because they did not
/// complete (`left_out`). With no completed member the statistics are empty fields, never NaN.
/// Returns the same as a text table; `None` when no point is an ensemble member. An error
/// names the file.
pub fn write_ensemble(rows: &[SweepRow], dir: &Path) -> std::io::Result<Option<String>> {
    let mut groups: std::collections::BTreeMap<String, Vec<&SweepRow>> = Default::default();
    for r in rows {
        if !r.params.iter().any(|(k, _)| k == "member") {
            continue;
        }
        let base = match r.case.rfind("_e") {
            Some(i) => r.case[..i].to_string(),
            None => r.case.clone(),
        };
        groups.entry(base).or_default().push(r);
    }
    if groups.is_empty() {
        return Ok(None);
    }
    // Mean and sample standard deviation; none of an empty list.
    let stats = |v: &[f64]| -> Option<(f64, f64)> {
        if v.is_empty() {
            return None;
        }
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = if v.len() > 1 {
            v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64
        } else {
            0.0
        };
        Some((m, var.sqrt()))
    };
    let mut csv = String::from(
        "case,members,completed,upper_mean,upper_sd,lower_mean,lower_sd,pending_mean,left_out\n",
    );
    let mut table = format!(
        "{:<28} {:>7} {:>9} {:>13} {:>13} {:>8}\n",
        "ensemble", "members", "completed", "upper", "lower", "pending"
    );
    for (base, rs) in &groups {
        let done: Vec<&&SweepRow> = rs.iter().filter(|r| r.status == "completed").collect();
        let left_out = rs.len() - done.len();
        let vals = |f: fn(&SweepRow) -> Option<u64>| -> Vec<f64> {
            done.iter().filter_map(|r| f(r).map(|x| x as f64)).collect()
        };
        let (up, lo, pe) = (
            stats(&vals(|r| r.upper)),
            stats(&vals(|r| r.lower)),
            stats(&vals(|r| r.pending)),
        );
        let field = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
        csv += &format!(
            "{base},{},{},{},{},{},{},{},{left_out}\n",
            rs.len(),
            done.len(),
            field(up.map(|s| s.0)),
            field(up.map(|s| s.1)),
            field(lo.map(|s| s.0)),
            field(lo.map(|s| s.1)),
            field(pe.map(|s| s.0)),
        );
        table += &format!("{:<28} {:>7} {:>9} ", base, rs.len(), done.len());
        table += &match (up, lo, pe) {
            (Some((um, us)), Some((lm, ls)), Some((pm, _))) => {
                format!("{um:>6.2} +- {us:<4.2} {lm:>6.2} +- {ls:<4.2} {pm:>8.2}")
            }
            _ if done.is_empty() => format!("{:<38}", "no completed member"),
            _ => format!("{:<38}", "no counts in the completed members"),
        };
        if left_out > 0 {
            table += &format!("  ({left_out} left out: did not complete)");
        }
        table += "\n";
    }
    write_named(&dir.join("ensemble.csv"), csv.as_bytes())?;
    Ok(Some(table))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An ensemble with no completed member gets empty fields in ensemble.csv, not NaN, and
    /// "no completed member" in the table; both say how many members were left out.
    #[test]
    fn an_ensemble_without_a_completed_member_has_no_nan() {
        let dir = std::env::temp_dir().join(format!("rbcflow_ens_nan_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let member = |base: &str, k: u32, status: &str, counts: Option<(u64, u64, u64)>| SweepRow {
            case: format!("{base}_e{k}"),
            params: vec![("member".into(), k.to_string())],
            status: status.into(),
            upper: counts.map(|c| c.0),
            lower: counts.map(|c| c.1),
            pending: counts.map(|c| c.2),
            ..Default::default()
        };
        let rows = [
            member("none", 1, "missing", None),
            member("none", 2, "diverged", Some((0, 0, 1))),
            member("some", 1, "completed", Some((1, 0, 0))),
            member("some", 2, "completed", Some((0, 1, 0))),
            member("some", 3, "interrupted", None),
        ];
        let table = write_ensemble(&rows, &dir).unwrap().unwrap();
        let csv = std::fs::read_to_string(dir.join("ensemble.csv")).unwrap();
        assert!(!csv.to_lowercase().contains("nan"), "{csv}");
        assert!(!table.to_lowercase().contains("nan"), "{table}");
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].ends_with(",pending_mean,left_out"), "{csv}");
        assert_eq!(lines[1], "none,2,0,,,,,,2", "{csv}");
        assert!(lines[2].starts_with("some,3,2,0.5,"), "{csv}");
        assert!(lines[2].ends_with(",0,1"), "{csv}");
        let none = table.lines().find(|l| l.starts_with("none")).unwrap();
        assert!(none.contains("no completed member"), "{table}");
        assert!(none.contains("2 left out: did not complete"), "{table}");
        let some = table.lines().find(|l| l.starts_with("some")).unwrap();
        assert!(some.contains("0.50 +-"), "{table}");
        assert!(some.contains("1 left out: did not complete"), "{table}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
