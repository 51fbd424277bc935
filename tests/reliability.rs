//! Reproducibility and interruption, end to end through the command line: the state digest
//! does not depend on the thread count or on a checkpoint/resume in the middle, a real SIGINT
//! stops a run with a checkpoint and exit code 130, and damaged checkpoints are refused.

mod common;

use common::{rbcflow, stderr, summary};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmp(name: &str) -> PathBuf {
    common::fresh_tmp("rel", name)
}

/// `rbcflow resume DIR --until T --quiet`, plus `extra`.
fn resume(dir: &Path, until: &str, extra: &[&str]) -> Output {
    let mut args = vec!["resume", dir.to_str().unwrap(), "--until", until, "--quiet"];
    args.extend_from_slice(extra);
    rbcflow(&args)
}

/// One cell in the straight channel at dx = 0.5 um and tau = 1: cells, contact and IB all
/// take part.
fn run(out: &Path, until: &str, threads: &str, extra: &[&str]) -> Output {
    run_text(out, &shipped_cell(), until, threads, extra)
}

fn shipped_cell() -> String {
    std::fs::read_to_string(common::case_path("single_cell_channel.ron")).unwrap()
}

/// The same with the case `text`, written beside `out`.
fn run_text(out: &Path, text: &str, until: &str, threads: &str, extra: &[&str]) -> Output {
    let case = common::write_case(&out.with_extension("case"), "single_cell_channel.ron", text);
    let mut args = vec![
        "--dx",
        "0.5e-6",
        "--tau",
        "1",
        "--until",
        until,
        "--threads",
        threads,
    ];
    args.extend_from_slice(extra);
    common::run_case(&case, out, &args)
}

/// The single cell with the literal reading of the paper's constant (3e-13 J/m, a 1 m depth)
/// and the stretch guard at 3 rest lengths: the channel's shear draws a spring past it at about
/// 4.1e-4 s, and the run stops there (exit 4, `over_stretched`).
fn over_stretching_cell() -> String {
    shipped_cell()
        .replace("depth_m: 1.0e-2", "depth_m: 1.0")
        .replace(
            "    observe: (",
            "    monitor: (max_stretch: 3.0),\n    observe: (",
        )
}

#[test]
fn digest_is_the_same_for_one_and_two_threads() {
    let (a, b) = (tmp("t1"), tmp("t2"));
    let oa = run(&a, "4e-5", "1", &[]);
    let ob = run(&b, "4e-5", "2", &[]);
    assert!(
        oa.status.success() && ob.status.success(),
        "{}",
        stderr(&oa)
    );
    let (sa, sb) = (summary(&a), summary(&b));
    assert_eq!(sa["state_digest"].as_str().unwrap().len(), 16);
    assert_eq!(sa["state_digest"], sb["state_digest"]);
}

