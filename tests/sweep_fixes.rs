//! `rbcflow sweep`: reruns, ensembles, refusals and `--collect`, end to end.

mod common;

use common::{rbcflow, stderr, write_case};

use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    common::fresh_tmp("sweepfix", name)
}

fn shipped(name: &str) -> String {
    std::fs::read_to_string(common::case_path(name)).unwrap()
}

/// Every file under `dir`, relative to it, sorted.
fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

/// A point that runs again (its case changed) keeps nothing of its earlier run: no old
/// profiles, snapshots, checkpoint or cell table beside the new summary. Files the run does
/// not write stay.
#[test]
fn a_rerun_point_keeps_no_file_of_its_earlier_run() {
    let dir = tmp("rerun");
    let inputs = dir.join("in");
    let out = dir.join("out");
    let text = shipped("poiseuille.ron");
    let case = write_case(&inputs, "p.ron", &text);
    let args = [
        "sweep",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--dx",
        "1e-6",
        "--until",
        "2e-5",
    ];
    let o = rbcflow(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    // What a longer earlier run would have left, and two files of the user's.
    let point = out.join("p");
    let old = [
        "checkpoint.bin",
        "cells.csv",
        "profiles.csv.tmp",
        "vtk/fluid_000009.vti",
        "vtk/series.pvd",
        "snapshots/t_000.3000ms.png",
    ];
    let mine = ["notes.txt", "vtk/mine.txt"];
    for f in old.iter().chain(&mine) {
        let p = point.join(f);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, "earlier").unwrap();
    }
    std::fs::write(&case, text.replace("tau: 1.0", "tau: 0.9")).unwrap();
    let o = rbcflow(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("rerunning 1 point(s) finished, but from another case"),
        "{}",
        stderr(&o)
    );
    let left = files_under(&point);
    for f in old {
        // Gone, or written anew by this run (vtk/series.pvd is).
        let text = std::fs::read_to_string(point.join(f)).unwrap_or_default();
        assert_ne!(text, "earlier", "{f} is the earlier run's: {left:?}");
    }
    for f in mine {
        assert!(left.contains(&f.to_string()), "{f} was removed: {left:?}");
    }
    assert!(left.contains(&"summary.json".to_string()), "{left:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `clear_run_outputs` knows every file a run writes: after a run that writes every kind
/// (profiles, VTK, pictures, a checkpoint, the cell table), only the user's file is left.
#[test]
fn clear_run_outputs_leaves_nothing_of_a_run_that_wrote_every_kind_of_file() {
    let dir = tmp("every_output");
    let text = shipped("single_cell_channel.ron")
        .replace("stop: Time(end_s: 2.0e-3)", "stop: Time(end_s: 2.0e-5)")
        .replace(
            "output: (vtk_every_s: 2.5e-4)",
            "output: (vtk_every_s: 1.0e-5, profile_times_s: [1.0e-5], \
             snapshot_times_s: [1.0e-5])",
        );
    assert!(
        text.contains("snapshot_times_s"),
        "the shipped case changed"
    );
    let case = write_case(&dir.join("in"), "c.ron", &text);
    let out = dir.join("out");
    let o = common::run_case(
        &case,
        &out,
        &["--dx", "0.5e-6", "--checkpoint-every", "1e-5"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let wrote = files_under(&out);
    for f in [
        "summary.json",
        "profiles.csv",
        "cells.csv",
        "checkpoint.bin",
        "vtk/series.pvd",
        "vtk/fluid_000000.vti",
        "vtk/cells_000000.vtp",
    ] {
        assert!(wrote.contains(&f.to_string()), "{f} not written: {wrote:?}");
    }
    assert!(
        wrote.iter().any(|f| f.starts_with("snapshots/")),
        "{wrote:?}"
    );
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    rbcflow::output::clear_run_outputs(&out).unwrap();
    assert_eq!(files_under(&out), ["notes.txt"], "wrote {wrote:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `kernel` and `k_b` set only the cells: over a base case without cells they are refused
/// with exit 2, naming the axis, and nothing is written.
#[test]
fn cells_only_axes_over_a_case_without_cells_exit_2() {
    let dir = tmp("cell_axes");
    std::fs::create_dir_all(&dir).unwrap();
    let base = common::case_path("poiseuille.ron");
    for (vary, axis) in [
        (
            "kernel: [Cosine, Peskin4], k_b: [3e-13, 3e-11]",
            "vary.kernel",
        ),
        ("k_b: [3e-13, 3e-11]", "vary.k_b"),
    ] {
        let spec = write_case(
            &dir,
            "grid.ron",
            &format!("Sweep(base: {:?}, vary: ({vary}))", base.to_str().unwrap()),
        );
        let emit = dir.join("emitted");
        let o = rbcflow(&[
            "sweep",
            spec.to_str().unwrap(),
            "--emit",
            emit.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains(axis) && stderr(&o).contains("has none"),
            "{}",
            stderr(&o)
        );
        assert!(!emit.exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--collect` exits as a sweep run from the same table would: 0 all completed, 3 some
/// diverged, 1 any missing or stale; a directory that is not there is an error (exit 2)
/// and is not created.
#[test]
fn collect_exits_as_the_sweep_would() {
    let dir = tmp("collect_exit");
    let case = write_case(&dir.join("in"), "p.ron", &shipped("poiseuille.ron"));
    let out = dir.join("out");
    let collect = || {
        rbcflow(&[
            "sweep",
            case.to_str().unwrap(),
            "--collect",
            out.to_str().unwrap(),
        ])
    };
    let o = collect();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    assert!(!out.exists(), "--collect created {}", out.display());
    std::fs::write(&out, "a file").unwrap();
    let o = collect();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    std::fs::remove_file(&out).unwrap();

    std::fs::create_dir_all(out.join("p")).unwrap();
    let o = collect();
    assert_eq!(o.status.code(), Some(1), "missing: {}", stderr(&o));
    let summary = out.join("p/summary.json");
    for (text, code) in [
        (r#"{"status": "completed", "reason": "end_time"}"#, 0),
        (
            r#"{"status": "diverged", "divergence": {"scheduled": true}}"#,
            3,
        ),
        (r#"{"status": "interrupted"}"#, 1),
        (
            r#"{"status": "completed", "case_digest": "0123456789abcdef"}"#,
            1,
        ),
    ] {
        std::fs::write(&summary, text).unwrap();
        let o = collect();
        assert_eq!(o.status.code(), Some(code), "{text}: {}", stderr(&o));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An ensemble.csv that cannot be written fails `--collect` (and a sweep run), naming the
/// file, with exit 1, and leaves no `ensemble.csv.tmp`.
#[test]
fn an_unwritable_ensemble_csv_fails_the_sweep_and_leaves_no_tmp() {
    let dir = tmp("ensemble_unwritable");
    let case = common::case_path("single_cell_channel.ron");
    let out = dir.join("out");
    let args = |mode: &'static str| {
        vec![
            "sweep".to_string(),
            case.to_str().unwrap().into(),
            "--ensemble".into(),
            "2".into(),
            "--dx".into(),
            "0.5e-6".into(),
            "--until".into(),
            "1e-5".into(),
            mode.into(),
            out.to_str().unwrap().into(),
        ]
    };
    let run = |mode| {
        let a = args(mode);
        rbcflow(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = run("--out");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(run("--collect").status.success());
    let ens = out.join("ensemble.csv");
    std::fs::remove_file(&ens).unwrap();
    std::fs::create_dir(&ens).unwrap();
    for mode in ["--collect", "--out"] {
        let o = run(mode);
        assert_eq!(o.status.code(), Some(1), "{mode}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("error: writing {}", ens.display())),
            "{mode}: {}",
            stderr(&o)
        );
        assert!(!out.join("ensemble.csv.tmp").exists(), "{mode}: .tmp left");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A spec that opens with a RON attribute or a block comment is a spec, not a case.
#[test]
fn a_spec_opening_with_an_attribute_or_block_comment_is_a_spec() {
    let dir = tmp("spec_head");
    let base = common::case_path("poiseuille.ron");
    for (k, head) in ["#![enable(implicit_some)]\n", "/* two\n   resolutions */\n"]
        .iter()
        .enumerate()
    {
        let spec = write_case(
            &dir,
            &format!("grid{k}.ron"),
            &format!(
                "{head}Sweep(base: {:?}, vary: (dx_m: [1e-6, 0.5e-6]))\n",
                base.to_str().unwrap()
            ),
        );
        let emit = dir.join(format!("emitted{k}"));
        let o = rbcflow(&[
            "sweep",
            spec.to_str().unwrap(),
            "--emit",
            emit.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{head:?}: {}", stderr(&o));
        let list = std::fs::read_to_string(emit.join("cases.txt")).unwrap();
        assert_eq!(list.lines().count(), 2, "{list}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
