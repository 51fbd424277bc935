//! `rbcflow bench`: time fixed scenes.

use super::{thread_pool, usage_error};
use clap::Args;
use std::process::ExitCode;

#[derive(Args)]
pub(crate) struct BenchArgs {
    /// Print a JSON array of records instead of a table.
    #[arg(long)]
    json: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Run only the scenes with this name.
    #[arg(long, value_name = "NAME")]
    only: Option<String>,
    /// Repetitions per scene (the median is reported).
    #[arg(long, default_value_t = 5)]
    reps: usize,
}

pub(crate) fn cmd_bench(a: BenchArgs) -> ExitCode {
    let pool = match thread_pool(a.threads) {
        Ok(p) => p,
        Err(e) => return usage_error(&e),
    };
    let (scenes, others): (Vec<_>, Vec<_>) = rbcflow::study::bench::scenes()
        .into_iter()
        .partition(|s| a.only.as_deref().is_none_or(|n| n == s.name));
    if scenes.is_empty() {
        let mut names: Vec<&str> = Vec::new();
        for s in &others {
            if !names.contains(&s.name) {
                names.push(s.name);
            }
        }
        let names = names.join(", ");
        return usage_error(&format!("--only names no benchmark scene ({names})"));
    }
    if a.reps == 0 {
        return usage_error("--reps must be at least 1");
    }
    let mut records = Vec::new();
    if !a.json {
        println!(
            "lattice and IB kernels: {} (cap with RBCFLOW_SIMD=generic|avx2|avx512)",
            rbcflow::lattice::simd::Simd::active().name()
        );
        println!(
            "{:<18} {:>10} {:>5} {:>7} {:>6} {:>10} {:>8} {:>11} {:>11} {:>5}",
            "scene",
            "size",
            "prec",
            "threads",
            "steps",
            "median_s",
            "MLUPS",
            "fluid_MLUPS",
            "ib_fraction",
            "fused"
        );
    }
    for s in &scenes {
        let r = pool.install(|| rbcflow::study::bench::run_scene(s, a.reps));
        if !a.json {
            println!(
                "{:<18} {:>10} {:>5} {:>7} {:>6} {:>10.4} {:>8.1} {:>11.1} {:>11.3} {:>5}",
                r.name,
                format!("{}x{}", r.nx, r.ny),
                r.precision,
                r.threads,
                r.steps,
                r.seconds,
                r.mlups,
                r.fluid_mlups,
                r.ib_fraction,
                r.fused_steps
            );
            if let Some(p) = &r.ib_phases_ns_per_node {
                println!(
                    "{:<18} ns per membrane node and step: membrane {:.1}, contact {:.1}, \
                     stencils {:.1}, spread {:.1}, add patches {:.1}, interpolate and move {:.1}",
                    "",
                    p.membrane,
                    p.contact,
                    p.stencils,
                    p.spread,
                    p.add_patches,
                    p.interpolate_move
                );
            }
        }
        records.push(r);
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&records).expect("serialisable")
        );
    }
    ExitCode::SUCCESS
}
