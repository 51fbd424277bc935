//! Stability at the extremes (issue 5): runs at the edge of what the solver holds must hold,
//! and runs beyond it must stop cleanly: exit code 3, a "diverged" summary, a message naming
//! the step, the time, the place and the reason, and no NaN or infinity in any file written.
//! `validation/stability.md` maps the edges these points were taken from.

mod common;

use common::{fresh_tmp, stderr, summary};

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    fresh_tmp("stability", name)
}

fn shipped(name: &str) -> String {
    std::fs::read_to_string(common::case_path(name)).unwrap()
}

/// `text` with `old` replaced by `new`, which must occur exactly once.
fn replace_once(text: &str, old: &str, new: &str) -> String {
    assert_eq!(text.matches(old).count(), 1, "{old:?} in the case");
    text.replace(old, new)
}

fn write_case(dir: &Path, text: &str) -> PathBuf {
    common::write_case(dir, "case.ron", text)
}

/// `rbcflow run CASE --out OUT --quiet --threads 1 EXTRA...`.
fn run(case: &Path, out: &Path, extra: &[&str]) -> Output {
    let args: Vec<&str> = ["--threads", "1"].iter().chain(extra).copied().collect();
    common::run_case(case, out, &args)
}

fn is_nonfinite_word(t: &str) -> bool {
    let t = t.trim_matches('"').trim_start_matches(['+', '-']);
    ["nan", "inf", "infinity"]
        .iter()
        .any(|w| t.eq_ignore_ascii_case(w))
}

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// The point and cell data arrays of a VTK piece, as f64.
fn data_arrays(a: &vtkio::model::Attributes) -> Vec<Vec<f64>> {
    a.point
        .iter()
        .chain(&a.cell)
        .filter_map(|at| match at {
            vtkio::model::Attribute::DataArray(d) => Some(d.data.clone().cast_into().unwrap()),
            _ => None,
        })
        .collect()
}

/// The NaN and infinite values written anywhere under `dir` (empty when there are none), and
/// how many VTK files were read. CSV and PVD: any field, or entry of a `;` list, reading
/// nan/inf; JSON: it must parse (serde_json refuses NaN); VTK: the tags' attribute values,
/// and every data array and point coordinate decoded.
fn nonfinite_under(dir: &Path) -> (Vec<String>, usize) {
    let mut bad = vec![];
    let mut vtk_files = 0;
    for p in files_under(dir) {
        let name = p.display().to_string();
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        match ext {
            "csv" | "pvd" => {
                let text = std::fs::read_to_string(&p).unwrap();
                let n = text
                    .split([',', ';', '\n', ' ', '='])
                    .filter(|t| is_nonfinite_word(t))
                    .count();
                if n > 0 {
                    bad.push(format!("{name}: {n} nan/inf fields"));
                }
            }
            "json" => {
                let text = std::fs::read_to_string(&p).unwrap();
                if serde_json::from_str::<serde_json::Value>(&text).is_err() {
                    bad.push(format!("{name}: not valid JSON (NaN?)"));
                }
            }
            "vti" | "vtp" => {
                vtk_files += 1;
                let text = std::fs::read_to_string(&p).unwrap();
                for tag in text.split('<').filter_map(|s| s.split('>').next()) {
                    if tag.split('"').any(is_nonfinite_word) {
                        bad.push(format!("{name}: nan/inf in <{tag}>"));
                    }
                }
                let vtk = vtkio::Vtk::import(&p).expect("VTK file reads back");
                let mut arrays: Vec<Vec<f64>> = vec![];
                match &vtk.data {
                    vtkio::model::DataSet::ImageData { pieces, .. } => {
                        for pc in pieces {
                            if let vtkio::model::Piece::Inline(pc) = pc {
                                arrays.extend(data_arrays(&pc.data));
                            }
                        }
                    }
                    vtkio::model::DataSet::PolyData { pieces, .. } => {
                        for pc in pieces {
                            if let vtkio::model::Piece::Inline(pc) = pc {
                                arrays.extend(data_arrays(&pc.data));
                                arrays.push(pc.points.clone().cast_into().unwrap());
                            }
                        }
                    }
                    _ => bad.push(format!("{name}: unexpected data set")),
                }
                for a in &arrays {
                    let n = a.iter().filter(|v| !v.is_finite()).count();
                    if n > 0 {
                        bad.push(format!("{name}: {n} non-finite values"));
                    }
                }
            }
            _ => {}
        }
    }
    (bad, vtk_files)
}

