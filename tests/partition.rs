//! The steady partition over many passages (`summary.json`'s `partition`, `passages.csv`):
//! exact where it can be checked by hand. One cell that goes round N times gives N passages,
//! and a suspension in the straight channel gives the discharge hematocrit that its cells'
//! speeds and the flow rate give by hand.

mod common;

use common::*;
use rbcflow::case::{Overrides, Scene};
use rbcflow::cells::CellSystem;
use rbcflow::run::{RunOptions, run};
use rbcflow::sim::Simulation;

/// Stations `x_b + k L` (k >= 0) at or left of `x`: the count the cells keep.
fn stations_left_of(x: f64, xb: f64, l: f64) -> i64 {
    ((x - xb) / l).floor() as i64 + 1
}

/// The straight 20 um channel, 40 um long, at dx = 0.5 um, with `cells` and stop `stop`.
fn channel(dir: &std::path::Path, cells: &str, stop: &str) -> Scene {
    let text = shipped_text("single_cell_channel.ron")
        .replace("dx_m: 0.25e-6", "dx_m: 0.5e-6")
        .replace("stop: Time(end_s: 2.0e-3)", stop)
        .replace("output: (vtk_every_s: 2.5e-4)", "output: ()");
    let start = text.find("    cells: (").expect("cells block");
    let text = format!("{}    cells: {cells},\n)\n", &text[..start]);
    let path = write_case(dir, "channel.ron", &text);
    Scene::load(&path, &Overrides::default()).expect("valid case")
}

fn opts(dir: &std::path::Path) -> RunOptions {
    std::fs::create_dir_all(dir).unwrap();
    RunOptions {
        out_dir: dir.to_path_buf(),
        threads: 1,
        ..Default::default()
    }
}

const ONE_CELL: &str = "(files: [(count: 1, gap_m: 3.75e-6, first_x_m: 5.0e-6, y_m: 16.0e-6, \
                        reduced_area: 0.481, k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2))])";

