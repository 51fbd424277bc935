//! `rbcflow sweep`: parallel points and their table, restarts and reruns, ensembles, specs,
//! job arrays, refusals and `--collect`, end to end.

mod common;

use common::{blow_up_text, rbcflow, shipped_text as shipped, stderr, write_case};

use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    common::fresh_tmp("sweep", name)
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
    rbcflow::io::clear_run_outputs(&out).unwrap();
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

/// `sweep` runs each case as its own process, tabulates them, and refuses bad input first.
/// `rbcflow sweep CASES... --out OUT` at dx = 1 um to 5e-5 s: a few seconds of Poiseuille.
fn short_sweep<'a>(cases: &[&'a Path], out: &'a Path) -> Vec<&'a str> {
    let mut args = vec!["sweep"];
    args.extend(cases.iter().map(|c| c.to_str().unwrap()));
    args.extend([
        "--out",
        out.to_str().unwrap(),
        "--dx",
        "1e-6",
        "--until",
        "5e-5",
    ]);
    args
}

#[test]
fn sweep_runs_cases_in_parallel_and_tabulates_them() {
    let out = tmp("sweep");
    let inputs = out.with_extension("in");
    let text = shipped("poiseuille.ron");
    let a = write_case(&inputs, "a.ron", &text);
    let b = write_case(&inputs, "b.ron", &text);
    let mut args = short_sweep(&[&a, &b], &out);
    args.extend(["--jobs", "2"]);
    let o = rbcflow(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("index.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(rows[1].starts_with("a,completed,end_time,0,"), "{csv}");
    assert!(rows[2].starts_with("b,completed,end_time,0,"), "{csv}");
    assert!(out.join("a/summary.json").is_file() && out.join("logs/b.log").is_file());
    assert!(out.join("cases/a.ron").is_file());
    // Run again: both points are complete, so nothing runs and the table is rewritten.
    let again = rbcflow(&args);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        stderr(&again).contains("2 of 2 points already finished"),
        "{}",
        stderr(&again)
    );
    // The whole file: a rerun gives the same state digest but another wall time.
    let summary_of = |point: &str| -> String {
        std::fs::read_to_string(out.join(point).join("summary.json")).unwrap()
    };
    let digest_of = |point: &str| -> String {
        let v: serde_json::Value = serde_json::from_str(&summary_of(point)).unwrap();
        v["state_digest"].as_str().unwrap().to_string()
    };
    let (a_before, b_before) = (digest_of("a"), summary_of("b"));

    assert!(text.contains("tau: 1.0"));
    // Edit one case: its completed run is of another case now, so it alone runs again, and
    // with the new value (a different final state).
    std::fs::write(&a, text.replace("tau: 1.0", "tau: 0.9")).unwrap();
    let edited = rbcflow(&args);
    assert!(edited.status.success(), "{}", stderr(&edited));
    assert!(
        stderr(&edited).contains("1 of 2 points already finished")
            && stderr(&edited).contains("rerunning 1 point(s) finished, but from another case"),
        "{}",
        stderr(&edited)
    );
    assert_ne!(digest_of("a"), a_before);
    assert_eq!(summary_of("b"), b_before, "b was not rerun");

    // A run made by a build from other source is not mixed into the table either.
    let summary = out.join("b/summary.json");
    let s = std::fs::read_to_string(&summary).unwrap();
    let ours = rbcflow::SOURCE_DIGEST;
    assert!(s.contains(ours), "summary.json records the source digest");
    std::fs::write(&summary, s.replace(ours, "0123456789abcdef")).unwrap();
    let a_summary = summary_of("a");
    let rebuilt = rbcflow(&args);
    assert!(rebuilt.status.success(), "{}", stderr(&rebuilt));
    assert!(
        stderr(&rebuilt).contains("1 of 2 points already finished")
            && stderr(&rebuilt)
                .contains("rerunning 1 point(s) finished, but by a build from other"),
        "{}",
        stderr(&rebuilt)
    );
    assert_eq!(summary_of("a"), a_summary, "a was not rerun");
    assert!(std::fs::read_to_string(&summary).unwrap().contains(ours));

    // --collect does not run anything: a run of another case is tabulated as stale, and
    // fails the sweep's exit code as it would a sweep run.
    std::fs::write(&a, text.replace("tau: 1.0", "tau: 0.8")).unwrap();
    let mut collect = args.to_vec();
    collect[3] = "--collect";
    let o = rbcflow(&collect);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("index.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(rows[0].ends_with(",state_digest,source_digest"), "{csv}");
    assert!(rows[1].starts_with("a,stale,"), "{csv}");
    assert!(rows[2].starts_with("b,completed,end_time,"), "{csv}");

    // A bad case anywhere in the list: exit 2, naming the file, and nothing started.
    let bad = write_case(&inputs, "bad.ron", &text.replace("tau:", "tau_typo:"));
    let out2 = tmp("sweep_bad");
    let o = rbcflow(&[
        "sweep",
        a.to_str().unwrap(),
        bad.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.ron"), "{}", stderr(&o));
    assert!(!out2.exists());
}

/// A point that diverged is a result, not a failure to retry: the same case and build diverge
/// the same way again. A second sweep reuses it and exits with the divergence's code, read
/// from the table; `--force` reruns it.
#[test]
fn a_restarted_sweep_keeps_its_diverged_points() {
    let out = tmp("sweep_diverged");
    let inputs = out.with_extension("in");
    let ok = write_case(&inputs, "ok.ron", &shipped("poiseuille.ron"));
    let boom = write_case(&inputs, "boom.ron", &blow_up_text());
    let args = short_sweep(&[&ok, &boom], &out);
    let first = rbcflow(&args);
    assert_eq!(first.status.code(), Some(3), "{}", stderr(&first));
    let summary = out.join("boom/summary.json");
    let before = std::fs::read_to_string(&summary).unwrap();
    assert!(before.contains("\"status\": \"diverged\""), "{before}");

    let again = rbcflow(&args);
    assert_eq!(again.status.code(), Some(3), "{}", stderr(&again));
    assert!(
        stderr(&again).contains("2 of 2 points already finished"),
        "{}",
        stderr(&again)
    );
    assert_eq!(
        std::fs::read_to_string(&summary).unwrap(),
        before,
        "not rerun"
    );
    let csv = std::fs::read_to_string(out.join("index.csv")).unwrap();
    assert!(
        csv.lines().any(|l| l.starts_with("boom,diverged,")),
        "{csv}"
    );
    assert!(csv.lines().any(|l| l.starts_with("ok,completed,")), "{csv}");

    // A divergence found only by a check for a checkpoint or an interruption is run again.
    assert!(before.contains("\"scheduled\": true"), "{before}");
    std::fs::write(
        &summary,
        before.replace("\"scheduled\": true", "\"scheduled\": false"),
    )
    .unwrap();
    let unscheduled = rbcflow(&args);
    assert_eq!(
        unscheduled.status.code(),
        Some(3),
        "{}",
        stderr(&unscheduled)
    );
    assert!(
        stderr(&unscheduled).contains("1 of 2 points already finished"),
        "{}",
        stderr(&unscheduled)
    );
    let before = std::fs::read_to_string(&summary).unwrap();
    assert!(before.contains("\"scheduled\": true"), "rerun: {before}");

    let mut forced = args.clone();
    forced.push("--force");
    let o = rbcflow(&forced);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    // The rerun diverges at the same step, in another wall time.
    let after = std::fs::read_to_string(&summary).unwrap();
    assert_ne!(after, before, "--force reran it");
    let before: serde_json::Value = serde_json::from_str(&before).unwrap();
    let after = common::summary(&out.join("boom"));
    let step = |v: &serde_json::Value| v["divergence"]["step"].as_u64().unwrap();
    assert_eq!(step(&after), step(&before));
}

/// A point that is rerun loses its earlier summary before the rerun starts, so a rerun that
/// dies cannot leave the old result in the table as if it were the new one.
#[test]
fn a_rerun_that_fails_does_not_keep_the_earlier_result() {
    let out = tmp("sweep_rerun_fails");
    let inputs = out.with_extension("in");
    let a = write_case(&inputs, "a.ron", &shipped("poiseuille.ron"));
    let args = short_sweep(&[&a], &out);
    let o = rbcflow(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("a/summary.json").is_file());
    // The rerun cannot create its vtk/ directory, so it fails before it writes anything.
    let vtk = out.join("a/vtk");
    if vtk.is_dir() {
        std::fs::remove_dir_all(&vtk).unwrap();
    }
    std::fs::write(&vtk, "a file where the run wants a directory").unwrap();
    let mut forced = args.clone();
    forced.push("--force");
    let o = rbcflow(&forced);
    assert!(!o.status.success(), "the point failed: {}", stderr(&o));
    assert!(
        !out.join("a/summary.json").exists(),
        "the earlier run's summary is gone"
    );
    let csv = std::fs::read_to_string(out.join("index.csv")).unwrap();
    let row = csv.lines().nth(1).unwrap();
    assert!(!row.contains("completed"), "{csv}");
}

/// `sweep --ensemble N` runs N seeded perturbations of a cell case and tabulates their spread.
#[test]
fn sweep_ensembles_perturb_the_cells_and_tabulate_the_spread() {
    let out = tmp("ensemble");
    let case = common::case_path("paper/sym_s0.481_h0.ron");
    let o = rbcflow(&[
        "sweep",
        case.to_str().unwrap(),
        "--ensemble",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
        "--dx",
        "0.5e-6",
        "--until",
        "1e-5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let digest = |k: u32| -> String {
        let p = out.join(format!("sym_s0.481_h0_e{k}/summary.json"));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        v["state_digest"].as_str().unwrap().to_string()
    };
    assert_ne!(digest(1), digest(2), "members must differ");
    let ens = std::fs::read_to_string(out.join("ensemble.csv")).unwrap();
    assert!(
        ens.lines()
            .nth(1)
            .unwrap()
            .starts_with("sym_s0.481_h0,2,2,"),
        "{ens}"
    );
    // A case without cells cannot be perturbed: refused before anything is written.
    let out2 = tmp("ensemble_bad");
    let o = rbcflow(&[
        "sweep",
        common::case_path("poiseuille.ron").to_str().unwrap(),
        "--ensemble",
        "2",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out2.exists());
}

/// A sweep spec expands into the cartesian product of its values; `--emit` writes a job-array
/// script whose tasks run one point each, and `--collect` gathers them.
#[test]
fn sweep_specs_expand_emit_a_job_array_and_collect() {
    let dir = tmp("spec");
    std::fs::create_dir_all(&dir).unwrap();
    let base = common::case_path("poiseuille.ron");
    let spec = dir.join("grid.ron");
    std::fs::write(
        &spec,
        format!(
            "// two resolutions, two collisions\nSweep(base: {:?}, vary: (dx_m: [1e-6, 0.5e-6], collision: [Bgk, Trt], until_s: [2e-5]))\n",
            base.to_str().unwrap()
        ),
    )
    .unwrap();
    // Emitted into a relative directory, then run from elsewhere: the script and its list
    // hold absolute paths.
    let emit = dir.join("emitted");
    let o = Command::new(env!("CARGO_BIN_EXE_rbcflow"))
        .current_dir(&dir)
        .args(["sweep", spec.to_str().unwrap(), "--emit", "emitted"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let list = std::fs::read_to_string(emit.join("cases.txt")).unwrap();
    assert_eq!(list.lines().count(), 4, "{list}");
    assert!(list.lines().all(|l| l.starts_with('/')), "{list}");
    // Run array task 3 as the scheduler would.
    let st = Command::new("bash")
        .current_dir("/")
        .arg(emit.join("sweep.slurm"))
        .env("SLURM_ARRAY_TASK_ID", "3")
        .status()
        .unwrap();
    assert!(st.success());
    let o = rbcflow(&[
        "sweep",
        spec.to_str().unwrap(),
        "--collect",
        emit.to_str().unwrap(),
    ]);
    // Three points are still missing: exit 1, as a sweep run would.
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let index = std::fs::read_to_string(emit.join("index.csv")).unwrap();
    let rows: Vec<&str> = index.lines().collect();
    assert!(
        rows[0].starts_with("case,dx_m,collision,until_s,status"),
        "{index}"
    );
    assert_eq!(rows.len(), 5, "{index}");
    assert!(
        rows[3].starts_with("grid_dx5e-7_bgk_until2e-5,5e-7,bgk,2e-5,completed"),
        "{index}"
    );
    assert_eq!(
        rows.iter().filter(|r| r.contains(",missing,")).count(),
        3,
        "{index}"
    );
    // An unknown field in the spec is refused, naming the file and the place.
    std::fs::write(&spec, "Sweep(base: \"x.ron\", vary: (dxm: [1e-6]))").unwrap();
    let o = rbcflow(&[
        "sweep",
        spec.to_str().unwrap(),
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("grid.ron") && stderr(&o).contains("line 1"),
        "{}",
        stderr(&o)
    );
}

/// `vary.paths` sweeps any numeric field of the case by its path: the points' case files hold
/// the values, their names and the index's columns follow the path, `--emit` and `--collect`
/// too; a path that is not there, or names no number, is refused with exit 2 naming it, and
/// nothing is written.
#[test]
fn a_spec_varies_any_numeric_field_by_its_path() {
    let dir = tmp("paths");
    std::fs::create_dir_all(&dir).unwrap();
    let base = common::case_path("empty_asymmetric.ron");
    let spec = dir.join("island.ron");
    let write_spec = |paths: &str| {
        std::fs::write(
            &spec,
            format!(
                "Sweep(base: {:?}, vary: (dx_m: [1e-6], until_s: [2e-6], paths: [{paths}]))\n",
                base.to_str().unwrap()
            ),
        )
        .unwrap()
    };
    write_spec(
        "(\"geometry[2].centre_m[1]\", [2.0e-5, 2.4e-5]), \
         (\"drive.pressure_gradient_pa_m\", [6.0e5])",
    );
    let emit = dir.join("emitted");
    let o = rbcflow(&[
        "sweep",
        spec.to_str().unwrap(),
        "--emit",
        emit.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let list = std::fs::read_to_string(emit.join("cases.txt")).unwrap();
    assert_eq!(list.lines().count(), 2, "{list}");
    let name = "island_dx1e-6_until2e-6_geometry2_centre_m12.4e-5_drive_pressure_gradient_pa_m6e5";
    let case = rbcflow::case::Case::load(&emit.join("cases").join(format!("{name}.ron"))).unwrap();
    match &case.geometry[2] {
        rbcflow::geometry::Region::Difference(rbcflow::geometry::Shape::Ellipse {
            centre_m,
            ..
        }) => assert_eq!(centre_m.1, 2.4e-5),
        other => panic!("{other:?}"),
    }
    assert_eq!(case.drive.pressure_gradient_pa_m, 6.0e5);
    // Run both and tabulate: the columns are the paths.
    let out = dir.join("out");
    let o = rbcflow(&[
        "sweep",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let index = std::fs::read_to_string(out.join("index.csv")).unwrap();
    let rows: Vec<&str> = index.lines().collect();
    assert!(
        rows[0].starts_with(
            "case,dx_m,until_s,geometry[2].centre_m[1],drive.pressure_gradient_pa_m,status"
        ),
        "{index}"
    );
    assert!(
        rows[2].starts_with(&format!("{name},1e-6,2e-6,2.4e-5,6e5,completed")),
        "{index}"
    );
    // Refusals name the path and write nothing.
    for (paths, says) in [
        (
            "(\"geometry[2].centre_mm[1]\", [2.0e-5])",
            "no field `centre_mm`",
        ),
        ("(\"lattice.collision\", [1.0])", "not a number"),
        ("(\"geometry[9].centre_m[1]\", [2.0e-5])", "[9]"),
        ("(\"cells.files[0].y_m\", [2.0e-5])", "not set"),
        ("(\"drive.pressure_gradient_pa_m\", [])", "no values"),
    ] {
        write_spec(paths);
        let fresh = dir.join("refused");
        let o = rbcflow(&[
            "sweep",
            spec.to_str().unwrap(),
            "--out",
            fresh.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{paths}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains("vary.paths[0]") && e.contains(says),
            "{paths}: {e}"
        );
        assert!(!fresh.exists(), "{paths}: wrote {}", fresh.display());
    }
}
