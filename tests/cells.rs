//! Cells coupled to the fluid: unit consistency, conservation of cell shape, migration.

mod common;

use rbcflow::case::{Case, Scene};
use rbcflow::sim::Simulation;

/// A box of fluid at rest holding one round cell, inflated 1 % in radius beyond its target area,
/// so the area penalty pushes outward with p = k_s (s - s_e) / s_e^2. The fluid pressure inside
/// must exceed the pressure outside by that much (Laplace's law for the penalty; the stretch
/// and bending contributions are a thousand times smaller here). This checks the chain of units
/// from the membrane energy (J/m) through spreading (N/m^3) to the lattice.
#[test]
fn penalty_pressure_appears_in_the_fluid() {
    let text = r#"Case(
        name: "laplace",
        fluid: (density_kg_m3: 1000.0, viscosity_pa_s: 1.2e-3),
        lattice: (dx_m: 0.25e-6, tau: 1.0, collision: Trt),
        drive: (pressure_gradient_pa_m: 0.0),
        domain: (size_m: (16.0e-6, 16.0e-6)),
        geometry: [Union(Box(min_m: (-1.0, -1.0), max_m: (1.0, 1.0)))],
        stop: Time(end_s: 1.0e-5),
        observe: (stations: [], flux: (parent_x_m: 8.0e-6, branch_x_m: 8.0e-6, split_y_m: 8.0e-6)),
        cells: (contact: (enabled: false), files: [(count: 1, gap_m: 1.0e-5, first_x_m: 8.0e-6,
                 y_m: 8.0e-6, reduced_area: 0.98, k_b: 3.0e-13)]),
    )"#;
    let case = Case::parse(text, "laplace").unwrap();
    let scene = Scene::new(case, "laplace").unwrap();
    let mut sim = Simulation::<f64>::new(scene);
    let (s_e, k_s) = {
        let c = &mut sim.cells_mut().unwrap().cells[0];
        let cen = c.centroid();
        for p in &mut c.pos {
            p[0] = cen[0] + 1.01 * (p[0] - cen[0]);
            p[1] = cen[1] + 1.01 * (p[1] - cen[1]);
        }
        (c.params.area_eq_m2, c.params.k_s)
    };
    // Let the acoustic waves die out (about 1/(nu k^2) = 600 steps for the box mode), then
    // compare with the penalty pressure of the area the cell has now.
    sim.advance(4000);
    let s = rbcflow::cells::membrane::area(&sim.cells().unwrap().cells[0].pos);
    let expected = k_s * (s - s_e) / (s_e * s_e);
    let f = sim.flow_field();
    let g = f.grid;
    let p_at = |x: f64, y: f64| {
        let i = ((x / g.dx_m) - 0.5).round() as usize;
        let j = ((y / g.dx_m) - 0.5).round() as usize;
        f.pressure_pa[j * g.nx + i]
    };
    let inside = p_at(8e-6, 8e-6);
    let outside = p_at(1.5e-6, 1.5e-6);
    let jump = inside - outside;
    println!("expected {expected:.4} Pa, lattice jump {jump:.4} Pa");
    assert!(
        (jump / expected - 1.0).abs() < 0.02,
        "jump {jump} vs {expected}"
    );
}

/// The single-cell channel case at dx = 0.5 um and tau = 1, with the membrane constant `k_b`
/// (J/m; the case's is 3e-11, the paper's 3e-13 "N m" over a 1 cm depth).
fn single_cell(k_b: f64, y_m: f64) -> Simulation<f64> {
    let mut case = common::case("single_cell_channel.ron");
    case.lattice.dx_m = 0.5e-6;
    case.lattice.tau = 1.0;
    let cells = case.cells.as_mut().unwrap();
    cells.files[0].k_b = rbcflow::cells::stiffness::Stiffness::PerDepth(k_b);
    cells.files[0].y_m = y_m;
    Simulation::new(Scene::new(case, "single_cell_channel").unwrap())
}

