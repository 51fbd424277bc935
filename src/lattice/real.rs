//! The number type the collision arithmetic is written in: a [`Scalar`] (`f64`, or `f32` for
//! the bulk of f32 runs) for one node, or [`Lanes`] for four neighbouring f64 nodes at once.
//!
//! The equilibrium, the Guo source and both collision operators are written once, generic over
//! [`Real`]. The streaming kernel's bulk loops are plain per-node code in the storage's
//! [`Scalar`], which the compiler vectorises; other combinations run packs of `Lanes`; wall
//! and seam nodes run node by node in `f64`. Each lane computes exactly what the scalar code
//! computes, so the f64 paths agree to the last bit.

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

    /// `self * a + b` with one rounding (fused multiply-add). The kernel is compiled with
    /// the FMA instructions enabled where the CPU has them; elsewhere this is the (exact,
    /// slower) library `fma`, so every machine computes the same bits.
    fn mul_add(self, a: Self, b: Self) -> Self;
}

/// A plain floating-point number the kernel can compute in: `f64`, or `f32` for runs that
/// store `f32` populations (the bulk arithmetic then runs at twice the SIMD width).
pub trait Scalar: Real {
    fn of(v: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl Scalar for f64 {
    #[inline(always)]
    fn of(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Scalar for f32 {
    #[inline(always)]
    fn of(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl Real for f32 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f32::mul_add(self, a, b)
    }
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
}

/// Number of nodes in a [`Lanes`] pack.
pub const LANES: usize = 4;

/// `[f(0), f(1), f(2), f(3)]`, spelled out: `std::array::from_fn` is not always inlined in
/// the hot loop, and a call per lane there costs a quarter of the step.
#[inline(always)]
pub fn map_lanes<T>(mut f: impl FnMut(usize) -> T) -> [T; LANES] {
    [f(0), f(1), f(2), f(3)]
}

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
                let (a, b) = (self.0, o.0);
                Lanes([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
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
        let a = self.0;
        Lanes([-a[0], -a[1], -a[2], -a[3]])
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
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        let (x, y, z) = (self.0, a.0, b.0);
        Lanes(map_lanes(|l| x[l].mul_add(y[l], z[l])))
    }
}
