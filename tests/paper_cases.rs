//! The shipped paper cases as a user meets them: the stiffness reading, every cell on its line,
//! the reference partition, and a jam at the diverging apex that holds at the shipped step.

mod common;

use common::{rbcflow, stderr, summary};

fn info_json(case: &str, extra: &[&str]) -> serde_json::Value {
    let path = common::case_path(case);
    let mut args = vec!["info", path.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let o = rbcflow(&args);
    assert!(o.status.success(), "{case}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("info --json is JSON")
}

fn table_cases() -> Vec<String> {
    let mut v = vec![];
    for g in ["sym", "asym"] {
        for s in ["0.481", "0.7", "0.9"] {
            for h in ["0", "2.5", "5"] {
                v.push(format!("paper/{g}_s{s}_h{h}.ron"));
            }
        }
    }
    v
}

/// Every file of the Table cases (and the 8- and 16-cell hematocrit cases) places every cell
/// on its line: `info --json` reports no cell moved. The s* = 0.9 files widen their gap to the
/// smallest that clears contact, and say so; the others keep the paper's 3.75 um. Each gives
/// the paper's counts as its reference, and the paper's constant over 1 cm.
#[test]
fn every_table_case_keeps_its_cells_on_their_line() {
    let mut cases = table_cases();
    for g in ["sym", "asym"] {
        for n in [8, 16] {
            cases.push(format!("paper/{g}_hct{n}.ron"));
        }
    }
    for case in &cases {
        let v = info_json(case, &[]);
        let c = &v["cells"];
        assert_eq!(c["moved_at_placement"], 0, "{case}: {c}");
        let widened = c["widened_gaps"].as_array().unwrap();
        if case.contains("_s0.9_") {
            assert_eq!(widened.len(), 1, "{case}");
            let used = widened[0]["used_m"].as_f64().unwrap();
            let extent = widened[0]["cell_extent_m"].as_f64().unwrap();
            assert_eq!(widened[0]["asked_m"].as_f64().unwrap(), 3.75e-6);
            // The cell (4.02 um across) plus the contact range (0.5 um), to 0.01 um.
            assert!((4.01e-6..4.03e-6).contains(&extent), "{case}: {extent}");
            assert!(
                used > extent + 0.45e-6 && used < extent + 0.52e-6,
                "{case}: {used}"
            );
        } else {
            assert!(widened.is_empty(), "{case}: {widened:?}");
        }
        if !case.contains("hct") {
            let r = &c["reference"];
            assert_eq!(
                r["upper"].as_u64().unwrap() + r["lower"].as_u64().unwrap(),
                8,
                "{case}"
            );
            assert!(r["source"].as_str().unwrap().contains("Table"), "{case}");
        }
        let k = c["stiffness"][0]["k_b_j_m"].as_f64().unwrap();
        assert!((k - 3e-11).abs() < 1e-24, "{case}: {k}");
    }
}

/// The conversion happens once, from the case's `Slab(energy_j, depth_m)`: the paper's
/// 3.0e-13 over 1 cm is 3e-11 J/m, with the capillary numbers of docs/model.md's table (about
/// 0.1 stretching, 60-80 bending, at the parent channel's mean shear rate of 5000 /s); the
/// literal reading (a 1 m depth) is reachable and 100 times softer; a bare number is J/m.
#[test]
fn the_paper_constant_over_its_depth_is_the_membranes_j_per_m() {
    let v = info_json("paper/asym_s0.481_h5.ron", &[]);
    let st = &v["cells"]["stiffness"][0];
    assert_eq!(st["given_as"], "3e-13 J over a 0.01 m depth");
    assert!((st["k_b_j_m"].as_f64().unwrap() - 3e-11).abs() < 1e-24);
    let ca = &st["capillary_numbers"];
    assert!((ca["shear_rate_per_s"].as_f64().unwrap() - 5000.0).abs() < 1e-6);
    let (cs, cb) = (
        ca["stretching"].as_f64().unwrap(),
        ca["bending"].as_f64().unwrap(),
    );
    assert!(
        (0.1..0.2).contains(&cs) && (60.0..80.0).contains(&cb),
        "{ca}"
    );
    // The same file with other depths, and with J/m given directly.
    let text = std::fs::read_to_string(common::case_path("paper/asym_s0.481_h5.ron")).unwrap();
    let dir = common::fresh_tmp("paper_cases", "depth");
    for (from, to, want) in [
        ("depth_m: 1.0e-2", "depth_m: 1.0", 3e-13),
        ("depth_m: 1.0e-2", "depth_m: 3.0e-3", 1e-10),
        (
            "k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2)",
            "k_b: 2.5e-11",
            2.5e-11,
        ),
    ] {
        assert_eq!(text.matches(from).count(), 1);
        let p = common::write_case(&dir, "case.ron", &text.replace(from, to));
        let o = rbcflow(&["info", p.to_str().unwrap(), "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let k = v["cells"]["stiffness"][0]["k_b_j_m"].as_f64().unwrap();
        assert!((k - want).abs() < 1e-9 * want, "{to}: {k}");
    }
    // A depth that is not a length is refused, naming the field.
    let p = common::write_case(
        &dir,
        "bad.ron",
        &text.replace("depth_m: 1.0e-2", "depth_m: 0.0"),
    );
    let o = rbcflow(&["info", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("cells.files[0].k_b.depth_m"),
        "{}",
        stderr(&o)
    );
    // The human-readable listing shows both numbers and both capillary numbers.
    let o = rbcflow(&[
        "info",
        common::case_path("paper/asym_s0.481_h5.ron")
            .to_str()
            .unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("3.000e-11 J/m (3e-13 J over a 0.01 m depth)")
            && out.contains("(stretching)")
            && out.contains("(bending)"),
        "{out}"
    );
}

/// A reference partition must count the case's cells.
#[test]
fn a_reference_partition_that_miscounts_is_refused() {
    let text = std::fs::read_to_string(common::case_path("paper/asym_s0.481_h5.ron")).unwrap();
    let bad = text.replace("upper: 3, lower: 5", "upper: 3, lower: 6");
    assert_ne!(bad, text);
    let dir = common::fresh_tmp("paper_cases", "reference");
    let p = common::write_case(&dir, "case.ron", &bad);
    let o = rbcflow(&["info", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cells.reference"), "{}", stderr(&o));
}

/// A jam: the s* = 0.9 cells 5 um above the axis of the asymmetric bifurcation pile up at the
/// diverging apex, where one drapes over the tip, its springs stretched to several rest
/// lengths (with node-only contact, a copy of this case once let two cells pass through each
/// other there at tau = 3). On the CI lattice (dx = 0.5 um, tau = 1) the jam must hold: no
/// overlap, no node in a wall, no spring past the guard, and every cell through within the
/// cap. `run` prints the partition beside the paper's.
#[test]
fn a_jam_at_the_apex_holds() {
    let out = common::fresh_tmp("paper_cases", "jam");
    let o = common::run_case(
        &common::case_path("paper/asym_s0.9_h5.ron"),
        &out,
        &["--dx", "0.5e-6", "--tau", "1", "--threads", "1"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["status"], "completed");
    assert_eq!(s["reason"], "all_cells_passed");
    let c = &s["cells"];
    assert_eq!(c["pending"], 0);
    // Crowded: the run lasts far beyond the 2.7 ms of a file that does not jam.
    assert!(s["time_s"].as_f64().unwrap() > 5e-3, "{s}");
    assert!(c["max_stretch"].as_f64().unwrap() > 1.5, "{c}");
    let err = stderr(&o);
    assert!(
        err.contains("partition   upper") && err.contains("the paper's Table 3: upper 4, lower 4"),
        "{err}"
    );
}

/// The same jam at the shipped settings (dx = 0.25 um, tau = 3): about 90 s on one thread, so
/// it is not in the default run (`cargo test --release -- --ignored`).
#[test]
#[ignore]
fn a_jam_at_the_apex_holds_at_the_shipped_step() {
    let out = common::fresh_tmp("paper_cases", "jam_shipped");
    let o = common::run_case(&common::case_path("paper/asym_s0.9_h5.ron"), &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["reason"], "all_cells_passed", "{s}");
}
