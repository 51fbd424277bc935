//! Fused in-place steps (temporal blocking): how many steps [`Fluid::advance`] fuses, the row
//! blocks it tiles, and the tiled sweep itself.

use super::in_place_step::InPlaceStep;
use super::{Fluid, NoVelocity};
use crate::lattice::collision::Collision;
use crate::lattice::node::BodyForce;
use crate::lattice::precision::Storage;
use rayon::prelude::*;

/// How many in-place steps [`Fluid::advance`] fuses at most, unless `RBCFLOW_FUSED_STEPS`
/// says otherwise: [`FUSED_STEPS`] for a lattice whose populations exceed
/// [`CACHED_BYTES`], two below that.
pub const FUSED_STEPS: usize = 4;

/// Population bytes up to which a lattice counts as cache-resident (a laptop's last-level
/// cache). There the rows come from the caches whatever the order, and fusing four steps
/// measured slower than two (`box_560x160` in f32: about 1000 MLUPS against 1100-1150, and
/// 1060-1135 unfused), while from memory it is the faster (`channel_2048`).
pub const CACHED_BYTES: usize = 16 << 20;

/// The contiguous blocks of rows that [`Fluid::fused_steps_in_place`] tiles for `levels`
/// steps: a few per thread, so that a block with more fluid than the others does not hold
/// the pass up, and at least `max(8, 2 levels)` rows each (fewer blocks where the box has
/// too few rows), so that the boundaries' rows, updated out of order, are few.
fn row_blocks(ny: usize, threads: usize, levels: usize) -> Vec<std::ops::Range<usize>> {
    let count = (4 * threads.max(1)).min(ny / (2 * levels).max(8)).max(1);
    (0..count)
        .map(|b| b * ny / count..(b + 1) * ny / count)
        .collect()
}

/// The most steps [`Fluid::advance`] fuses for populations of `bytes` unless the fluid says
/// otherwise: `RBCFLOW_FUSED_STEPS` where set, else [`FUSED_STEPS`] or two ([`CACHED_BYTES`]).
fn default_fused_depth(bytes: usize) -> usize {
    static SET: std::sync::OnceLock<Option<usize>> = std::sync::OnceLock::new();
    let set = SET.get_or_init(|| {
        std::env::var("RBCFLOW_FUSED_STEPS")
            .ok()
            .and_then(|v| v.parse().ok())
            .filter(|&k| k >= 1)
    });
    set.unwrap_or(if bytes > CACHED_BYTES { FUSED_STEPS } else { 2 })
}

impl<T: Storage> Fluid<T> {
    /// How many steps [`Fluid::advance`] fuses at most in the current thread pool:
    /// [`Fluid::set_fused_steps`]'s, else `RBCFLOW_FUSED_STEPS`, else by the lattice's size;
    /// 1 (none) on two grids, and where the lattice has too few rows to give every thread a
    /// block (`row_blocks`), as single steps keep them all busy.
    pub fn fused_depth(&self) -> usize {
        self.fused_plan().0
    }

    /// [`Fluid::fused_depth`] and, where it is more than 1, the row blocks its groups tile.
    fn fused_plan(&self) -> (usize, Vec<std::ops::Range<usize>>) {
        if self.layout.is_none() {
            return (1, Vec::new());
        }
        let most = self
            .fused_steps
            .unwrap_or_else(|| default_fused_depth(self.bytes()));
        let threads = rayon::current_num_threads();
        let blocks = if most > 1 {
            row_blocks(self.plan.ny, threads, most)
        } else {
            Vec::new()
        };
        if blocks.len() < threads {
            return (1, Vec::new());
        }
        (most, blocks)
    }

    /// Advance `n` time steps under a force that does not change between them, handing no
    /// velocities out (the cell-free step). In place, groups of up to
    /// [`Fluid::fused_depth`] steps run fused (temporal blocking,
    /// `Fluid::fused_steps_in_place`), the last group taking what is left; the populations
    /// are the same to the last bit as `n` calls of [`Fluid::step`].
    pub fn advance<C: Collision, F: BodyForce>(&mut self, coll: &C, force: &F, n: u64) {
        let (most, blocks) = self.fused_plan();
        let mut left = n;
        while left > 0 {
            let k = left.min(most as u64);
            if k > 1 {
                self.fused_steps_in_place(coll, force, k as usize, &blocks);
            } else {
                self.step(coll, force);
            }
            left -= k;
        }
    }

