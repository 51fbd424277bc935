//! Storage precision of the populations. f64 runs compute in f64. f32 runs store f32 and
//! compute the bulk collisions in f32 too (twice the SIMD width; the stored values are
//! rounded to f32 at every step anyway); wall and seam nodes, moments and observables are
//! computed in f64 for both.

use super::real::Scalar;
use serde::{Deserialize, Serialize};

/// Which floating-point type stores the populations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
    /// Bytes per stored population.
    pub fn bytes(self) -> usize {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }
}

/// A population storage type.
pub trait Storage: Copy + Send + Sync + Default + 'static {
    const PRECISION: Precision;
    /// What the bulk collision computes in: the storage type itself. Rows' wall and seam
    /// nodes, moments and observables always compute in f64.
    type Calc: Scalar;
    fn to_calc(self) -> Self::Calc;
    fn from_calc(v: Self::Calc) -> Self;
    fn to_f64(self) -> f64;
    fn from_f64(v: f64) -> Self;
}

impl Storage for f64 {
    const PRECISION: Precision = Precision::F64;
    type Calc = f64;
    #[inline(always)]
    fn to_calc(self) -> f64 {
        self
    }
    #[inline(always)]
    fn from_calc(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
}

impl Storage for f32 {
    const PRECISION: Precision = Precision::F32;
    type Calc = f32;
    #[inline(always)]
    fn to_calc(self) -> f32 {
        self
    }
    #[inline(always)]
    fn from_calc(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}