/// An off-centre deformable cell drifts towards the centreline of Poiseuille flow, keeps its
/// area (penalty) and a bounded perimeter, crosses the periodic seam and completes a transit.
#[test]
fn off_centre_cell_migrates_and_keeps_its_shape() {
    let mut sim = single_cell(3e-11, 16e-6);
    let y0 = sim.cells().unwrap().cells[0].centroid()[1];
    let dt = sim.scene().units.dt_s;
    let mut worst_area = 0.0f64;
    let mut worst_perimeter = 0.0f64;
    for _ in 0..30 {
        sim.advance((5e-5 / dt) as u64);
        let c = &sim.cells().unwrap().cells[0];
        worst_area = worst_area.max(c.area_drift_rel().abs());
        let per = rbcflow::cells::membrane::perimeter(&c.pos) / c.perimeter0_m - 1.0;
        worst_perimeter = worst_perimeter.max(per.abs());
        assert!(sim.check().is_none(), "{:?}", sim.check());
    }
    let c = &sim.cells().unwrap().cells[0];
    let y1 = c.centroid()[1];
    println!(
        "centroid y {:.3} -> {:.3} um, area drift <= {worst_area:.2e}, perimeter change <= {worst_perimeter:.3}",
        y0 * 1e6,
        y1 * 1e6
    );
    assert!(
        (20e-6 - y1) < (20e-6 - y0) - 0.2e-6,
        "no migration: {y0} -> {y1}"
    );
    assert!(worst_area < 5e-3, "area drift {worst_area}");
    assert!(worst_perimeter < 0.35, "perimeter change {worst_perimeter}");
    // 1.5 ms at a few cm/s: the cell has gone round the 40 um box at least once
    assert!(c.centroid()[0] > 40e-6, "unwrapped x {}", c.centroid()[0]);
    assert!(c.transit_s.is_some());
}

/// A node pushed into the wall is reported, naming the cell; it is never clamped.
#[test]
fn a_node_inside_a_wall_is_an_error() {
    let mut sim = single_cell(3e-11, 20e-6);
    assert!(sim.check().is_none());
    sim.cells_mut().unwrap().cells[0].pos[5][1] = 9.0e-6;
    let d = sim.check().expect("detected");
    assert!(
        d.reason.contains("cell 0") && d.reason.contains("inside a wall"),
        "{}",
        d.reason
    );
    assert_eq!(sim.cells().unwrap().cells[0].pos[5][1], 9.0e-6);
    // And it says where, for summary.json's divergence.x_m, y_m.
    let (x, y) = d.at_m.expect("a place");
    assert_eq!(y, 9.0e-6);
    assert!((0.0..40e-6).contains(&x), "{x}");
}

/// Placement refuses cells that overlap a wall, naming the file and the cell.
#[test]
fn cells_overlapping_walls_are_refused() {
    let mut case = common::case("single_cell_channel.ron");
    case.lattice.dx_m = 0.5e-6;
    // a 7.6 um tall upright cell centred 2 um from the wall cannot be placed anywhere on that
    // line (the scan tries vertical offsets of up to 5 um, so move the line out of reach)
    case.domain.size_m.1 = 22.0e-6;
    let cells = case.cells.as_mut().unwrap();
    cells.files[0].y_m = 3.0e-6;
    cells.files[0].count = 1;
    let err = Scene::new(case, "wall.ron").unwrap_err().to_string();
    assert!(
        err.contains("cells.files[0]") && err.contains("cell 0"),
        "{err}"
    );
}

/// A cell within reach of the scan's offsets is moved, and the move is recorded (the listing
/// of `run` and `info` reports it): 0.5 um off the wall, it goes 4 um up; on the centreline,
/// nothing moves; cells 1 um apart along x are pushed along x (and tried up and down), and the
/// third carries the second's push, so both count as moved from their spots.
#[test]
fn a_moved_cell_is_recorded() {
    let placed = |y_m: f64, count: usize, gap_m: f64| {
        let mut case = common::case("single_cell_channel.ron");
        case.lattice.dx_m = 0.5e-6;
        let f = &mut case.cells.as_mut().unwrap().files[0];
        (f.y_m, f.count, f.gap_m) = (y_m, count, gap_m);
        let scene = Scene::new(case, "moved.ron").unwrap();
        scene.cells.unwrap().placement_moves_m
    };
    assert!(placed(20e-6, 1, 3.75e-6).is_empty());
    assert!(placed(20e-6, 3, 3.75e-6).is_empty());
    let moves = placed(10.5e-6, 1, 3.75e-6);
    assert_eq!(moves.len(), 1, "{moves:?}");
    let (id, [mx, my]) = moves[0];
    assert_eq!((id, mx), (0, 0.0));
    assert!(my > 3e-6 && my <= 5e-6, "{my}");
    let moves = placed(20e-6, 3, 1e-6);
    let ids: Vec<usize> = moves.iter().map(|m| m.0).collect();
    assert_eq!(ids, [1, 2], "{moves:?}");
    assert!(moves.iter().all(|m| m.1[0] > 1e-6), "{moves:?}");
    assert!(
        moves[1].1[0] > moves[0].1[0],
        "the third carries the second's push"
    );
}

