//! Tests of the module as a whole: patches and their row-by-row assembly against the point
//! spread, and every instruction-set level against the generic build.

use super::*;
use crate::cells::ib::patch::spread_patch_simd;
use crate::cells::ib::stencil::{interpolate_stencils_simd, stencils_simd};
use crate::cells::ib::test_support::{Rng, box_len, grid};
use crate::geometry::Grid;
use crate::lattice::simd::Simd;
use crate::lattice::{BodyForce, RowTask, UniformForce};
use std::sync::atomic::{AtomicU64, Ordering};

/// Spreading cell by cell onto patches and adding the patches row by row gives the point
/// form's sums to the bit: for one set alone (so the orders agree), and for all the sets at
/// once against the point forms of each set added in set order. Points past both x ends
/// (a patch across the seam), past the y edges, far flung, and a set spanning more than
/// the box (a folded patch), for every kernel, on grids of 16 and 18 rows, in pools of 1, 2
/// and 3 threads; a second call zeroes what the first wrote, and the dirty flags are the
/// rows the patches cover.
#[test]
fn patches_equal_the_point_spread_bit_for_bit() {
    for g in [grid(), Grid { ny: 18, ..grid() }] {
        for threads in [1, 2, 3] {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a thread pool")
                .install(|| check_patches(&g));
        }
    }
}

fn patch_of(g: &Grid, st: &[Stencil], forces: &[[f64; 2]]) -> Patch {
    let mut p = Patch::default();
    p.spread(g, st, forces, 1.0);
    p
}

/// `a` and `b`, two (x, y) fields, hold the same bits.
fn assert_same_bits(a: (&[f64], &[f64]), b: (&[f64], &[f64]), what: &str) {
    assert!(a.0.len() == b.0.len() && a.1.len() == b.1.len() && a.0.len() == a.1.len());
    for i in 0..a.0.len() {
        assert_eq!(
            (a.0[i].to_bits(), a.1[i].to_bits()),
            (b.0[i].to_bits(), b.1[i].to_bits()),
            "{what}: node {i}"
        );
    }
}