/// A run that stopped cleanly: exit 3, "diverged" with the step in summary.json and stderr,
/// stderr naming the time and the reason of summary.json, nothing non-finite written.
/// Returns the summary.
fn assert_stopped_cleanly(o: &Output, out: &Path) -> serde_json::Value {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    let s = summary(out);
    assert_eq!(s["status"], "diverged", "{s}");
    let step = s["divergence"]["step"].as_u64().expect("divergence.step");
    assert!(step > 0);
    assert_eq!(s["steps"].as_u64(), Some(step));
    let reason = s["reason"].as_str().unwrap();
    assert!(
        e.contains(&format!("diverged at step {step} (t = ")) && e.contains(reason),
        "stderr must name the step, time and reason: {e}"
    );
    let (bad, _) = nonfinite_under(out);
    assert!(bad.is_empty(), "{bad:?}");
    // The state it stopped in is no flow to measure: null, never zeros that read as one.
    for k in ["u_max_lat", "mach", "reynolds"] {
        assert!(s["lattice"][k].is_null(), "lattice.{k}: {s}");
    }
    assert!(s["flux_m2_s"].is_null(), "{s}");
    for k in [
        "flow_ratio",
        "separation_efficiency",
        "separation_efficiency_passed",
    ] {
        assert!(s.get(k).is_none(), "{k}: {s}");
    }
    s
}

/// A run that held: exit 0, "completed", nothing non-finite written. Returns the summary.
fn assert_held(o: &Output, out: &Path) -> serde_json::Value {
    assert_eq!(o.status.code(), Some(0), "{}", stderr(o));
    let s = summary(out);
    assert_eq!(s["status"], "completed", "{s}");
    let (bad, vtk) = nonfinite_under(out);
    assert!(bad.is_empty(), "{bad:?}");
    assert!(vtk > 0, "a finished run writes its final VTK snapshot");
    s
}

fn parent_over_upper(s: &serde_json::Value) -> (f64, f64) {
    let q = &s["flux_m2_s"];
    let (p, u) = (q["parent"].as_f64().unwrap(), q["upper"].as_f64().unwrap());
    (p, p / u)
}

/// tau = 0.505, the low edge of the sweep, with TRT: 144 000 steps to the same physical time
/// as 1440 steps at tau = 1, and it must hold and give the same flow (diffusive scaling keeps
/// the physics; Lambda = 3/16 keeps the walls in place). BGK's tau-dependent wall slip moves
/// its flow ratio by 2.5 % between these two tau (validation/stability.md). Half-way walls:
/// with TRT and Lambda = 3/16 their position does not depend on tau, while Bouzidi's linear
/// interpolation does (measured here: the flow ratio moves by 1 % between these two tau at
/// dx = 1 um), so the case's default Bouzidi walls are overridden.
#[test]
fn trt_at_tau_0505_holds_and_matches_tau_1() {
    let case = common::case_path("empty_asymmetric.ron");
    let mut got = vec![];
    for tau in ["0.505", "1"] {
        let out = tmp(&format!("tau{tau}"));
        let o = run(
            &case,
            &out,
            &[
                "--dx",
                "1e-6",
                "--tau",
                tau,
                "--collision",
                "trt",
                "--boundary",
                "halfway",
                "--until",
                "2e-4",
            ],
        );
        let s = assert_held(&o, &out);
        let ma = s["lattice"]["mach"].as_f64().unwrap();
        assert!(ma > 0.0 && ma < 0.05, "Mach {ma}");
        got.push(parent_over_upper(&s));
    }
    let ((q_low, r_low), (q_one, r_one)) = (got[0], got[1]);
    eprintln!("tau 0.505: parent {q_low:e}, ratio {r_low}; tau 1: parent {q_one:e}, ratio {r_one}");
    assert!(q_low > 0.0);
    assert!(
        (q_low / q_one - 1.0).abs() < 5e-3,
        "parent flux {q_low} vs {q_one}"
    );
    assert!(
        (r_low / r_one - 1.0).abs() < 5e-3,
        "flow ratio {r_low} vs {r_one}"
    );
}

