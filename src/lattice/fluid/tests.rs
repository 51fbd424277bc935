//! Tests of the module as a whole (both streaming schemes compute the same bits), and the
//! random lattices the other files' tests share.

use super::{Fluid, StreamPlan, Streaming, UniformForce};
use crate::lattice::{Storage, Trt};

/// A 12 x 10 channel (walls at rows 0 and 9) with a slit one node wide: node (5, 4) has
/// walls both above and below, so each of its two vertical links reads the slot the other
/// writes (fractions 0.7 and 0.85, where the rule reads it). With `bouzidi`, every walled link gets a fraction other than 1/2, those of the
/// seam nodes (whose `x - c_p` wraps in x) too. The state is perturbed at random.
pub(super) fn slit<T: Storage>(
    streaming: Streaming,
    bouzidi: bool,
) -> (Fluid<T>, Vec<Vec<[f64; 9]>>) {
    let (nx, ny) = (12, 10);
    let solid: Vec<bool> = (0..nx * ny)
        .map(|k| {
            let (i, j) = (k % nx, k / nx);
            j == 0 || j == ny - 1 || (i == 5 && (j == 3 || j == 5))
        })
        .collect();
    let plan = StreamPlan::new(&solid, nx, ny);
    let mut seed = 0.1234f64;
    let mut next = || {
        seed = (seed * 9301.0 + 0.49297).fract();
        seed
    };
    let mut fractions = random_fractions(&plan, &mut next);
    // In the slit both links use f*_q(x), the other link's half-way slot (delta > 1/2).
    let k = plan.rows[4].edge.iter().position(|e| e.i == 5).unwrap();
    (fractions[4][k][2], fractions[4][k][4]) = (0.7, 0.85);
    // Pull directions 2 (N) and 4 (S) both come from walls at the slit.
    assert!(
        plan.rows[4]
            .edge
            .iter()
            .any(|e| e.i == 5 && e.walls & 0b10100 == 0b10100)
    );
    let f = random_fluid(
        plan,
        &solid,
        streaming,
        bouzidi.then(|| fractions.clone()),
        next,
    );
    (f, fractions)
}

/// A fraction in (0.05, 0.95) for every walled link of `plan`, 1/2 elsewhere.
pub(super) fn random_fractions(
    plan: &StreamPlan,
    mut next: impl FnMut() -> f64,
) -> Vec<Vec<[f64; 9]>> {
    plan.rows
        .iter()
        .map(|r| {
            r.edge
                .iter()
                .map(|e| {
                    std::array::from_fn(|q| {
                        if q > 0 && e.walls & (1 << q) != 0 {
                            0.05 + 0.9 * next()
                        } else {
                            0.5
                        }
                    })
                })
                .collect()
        })
        .collect()
}

/// A fluid on `plan` (`solid` its mask) with a random state, and Bouzidi walls where
/// `fractions` are given.
pub(super) fn random_fluid<T: Storage>(
    plan: StreamPlan,
    solid: &[bool],
    streaming: Streaming,
    fractions: Option<Vec<Vec<[f64; 9]>>>,
    mut next: impl FnMut() -> f64,
) -> Fluid<T> {
    let mut f = Fluid::<T>::with_streaming(plan, streaming);
    if let Some(fractions) = fractions {
        f.set_link_fractions(fractions);
    }
    for k in (0..solid.len()).filter(|&k| !solid[k]) {
        let (a, b, c) = (next(), next(), next());
        f.set_node(
            k,
            1e-3 * (a - 0.5),
            1e-2 * (b - 0.5),
            1e-2 * (c - 0.5),
            1e-5,
            0.0,
        );
    }
    f
}

/// The bits of the last collision's populations.
pub(super) fn bits<T: Storage>(f: &Fluid<T>) -> Vec<u64> {
    f.populations()
        .iter()
        .map(|x| x.to_f64().to_bits())
        .collect()
}

pub(super) fn advance<T: Storage>(f: &mut Fluid<T>, steps: usize) {
    for _ in 0..steps {
        f.step(
            &Trt::new(0.8, 3.0 / 16.0),
            &UniformForce { fx: 1e-5, fy: 0.0 },
        );
    }
}

/// In place and on two grids, Bouzidi walls give the same populations to the last bit
/// after odd and even step counts, in both precisions, on the seam and in the slit, and
/// they differ from half-way walls.
#[test]
fn bouzidi_on_the_seam_and_in_a_one_node_slit_is_the_same_in_place_and_on_two_grids() {
    fn run<T: Storage>(streaming: Streaming, bouzidi: bool, steps: usize) -> Vec<u64> {
        let (mut f, _) = slit::<T>(streaming, bouzidi);
        advance(&mut f, steps);
        bits(&f)
    }
    for steps in [1, 2, 5, 12] {
        let a = run::<f64>(Streaming::InPlace, true, steps);
        assert_eq!(
            a,
            run::<f64>(Streaming::TwoGrid, true, steps),
            "f64, {steps} steps"
        );
        assert_ne!(a, run::<f64>(Streaming::InPlace, false, steps));
        let a = run::<f32>(Streaming::InPlace, true, steps);
        assert_eq!(
            a,
            run::<f32>(Streaming::TwoGrid, true, steps),
            "f32, {steps} steps"
        );
    }
}