/// Run `f` on the hct44 case (symmetric, 44 cells, dx 0.5 um) in a pool of `threads`.
fn with_hct44<R: Send>(threads: usize, f: impl FnOnce(Simulation<f64>) -> R + Send) -> R {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut case = common::case("paper/sym_hct44.ron");
        case.lattice.dx_m = 0.5e-6;
        f(Simulation::<f64>::new(Scene::new(case, "hct44").unwrap()))
    })
}

/// Cells crowd the parent channel (44 cells, Hct 17.8 %): the membrane work runs in parallel,
/// and the positions after some steps are bit-for-bit the same with 1 and 2 threads.
#[test]
fn cell_results_do_not_depend_on_the_thread_count() {
    let run = |threads: usize| {
        with_hct44(threads, |mut sim| {
            sim.advance(60);
            sim.cells()
                .unwrap()
                .cells
                .iter()
                .flat_map(|c| c.pos.iter().flat_map(|p| [p[0].to_bits(), p[1].to_bits()]))
                .collect::<Vec<u64>>()
        })
    };
    assert_eq!(run(1), run(2));
}

/// Timing the IB phases (for `rbcflow bench`) reads clocks and changes nothing: the state
/// after some steps is the same to the bit with the timing on, on 2 threads, and every phase
/// was seen to take time.
#[test]
fn timing_the_ib_phases_changes_no_result() {
    let run = |timed: bool| {
        with_hct44(2, |mut sim| {
            let phases = if timed {
                rbcflow::study::bench::time_ib_phases(&mut sim, 40).unwrap()
            } else {
                sim.advance(40);
                sim.cells().unwrap().phases()
            };
            (sim.state_digest(), phases)
        })
    };
    let (plain, none) = run(false);
    let (timed, phases) = run(true);
    assert_eq!(plain, timed);
    assert_eq!(
        none,
        rbcflow::cells::IbPhases::default(),
        "nothing is timed unless asked"
    );
    for (name, t) in [
        ("membrane", phases.membrane),
        ("contact", phases.contact),
        ("stencils", phases.stencils),
        ("spread", phases.spread),
        ("add_patches", phases.add_patches),
        ("interpolate_move", phases.interpolate_move),
    ] {
        assert!(t > 0.0 && t.is_finite(), "phase {name}: {t} s");
    }
}

/// The paper's hematocrits: cell area over fluid area, about 3.2 / 6.4 / 17.6 / 32 %.
#[test]
fn hematocrit_series_matches_the_paper() {
    for (name, expect) in [
        ("paper/sym_hct8.ron", 3.23),
        ("paper/sym_hct16.ron", 6.46),
        ("paper/asym_hct44.ron", 17.77),
        ("paper/asym_hct80.ron", 32.31),
    ] {
        let mut case = common::case(name);
        case.lattice.dx_m = 0.5e-6;
        let sc = Scene::new(case, name).unwrap();
        let c = sc.cells.as_ref().unwrap();
        let hct = 100.0 * c.cell_area_m2()
            / rbcflow::geometry::Geometry::sample(sc.grid(), &sc.case.geometry).fluid_area_m2();
        assert!((hct - expect).abs() < 0.15, "{name}: {hct:.2} %");
        assert!(c.check_overlap().is_none() && c.check_walls().is_none());
    }
}