fn check_patches(g: &Grid) {
    let g = *g;
    let l = box_len(&g);
    let (x_lo, y_lo) = g.origin_m;
    let h = g.ny as f64 * g.dx_m;
    let mut rng = Rng(4242);
    let around = |rng: &mut Rng, x: f64, y: f64, n: usize| -> Vec<[f64; 2]> {
        (0..n)
            .map(|_| {
                [
                    x + rng.range(-3.0, 3.0) * g.dx_m,
                    y + rng.range(-3.0, 3.0) * g.dx_m,
                ]
            })
            .collect()
    };
    let sets = [
        around(&mut rng, x_lo + 0.4 * l, y_lo + 0.5 * h, 40),
        around(&mut rng, x_lo + 0.2 * g.dx_m, y_lo + 0.5 * h, 40), // across the seam
        around(&mut rng, x_lo + l, y_lo + 0.3 * g.dx_m, 40),       // seam and y edge
        around(&mut rng, x_lo + 0.7 * l, y_lo + h - 0.3 * g.dx_m, 40), // the top edge
        // Far-flung: a node a billion box lengths on, and one far above the box.
        vec![
            [x_lo + 0.5 * l, y_lo + 0.5 * h],
            [x_lo + 1e9 * l, y_lo + 0.5 * h],
            [x_lo + 0.5 * l, y_lo + 1e6 * h],
        ],
        (0..60)
            .map(|_| {
                [
                    rng.range(x_lo - l, x_lo + 2.0 * l),
                    rng.range(y_lo, y_lo + h),
                ]
            })
            .collect(), // folded: wider than the box
    ];
    for k in Kernel::all() {
        let (mut bare_rows, mut nested_runs) = (0, 0);
        // Point-form spreads of each set alone, summed over the sets in order: the order of
        // sums `add_patches` promises.
        let n = g.nodes();
        let (mut rx, mut ry) = (vec![0.0; n], vec![0.0; n]);
        let mut all_st = Vec::new();
        let mut all_f = Vec::new();
        for pts in &sets {
            let forces: Vec<[f64; 2]> = pts
                .iter()
                .map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)])
                .collect();
            let (mut ax, mut ay) = (vec![0.0; n], vec![0.0; n]);
            spread(k, &g, pts, &forces, &mut ax, &mut ay);
            let mut st = Vec::new();
            stencils(k, &g, pts, &mut st);
            let patch = patch_of(&g, &st, &forces);
            // Start from a field the previous call left dirty everywhere.
            let (mut bx, mut by) = (vec![7.0; n], vec![7.0; n]);
            let mut dirty = vec![true; g.ny];
            add_patches(&g, &[&patch], |p| *p, &mut bx, &mut by, &mut dirty);
            assert_same_bits((&ax, &ay), (&bx, &by), k.name());
            let one = std::slice::from_ref(&patch);
            let (bare, nested) =
                check_patch_force(&g, one, &bx, &by, &dirty, &format!("{}, one set", k.name()));
            bare_rows += bare;
            nested_runs += nested as usize;
            // An empty call clears the rows the last one wrote, and flags none.
            add_patches(&g, &[] as &[&Patch], |p| *p, &mut bx, &mut by, &mut dirty);
            assert!(bx.iter().chain(&by).all(|&v| v == 0.0) && !dirty.contains(&true));
            for i in 0..n {
                rx[i] += ax[i];
                ry[i] += ay[i];
            }
            all_st.push(st);
            all_f.push(forces);
        }
        // All the sets at once, overlapping one another.
        let all: Vec<Patch> = all_st
            .iter()
            .zip(&all_f)
            .map(|(st, f)| patch_of(&g, st, f))
            .collect();
        let (mut bx, mut by) = (vec![0.0; n], vec![0.0; n]);
        let mut dirty = vec![false; g.ny];
        add_patches(&g, &all, |p| p, &mut bx, &mut by, &mut dirty);
        assert_same_bits((&rx, &ry), (&bx, &by), &format!("{}, all sets", k.name()));
        let (bare, nested) = check_patch_force(&g, &all, &bx, &by, &dirty, k.name());
        bare_rows += bare;
        nested_runs += nested as usize;
        assert!(
            bare_rows > 0 && nested_runs > 0,
            "{}: rows without patches and nested rows were both checked",
            k.name()
        );
        for (j, &d) in dirty.iter().enumerate() {
            let row = j * g.nx..(j + 1) * g.nx;
            let any = all.iter().any(|p| p.rows().contains(&j));
            assert_eq!(d, any, "row {j}");
            if !any {
                assert!(bx[row.clone()].iter().chain(&by[row]).all(|&v| v == 0.0));
            }
        }
    }
}

/// The force one row's task reads ([`BodyForce::with_row`]): every node's `at`.
struct ReadRow<'a> {
    j: usize,
    nx: usize,
    /// Ask this force for this other row from inside the task (whose buffer is then
    /// taken), and append what it reads.
    nested: Option<(&'a PatchForce<'a>, usize)>,
}

impl RowTask for ReadRow<'_> {
    type Out = Vec<(f64, f64)>;
    fn run<F: BodyForce>(self, force: &F) -> Self::Out {
        let inner = self.nested.map(|(outer, j)| {
            let task = ReadRow {
                j,
                nx: self.nx,
                nested: None,
            };
            outer.with_row(j, task)
        });
        let row = self.j * self.nx..(self.j + 1) * self.nx;
        let mut out: Vec<(f64, f64)> = match force.field() {
            // The kernels' way in: slices from the field's first node, `base`.
            Some(f) => row
                .clone()
                .map(|idx| {
                    let k = idx - f.base;
                    (f.uniform.fx + f.fx[k], f.uniform.fy + f.fy[k])
                })
                .collect(),
            None => row.clone().map(|idx| force.at(idx)).collect(),
        };
        for (idx, v) in row.zip(&out) {
            let a = force.at(idx);
            assert_eq!(
                (a.0.to_bits(), a.1.to_bits()),
                (v.0.to_bits(), v.1.to_bits())
            );
        }
        // A row with a field is not uniform, and one without is.
        assert_eq!(force.row_uniform(self.j).is_some(), force.field().is_none());
        out.extend(inner.into_iter().flatten());
        out
    }
}