/// The Mach check on both sides of one run: BGK at dx = 1 um, tau = 6.8626 (estimated Mach
/// 0.3) peaks at a measured Mach between 0.2 and 0.3. With the default limit of 0.3 it holds;
/// with the limit at 0.2 the same run must stop cleanly on the Mach check.
#[test]
fn a_mach_just_under_the_limit_holds_and_just_over_it_stops() {
    let args = [
        "--dx",
        "1e-6",
        "--tau",
        "6.8626",
        "--collision",
        "bgk",
        "--until",
        "1e-3",
    ];
    let dir = tmp("mach_edge");
    let out = dir.join("held");
    let o = run(&common::case_path("empty_asymmetric.ron"), &out, &args);
    let s = assert_held(&o, &out);
    let ma = s["lattice"]["mach"].as_f64().unwrap();
    assert!(ma > 0.2 && ma < 0.3, "measured Mach {ma}: not at the edge");

    let strict = write_case(
        &dir,
        &replace_once(
            &shipped("empty_asymmetric.ron"),
            "max_mach: 0.3,",
            "max_mach: 0.2,",
        ),
    );
    let out = dir.join("stopped");
    let o = run(&strict, &out, &args);
    let s = assert_stopped_cleanly(&o, &out);
    let reason = s["reason"].as_str().unwrap();
    assert!(
        reason.contains("Mach") && reason.contains("0.2"),
        "{reason}"
    );
    assert!(s["divergence"]["x_m"].is_number() && s["divergence"]["y_m"].is_number());
    assert!(stderr(&o).contains("at (x, y) = ("), "{}", stderr(&o));
}

/// Beyond the edge with the Mach check relaxed to 100: TRT at dx = 1 um, tau = 21.7 (an
/// estimated Mach number of 1) goes unstable within a hundred steps. The density check must
/// stop it cleanly, naming the node, after VTK snapshots and profiles have been written, and
/// none of them may hold a NaN.
#[test]
fn a_blow_up_with_the_mach_check_relaxed_stops_cleanly() {
    let dir = tmp("blowup");
    let text = replace_once(
        &shipped("empty_asymmetric.ron"),
        "max_mach: 0.3,",
        "max_mach: 100.0,",
    );
    let text = replace_once(
        &text,
        "    observe: (",
        "    output: (vtk_every_s: 5.0e-5, profile_times_s: [5.0e-5, 1.0e-4]),\n    observe: (",
    );
    let case = write_case(&dir, &text);
    let out = dir.join("out");
    let o = run(
        &case,
        &out,
        &["--dx", "1e-6", "--tau", "21.7088", "--until", "1e-3"],
    );
    let s = assert_stopped_cleanly(&o, &out);
    let reason = s["reason"].as_str().unwrap();
    assert!(
        reason.starts_with("non-positive density") || reason.starts_with("NaN"),
        "{reason}"
    );
    // The density in scientific notation, not a hundred digits.
    assert!(reason.len() < 80, "{reason}");
    assert!(s["divergence"]["x_m"].is_number() && s["divergence"]["y_m"].is_number());
    assert!(stderr(&o).contains("at (x, y) = ("), "{}", stderr(&o));
    // Snapshots were written before the blow-up, and were checked above.
    let (_, vtk) = nonfinite_under(&out);
    assert!(
        vtk >= 2,
        "only {vtk} VTK files were written before the blow-up"
    );
    assert!(
        std::fs::read_to_string(out.join("profiles.csv"))
            .unwrap()
            .lines()
            .count()
            > 1
    );
}

