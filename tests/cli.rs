//! The command line end to end: outputs, refusals and exit codes.

mod common;

use common::{blow_up_text, rbcflow, shipped_text as shipped, stderr, write_case};

use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    common::fresh_tmp("cli", name)
}

#[test]
fn run_writes_summary_profiles_and_vtk() {
    let out = tmp("run");
    let case = common::case_path("poiseuille.ron");
    let text = shipped("poiseuille.ron").replace(
        "stop: SteadyState(",
        "output: (profile_times_s: [1.0e-4, 2.0e-4], vtk_times_s: [1.0e-4]),\n    stop: SteadyState(",
    );
    let case2 = write_case(&out.with_extension("in"), "p.ron", &text);
    let o = rbcflow(&[
        "run",
        case2.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--dx",
        "1e-6",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = case;

    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    assert_eq!(s["reason"], "steady_state");
    assert_eq!(s["case"], "poiseuille");
    for k in ["time_s", "steps", "wall_s", "mlups", "mass_drift_rel"] {
        assert!(s[k].is_number(), "{k}");
    }
    for k in [
        "nx",
        "ny",
        "dx_m",
        "dt_s",
        "tau",
        "u_max_lat",
        "mach",
        "reynolds",
    ] {
        assert!(s["lattice"][k].is_number(), "lattice.{k}");
    }
    assert_eq!(s["lattice"]["collision"], "trt");
    assert_eq!(s["lattice"]["precision"], "f64");
    assert_eq!(s["lattice"]["trt_magic"], 0.1875);
    assert!(s["lattice"]["boundary"].is_string());
    // Q = G H^3 / (12 mu) = 6.667e-7 m^2/s; the node sum of the exact parabola is higher by
    // dx^2 / (2 H^2) = 1.25e-3 at dx = 1 um.
    let q = s["flux_m2_s"]["parent"].as_f64().unwrap();
    let exact = 1.2e6 * (20e-6f64).powi(3) / (12.0 * 1.2e-3);
    assert!((q / exact - 1.0 - 1.25e-3).abs() < 1e-5, "flux {q}");

    // profiles: header, blocks at the two listed times and at the end, 20 fluid rows each
    let csv = std::fs::read_to_string(out.join("profiles.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "time_s,station,x_m,y_m,ux_m_s,uy_m_s"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3 * 20);
    let times: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(times.len(), 3);
    for r in &rows {
        assert_eq!(r[1], "parent");
        for v in [r[0], r[2], r[3], r[4], r[5]] {
            let x: f64 = v.parse().unwrap();
            assert!(x.is_finite());
        }
    }

    // VTK: one snapshot at 1e-4 s and one at the end, both in series.pvd
    let pvd = std::fs::read_to_string(out.join("vtk/series.pvd")).unwrap();
    assert!(pvd.contains("fluid_000000.vti") && pvd.contains("fluid_000001.vti"));
    let first_t: f64 = pvd
        .split("timestep=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((first_t - 1e-4).abs() < 1e-7, "first snapshot at {first_t}");
    let vtk = vtkio::Vtk::import(out.join("vtk/fluid_000001.vti")).expect("vti reads back");
    let vtkio::model::DataSet::ImageData {
        pieces,
        origin,
        spacing,
        ..
    } = vtk.data
    else {
        panic!("not ImageData")
    };
    assert!((spacing[0] - 1e-6).abs() < 1e-12);
    assert!((origin[1] - 9.5e-6).abs() < 1e-11);
    let piece = match &pieces[0] {
        vtkio::model::Piece::Inline(p) => p,
        _ => panic!("inline piece expected"),
    };
    let names: Vec<&str> = piece.data.point.iter().map(|a| a.name()).collect();
    assert_eq!(names, ["velocity", "pressure", "wall"]);
    if let vtkio::model::Attribute::DataArray(a) = &piece.data.point[0] {
        let v: Vec<f64> = a.data.clone().cast_into().unwrap();
        assert_eq!(v.len(), 3 * 22);
        assert!(v.iter().all(|x| x.is_finite()));
        let umax = v.iter().step_by(3).fold(0.0f64, |m, &x| m.max(x));
        assert!((umax - 0.05).abs() < 1e-3, "peak velocity {umax}");
    }
}

#[test]
fn a_non_empty_output_directory_needs_force() {
    let out = tmp("force");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "precious").unwrap();
    let case = common::case_path("poiseuille.ron");
    let args = [
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--dx",
        "1e-6",
        "--until",
        "1e-5",
    ];
    let o = rbcflow(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert!(!out.join("summary.json").exists());
    // An earlier run's files, which this Poiseuille run does not write: with --force they go
    // (a checkpoint left there would have `resume` continue the other run), the user's stay.
    std::fs::write(out.join("checkpoint.bin"), "an earlier run's").unwrap();
    std::fs::write(out.join("cells.csv"), "an earlier run's").unwrap();
    std::fs::create_dir_all(out.join("snapshots")).unwrap();
    std::fs::write(out.join("snapshots/t_000.5000ms.png"), "an earlier run's").unwrap();
    let mut with_force = args.to_vec();
    with_force.push("--force");
    let o = rbcflow(&with_force);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("summary.json").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).unwrap(),
        "precious"
    );
    for f in ["checkpoint.bin", "cells.csv", "snapshots"] {
        assert!(
            !out.join(f).exists(),
            "{f} of the earlier run is still there"
        );
    }
}

#[test]
fn bad_input_is_refused_before_anything_is_written() {
    let dir = tmp("bad");
    let out = dir.join("out");
    let cases = [
        (
            "tau.ron",
            shipped("poiseuille.ron").replace("tau: 1.0", "tau: 0.5"),
            "lattice.tau",
        ),
        (
            "unknown.ron",
            shipped("poiseuille.ron").replace("tau: 1.0,", "tau: 1.0, colour: 3,"),
            "line",
        ),
        (
            "dx.ron",
            shipped("poiseuille.ron").replace("dx_m: 0.25e-6", "dx_m: -1.0"),
            "lattice.dx_m",
        ),
        (
            "size.ron",
            shipped("poiseuille.ron")
                .replace("size_m: (1.0e-6, 22.0e-6)", "size_m: (1.0e-6, 22.1e-6)"),
            "domain.size_m.1",
        ),
        (
            "stretch.ron",
            shipped("poiseuille.ron").replace(
                "stop: SteadyState(",
                "monitor: (max_stretch: 0.5),\n    stop: SteadyState(",
            ),
            "monitor.max_stretch",
        ),
        (
            "station_comma.ron",
            shipped("poiseuille.ron").replace("name: \"parent\"", "name: \"par,ent\""),
            "observe.stations[0].name",
        ),
        (
            "station_blank.ron",
            shipped("poiseuille.ron").replace("name: \"parent\"", "name: \" parent\""),
            "observe.stations[0].name",
        ),
        (
            "station_twice.ron",
            shipped("poiseuille.ron").replace(
                "stations: [(name: \"parent\", x_m: 0.5e-6)]",
                "stations: [(name: \"parent\", x_m: 0.5e-6), (name: \"parent\", x_m: 0.25e-6)]",
            ),
            "observe.stations[1].name",
        ),
        (
            "missing.ron",
            shipped("poiseuille.ron").replace("density_kg_m3: 1000.0,", ""),
            "density_kg_m3",
        ),
    ];
    for (name, text, expect) in cases {
        let p = write_case(&dir, name, &text);
        let o = rbcflow(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains(expect), "{name}: {e}");
        assert!(e.contains(name), "{name}: the message names the file: {e}");
        assert!(!out.exists(), "{name}: output was created");
    }
    let o = rbcflow(&[
        "run",
        "/nonexistent/case.ron",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    // A bad value from the command line is blamed on its flag, not on a field of the file
    // (which may not even hold it: this case stops at a steady state, not at an end_s).
    let case = common::case_path("poiseuille.ron");
    for (flag, value) in [
        ("--tau", "0.45"),
        ("--until", "0"),
        ("--dx", "-1"),
        ("--kernel", "roma3"),
    ] {
        let o = rbcflow(&[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            flag,
            value,
        ]);
        assert_eq!(o.status.code(), Some(2), "{flag}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains("command line") && e.contains(&format!("{flag}: ")),
            "{flag}: {e}"
        );
        assert!(!out.exists());
        // A sweep of the same case with the same flag says the same.
        let o = rbcflow(&[
            "sweep",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            flag,
            value,
        ]);
        assert_eq!(o.status.code(), Some(2), "sweep {flag}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("{flag}: ")),
            "sweep {flag}: {}",
            stderr(&o)
        );
        assert!(!out.exists());
    }
}

#[test]
fn low_tau_warns() {
    let case = common::case_path("poiseuille.ron");
    let o = rbcflow(&["info", case.to_str().unwrap(), "--tau", "0.52"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("warning"));
}

#[test]
fn info_json_reports_the_lattice() {
    let case = common::case_path("empty_asymmetric.ron");
    let o = rbcflow(&["info", case.to_str().unwrap(), "--json", "--dx", "0.5e-6"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["nx"], 280);
    assert_eq!(v["ny"], 80);
    assert!((v["dt_s"].as_f64().unwrap() - 3.4722e-8).abs() < 1e-11);
    assert!(v["estimate"]["steps"].as_u64().unwrap() > 0);
    assert!(v["estimate"]["memory_bytes"].as_u64().unwrap() > 0);
    // The speed/accuracy study has this exact point (validation/pareto.csv).
    let e = &v["expected_error"];
    assert_eq!(e["exact"], true, "{e}");
    assert!(e["quantity"].as_str().unwrap().contains("flow ratio"));
    let err = e["error"].as_f64().unwrap();
    assert!(err > 0.0 && err < 0.1, "{err}");
}

/// `info` quotes the nearest measured point when the settings were not measured exactly, and
/// says so.
#[test]
fn info_quotes_the_nearest_measured_accuracy() {
    let case = common::case_path("empty_asymmetric.ron");
    let o = rbcflow(&[
        "info",
        case.to_str().unwrap(),
        "--tau",
        "0.9",
        "--dx",
        "0.4e-6",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("accuracy"))
        .expect("an accuracy line");
    assert!(line.contains("nearest point"), "{line}");
}

/// A drive far too strong for the lattice: the Mach check stops it with exit code 3, a
/// "diverged" summary and no NaN anywhere in what was written.
#[test]
fn a_blow_up_stops_cleanly() {
    let dir = tmp("diverge");
    let out = dir.join("out");
    let text = blow_up_text().replace(
        "stop: SteadyState(",
        "output: (vtk_every_s: 1.0e-6),\n    stop: SteadyState(",
    );
    let p = write_case(&dir, "boom.ron", &text);
    let o = rbcflow(&[
        "run",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--dx",
        "1e-6",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("diverged") && e.contains("step"), "{e}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "diverged");
    assert!(s["reason"].as_str().unwrap().contains("Mach"));
    assert!(s["divergence"]["step"].as_u64().unwrap() > 0);
    assert_eq!(
        s["divergence"]["scheduled"], true,
        "found by a monitor check"
    );
    for entry in std::fs::read_dir(out.join("vtk")).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        assert!(!text.contains("NaN"));
    }
    let csv = std::fs::read_to_string(out.join("profiles.csv")).unwrap_or_default();
    assert!(!csv.to_lowercase().contains("nan"));

    // A checkpoint every step checks every step: the divergence is found sooner, at a step
    // the case's own checks do not visit, and the summary says so.
    let out2 = dir.join("out_checkpointed");
    let o = common::run_case(&p, &out2, &["--dx", "1e-6", "--checkpoint-every", "1e-7"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let s2 = common::summary(&out2);
    assert_eq!(s2["divergence"]["scheduled"], false);
    assert!(s2["divergence"]["step"].as_u64().unwrap() < s["divergence"]["step"].as_u64().unwrap());
}

#[test]
fn shape_writes_the_relaxed_nodes() {
    let dir = tmp("shape");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("rbc.csv");
    let o = rbcflow(&[
        "shape",
        "--reduced-area",
        "0.481",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("length") && text.contains("7.6"), "{text}");
    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("x_m,y_m"));
    let pts: Vec<(f64, f64)> = lines
        .map(|l| {
            let (a, b) = l.split_once(',').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    assert_eq!(pts.len(), 76);
    let (cx, cy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    assert!(cx.abs() / 76.0 < 1e-8 && cy.abs() / 76.0 < 1e-8, "centred");
    let o = rbcflow(&[
        "shape",
        "--reduced-area",
        "1.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

/// A lattice that would not fit in memory is refused before anything is allocated or written.
#[test]
fn a_lattice_too_big_for_memory_is_refused() {
    let out = tmp("memory");
    let case = common::case_path("empty_asymmetric.ron");
    // 1.6 TB at dx = 1 nm, against the machine's real memory.
    let o = rbcflow(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--dx",
        "1e-9",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // The dx came from the command line, so the message names the flag that set it.
    assert!(stderr(&o).contains("--dx: "), "{}", stderr(&o));
    assert!(stderr(&o).contains("GiB"), "{}", stderr(&o));
    assert!(!out.exists());
    // The default lattice (14 MiB) against a 1 MiB limit.
    let o = Command::new(env!("CARGO_BIN_EXE_rbcflow"))
        .args(["info", case.to_str().unwrap()])
        .env("RBCFLOW_MEMORY_LIMIT_BYTES", "1048576")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("more than the 0.0 GiB"),
        "{}",
        stderr(&o)
    );
    // The file's own dx: the message names its field.
    assert!(stderr(&o).contains("lattice.dx_m"), "{}", stderr(&o));
}

/// `compare` sets two runs side by side; a run compared with itself differs by nothing.
#[test]
fn compare_reports_profile_and_flux_differences() {
    let (a, b) = (tmp("cmp_a"), tmp("cmp_b"));
    let case = common::case_path("poiseuille.ron");
    for (out, dx) in [(&a, "1e-6"), (&b, "0.5e-6")] {
        let o = rbcflow(&[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--dx",
            dx,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let same = rbcflow(&[
        "compare",
        a.to_str().unwrap(),
        a.to_str().unwrap(),
        "--json",
    ]);
    assert!(same.status.success(), "{}", stderr(&same));
    let v: serde_json::Value = serde_json::from_slice(&same.stdout).unwrap();
    assert_eq!(v["fluxes"]["parent_rel"], 0.0);
    assert_eq!(v["stations"][0]["max_rel"], 0.0);
    let o = rbcflow(&[
        "compare",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // TRT Poiseuille is exact at both resolutions: only round-off and the steady tolerance.
    let d = v["fluxes"]["parent_rel"].as_f64().unwrap().abs();
    assert!(d < 1e-2, "{v}");
    assert!(v["stations"][0]["points"].as_u64().unwrap() > 10, "{v}");
    let bad = rbcflow(&["compare", a.to_str().unwrap(), "/nonexistent-rbcflow"]);
    assert_eq!(bad.status.code(), Some(2));
}

/// Inputs the fuzzer found (fuzz/artifacts/case_parser/): refused with exit 2, never a panic.
#[test]
fn fuzzer_findings_are_refused_cleanly() {
    let dir = tmp("fuzz_findings");
    let base = "Case(name:\"\",fluid:(density_kg_m3:1,viscosity_pa_s:1),lattice:(dx_m:1,tau:1,\
                collision:Bgk),drive:(pressure_gradient_pa_m:0),domain:(size_m:(1,1)),\
                geometry:[Union(Strip(y_min_m:-1,y_max_m:2))],stop:Time(end_s:1),\
                observe:(stations:[],flux:(parent_x_m:0,branch_x_m:0)),cells:(contact:\
                (range_m:RANGE),files:[(count:1,gap_m:1,y_m:0,reduced_area:1,k_b:1)]))";
    for (range, field) in [
        ("1e20", "cells.contact.range_m"),
        ("1e-7", "cells.files[0].radius_m"),
    ] {
        let p = write_case(&dir, "f.ron", &base.replace("RANGE", range));
        let o = rbcflow(&["info", p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(field), "{}", stderr(&o));
    }
    // A disabled contact's huge range once sized the wall-distance band (minutes of work).
    let slow = "Case(name:\"\",fluid:(density_kg_m3:1,viscosity_pa_s:1),lattice:(dx_m:1e-6,tau:1,\
                collision:Bgk),drive:(pressure_gradient_pa_m:0),domain:(size_m:(20e-6,20e-6)),\
                geometry:[Union(Strip(y_min_m:-1,y_max_m:30e-6))],stop:Time(end_s:1e-6),\
                observe:(stations:[],flux:(parent_x_m:0,branch_x_m:0)),cells:(contact:\
                (enabled:false,range_m:1e5),files:[(count:1,gap_m:1,y_m:10e-6,reduced_area:1,k_b:1)]))";
    let p = write_case(&dir, "slow.ron", slow);
    let t0 = std::time::Instant::now();
    let o = rbcflow(&["info", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(t0.elapsed().as_secs() < 20);
}

/// Every input saved by fuzzing (fuzz/artifacts/case_parser/: panics, hangs and memory
/// blow-ups found while fuzzing the case parser) is refused with exit 2 and a message.
#[test]
fn saved_fuzz_artifacts_are_refused() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/artifacts/case_parser");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let t0 = std::time::Instant::now();
        let o = rbcflow(&["info", p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}: {}", p.display(), stderr(&o));
        assert!(stderr(&o).starts_with("error: "), "{}", stderr(&o));
        assert!(
            t0.elapsed().as_secs() < 20,
            "{} took {:?}",
            p.display(),
            t0.elapsed()
        );
        n += 1;
    }
    assert!(n >= 8);
}

/// `rbcflow bench --json` prints one record per precision of the scene asked for, with the
/// documented fields; an unknown scene is a usage error that lists the scenes.
#[test]
fn bench_prints_json_records_and_names_its_scenes() {
    let o = rbcflow(&[
        "bench",
        "--only",
        "box_560x160",
        "--reps",
        "1",
        "--json",
        "--threads",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let recs = v.as_array().unwrap();
    assert_eq!(recs.len(), 2);
    for (r, p) in recs.iter().zip(["f64", "f32"]) {
        assert_eq!(r["name"], "box_560x160");
        assert_eq!(r["precision"], p);
        assert_eq!((r["nx"].as_u64(), r["ny"].as_u64()), (Some(560), Some(160)));
        for k in [
            "steps",
            "seconds",
            "mlups",
            "fluid_mlups",
            "ib_fraction",
            "threads",
            "fused_steps",
        ] {
            assert!(r[k].is_number(), "{k}: {r}");
        }
        assert!(r["mlups"].as_f64().unwrap() > 0.0);
        assert_eq!(r["ib_fraction"].as_f64(), Some(0.0));
        // A cache-sized lattice without cells fuses two steps per sweep.
        if std::env::var_os("RBCFLOW_FUSED_STEPS").is_none() {
            assert_eq!(r["fused_steps"].as_u64(), Some(2), "{r}");
        }
    }
    let o = rbcflow(&["bench", "--only", "nope"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    for name in ["channel_2048", "bifurcation_asym_bouzidi", "hct32_asym"] {
        assert!(e.contains(name), "{e}");
    }
}

/// A reader that closes the pipe early (`rbcflow bench | head -1`) ends the program quietly:
/// no panic and no backtrace on stderr.
#[cfg(target_os = "linux")]
#[test]
fn a_closed_stdout_pipe_ends_the_program_quietly() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_rbcflow"))
        .args([
            "bench",
            "--only",
            "box_560x160",
            "--reps",
            "1",
            "--threads",
            "1",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    // The reader is gone: the next lines go to a closed pipe.
    let o = child.wait_with_output().unwrap();
    assert!(first.contains("kernels"), "{first}");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!e.contains("panicked"), "{e}");
    assert!(!o.status.success());
}

/// `run --animate` writes a looping GIF with one frame per interval of simulated time, and
/// drawing the frames changes no result; a time that is not positive is refused (exit 2)
/// before anything is written.
#[test]
fn animate_writes_a_gif_and_changes_no_result() {
    let case = common::case_path("single_cell_channel.ron");
    let run = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec!["--dx", "0.5e-6", "--tau", "1", "--until", "2e-4"];
        args.extend_from_slice(extra);
        common::run_case(&case, out, &args)
    };
    let (plain, anim) = (tmp("anim_plain"), tmp("anim_gif"));
    let o = run(&plain, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!plain.join("animation.gif").exists());
    let o = run(&anim, &["--animate", "5e-5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        common::summary(&plain)["state_digest"],
        common::summary(&anim)["state_digest"]
    );
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let file = std::fs::File::open(anim.join("animation.gif")).unwrap();
    let mut dec = opts.read_info(file).unwrap();
    assert!(dec.width() <= 800, "{} px wide", dec.width());
    let mut frames = 0;
    while dec.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    // Frames at 0.05, 0.1, 0.15 and 0.2 ms.
    assert_eq!(frames, 4);
    assert!(!anim.join("animation.gif.tmp").exists());
    for bad in ["0", "-0.0001", "nan"] {
        let out = tmp("anim_bad");
        let o = run(&out, &["--animate", bad]);
        assert_eq!(o.status.code(), Some(2), "--animate {bad}: {}", stderr(&o));
        assert!(stderr(&o).contains("--animate"), "{}", stderr(&o));
        assert!(!out.exists(), "--animate {bad} wrote {}", out.display());
    }
}

/// `info --json` reports a suspension's cells and the hematocrit reached; a target random
/// packing cannot reach exits 2 with the largest reached, and `run` writes nothing.
#[test]
fn info_reports_a_packed_suspension_and_run_refuses_an_unreachable_one() {
    let dir = tmp("suspension");
    let text = |h: f64| {
        let base = common::shipped_text("empty_asymmetric.ron");
        let body = base.trim_end().strip_suffix(')').unwrap().trim_end();
        let sep = if body.ends_with(',') { "" } else { "," };
        format!(
            "{body}{sep}\n    cells: (suspension: (hematocrit: {h}, reduced_area: 0.481, \
             k_b: 3.0e-11, seed: 3)),\n)\n"
        )
    };
    let ok = write_case(&dir, "ok.ron", &text(0.15));
    let o = rbcflow(&["info", ok.to_str().unwrap(), "--dx", "0.5e-6", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let s = &v["cells"]["suspension"];
    let n = s["cells"].as_u64().unwrap();
    assert_eq!(v["cells"]["count"].as_u64(), Some(n));
    let h = s["hematocrit"].as_f64().unwrap();
    assert!((h - 0.15).abs() < 0.01, "{s}");
    let bad = write_case(&dir, "bad.ron", &text(0.6));
    let out = dir.join("out");
    let o = common::run_case(&bad, &out, &["--dx", "0.5e-6"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cells.suspension") && stderr(&o).contains("largest hematocrit"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}
