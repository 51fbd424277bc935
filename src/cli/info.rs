//! `rbcflow info`: the derived lattice parameters and the cost of a case, without running it.

use super::{OverrideArgs, input_error};
use clap::Args;
use rbcflow::case::{Estimate, Scene, StopSpec};
use rbcflow::lattice::CollisionKind;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub(crate) struct InfoArgs {
    /// Case file (RON).
    case: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    over: OverrideArgs,
}

/// The parameter listing shown before a run and by `info`.
pub(crate) fn describe(scene: &Scene, est: &Estimate) -> String {
    let g = scene.grid();
    let u = scene.units;
    let lat = &scene.case.lattice;
    let stop = match scene.case.stop {
        StopSpec::Time { end_s } => format!("at t = {end_s:e} s"),
        StopSpec::AllCellsPassed { max_time_s } => format!(
            "when every cell has passed x = {:e} m, at most t = {max_time_s:e} s",
            scene.case.observe.flux.branch_x_m
        ),
        StopSpec::AllCellsTransited { max_time_s } => {
            format!("when every cell has travelled one box length, at most t = {max_time_s:e} s")
        }
        StopSpec::MeasuredPassages { count, max_time_s } => format!(
            "when {count} passages through x = {:e} m have been measured after every cell's \
             first lap, at most t = {max_time_s:e} s",
            scene.case.observe.flux.branch_x_m
        ),
        StopSpec::SteadyState {
            tolerance_per_s,
            max_time_s,
        } => format!(
            "at steady state (change < {tolerance_per_s:e} /s), at most t = {max_time_s:e} s; expected near t = {:.3e} s",
            est.end_s
        ),
    };
    let mut s = String::new();
    s += &format!("case        {}\n", scene.case.name);
    s += &format!(
        "lattice     {} x {} nodes ({} fluid, {:.1} %), dx = {:e} m\n",
        g.nx,
        g.ny,
        est.fluid_nodes,
        100.0 * est.fluid_nodes as f64 / est.box_nodes as f64,
        u.dx_m
    );
    s += &format!(
        "collision   {}{}, tau = {}, nu_lat = {:.5}, precision {}\n",
        lat.collision.name(),
        if lat.collision == CollisionKind::Trt {
            format!(" (Lambda = {})", lat.trt_magic)
        } else {
            String::new()
        },
        lat.tau,
        scene.nu_lat,
        lat.precision.name()
    );
    s += &format!("time step   dt = {:.4e} s\n", u.dt_s);
    s += &format!(
        "drive       G = {:e} Pa/m = {:.4e} (lattice force density)\n",
        scene.case.drive.pressure_gradient_pa_m, scene.force_lat
    );
    let walls = &scene.case.walls;
    if !walls.is_still() {
        s += &format!(
            "walls       the box's top edge moves at {:e} m/s, its bottom edge at {:e} m/s (along \
             x; moving-wall bounce-back)\n",
            walls.top_velocity_m_s.0, walls.bottom_velocity_m_s.0
        );
    }
    s += &format!(
        "estimate    u_max <= {:.4} m/s = {:.3e} lattice, Mach <= {:.4}, Re <= {:.3} (plane Poiseuille \
         in the widest cross-section, plus the faster moving wall: an upper bound)\n",
        est.u_max_m_s, est.u_max_lat, est.mach, est.reynolds
    );
    s += &format!("stop        {stop}\n");
    s += &format!(
        "cost        {} steps, {:.3e} fluid-node updates, {:.1} MiB, about {:.0} s on one thread \
         of the benchmark machine (fluid and IB rates measured by rbcflow bench)\n",
        est.steps,
        est.fluid_updates,
        est.memory_bytes as f64 / (1 << 20) as f64,
        est.wall_s_one_thread,
    );
    if let Some(c) = &scene.cells {
        s += &format!(
            "cells       {} cells, {} membrane nodes, kernel {}, hematocrit {:.2} % (cell area / fluid area)\n",
            c.cells.len(),
            c.node_count(),
            c.kernel.name(),
            100.0 * c.cell_area_m2() / scene.geometry.fluid_area_m2()
        );
        if let Some(p) = &scene.suspension {
            s += &format!(
                "suspension  {} cells packed at random (seed {}), hematocrit {:.4} reached for a \
                 target of {} (cell area {:.3} um^2 over fluid area {:.1} um^2)\n",
                p.cells,
                p.spec.seed,
                p.hematocrit,
                p.spec.hematocrit,
                p.cell_area_m2 * 1e12,
                p.fluid_area_m2 * 1e12
            );
        }
        // A packed suspension's files are its cells, alike: one line says it for all.
        let shown = if scene.suspension.is_some() {
            1
        } else {
            usize::MAX
        };
        for (f, st) in (c_files(scene).iter().zip(scene.stiffness())).take(shown) {
            let ca = st.capillary_numbers;
            s += &format!(
                "membrane    file {}: k_l = k_b = {:.3e} J/m ({}), capillary number {} \
                 (stretching) and {} (bending) at {:.0} /s, the parent channel's mean shear rate\n",
                st.file,
                st.k_b_j_m,
                if f.k_b.source().ends_with("J/m") {
                    "given per unit depth".to_string()
                } else {
                    f.k_b.source()
                },
                three_figures(ca.stretching),
                three_figures(ca.bending),
                ca.shear_rate_per_s
            );
        }
        for w in &c.widened_gaps {
            s += &format!(
                "gap         file {}: widened from {:.2} to {:.2} um, the smallest at which \
                 neighbours ({:.2} um across the file) clear the contact range; the cells stay on their line\n",
                w.file,
                w.asked_m * 1e6,
                w.used_m * 1e6,
                w.cell_extent_m * 1e6
            );
        }
        if !c.placement_moves_m.is_empty() {
            s += &format!(
                "placement   {} of {} cells moved from their spot on their file's line to clear a \
                 wall or another cell, by up to {:.2} um (docs/model.md, \"Placement\")\n",
                c.placement_moves_m.len(),
                c.cells.len(),
                largest_move_m(c) * 1e6
            );
        }
    }
    s += &rbcflow::study::accuracy::describe(scene);
    for w in &scene.warnings {
        s += &format!("warning     {w}\n");
    }
    s
}