#[test]
fn one_cell_that_goes_round_n_times_gives_n_passages() {
    let dir = fresh_tmp("partition", "one_cell");
    let scene = channel(&dir, ONE_CELL, "stop: Time(end_s: 4.5e-3)");
    let steps = scene.units.steps_for(4.5e-3);
    let (xb, l) = (20e-6, 40e-6);

    // The centroid's own path, stepped here: the crossings of x_b + k L it made.
    let mut sim = Simulation::<f64>::new(scene.clone());
    sim.advance(steps);
    let c = &sim.cells().unwrap().cells[0];
    let (x0, x1) = (c.start_centroid[0], c.centroid()[0]);
    let n = stations_left_of(x1, xb, l) - stations_left_of(x0, xb, l);
    assert!(
        n >= 3,
        "the cell went round {n} times only (x {x0:e} -> {x1:e})"
    );
    assert_eq!(c.passages_s.len() as i64, n);
    assert_eq!(c.passage_branches.len() as i64, n);
    // The warm-up is the first lap: x0 -> x0 + L. Those after it are measured.
    let measured = stations_left_of(x1, xb, l) - stations_left_of(x0 + l, xb, l);

    // The run of the same scene: the same trajectory, and its partition counts them.
    let out = dir.join("run");
    let s = run(scene, &opts(&out)).unwrap();
    assert_eq!(s.state_digest, sim.state_digest());
    let p = s
        .partition
        .as_ref()
        .expect("a run with cells has a partition");
    assert_eq!(p.passages as i64, measured);
    assert_eq!(p.upper + p.lower, p.passages);
    assert_eq!(p.window_start_s, c.transit_s);
    assert!(p.fqe_upper.unwrap() == 0.0 || p.fqe_upper.unwrap() == 1.0);

    // passages.csv: one row per passage, the measured ones flagged.
    let csv = std::fs::read_to_string(out.join("passages.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len() as i64, n);
    let flagged = rows.iter().filter(|r| r.ends_with(",true")).count();
    assert_eq!(flagged as i64, measured);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Cell area through the station over blood through it: by hand, each cell carries its area
/// once a box length, `HD = sum_i A_i V_i / (L Q)`, with `V_i` the cell's mean speed over the
/// window. The run counts whole passages, which differ from `V_i T / L` by less than one a
/// cell: the two agree to `cells / passages` of HD.
#[test]
fn a_suspension_in_the_straight_channel_gives_hd_by_hand() {
    let dir = fresh_tmp("partition", "suspension");
    let cells = "(suspension: (hematocrit: 0.12, reduced_area: 0.481, seed: 3, \
                 k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2)))";
    let t_end = 6.0e-3;
    let scene = channel(&dir, cells, &format!("stop: Time(end_s: {t_end:e})"));
    let steps = scene.units.steps_for(t_end);
    let l = 40e-6;

    // Stepped here: the positions at the step the window opens (the last first lap done)
    // and at the end.
    let mut sim = Simulation::<f64>::new(scene.clone());
    let window_open = |c: &CellSystem| c.cells.iter().all(|c| c.transit_s.is_some());
    while !window_open(sim.cells().unwrap()) {
        sim.advance(1);
        assert!(sim.steps() < steps, "the window never opened");
    }
    let at_window: Vec<f64> = sim
        .cells()
        .unwrap()
        .cells
        .iter()
        .map(|c| c.centroid()[0])
        .collect();
    sim.advance(steps - sim.steps());
    let cs = sim.cells().unwrap();
    let ncell = cs.cells.len();
    assert!(ncell >= 6, "{ncell} cells packed");

    let out = dir.join("run");
    let s = run(scene, &opts(&out)).unwrap();
    assert_eq!(s.state_digest, sim.state_digest());
    let p = s.partition.as_ref().unwrap();
    let t_w = p.window_start_s.unwrap();
    let duration = t_end - t_w;
    let q = p.mean_flux_m2_s.unwrap()[0];
    let by_hand: f64 = (cs.cells.iter().zip(&at_window))
        .map(|(c, x_w)| c.params.area_eq_m2 * (c.centroid()[0] - x_w) / duration)
        .sum::<f64>()
        / (l * q);
    let parent = p.parent.unwrap();
    let hd = parent.discharge.unwrap();
    let bound = hd * ncell as f64 / p.passages as f64;
    assert!(p.passages >= 4 * ncell, "{} passages", p.passages);
    // Exactly: the stations each centroid crossed inside the window, each carrying its area.
    let crossed =
        |x0: f64, x1: f64| (stations_left_of(x1, 20e-6, l) - stations_left_of(x0, 20e-6, l)) as f64;
    let counted: f64 = (cs.cells.iter().zip(&at_window))
        .map(|(c, &x_w)| c.params.area_eq_m2 * crossed(x_w, c.centroid()[0]))
        .sum::<f64>()
        / (duration * q);
    assert!(
        (hd - counted).abs() < 1e-12 * hd,
        "HD {hd} against {counted} counted"
    );
    assert!(
        (hd - by_hand).abs() <= bound,
        "HD {hd:.4} by passages, {by_hand:.4} by hand (bound {bound:.4})"
    );
    // Tube hematocrit: the cells' area over the channel's, all of it inside the section.
    let area: f64 = cs.cells.iter().map(|c| c.params.area_eq_m2).sum();
    let ht = area / (20e-6 * l);
    assert!(
        (parent.tube - ht).abs() < 0.02 * ht,
        "HT {} against {ht}",
        parent.tube
    );
    // Cells lag the mean flow near the wall and lead it at the centre: HT/HD is a Fahraeus
    // ratio, near one in a channel four cell radii wide, never far from it.
    let r = parent.tube_over_discharge.unwrap();
    assert!((0.6..1.2).contains(&r), "HT/HD {r}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_stops_after_its_measured_passages() {
    let dir = fresh_tmp("partition", "stop");
    let scene = channel(
        &dir,
        ONE_CELL,
        "stop: MeasuredPassages(count: 2, max_time_s: 1.0e-2)",
    );
    let s = run(scene, &opts(&dir.join("run"))).unwrap();
    assert_eq!(s.reason, "passages_measured");
    let p = s.partition.unwrap();
    assert_eq!(p.passages, 2);
    assert!(s.time_s < 1.0e-2);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_measured_passages_stop_needs_a_count_and_cells() {
    let dir = fresh_tmp("partition", "bad");
    for (cells, stop, names) in [
        (
            ONE_CELL,
            "stop: MeasuredPassages(count: 0, max_time_s: 1.0e-3)",
            "stop.count",
        ),
        (
            "()",
            "stop: MeasuredPassages(count: 5, max_time_s: 1.0e-3)",
            "cells",
        ),
    ] {
        let text =
            shipped_text("single_cell_channel.ron").replace("stop: Time(end_s: 2.0e-3)", stop);
        let start = text.find("    cells: (").unwrap();
        let text = if cells == "()" {
            format!("{})\n", &text[..start])
        } else {
            format!("{}    cells: {cells},\n)\n", &text[..start])
        };
        let case = write_case(&dir, "bad.ron", &text);
        let out = dir.join("out");
        let o = run_case(&case, &out, &[]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(names), "{}", stderr(&o));
        assert!(!out.join("summary.json").exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run resumed after its window opened ends with the straight run's partition and
/// `passages.csv`: the partition's samples travel in the checkpoint.
#[test]
fn a_resumed_run_measures_the_straight_runs_partition() {
    let dir = fresh_tmp("partition", "resume");
    let cells = "(suspension: (hematocrit: 0.12, reduced_area: 0.481, seed: 3, \
                 k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2)))";
    channel(&dir, cells, "stop: Time(end_s: 4.0e-3)");
    let case = dir.join("channel.ron");
    let (straight, split) = (dir.join("straight"), dir.join("split"));
    let o = run_case(&case, &straight, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run_case(
        &case,
        &split,
        &["--until", "3.0e-3", "--checkpoint-every", "1e-3"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = rbcflow(&[
        "resume",
        split.to_str().unwrap(),
        "--until",
        "4.0e-3",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (summary(&straight), summary(&split));
    assert!(
        a["partition"]["passages"].as_u64().unwrap() > 0,
        "{}",
        a["partition"]
    );
    assert_eq!(a["state_digest"], b["state_digest"]);
    assert_eq!(a["partition"], b["partition"]);
    let read = |d: &std::path::Path| std::fs::read_to_string(d.join("passages.csv")).unwrap();
    assert_eq!(read(&straight), read(&split));
    std::fs::remove_dir_all(&dir).unwrap();
}