/// The all-or-nothing entries of the paper's tables (every cell into one branch), as shipped
/// (the paper's k_b read over a 1 cm depth, 3e-11 J/m; cells on their lines; the seeded
/// 0.05 um shift) but on the CI lattice: dx = 0.5 um with tau = 1, whose time step (3.5e-8 s)
/// is near the shipped one (4.3e-8 s at dx = 0.25 um, tau = 3; tau = 3 at dx = 0.5 um is past
/// the membrane's stability limit, validation/cell_time_step.md). Seven of the eleven entries
/// give the paper's counts at this dx; the other four (symmetric h_off = 2.5 um: 7/1 for every
/// s*; asymmetric s* = 0.481, h_off = 2.5 um: 1/7) are left to the shipped lattice
/// (validation/REPORT.md, "Tables 2 and 3").
fn partition(case_name: &str) -> (usize, usize) {
    let mut case = common::case(case_name);
    case.lattice.dx_m = 0.5e-6;
    case.lattice.tau = 1.0;
    case.output = Default::default();
    let want = case.cells.as_ref().unwrap().reference.clone().unwrap();
    let mut sim = Simulation::<f64>::new(Scene::new(case, case_name).unwrap());
    assert!(
        sim.cells().unwrap().placement_moves_m.is_empty(),
        "{case_name}: every cell on its line"
    );
    let dt = sim.scene().units.dt_s;
    let mut t = 0.0;
    while !sim.cells().unwrap().all_passed() {
        sim.advance((1e-5 / dt) as u64);
        t += 1e-5;
        assert!(sim.check().is_none(), "{case_name}: {:?}", sim.check());
        assert!(sim.over_stretched().is_none(), "{case_name}");
        assert!(t < 15e-3, "{case_name}: not all cells passed by 15 ms");
    }
    let c = sim.cells().unwrap();
    let up = c
        .cells
        .iter()
        .filter(|c| c.first_branch == Some(rbcflow::cells::Branch::Upper))
        .count();
    let got = (up, c.cells.len() - up);
    assert_eq!(
        got,
        (want.upper, want.lower),
        "{case_name} against {}",
        want.source
    );
    got
}

#[test]
fn symmetric_h5_sends_every_cell_up_s0481() {
    assert_eq!(partition("paper/sym_s0.481_h5.ron"), (8, 0));
}

#[test]
fn symmetric_h5_sends_every_cell_up_s07() {
    assert_eq!(partition("paper/sym_s0.7_h5.ron"), (8, 0));
}

#[test]
fn symmetric_h5_sends_every_cell_up_s09() {
    assert_eq!(partition("paper/sym_s0.9_h5.ron"), (8, 0));
}

#[test]
fn asymmetric_h0_sends_every_cell_into_the_bigger_branch_s0481() {
    assert_eq!(partition("paper/asym_s0.481_h0.ron"), (0, 8));
}

#[test]
fn asymmetric_h0_sends_every_cell_into_the_bigger_branch_s07() {
    assert_eq!(partition("paper/asym_s0.7_h0.ron"), (0, 8));
}

#[test]
fn asymmetric_h0_sends_every_cell_into_the_bigger_branch_s09() {
    assert_eq!(partition("paper/asym_s0.9_h0.ron"), (0, 8));
}

/// The s* = 0.9 cells 2.5 um above the axis of the asymmetric bifurcation crowd at the
/// diverging apex (the run takes 8.4 ms, the longest of these) and all go into the bigger
/// branch, as in the paper.
#[test]
fn asymmetric_h25_sends_every_swollen_cell_into_the_bigger_branch() {
    assert_eq!(partition("paper/asym_s0.9_h2.5.ron"), (0, 8));
}

/// Both kernels run the rows no cell reaches through the cell-free path and write no velocity
/// there, and the rows the cells reach through the field path. They compute the same numbers
/// node for node, so a cell run ends with the same membrane and the same flow to the last bit
/// on either, in f64 and in f32 (whose bulk nodes compute in f32 on both), which holds only if
/// every row the interpolation read was written in that step.
#[test]
fn a_cell_run_is_the_same_on_both_streaming_kernels() {
    same_on_both_streaming_kernels::<f64>();
    same_on_both_streaming_kernels::<f32>();
}

