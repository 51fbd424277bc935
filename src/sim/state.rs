//! The simulation's state as data: what a checkpoint keeps and what the state digest hashes.

use crate::cells::{CellState, CellSystem};
use crate::fnv::Fnv64;
use crate::lattice::Storage;
use serde::{Deserialize, Serialize};

/// Populations in the run's storage precision (`q * n + idx`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Populations {
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// Everything of a [`super::Simulation`] that changes as it runs (the scene is rebuilt from
/// the case).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SimState {
    pub step: u64,
    /// Fluid mass at t = 0 (for the mass drift).
    pub mass0: f64,
    pub populations: Populations,
    pub cells: Vec<CellState>,
}

/// Hex FNV-1a 64 of the bits of every stored population (in storage order, storage precision)
/// followed by every membrane node position (cells in order, x then y, as f64 bits).
pub fn state_digest<T: Storage>(populations: &[T], cells: Option<&CellSystem>) -> String {
    let mut h = Fnv64::default();
    for p in populations {
        let v = p.to_f64();
        // f32 -> f64 is exact, so hashing the widened value hashes the stored bits.
        h.bytes(&v.to_bits().to_le_bytes());
    }
    if let Some(cs) = cells {
        for c in &cs.cells {
            for p in &c.pos {
                h.bytes(&p[0].to_bits().to_le_bytes());
                h.bytes(&p[1].to_bits().to_le_bytes());
            }
        }
    }
    format!("{:016x}", h.finish())
}