/// `x` to three significant figures, without an exponent for everyday sizes.
pub(crate) fn three_figures(x: f64) -> String {
    if !(x.is_finite() && (1e-3..1e6).contains(&x)) {
        return format!("{x:.3e}");
    }
    let decimals = (2 - x.log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

/// The case's files of cells (none for a cell-free case).
pub(crate) fn c_files(scene: &Scene) -> &[rbcflow::cells::CellFile] {
    scene.case.cells.as_ref().map_or(&[], |c| &c.files[..])
}

/// The longest of the placement's moves (m), 0 when none was moved.
pub(crate) fn largest_move_m(c: &rbcflow::cells::CellSystem) -> f64 {
    c.placement_moves_m
        .iter()
        .map(|(_, d)| d[0].hypot(d[1]))
        .fold(0.0, f64::max)
}

pub(crate) fn cmd_info(a: InfoArgs) -> ExitCode {
    let scene = match Scene::load(&a.case, &a.over.overrides()) {
        Ok(s) => s,
        Err(e) => return input_error(&e),
    };
    let est = scene.estimate();
    if a.json {
        let g = scene.grid();
        let v = serde_json::json!({
            "case": scene.case.name,
            "nx": g.nx, "ny": g.ny, "dx_m": scene.units.dx_m, "dt_s": scene.units.dt_s,
            "tau": scene.case.lattice.tau, "nu_lat": scene.nu_lat,
            "collision": scene.case.lattice.collision.name(),
            "trt_magic": scene.case.lattice.trt_magic,
            "precision": scene.case.lattice.precision.name(),
            "force_lat": scene.force_lat,
            "boundary": scene.case.lattice.boundary.name(),
            "walls": scene.case.walls,
            "stop": scene.case.stop,
            "cells": scene.cells.as_ref().map(|c| serde_json::json!({
                "count": c.cells.len(),
                "membrane_nodes": c.node_count(),
                "kernel": c.kernel.name(),
                "hematocrit": c.cell_area_m2() / scene.geometry.fluid_area_m2(),
                "moved_at_placement": c.placement_moves_m.len(),
                "largest_placement_move_m": largest_move_m(c),
                "widened_gaps": c.widened_gaps,
                "stiffness": scene.stiffness(),
                "max_stretch_limit": scene.case.monitor.max_stretch,
                "reference": scene.case.cells.as_ref().and_then(|s| s.reference.clone()),
                "suspension": scene.suspension,
            })),
            "estimate": est,
            "expected_error": rbcflow::study::accuracy::expected(&scene),
            "warnings": scene.warnings,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).expect("serialisable")
        );
    } else {
        print!("{}", describe(&scene, &est));
    }
    ExitCode::SUCCESS
}