    /// `levels` AA-pattern steps in one sweep over the rows (temporal blocking): step m + 1
    /// of row j runs as soon as step m has updated rows j - 1, j and j + 1, while they are
    /// still in the cache, so each row comes in from memory once per `levels` steps.
    ///
    /// That order is enough: in either kind of step node x touches only slots of its own row
    /// and the rows next to it (the odd step's slot q at `x + c_q`), and only its own slots,
    /// and the nodes that own a slot of row j's in the step before or after lie in rows
    /// j - 1 ..= j + 1. So step m + 1 of row j must follow step m of rows j - 1 ..= j + 1, and
    /// nothing else is ordered. Interpolated walls keep their per-row work: each row's task
    /// does it for its own links before and after its update ([`Fluid::step_in_place`]),
    /// and their inputs (the half-way slot, `f*_p(x - c_p)` and the saved `f*_q(x)`) are the
    /// step's own by then. Rows never wrap in y.
    ///
    /// In parallel, the rows are cut into contiguous blocks of at least `2 (levels - 1)` rows
    /// and the steps tiled in two passes. The first pass sweeps each block from its bottom
    /// row up, running step m on the rows at least m rows inside the block (a trapezoid
    /// shrinking by one row at each end per step); the second fills, at each boundary
    /// between blocks, the inverted trapezoid left over (step m on the m rows either side),
    /// step by step. The box's own bottom and top are boundaries with nothing beyond.
    /// Every node computes what a single step computes, so neither the blocks nor the thread
    /// count change a bit.
    fn fused_steps_in_place<C: Collision, F: BodyForce>(
        &mut self,
        coll: &C,
        force: &F,
        levels: usize,
        blocks: &[std::ops::Range<usize>],
    ) {
        let ny = self.plan.ny;
        // The tiling's premise, checked once per group: contiguous blocks from row 0 to the
        // top, each long enough that the inverted trapezoids of its two ends do not meet.
        assert!(
            blocks.first().is_some_and(|b| b.start == 0)
                && blocks.last().is_some_and(|b| b.end == ny)
                && blocks.windows(2).all(|w| w[0].end == w[1].start)
                && blocks.iter().all(|b| b.len() >= 2 * (levels - 1)),
            "row blocks {blocks:?} do not tile {ny} rows for {levels} fused steps"
        );
        let start = self.prepare_in_place();
        let (plan, steps) = self.in_place_steps(start);
        let steps: Vec<InPlaceStep<'_, T>> = (0..levels).map(|m| steps.level(m)).collect();
        let rows = &plan.rows;
        let vel = &NoVelocity;
        let update = |m: usize, j: usize| steps[m].row(j, &rows[j], coll, force, vel);
        // Step m of a block's first pass covers its rows a + m ..= b - 1 - m, except at the
        // box's bottom and top, where no inverted trapezoid is filled in.
        let inner = |b: &std::ops::Range<usize>, m: usize| {
            let lo = if b.start == 0 { 0 } else { b.start + m };
            let hi = if b.end == ny { ny } else { b.end - m };
            lo..hi
        };
        blocks.par_iter().with_max_len(1).for_each(|b| {
            // Row sweep t: step m updates row t - m, one row behind step m - 1.
            for t in b.start..b.end + levels {
                for m in (0..levels).filter(|&m| t >= m) {
                    if inner(b, m).contains(&(t - m)) {
                        update(m, t - m);
                    }
                }
            }
        });
        // The boundary at each block's start (none at the box's bottom): step m on rows
        // start - m .. start + m.
        blocks[1..].par_iter().with_max_len(1).for_each(|b| {
            for m in 1..levels {
                for j in b.start - m..b.start + m {
                    update(m, j);
                }
            }
        });
        self.links.kept_fresh = !self.links.delta.is_empty();
        self.layout = Some(start.after(levels));
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{advance, bits, random_fluid, random_fractions, slit};
    use super::super::{Fluid, StreamPlan, Streaming, UniformForce};
    use crate::lattice::{Storage, Trt};

    /// Fused in-place steps leave the populations of single steps to the last bit: two to
    /// eight steps at a time, from either layout, for step counts that leave a remainder,
    /// with Bouzidi and half-way walls (pillars, one on the seam, and a slit one node wide),
    /// in f64 and f32, in pools of one, two, three and eight threads, and in blocks of the
    /// fewest rows allowed and more.
    #[test]
    fn fused_steps_equal_single_steps_bit_for_bit() {
        use super::row_blocks;
        let (nx, ny) = (24, 64);
        let solid: Vec<bool> = (0..nx * ny)
            .map(|k| {
                let (i, j) = ((k % nx) as f64, (k / nx) as f64);
                let near = |x: f64, y: f64, r: f64| {
                    let dx = (i - x).abs().min(nx as f64 - (i - x).abs());
                    dx * dx + (j - y) * (j - y) <= r * r
                };
                j == 0.0
                    || j == (ny - 1) as f64
                    || near(6.0, 10.0, 3.0)
                    || near(17.3, 22.6, 4.2)
                    || near(0.5, 31.0, 2.5)
                    || near(11.0, 47.5, 3.5)
                    || (i == 12.0 && (j == 4.0 || j == 6.0))
            })
            .collect();
        type Blocks = [std::ops::Range<usize>];
        let run = |precision32: bool,
                   bouzidi: bool,
                   (before, steps): (usize, usize),
                   fused: Option<(usize, &Blocks)>|
         -> Vec<u64> {
            fn go<T: Storage>(
                solid: &[bool],
                (nx, ny): (usize, usize),
                bouzidi: bool,
                (before, steps): (usize, usize),
                fused: Option<(usize, &Blocks)>,
            ) -> Vec<u64> {
                let plan = StreamPlan::new(solid, nx, ny);
                let mut seed = 0.4321f64;
                let mut next = move || {
                    seed = (seed * 9301.0 + 0.49297).fract();
                    seed
                };
                let fractions = random_fractions(&plan, &mut next);
                let mut f = random_fluid::<T>(
                    plan,
                    solid,
                    Streaming::InPlace,
                    bouzidi.then_some(fractions),
                    next,
                );
                let coll = Trt::new(0.8, 3.0 / 16.0);
                let force = UniformForce { fx: 1e-5, fy: 0.0 };
                advance(&mut f, before);
                match fused {
                    None => advance(&mut f, steps),
                    Some((levels, blocks)) => {
                        for _ in 0..steps / levels {
                            f.fused_steps_in_place(&coll, &force, levels, blocks);
                        }
                        advance(&mut f, steps % levels);
                    }
                }
                bits(&f)
            }
            if precision32 {
                go::<f32>(&solid, (nx, ny), bouzidi, (before, steps), fused)
            } else {
                go::<f64>(&solid, (nx, ny), bouzidi, (before, steps), fused)
            }
        };
        let mut compared = 0;
        let pools = [1, 2, 3, 8];
        for levels in 2..=8 {
            // Blocks of the fewest rows the tiling allows, and longer ones.
            let least = 2 * (levels - 1);
            let mut tight = Vec::new();
            for (k, len) in [least, least + 1, least, least.max(9)]
                .into_iter()
                .cycle()
                .enumerate()
            {
                let at = tight.last().map_or(0, |b: &std::ops::Range<usize>| b.end);
                if at + len + least > ny || k > 8 {
                    tight.push(at..ny);
                    break;
                }
                tight.push(at..at + len);
            }
            assert!(tight.len() >= 4 && tight.iter().all(|b| b.len() >= least));
            for bouzidi in [true, false] {
                for start in [
                    (0, levels),
                    (1, levels),
                    (0, 2 * levels + 1),
                    (1, 3 * levels - 1),
                ] {
                    let what = format!("{levels} levels, Bouzidi {bouzidi}, {start:?}");
                    for f32 in [false, true] {
                        let want = run(f32, bouzidi, start, None);
                        let got = run(f32, bouzidi, start, Some((levels, &tight)));
                        assert!(want == got, "{what}, f32 {f32}, blocks {tight:?}");
                        for threads in pools {
                            let pool = rayon::ThreadPoolBuilder::new()
                                .num_threads(threads)
                                .build()
                                .unwrap();
                            let got = pool.install(|| {
                                let blocks = row_blocks(ny, threads, levels);
                                assert!(blocks.len() > 1);
                                run(f32, bouzidi, start, Some((levels, &blocks)))
                            });
                            assert!(want == got, "{what}, f32 {f32}, {threads} threads");
                            compared += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(compared, 7 * 2 * 4 * 2 * pools.len());
    }

    /// [`Fluid::advance`] leaves the bits of single steps for every count up to two fused
    /// groups and a remainder: on the slit (one block, one thread), and on a channel with a
    /// pillar large enough for the default of four fused steps, with Bouzidi walls, in f64
    /// and f32, in pools of two and three threads. Without `RBCFLOW_FUSED_STEPS`, the depth
    /// is two on the slit and `FUSED_STEPS` on the channel.
    #[test]
    fn advance_equals_single_steps() {
        use super::{CACHED_BYTES, FUSED_STEPS};
        let coll = Trt::new(0.8, 3.0 / 16.0);
        let force = UniformForce { fx: 1e-5, fy: 0.0 };
        let (nx, ny) = (512, 480);
        let solid: Vec<bool> = (0..nx * ny)
            .map(|k| {
                let (i, j) = ((k % nx) as f64, (k / nx) as f64);
                j == 0.0 || j == (ny - 1) as f64 || (i - 200.0).hypot(j - 170.0) < 40.0
            })
            .collect();
        fn large<T: Storage>(solid: &[bool], (nx, ny): (usize, usize)) -> Fluid<T> {
            let mut seed = 0.77f64;
            let mut next = move || {
                seed = (seed * 9301.0 + 0.49297).fract();
                seed
            };
            let plan = StreamPlan::new(solid, nx, ny);
            let fractions = random_fractions(&plan, &mut next);
            random_fluid::<T>(plan, solid, Streaming::InPlace, Some(fractions), next)
        }
        fn same<T: Storage>(mut one: Fluid<T>, mut all: Fluid<T>, n: usize, depth: usize) {
            let coll = Trt::new(0.8, 3.0 / 16.0);
            let force = UniformForce { fx: 1e-5, fy: 0.0 };
            all.set_fused_steps(Some(depth));
            advance(&mut one, n);
            all.advance(&coll, &force, n as u64);
            assert!(bits(&one) == bits(&all), "{n} steps, depth {depth}");
        }
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        if std::env::var_os("RBCFLOW_FUSED_STEPS").is_none() {
            let slit = slit::<f64>(Streaming::InPlace, true).0;
            assert!(slit.bytes() <= CACHED_BYTES);
            assert_eq!(one_thread.install(|| slit.fused_depth()), 2);
            let big = large::<f64>(&solid, (nx, ny));
            assert!(big.bytes() > CACHED_BYTES && big.fused_depth() == FUSED_STEPS);
        }
        for n in 0..=(2 * FUSED_STEPS + 1) {
            one_thread.install(|| {
                let (a, b) = (
                    slit::<f64>(Streaming::InPlace, true),
                    slit(Streaming::InPlace, true),
                );
                same::<f64>(a.0, b.0, n, 2);
            });
        }
        for threads in [2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                for n in [2, 3, FUSED_STEPS, FUSED_STEPS + 2, 2 * FUSED_STEPS + 1] {
                    same::<f64>(
                        large(&solid, (nx, ny)),
                        large(&solid, (nx, ny)),
                        n,
                        FUSED_STEPS,
                    );
                }
                let n = FUSED_STEPS + 3;
                same::<f32>(
                    large(&solid, (nx, ny)),
                    large(&solid, (nx, ny)),
                    n,
                    FUSED_STEPS,
                );
            });
        }
        // Too few rows for every thread's block: single steps, the same bits.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| {
            assert_eq!(slit::<f64>(Streaming::InPlace, true).0.fused_depth(), 1);
            let (mut one, mut all) = (
                slit::<f64>(Streaming::InPlace, true).0,
                slit::<f64>(Streaming::InPlace, true).0,
            );
            advance(&mut one, 5);
            all.advance(&coll, &force, 5);
            assert!(one.populations() == all.populations());
        });
    }
}