/// [`PatchForce`] gives every row, and every node through `at`, the uniform force plus
/// `add_patches`' field `(fx, fy)` (whose covered rows are `covered`), to the bit; rows no
/// patch covers read the uniform force itself.
/// Returns how many rows no patch covers, and whether the nested case ran (it needs two
/// adjacent covered rows).
fn check_patch_force(
    g: &Grid,
    patches: &[Patch],
    fx: &[f64],
    fy: &[f64],
    covered: &[bool],
    what: &str,
) -> (usize, bool) {
    let uniform = UniformForce {
        fx: 3.7e-7,
        fy: 0.0,
    };
    let refs: Vec<&Patch> = patches.iter().collect();
    let mut rows = vec![true; g.ny];
    covered_rows(refs.iter().copied(), &mut rows);
    assert_eq!(rows, covered, "{what}: covered rows");
    let clock: Vec<AtomicU64> = (0..g.ny).map(|_| AtomicU64::new(0)).collect();
    let force = PatchForce {
        uniform,
        patches: &refs,
        rows: &rows,
        nx: g.nx,
        clock: Some(&clock),
    };
    let expect = |j: usize| -> Vec<(u64, u64)> {
        (0..g.nx)
            .map(|i| {
                let idx = j * g.nx + i;
                let v = (uniform.fx + fx[idx], uniform.fy + fy[idx]);
                (v.0.to_bits(), v.1.to_bits())
            })
            .collect()
    };
    let bits = |v: &[(f64, f64)]| -> Vec<(u64, u64)> {
        v.iter().map(|p| (p.0.to_bits(), p.1.to_bits())).collect()
    };
    for j in 0..g.ny {
        let task = ReadRow {
            j,
            nx: g.nx,
            nested: None,
        };
        assert_eq!(bits(&force.with_row(j, task)), expect(j), "{what}: row {j}");
        let direct: Vec<_> = (0..g.nx).map(|i| force.at(j * g.nx + i)).collect();
        assert_eq!(bits(&direct), expect(j), "{what}: at() in row {j}");
    }
    // The column runs a covered row hands the kernels are exactly the columns its patches
    // cover, sorted and apart, and the field is zero outside them.
    struct Cols;
    impl RowTask for Cols {
        type Out = Option<Vec<std::ops::Range<usize>>>;
        fn run<F: BodyForce>(self, force: &F) -> Self::Out {
            force.field().and_then(|f| f.cols.map(|c| c.to_vec()))
        }
    }
    for j in (0..g.ny).filter(|&j| rows[j]) {
        let runs = force
            .with_row(j, Cols)
            .expect("a covered row gives its columns");
        assert!(
            runs.windows(2).all(|w| w[0].end < w[1].start) && runs.iter().all(|r| r.start < r.end),
            "{what}: row {j}: {runs:?}"
        );
        let mut want = vec![false; g.nx];
        for p in patches.iter().filter(|p| p.rows().contains(&j)) {
            for k in 0..p.width {
                want[(p.i0 + k as i64).rem_euclid(g.nx as i64) as usize] = true;
            }
        }
        let got: Vec<bool> = (0..g.nx)
            .map(|i| runs.iter().any(|r| r.contains(&i)))
            .collect();
        assert_eq!(got, want, "{what}: row {j}'s column runs");
        for i in (0..g.nx).filter(|&i| !got[i]) {
            let idx = j * g.nx + i;
            assert!(
                fx[idx] == 0.0 && fy[idx] == 0.0,
                "{what}: field outside the runs"
            );
        }
    }
    // A row asked for inside another row's task gets a buffer of its own.
    let bare = rows.iter().filter(|&&r| !r).count();
    let Some(a) = (0..g.ny - 1).find(|&j| rows[j] && rows[j + 1]) else {
        return (bare, false);
    };
    let b = a + 1;
    let task = ReadRow {
        j: a,
        nx: g.nx,
        nested: Some((&force, b)),
    };
    let mut both = expect(a);
    both.extend(expect(b));
    assert_eq!(bits(&force.with_row(a, task)), both, "{what}: nested rows");
    // Only the covered rows are timed (each summing takes well over a nanosecond, but a
    // coarse clock may read zero for one row: the test asks for time on some row only).
    let t: Vec<u64> = clock.iter().map(|c| c.load(Ordering::Relaxed)).collect();
    for (j, &tj) in t.iter().enumerate() {
        assert!(
            rows[j] || tj == 0,
            "{what}: row {j}, which no patch covers, timed"
        );
    }
    assert!(
        !rows.contains(&true) || t.iter().any(|&tj| tj > 0),
        "{what}: the covered rows are timed"
    );
    (bare, true)
}