/// Run with a deadline; the process is killed and the test fails if it is not done in time.
fn run_with_deadline(case: &Path, out: &Path, extra: &[&str], limit: Duration) -> Output {
    let mut args = vec![
        "run".to_string(),
        case.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
        "--threads".into(),
        "1".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_rbcflow"))
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("the run took more than {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// A membrane far too stiff for the explicit membrane step (k_b = 1e-8 J/m at dx = 0.5 um,
/// dt = 3.5e-8 s) explodes within the first monitor interval. It must stop cleanly at the
/// first check, quickly (the exploding nodes once made the force patch span millions of
/// columns: 7 minutes and 10 GB for 288 steps) and with one recorded passage rather than one
/// per box length the runaway centroid jumped.
#[test]
fn a_membrane_too_stiff_for_the_step_stops_cleanly_and_quickly() {
    let dir = tmp("stiff");
    let case = single_cell_case(&dir, "1.0e-8");
    let out = dir.join("out");
    let o = run_with_deadline(
        &case,
        &out,
        &["--dx", "0.5e-6", "--tau", "1", "--until", "1e-4"],
        Duration::from_secs(60),
    );
    let s = assert_stopped_cleanly(&o, &out);
    let reason = s["reason"].as_str().unwrap();
    // The membrane is named first (it dragged the fluid with it), and the numbers are short.
    assert!(reason.starts_with("cell 0"), "{reason}");
    assert!(reason.len() < 200, "{reason}");
    let csv = std::fs::read_to_string(out.join("cells.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "passages_s").unwrap();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let passages = row[col].split(';').filter(|t| !t.is_empty()).count();
    assert!(passages <= 1, "{passages} passages recorded in one jump");
}

/// A flat cell started two lattice spacings (the cosine kernel's reach) above the wall, with
/// contact on, at the shipped stiffness (k_b = 3e-11 J/m): it must hold, stay out of the wall
/// and keep its area.
#[test]
fn a_cell_two_spacings_from_the_wall_holds() {
    let dir = tmp("wall");
    // Lowest node of the flat s* = 0.481 shape: 0.990 um below its centre.
    let y = 10.0e-6 + 2.0 * 0.5e-6 + 0.9904e-6;
    let text = replace_once(
        &shipped("single_cell_channel.ron"),
        "y_m: 16.0e-6",
        &format!("y_m: {y:e}"),
    );
    let text = replace_once(
        &text,
        "k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2))",
        "k_b: 3.0e-11, orientation: Flat)",
    );
    let case = write_case(&dir, &text);
    let out = dir.join("out");
    let o = run(
        &case,
        &out,
        &["--dx", "0.5e-6", "--tau", "1", "--until", "1e-4"],
    );
    let s = assert_held(&o, &out);
    let drift = s["cells"]["area_drift_max_rel"].as_f64().unwrap();
    assert!(drift < 1e-2, "area drift {drift}");
    // The start really was about 2 dx from the wall, and the cell stayed out of it.
    let csv = std::fs::read_to_string(out.join("cells.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "start_y_m").unwrap();
    let y0: f64 = lines
        .next()
        .unwrap()
        .split(',')
        .nth(col)
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (y0 - y).abs() < 1e-9,
        "the cell was moved at placement: {y0}"
    );
    let vtp = files_under(&out.join("vtk"))
        .into_iter()
        .find(|p| p.extension().is_some_and(|e| e == "vtp"))
        .expect("a cells snapshot");
    let vtk = vtkio::Vtk::import(&vtp).unwrap();
    let vtkio::model::DataSet::PolyData { pieces, .. } = vtk.data else {
        panic!("not PolyData")
    };
    let vtkio::model::Piece::Inline(p) = &pieces[0] else {
        panic!("inline piece expected")
    };
    let pts: Vec<f64> = p.points.clone().cast_into().unwrap();
    let lowest = pts
        .iter()
        .skip(1)
        .step_by(3)
        .fold(f64::INFINITY, |m, &v| m.min(v));
    assert!(
        lowest > 10.0e-6 + 0.5 * 0.5e-6,
        "lowest membrane node at {lowest} m"
    );
}

/// The single-cell channel case with the membrane constant `k_b` (J/m), written into `dir`.
fn single_cell_case(dir: &Path, k_b: &str) -> PathBuf {
    write_case(
        dir,
        &replace_once(
            &shipped("single_cell_channel.ron"),
            "k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2)",
            &format!("k_b: {k_b}"),
        ),
    )
}

/// The time step is a membrane limit as well as a fluid one. In the single-cell channel at
/// dx = 0.5 um and k_b = 3e-11 J/m, the cell holds at tau = 3 (dt = 1.7e-7 s) and explodes
/// at tau = 5 (dt = 3.1e-7 s) within the first thousand steps (at step 96 when this was
/// written; validation/pareto.md's cell in the bifurcation breaks at the same tau): that run
/// must stop cleanly.
#[test]
fn a_cell_holds_at_tau_3_and_a_tau_5_step_stops_cleanly() {
    let dir = tmp("tau_cell");
    let case = single_cell_case(&dir, "3.0e-11");
    let held = dir.join("tau3");
    let o = run(
        &case,
        &held,
        &["--dx", "0.5e-6", "--tau", "3", "--until", "1e-3"],
    );
    let s = assert_held(&o, &held);
    let drift = s["cells"]["area_drift_max_rel"].as_f64().unwrap();
    assert!(drift < 1e-2, "area drift {drift}");
    let broke = dir.join("tau5");
    let o = run_with_deadline(
        &case,
        &broke,
        &["--dx", "0.5e-6", "--tau", "5", "--until", "1e-3"],
        Duration::from_secs(60),
    );
    let s = assert_stopped_cleanly(&o, &broke);
    assert!(s["steps"].as_u64().unwrap() < 1000, "{s}");
}
