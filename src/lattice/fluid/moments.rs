//! The macroscopic fields of the current state (density deviation and force-corrected
//! velocity) and the total mass.

use super::Fluid;
use crate::lattice::node::{BodyForce, RowTask};
use crate::lattice::precision::Storage;
use crate::lattice::stencil::{CX, CY, Q};
use rayon::prelude::*;

/// Macroscopic fields in lattice units, row-major, zero on solid nodes.
#[derive(Clone, Debug)]
pub struct Moments {
    /// Density deviation `rho - 1`.
    pub drho: Vec<f64>,
    /// Force-corrected velocity.
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
}

impl Moments {
    pub fn zeros(n: usize) -> Self {
        Moments {
            drho: vec![0.0; n],
            ux: vec![0.0; n],
            uy: vec![0.0; n],
        }
    }
}

impl<T: Storage> Fluid<T> {
    /// Density deviation and force-corrected velocity of the current state.
    ///
    /// The stored post-collision momentum is `rho u + F/2` (BGK and TRT alike), so
    /// `u = (sum_q c_q g*_q - F/2) / rho`.
    pub fn moments<F: BodyForce>(&self, force: &F, out: &mut Moments) {
        let nx = self.plan.nx;
        out.drho
            .par_chunks_mut(nx)
            .zip(out.ux.par_chunks_mut(nx))
            .zip(out.uy.par_chunks_mut(nx))
            .enumerate()
            .for_each(|(j, ((dr, ux), uy))| {
                dr.fill(0.0);
                ux.fill(0.0);
                uy.fill(0.0);
                let task = MomentsRow {
                    fluid: self,
                    j,
                    out: (dr, ux, uy),
                };
                force.with_row(j, task);
            });
    }

    /// Total mass, `sum over fluid nodes of rho`, summed row by row in a fixed order.
    pub fn total_mass(&self) -> f64 {
        let per_row: Vec<f64> = (0..self.plan.ny)
            .into_par_iter()
            .map(|j| {
                let mut sum = 0.0;
                self.visit_row(j, |i, walls| {
                    sum += 1.0
                        + (0..Q)
                            .map(|q| self.post(q, i, j, walls).to_f64())
                            .sum::<f64>();
                });
                sum
            })
            .collect();
        per_row.iter().sum()
    }
}

/// One row of [`Fluid::moments`], run on the force that row reads.
struct MomentsRow<'a, T: Storage> {
    fluid: &'a Fluid<T>,
    j: usize,
    /// The row's density deviation and velocity.
    out: (&'a mut [f64], &'a mut [f64], &'a mut [f64]),
}

impl<T: Storage> RowTask for MomentsRow<'_, T> {
    type Out = ();
    fn run<F: BodyForce>(self, force: &F) {
        let MomentsRow { fluid, j, out } = self;
        let (dr, ux, uy) = out;
        let nx = fluid.plan.nx;
        fluid.visit_row(j, |i, walls| {
            let idx = j * nx + i;
            let (mut d, mut jx, mut jy) = (0.0, 0.0, 0.0);
            for q in 0..Q {
                let gq = fluid.post(q, i, j, walls).to_f64();
                d += gq;
                jx += CX[q] as f64 * gq;
                jy += CY[q] as f64 * gq;
            }
            let (fx, fy) = force.at(idx);
            let rho = 1.0 + d;
            dr[i] = d;
            ux[i] = (jx - 0.5 * fx) / rho;
            uy[i] = (jy - 0.5 * fy) / rho;
        });
    }
}