#[test]
fn a_run_resumed_half_way_ends_bit_identical_to_a_straight_run() {
    let (straight, split) = (tmp("straight"), tmp("split"));
    assert!(run(&straight, "4e-5", "2", &[]).status.success());
    let o = run(&split, "2e-5", "1", &["--checkpoint-every", "1e-5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(split.join("checkpoint.bin").is_file());
    let o = resume(&split, "4e-5", &["--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (summary(&straight), summary(&split));
    assert_eq!(a["state_digest"], b["state_digest"]);
    assert_eq!(a["steps"], b["steps"]);
    // The outputs continue without repeated rows: the same files as the straight run.
    for f in ["profiles.csv", "cells.csv", "passages.csv"] {
        let x = std::fs::read_to_string(straight.join(f)).unwrap();
        let y = std::fs::read_to_string(split.join(f)).unwrap();
        assert_eq!(x, y, "{f}");
    }
}

/// A first leg that ends between two monitor samples (3.5e-5 s; the monitor samples every
/// 1e-5 s): the checkpoint is the state a straight run passes through, so the monitor's
/// observables (the steady-state residual, the cell-free layer's samples, the shapes) come out
/// as the straight run's, not with the first leg's end sample added.
#[test]
fn a_run_split_between_monitor_samples_ends_with_the_straight_runs_observables() {
    let (straight, split) = (tmp("mon_straight"), tmp("mon_split"));
    assert!(run(&straight, "4e-5", "1", &[]).status.success());
    let o = run(&split, "3.5e-5", "1", &["--checkpoint-every", "1e-5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = resume(&split, "4e-5", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (summary(&straight), summary(&split));
    for k in [
        "state_digest",
        "steps",
        "steady_residual_per_s",
        "cells",
        "partition",
        "flux_m2_s",
    ] {
        assert_eq!(a[k], b[k], "{k}");
    }
    for f in ["profiles.csv", "cells.csv", "passages.csv"] {
        let x = std::fs::read_to_string(straight.join(f)).unwrap();
        let y = std::fs::read_to_string(split.join(f)).unwrap();
        assert_eq!(x, y, "{f}");
    }
}

/// A resumed run that completes leaves a checkpoint of its own end, without being asked, so the
/// directory resumes from where it stands: a bare `resume` changes nothing, the next leg ends
/// as a straight run does, and an `--until` before the checkpoint is refused.
#[test]
fn a_resumed_run_resumes_again_from_its_own_end() {
    let (straight, split) = (tmp("again_straight"), tmp("again_split"));
    assert!(run(&straight, "4e-5", "1", &[]).status.success());
    let o = run(&split, "2e-5", "1", &["--checkpoint-every", "1e-5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = resume(&split, "3e-5", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let at_3 = summary(&split);
    let profiles_3 = std::fs::read_to_string(split.join("profiles.csv")).unwrap();
    // No --until: the stored case stops at 3e-5, where the checkpoint now is.
    let o = rbcflow(&["resume", split.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let again = summary(&split);
    for k in ["time_s", "steps", "state_digest"] {
        assert_eq!(again[k], at_3[k], "{k}");
    }
    let profiles = std::fs::read_to_string(split.join("profiles.csv")).unwrap();
    assert_eq!(profiles, profiles_3);
    let o = resume(&split, "1e-5", &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("before the checkpoint"),
        "{}",
        stderr(&o)
    );
    let o = resume(&split, "4e-5", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (summary(&straight), summary(&split));
    assert_eq!(a["state_digest"], b["state_digest"]);
    for f in ["profiles.csv", "cells.csv", "vtk/series.pvd"] {
        let x = std::fs::read_to_string(straight.join(f)).unwrap();
        let y = std::fs::read_to_string(split.join(f)).unwrap();
        assert_eq!(x, y, "{f}");
    }
}

/// A run that stopped at its steady state, checkpointed there, resumed: it is done, and the
/// resume says so without a step more (before, it stepped on to the next monitor sample).
#[test]
fn a_run_resumed_where_its_goal_was_met_stays_there() {
    let out = tmp("steady_again");
    let case = common::case_path("poiseuille.ron");
    let o = common::run_case(&case, &out, &["--dx", "1e-6", "--checkpoint-every", "1e-3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = summary(&out);
    assert_eq!(a["reason"], "steady_state");
    let profiles = std::fs::read_to_string(out.join("profiles.csv")).unwrap();
    let o = rbcflow(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b = summary(&out);
    for k in ["reason", "steps", "state_digest", "steady_residual_per_s"] {
        assert_eq!(a[k], b[k], "{k}");
    }
    assert_eq!(
        std::fs::read_to_string(out.join("profiles.csv")).unwrap(),
        profiles
    );
}

/// A picture drawn after the last checkpoint (at 3.5e-4 s, before this run stops at the
/// stretch guard at about 4.1e-4 s, which writes no checkpoint) is gone once a resume from that
/// checkpoint (3e-4 s) stops short of it.
#[test]
fn a_resume_removes_the_pictures_past_its_checkpoint() {
    let out = tmp("pictures");
    let text = over_stretching_cell().replace("output: (", "output: (snapshot_times_s: [3.5e-4], ");
    let o = run_text(&out, &text, "1e-3", "1", &["--checkpoint-every", "1.5e-4"]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert_eq!(summary(&out)["status"], "over_stretched");
    let picture = out.join("snapshots/t_000.3500ms.png");
    assert!(picture.exists(), "the first leg drew it before diverging");
    let o = resume(&out, "3.2e-4", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!picture.exists());
}

/// A resumed run that diverges leaves what a straight run that diverges leaves: the first
/// leg's end-of-run profile and snapshot, written after its checkpoint, are gone. A membrane of
/// 1.5e-9 J/m is too stiff for this step: it passes the check at 1e-5 s and has blown up by the
/// next, at 2e-5 s (validation/stability.md maps where this step holds).
#[test]
fn a_resumed_run_that_diverges_leaves_the_straight_runs_files() {
    resumed_stop_leaves_the_straight_runs_files(
        "div",
        &shipped_cell().replace(
            "k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2)",
            "k_b: 1.5e-9",
        ),
        ("1e-5", "5e-6", "1e-4"),
        3,
    );
}

/// The same for a run stopped by the stretch guard (which is not a divergence: the flow and
/// the cells at the stop are written, as at any end).
#[test]
fn a_resumed_run_stopped_by_the_stretch_guard_leaves_the_straight_runs_files() {
    resumed_stop_leaves_the_straight_runs_files(
        "stretch",
        &over_stretching_cell(),
        ("3e-4", "1e-4", "1e-3"),
        4,
    );
}

/// `text` run straight to `end`, and split at `first` (checkpoints every `every`) then resumed
/// to `end`: both stop with `code`, in the same state, with the same files.
fn resumed_stop_leaves_the_straight_runs_files(
    tag: &str,
    text: &str,
    (first, every, end): (&str, &str, &str),
    code: i32,
) {
    let (straight, split) = (
        tmp(&format!("{tag}_straight")),
        tmp(&format!("{tag}_split")),
    );
    let o = run_text(&straight, text, end, "1", &[]);
    assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
    let o = run_text(&split, text, first, "1", &["--checkpoint-every", every]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = resume(&split, end, &[]);
    assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
    let (a, b) = (summary(&straight), summary(&split));
    for k in ["state_digest", "steps", "reason"] {
        assert_eq!(a[k], b[k], "{k}");
    }
    let listing = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d.join("vtk"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v.extend(
            ["profiles.csv", "cells.csv"]
                .map(|f| format!("{f}: {:?}", std::fs::read_to_string(d.join(f)).ok())),
        );
        v
    };
    assert_eq!(listing(&straight), listing(&split));
}

/// The same with interpolated (Bouzidi) walls on curved ones, which the in-place kernel runs
/// by having each row set its interpolated links' populations (found wherever the AA pattern
/// left them) before its update, checkpointed after an odd step count (73): the resumed run
/// starts from the other layout and ends with the same bits.
#[test]
fn a_run_with_bouzidi_walls_resumed_after_an_odd_step_ends_bit_identical() {
    let (straight, split) = (tmp("bz_straight"), tmp("bz_split"));
    let case = common::case_path("empty_asymmetric.ron");
    let args =
        |until: &'static str| vec!["--dx", "1e-6", "--boundary", "bouzidi", "--until", until];
    let o = common::run_case(&case, &straight, &args("2e-5"));
    assert!(o.status.success(), "{}", stderr(&o));
    let mut first = args("1.02e-5");
    first.extend(["--checkpoint-every", "1.02e-5"]);
    let o = common::run_case(&case, &split, &first);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&split)["steps"], 73);
    let o = resume(&split, "2e-5", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (summary(&straight), summary(&split));
    assert_eq!(a["steps"], 144);
    assert_eq!(a["state_digest"], b["state_digest"]);
}

/// summary.json names the build that ran a run; a run that another build started and this one
/// finished names both, so that a sweep never takes it for this build's.
#[test]
fn a_resume_by_another_build_is_recorded_in_the_summary() {
    let dir = tmp("other_build");
    let o = run(&dir, "2e-5", "1", &["--checkpoint-every", "1e-5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ours = rbcflow::SOURCE_DIGEST;
    assert_eq!(summary(&dir)["source_digest"], ours);
    let o = resume(&dir, "3e-5", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&dir)["source_digest"], ours);
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));

    // Pretend the checkpoint came from another build.
    let path = dir.join(rbcflow::io::checkpoint::FILE_NAME);
    let mut ck = rbcflow::io::checkpoint::decode(&std::fs::read(&path).unwrap()).unwrap();
    ck.run.source_digest = "0123456789abcdef".into();
    std::fs::write(&path, rbcflow::io::checkpoint::encode(&ck)).unwrap();
    let o = resume(&dir, "4e-5", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("written by a build from other source (0123456789abcdef)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        summary(&dir)["source_digest"],
        format!("0123456789abcdef+{ours}")
    );
}

#[test]
fn sigint_checkpoints_and_exits_130_and_the_run_resumes() {
    let out = tmp("sigint");
    // The empty bifurcation: a run that never diverges, however long it is left going (the
    // cell case at the paper's stiffness tears within a second of wall time).
    let case = common::case_path("empty_asymmetric.ron");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rbcflow"))
        .args([
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--dx",
            "0.5e-6",
            "--until",
            "1.0",
            "--threads",
            "1",
        ])
        .spawn()
        .unwrap();
    // The handler is installed before the output directory is created; wait for the
    // directory, then for the run to be under way.
    let t0 = std::time::Instant::now();
    while !out.exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let k = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let s = summary(&out);
    assert_eq!(s["status"], "interrupted");
    let steps = s["steps"].as_u64().unwrap();
    assert!(steps > 0);
    assert!(out.join("checkpoint.bin").is_file());

    // Resume a little further and compare with a straight run to the same time.
    let dt = s["lattice"]["dt_s"].as_f64().unwrap();
    let until = format!("{:e}", (steps + 50) as f64 * dt);
    let o = resume(&out, &until, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let straight = tmp("sigint_straight");
    let o = rbcflow(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        straight.to_str().unwrap(),
        "--quiet",
        "--dx",
        "0.5e-6",
        "--until",
        &until,
        "--threads",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        summary(&out)["state_digest"],
        summary(&straight)["state_digest"]
    );
    assert_eq!(summary(&out)["steps"], summary(&straight)["steps"]);
}

#[test]
fn damaged_checkpoints_are_refused() {
    let out = tmp("damaged");
    assert!(
        run(&out, "1e-5", "2", &["--checkpoint-every", "1e-5"])
            .status
            .success()
    );
    let ck = out.join("checkpoint.bin");
    let bytes = std::fs::read(&ck).unwrap();
    let cases: [(&str, Vec<u8>); 3] = [
        ("truncated", bytes[..bytes.len() / 2].to_vec()),
        ("checksum", {
            let mut b = bytes.clone();
            let k = b.len() - 10;
            b[k] ^= 0x40;
            b
        }),
        ("not an rbcflow checkpoint", b"garbage".to_vec()),
    ];
    for (what, b) in cases {
        std::fs::write(&ck, &b).unwrap();
        let o = rbcflow(&["resume", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(o.status.code(), Some(2), "{what}: {}", stderr(&o));
        assert!(stderr(&o).contains(what), "{what}: {}", stderr(&o));
    }
    std::fs::remove_file(&ck).unwrap();
    let o = rbcflow(&["resume", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("checkpoint.bin"), "{}", stderr(&o));
}