fn same_on_both_streaming_kernels<T: rbcflow::lattice::Storage>() {
    use rbcflow::lattice::Streaming;
    let scene = common::scene(
        "paper/sym_s0.7_h5.ron",
        rbcflow::case::Overrides {
            dx_m: Some(0.5e-6),
            tau: Some(1.0),
            ..Default::default()
        },
    );
    let mut a = Simulation::<T>::new(scene.clone());
    let mut b = Simulation::<T>::new(scene);
    b.fluid_mut().set_streaming(Streaming::TwoGrid);
    // Some rows hold no cell, so the kernels do skip rows.
    let ny = a.scene().grid().ny;
    let rows_with_cells = |s: &Simulation<T>| {
        let g = s.scene().grid();
        let mut rows = vec![false; g.ny];
        for c in &s.cells().unwrap().cells {
            for p in &c.pos {
                let j = ((p[1] - g.origin_m.1) / g.dx_m).floor() as usize;
                rows[j.min(g.ny - 1)] = true;
            }
        }
        rows.iter().filter(|&&r| r).count()
    };
    assert!(rows_with_cells(&a) + 8 < ny);
    let what = std::any::type_name::<T>();
    for _ in 0..4 {
        a.advance(150);
        b.advance(150);
        assert_eq!(
            a.state_digest(),
            b.state_digest(),
            "{what}: populations and membranes"
        );
        let (ca, cb) = (a.cells().unwrap(), b.cells().unwrap());
        for (x, y) in ca.cells.iter().zip(&cb.cells) {
            for (p, q) in x.pos.iter().zip(&y.pos) {
                for d in 0..2 {
                    let (pd, qd) = (p[d].to_bits(), q[d].to_bits());
                    assert_eq!(pd, qd, "{what}: cell {} after {} steps", x.id, a.steps());
                }
            }
        }
        let (ma, mb) = (a.moments().clone(), b.moments().clone());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&ma.ux), bits(&mb.ux), "{what}: ux");
        assert_eq!(bits(&ma.uy), bits(&mb.uy), "{what}: uy");
    }
}

/// The output velocity of a cell run (its moments, force-corrected with the last step's force)
/// reads the cells' patches row by row; it equals the moments under the lattice-sized field
/// that `ib::add_patches` sums from the same patches, to the bit, on both kernels.
#[test]
fn moments_read_the_patches_as_the_field_they_sum_to() {
    use rbcflow::lattice::{FieldForce, Moments, Streaming};
    let scene = common::scene(
        "paper/asym_hct16.ron",
        rbcflow::case::Overrides {
            dx_m: Some(0.5e-6),
            ..Default::default()
        },
    );
    for streaming in [Streaming::InPlace, Streaming::TwoGrid] {
        let mut sim = Simulation::<f64>::new(scene.clone());
        sim.fluid_mut().set_streaming(streaming);
        sim.advance(40);
        let g = sim.scene().grid();
        let n = g.nx * g.ny;
        let (mut fx, mut fy, mut rows) = (vec![0.0; n], vec![0.0; n], vec![false; g.ny]);
        let patches = sim.cells().unwrap().patches();
        rbcflow::cells::ib::add_patches(&g, &patches, |p| *p, &mut fx, &mut fy, &mut rows);
        assert!(rows.contains(&true) && rows.contains(&false));
        let field = FieldForce {
            uniform: sim.force(),
            fx: &fx,
            fy: &fy,
            base: 0,
            rows: None,
            cols: None,
        };
        let mut expect = Moments::zeros(n);
        sim.fluid().moments(&field, &mut expect);
        let got = sim.moments().clone();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got.ux), bits(&expect.ux), "{streaming:?}: ux");
        assert_eq!(bits(&got.uy), bits(&expect.uy), "{streaming:?}: uy");
        assert_eq!(bits(&got.drho), bits(&expect.drho), "{streaming:?}: drho");
    }
}

