//! `rbcflow compare`: compare two runs, or a run with the finite-element reference.

use super::usage_error;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
#[command(
    after_help = "Either `rbcflow compare A B` (two run directories, A the reference) or \
                  `rbcflow compare --reference FILE.csv DIR` (an external reference: a profiles \
                  CSV with columns station,x_m,y_m,ux_m_s,uy_m_s; its fluxes are read from \
                  --reference-fluxes, or from FILE.json / the FILE without `_profiles` .json \
                  beside it, with keys parent, upper, lower in m^2/s)."
)]
pub(crate) struct CompareArgs {
    /// Run directories: the reference A and the run B, or only the run with --reference.
    #[arg(required = true, num_args = 1..=2)]
    dirs: Vec<PathBuf>,
    /// An external reference profile CSV (an FEM solution, say) instead of a run directory.
    #[arg(long, value_name = "FILE.csv")]
    reference: Option<PathBuf>,
    /// JSON with the reference fluxes (parent, upper, lower).
    #[arg(long, value_name = "FILE.json", requires = "reference")]
    reference_fluxes: Option<PathBuf>,
    /// Also write the comparison as JSON to this file.
    #[arg(long, value_name = "FILE.json")]
    write: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub(crate) fn cmd_compare(a: CompareArgs) -> ExitCode {
    use rbcflow::study::compare;
    let (name_a, side_a, dir_b) = match (&a.reference, a.dirs.as_slice()) {
        (Some(r), [b]) => (
            r.display().to_string(),
            compare::load_reference(r, a.reference_fluxes.as_deref()),
            b,
        ),
        (None, [x, b]) => (x.display().to_string(), compare::load_side(x), b),
        (Some(_), _) => return usage_error("with --reference, give one run directory"),
        (None, _) => return usage_error("give two run directories (or --reference FILE.csv DIR)"),
    };
    let (sa, sb) = match (side_a, compare::load_side(dir_b)) {
        (Ok(x), Ok(y)) => (x, y),
        (Err(e), _) | (_, Err(e)) => return usage_error(&e),
    };
    let c = compare::compare(&sa, &sb, &name_a, &dir_b.display().to_string());
    if let Some(w) = &a.write {
        let text = serde_json::to_string_pretty(&c).expect("comparison serialises");
        if let Err(e) = rbcflow::io::atomic_write(w, text.as_bytes()) {
            eprintln!("error: writing {}: {e}", w.display());
            return ExitCode::from(1);
        }
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&c).expect("comparison serialises")
        );
        return ExitCode::SUCCESS;
    }
    println!("reference   {} (t = {})", c.a, fmt_time(c.time_a_s));
    println!("compared    {} (t = {})", c.b, fmt_time(c.time_b_s));
    println!(
        "profiles    differences over the reference's largest speed, {:.4e} m/s",
        c.u_scale_m_s
    );
    println!(
        "{:<18} {:>7} {:>12} {:>12}",
        "station", "points", "L2", "max"
    );
    for s in &c.stations {
        println!(
            "{:<18} {:>7} {:>12.3e} {:>12.3e}",
            s.station, s.points, s.l2_rel, s.max_rel
        );
    }
    if !c.unmatched_stations.is_empty() {
        println!("unmatched   {}", c.unmatched_stations.join(", "));
    }
    for w in &c.warnings {
        println!("warning     {w}");
    }
    match &c.fluxes {
        Some(f) => {
            println!(
                "fluxes      parent {:+.3e}, upper {:+.3e}, lower {:+.3e} (relative, B - A)",
                f.parent_rel, f.upper_rel, f.lower_rel
            );
            println!(
                "flow ratio  {:.5} -> {:.5} ({:+.3e})",
                f.flow_ratio_a, f.flow_ratio_b, f.flow_ratio_rel
            );
        }
        None => println!("fluxes      not compared (a side has no summary.json fluxes)"),
    }
    ExitCode::SUCCESS
}

pub(crate) fn fmt_time(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.6e} s"))
        .unwrap_or_else(|| "not given".into())
}
