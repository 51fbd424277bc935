//! The number type the collision arithmetic is written in: `f64` for one node, or [`Lanes`]
//! for four neighbouring nodes at once.
//!
//! The equilibrium, the Guo source and both collision operators are written once, generic over
//! [`Real`]. The streaming kernel runs bulk rows four nodes at a time with `Lanes`, whose
//! element-wise operations the compiler turns into SIMD instructions, and the rest node by
//! node with `f64`. Each lane computes exactly what the scalar code computes, so the two
//! paths agree to the last bit.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// Arithmetic on one value or on a pack of values, lane by lane.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
{
    /// Every lane set to `v`.
    fn splat(v: f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
}

/// Number of nodes in a [`Lanes`] pack.
pub const LANES: usize = 4;

/// Four f64 values operated on lane by lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(align(32))]
pub struct Lanes(pub [f64; LANES]);

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, o: Lanes) -> Lanes {
                Lanes(std::array::from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        Lanes(std::array::from_fn(|l| -self.0[l]))
    }
}

impl AddAssign for Lanes {
    #[inline(always)]
    fn add_assign(&mut self, o: Lanes) {
        for l in 0..LANES {
            self.0[l] += o.0[l];
        }
    }
}

impl Real for Lanes {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; LANES])
    }
}