/// A passage's time is interpolated within the step that made it: it is the time at which the
/// centroid, moving in a straight line over that step, reaches the branch station (x = 20 um
/// in this case), not the step's end. The same holds for the transit (one box length).
#[test]
fn passage_and_transit_times_are_interpolated_within_their_step() {
    let mut sim = single_cell(3e-11, 16e-6);
    let (station_m, box_m) = (20e-6, 40e-6);
    let start = sim.cells().unwrap().cells[0].start_centroid[0];
    let (mut passage, mut transit) = (None, None);
    for _ in 0..400_000 {
        let (t0, x0) = (sim.time_s(), sim.cells().unwrap().cells[0].centroid()[0]);
        sim.advance(1);
        let (t1, c) = (sim.time_s(), &sim.cells().unwrap().cells[0]);
        let x1 = c.centroid()[0];
        let at = |x: f64| t0 + (t1 - t0) * (x - x0) / (x1 - x0);
        if passage.is_none() && !c.passages_s.is_empty() {
            assert!(x0 < station_m && x1 >= station_m, "{x0} {x1}");
            passage = Some((c.passages_s[0], at(station_m), t0, t1));
        }
        if let Some(t) = c.transit_s {
            transit = Some((t, at(start + box_m), t0, t1));
            break;
        }
    }
    for (what, got) in [("passage", passage), ("transit", transit)] {
        let (t, expected, t0, t1) = got.unwrap_or_else(|| panic!("no {what}"));
        println!("{what}: {t:e} s, step {t0:e} to {t1:e} s");
        assert!(t > t0 && t <= t1, "{what} {t} outside its step {t0}..{t1}");
        assert!(
            (t - expected).abs() <= 1e-9 * (t1 - t0),
            "{what} {t} vs {expected}"
        );
    }
}

/// Each move leaves the next step's contact snapshot (every cell's nodes and box) behind, so
/// that the spread makes no serial copy. It must equal the copy it replaces: a run that drops
/// it before every step (`cells_mut` does) ends in the same bits. The cells are moved by hand
/// after the first step, through `cells_mut`, which must drop the snapshot that step left:
/// a run that also calls `positions_changed` itself ends in the same bits. The two files of
/// cells have rings of different node counts.
#[test]
fn the_contact_snapshot_left_by_the_move_equals_a_fresh_copy() {
    let case = || {
        let mut c = common::case("paper/asym_hct80.ron");
        c.output = Default::default();
        c.cells.as_mut().unwrap().files[1].nodes = 60;
        c
    };
    // Placement keeps the cells out of each other's contact range (0.5 um); after one step,
    // every second cell moves 0.3 um towards the one before it.
    let sim = |c: Case, explicit: bool| {
        let mut s = Simulation::<f64>::new(Scene::new(c, "snapshot").unwrap());
        s.advance(1);
        let sys = s.cells_mut().unwrap();
        if explicit {
            sys.positions_changed();
        }
        let cells = &mut sys.cells;
        let before = cells[0].pos.clone();
        for c in cells.iter_mut().skip(1).step_by(2) {
            for p in &mut c.pos {
                p[0] -= 0.3e-6;
            }
        }
        let gap = cells[1]
            .pos
            .iter()
            .flat_map(|p| before.iter().map(move |q| (p[0] - q[0]).hypot(p[1] - q[1])))
            .fold(f64::MAX, f64::min);
        assert!(gap < 0.4e-6, "cells 0 and 1 are {gap:e} m apart");
        s
    };
    let (mut kept, mut fresh) = (sim(case(), false), sim(case(), false));
    let mut explicit = sim(case(), true);
    let mut no_contact = case();
    no_contact.cells.as_mut().unwrap().contact.enabled = false;
    let mut control = sim(no_contact, false);
    for _ in 0..40 {
        kept.advance(1);
        fresh.cells_mut();
        fresh.advance(1);
        explicit.advance(1);
        control.advance(1);
    }
    assert_eq!(kept.state_digest(), fresh.state_digest());
    assert_eq!(kept.state_digest(), explicit.state_digest());
    assert_ne!(kept.state_digest(), control.state_digest());
}

/// The asymmetric bifurcation at dx = 0.5 um with a suspension at hematocrit `h`, seed `seed`.
fn suspension_case(h: f64, seed: u64) -> rbcflow::case::Case {
    suspension_case_tilted(h, seed, 90.0)
}

/// The same, the long axes within `tilt` degrees of the flow.
fn suspension_case_tilted(h: f64, seed: u64, tilt: f64) -> rbcflow::case::Case {
    let mut case = common::case("empty_asymmetric.ron");
    case.lattice.dx_m = 0.5e-6;
    case.cells = Some(
        rbcflow::case::Case::parse(
            &format!(
                "Case(name: \"s\", fluid: (density_kg_m3: 1.0, viscosity_pa_s: 1.0), \
                 lattice: (dx_m: 1.0, tau: 1.0, collision: Trt), drive: (pressure_gradient_pa_m: 0.0), \
                 domain: (size_m: (1.0, 1.0)), geometry: [], stop: Time(end_s: 1.0), \
                 cells: (contact: (enabled: true, range_m: 0.5e-6, strength_n_m: 1.0e-5), \
                 suspension: (hematocrit: {h}, reduced_area: 0.481, k_b: 3.0e-11, seed: {seed}, \
                 max_tilt_deg: {tilt:?})))"
            ),
            "suspension",
        )
        .unwrap()
        .cells
        .unwrap(),
    );
    case
}