/// Every instruction-set level this CPU runs computes the generic build's stencils,
/// patches and interpolated velocities, bit for bit, for every kernel.
#[test]
fn every_instruction_set_gives_the_same_bits() {
    let g = grid();
    let l = box_len(&g);
    let (x_lo, y_lo) = g.origin_m;
    let h = g.ny as f64 * g.dx_m;
    let mut rng = Rng(4242);
    // More than one block of 64 each: one set across the seam and the y edges, wider than
    // the box (folded when spread), and one inside the box (not folded).
    let mut points = |x0: f64, x1: f64, y0: f64, y1: f64| -> Vec<[f64; 2]> {
        (0..150)
            .map(|_| [rng.range(x0, x1), rng.range(y0, y1)])
            .collect()
    };
    let folded = points(
        x_lo - 0.2 * l,
        x_lo + 0.9 * l,
        y_lo - 2.0 * g.dx_m,
        y_lo + h + 2.0 * g.dx_m,
    );
    let inside = points(
        x_lo + 0.1 * l,
        x_lo + 0.6 * l,
        y_lo + 2.0 * g.dx_m,
        y_lo + h - 3.0 * g.dx_m,
    );
    let forces: Vec<[f64; 2]> = (0..150)
        .map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)])
        .collect();
    let ux: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
    let uy: Vec<f64> = (0..g.nodes()).map(|_| rng.range(-1.0, 1.0)).collect();
    let run = |simd: Simd, k: Kernel, pts: &[[f64; 2]]| {
        let mut st = Vec::new();
        stencils_simd(simd, k, &g, pts, &mut st);
        let mut patch = Patch::default();
        spread_patch_simd(simd, &mut patch, &g, &st, &forces, 0.7);
        let mut vel = vec![[0.0; 2]; pts.len()];
        interpolate_stencils_simd(simd, &g, &ux, &uy, &st, &mut vel);
        let bits = |v: &[[f64; 2]]| -> Vec<u64> {
            v.iter()
                .flat_map(|e| [e[0].to_bits(), e[1].to_bits()])
                .collect()
        };
        let weights: Vec<u64> = st
            .iter()
            .flat_map(|s| s.wx.iter().chain(&s.wy).map(|w| w.to_bits()))
            .collect();
        let support: Vec<(i64, i32, u8)> = st.iter().map(|s| (s.col, s.row, s.len)).collect();
        let shape = (patch.i0, patch.j0, patch.width, patch.height);
        (shape, weights, support, bits(&patch.f), bits(&vel))
    };
    let levels = [Simd::Avx2, Simd::Avx512];
    for k in Kernel::all() {
        for (pts, wide) in [(&folded, true), (&inside, false)] {
            let generic = run(Simd::Generic, k, pts);
            assert_eq!(generic.0.2 == g.nx, wide, "folded patches span the box");
            for &simd in levels.iter().filter(|&&s| s <= Simd::detected()) {
                assert!(run(simd, k, pts) == generic, "{} {}", k.name(), simd.name());
            }
        }
    }
}
