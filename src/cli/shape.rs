//! `rbcflow shape`: relax a cell to its equilibrium shape and write its nodes.

use super::{EXIT_DIVERGED, usage_error};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub(crate) struct ShapeArgs {
    /// Reduced area s* = s_e / (pi r0^2), in (0.05, 1].
    #[arg(long, allow_negative_numbers = true, value_name = "S")]
    reduced_area: f64,
    /// Membrane nodes.
    #[arg(long, default_value_t = 76)]
    nodes: usize,
    /// Radius of the starting circle (m).
    #[arg(
        long,
        allow_negative_numbers = true,
        value_name = "M",
        default_value_t = 2.8e-6
    )]
    radius: f64,
    /// Output CSV (columns x_m,y_m).
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
}

pub(crate) fn cmd_shape(a: ShapeArgs) -> ExitCode {
    if !(a.reduced_area > 0.05 && a.reduced_area <= 1.0) {
        return usage_error(&format!(
            "--reduced-area must lie in (0.05, 1], got {}",
            a.reduced_area
        ));
    }
    if a.nodes < 8 {
        return usage_error("--nodes must be at least 8");
    }
    if !(a.radius.is_finite() && a.radius > 0.0) {
        return usage_error("--radius must be a positive length in metres");
    }
    let t0 = std::time::Instant::now();
    let s = rbcflow::cells::membrane::equilibrium_shape(
        a.nodes,
        a.radius,
        a.reduced_area,
        3e-13,
        &rbcflow::cells::membrane::RelaxOptions::default(),
    );
    if !s.converged {
        eprintln!(
            "error: the relaxation did not converge in {} steps; nothing written",
            s.steps
        );
        return ExitCode::from(EXIT_DIVERGED);
    }
    let mut text = String::from("x_m,y_m\n");
    for p in &s.nodes {
        text += &format!("{:e},{:e}\n", p[0], p[1]);
    }
    if let Err(e) = rbcflow::io::atomic_write(&a.out, text.as_bytes()) {
        eprintln!("error: writing {}: {e}", a.out.display());
        return ExitCode::from(1);
    }
    println!(
        "reduced area  {} (target), {:.6} (reached: area / (pi r0^2))",
        a.reduced_area, s.area_ratio
    );
    println!("length        {:.4} um", s.length_m * 1e6);
    println!("thickness     {:.4} um", s.thickness_m * 1e6);
    println!(
        "perimeter     {:.4} um ({:+.3} % from the {}-gon of radius {} um)",
        s.perimeter_m * 1e6,
        100.0
            * (s.perimeter_m
                / rbcflow::cells::membrane::perimeter(&rbcflow::cells::membrane::circle(
                    a.nodes, a.radius
                ))
                - 1.0),
        a.nodes,
        a.radius * 1e6
    );
    println!(
        "relaxation    {} steps, {:.2} s; wrote {}",
        s.steps,
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    ExitCode::SUCCESS
}