/// A suspension packs the number of cells nearest the target hematocrit, clear of the walls
/// and of each other (placement's own checks pass, and no cell had to move from where it was
/// drawn), the same for the same seed and otherwise for another; the effective case holds its
/// cells as files, so a checkpoint's case rebuilds the same scene.
#[test]
fn a_suspension_packs_to_its_hematocrit_deterministically() {
    let scene = |seed| Scene::new(suspension_case(0.2, seed), "suspension").unwrap();
    let (a, b, c) = (scene(1), scene(1), scene(2));
    let p = a.suspension.as_ref().unwrap();
    let one_cell = p.cell_area_m2 / p.fluid_area_m2;
    assert!((p.hematocrit - 0.2).abs() <= 0.5 * one_cell, "{p:?}");
    let cells = a.cells.as_ref().unwrap();
    assert_eq!(cells.cells.len(), p.cells);
    assert!(p.cells > 20, "{p:?}");
    assert!(
        cells.placement_moves_m.is_empty(),
        "{:?}",
        cells.placement_moves_m
    );
    assert_eq!(a.case, b.case);
    assert_ne!(a.case, c.case);
    let spec = a.case.cells.as_ref().unwrap();
    assert!(spec.suspension.is_none() && spec.files.len() == p.cells);
    // The effective case, as a checkpoint or a sweep point keeps it, is the same scene.
    let again = Scene::new(a.case.clone(), "again").unwrap();
    let pos = |s: &Scene| -> Vec<[f64; 2]> {
        (s.cells.as_ref().unwrap().cells.iter())
            .flat_map(|c| c.pos.clone())
            .collect()
    };
    assert_eq!(pos(&again), pos(&a));
    assert!(again.suspension.is_none());
}

/// A target that random packing cannot reach is refused, naming the field and the largest
/// hematocrit reached; so are a suspension beside files and a hematocrit outside (0, 1).
#[test]
fn a_suspension_that_cannot_be_packed_is_refused() {
    let e = Scene::new(suspension_case(0.6, 1), "suspension").unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("cells.suspension") && text.contains("largest hematocrit reached"),
        "{text}"
    );
    for h in [0.0, 1.0, -0.1] {
        let e = Scene::new(suspension_case(h, 1), "suspension").unwrap_err();
        assert!(e.to_string().contains("cells.suspension.hematocrit"), "{e}");
    }
    let mut both = suspension_case(0.1, 1);
    let files = common::case("single_cell_channel.ron").cells.unwrap().files;
    both.cells.as_mut().unwrap().files = files;
    let e = Scene::new(both, "suspension").unwrap_err();
    assert!(e.to_string().contains("not both"), "{e}");
}

/// Cells aligned with the flow pack denser: within 30 degrees of it, 30 % is reached where
/// any angle jams below it, and every cell's long axis is within the tilt; a tilt outside
/// [0, 90] degrees is refused.
#[test]
fn aligned_suspensions_pack_denser() {
    assert!(Scene::new(suspension_case(0.3, 1), "any").is_err());
    let scene = Scene::new(suspension_case_tilted(0.3, 1, 30.0), "aligned").unwrap();
    let p = scene.suspension.as_ref().unwrap();
    assert!(
        (p.hematocrit - 0.3).abs() <= 0.5 * p.cell_area_m2 / p.fluid_area_m2,
        "{p:?}"
    );
    for f in &scene.case.cells.as_ref().unwrap().files {
        match f.orientation {
            rbcflow::cells::Orientation::Degrees(a) => assert!(a.abs() <= 30.0, "{a}"),
            other => panic!("{other:?}"),
        }
    }
    for tilt in [-1.0, 91.0, f64::NAN] {
        let e = Scene::new(suspension_case_tilted(0.1, 1, tilt), "tilt").unwrap_err();
        assert!(e.to_string().contains("max_tilt_deg"), "{e}");
    }
}
