//! `floor`, `round` and the cosine kernel's `sin_cos` as a few inline instructions.
//!
//! Without SSE4.1 (which the portable x86-64 target does not assume) `f64::floor` and
//! `f64::round` are calls into libm, and the immersed-boundary step makes several per membrane
//! node. These return exactly what the std functions return, for every input.

/// Below this magnitude an f64 can have a fractional part; at and above it, it is an integer.
const INTEGRAL_FROM: f64 = 4_503_599_627_370_496.0; // 2^52

/// `x.floor()`, bit for bit, without branches, so that loops over it vectorise.
///
/// For `|x| < 2^52`, adding and then subtracting `2^52` (with the sign of `x`) rounds `x` to
/// the nearest integer exactly (both results lie where the spacing of f64s is 1 or finer), and
/// that integer is `floor(x)` or one more. NaN, infinities and integral magnitudes pass through.
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    let big = INTEGRAL_FROM.copysign(x);
    let t = (x + big) - big;
    let f = if t > x { t - 1.0 } else { t };
    // floor(-0.0) is -0.0, and a zero result otherwise comes from [0, 1): keep x's sign.
    let f = if f == 0.0 { f.copysign(x) } else { f };
    if x.abs() < INTEGRAL_FROM { f } else { x }
}

/// `x.round()` (half away from zero), bit for bit.
#[inline(always)]
pub fn round(x: f64) -> f64 {
    if x.is_nan() || x.abs() >= INTEGRAL_FROM {
        return x;
    }
    let t = x as i64 as f64;
    let d = x - t; // exact: t and x share their integer part
    let r = if d >= 0.5 {
        t + 1.0
    } else if d <= -0.5 {
        t - 1.0
    } else {
        t
    };
    if r == 0.0 { r.copysign(x) } else { r }
}

/// `i.rem_euclid(n)` as an index, without the integer division when `i` is already in
/// `[-n, 2n)`, which is every membrane node of a cell that has not left the box by more than
/// a box length since its last wrap.
#[inline(always)]
pub fn wrap_index(i: i64, n: usize) -> usize {
    let n_i = n as i64;
    // (No sum or difference here can overflow: i - n_i only for i >= 0, i + n_i only for i < 0.)
    if i >= 0 {
        if i < n_i {
            i as usize
        } else if i - n_i < n_i {
            (i - n_i) as usize
        } else {
            i.rem_euclid(n_i) as usize
        }
    } else if i >= -n_i {
        (i + n_i) as usize
    } else {
        i.rem_euclid(n_i) as usize
    }
}

/// `(sin(pi f / 2), cos(pi f / 2))` for `f` in [0, 1], to within 4e-16 (two ulps), inline: the
/// minimax kernels of fdlibm (`__kernel_sin`, `__kernel_cos`) on `phi = pi/2 (f - 1/2)` in
/// [-pi/4, pi/4], turned by pi/4. The cosine IB kernel calls this twice per membrane node and
/// step; libm's `sincos` is a call with range reduction this argument never needs.
#[inline(always)]
// The coefficients are quoted as fdlibm publishes them.
#[allow(clippy::excessive_precision)]
pub fn sin_cos_half_pi(f: f64) -> (f64, f64) {
    const S: [f64; 6] = [
        -1.666_666_666_666_663_243_48e-1,
        8.333_333_333_322_489_461_24e-3,
        -1.984_126_982_985_794_931_34e-4,
        2.755_731_370_707_006_767_89e-6,
        -2.505_076_025_340_686_341_95e-8,
        1.589_690_995_211_550_102_21e-10,
    ];
    const C: [f64; 6] = [
        4.166_666_666_666_660_190_37e-2,
        -1.388_888_888_887_410_957_49e-3,
        2.480_158_728_947_672_941_78e-5,
        -2.755_731_435_139_066_330_35e-7,
        2.087_572_321_298_174_827_90e-9,
        -1.135_964_755_778_819_482_65e-11,
    ];
    let x = std::f64::consts::FRAC_PI_2 * (f - 0.5);
    let z = x * x;
    let ps = S[0] + z * (S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5]))));
    let s = x + x * z * ps;
    let pc = C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5]))));
    let c = 1.0 - 0.5 * z + z * z * pc;
    let h = std::f64::consts::FRAC_1_SQRT_2;
    ((c + s) * h, (c - s) * h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_index_is_rem_euclid() {
        for n in [1usize, 2, 7, 560, 1 << 62, (1 << 63) - 1] {
            let n_i = n as i64;
            let near = (-3 * n_i.min(1000) - 2..3 * n_i.min(1000) + 2).chain([
                n_i - 1,
                n_i,
                2 * (n_i / 2),
            ]);
            for i in near.chain([i64::MIN, i64::MAX, -1_000_000_007, -n_i, 1 - n_i]) {
                assert_eq!(
                    wrap_index(i, n),
                    i.rem_euclid(n_i) as usize,
                    "i = {i}, n = {n}"
                );
            }
        }
    }

    #[test]
    fn sin_cos_half_pi_matches_std() {
        let mut worst: f64 = 0.0;
        for k in 0..=200_000 {
            let f = k as f64 / 200_000.0;
            let (s, c) = sin_cos_half_pi(f);
            let (s0, c0) = (std::f64::consts::FRAC_PI_2 * f).sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 4e-16, "worst error {worst:e}");
    }

    #[test]
    fn equal_to_std_bit_for_bit() {
        let mut xs = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            1e-300,
            -1e-300,
            0.3,
            -0.3,
            7.0,
            -7.0,
            4503599627370495.5,
            -4503599627370495.5,
            4503599627370495.0,
            -4503599627370495.0,
            2251799813685248.5,
            -2251799813685248.5,
            0.9999999999999999,
            -0.9999999999999999,
            1.0,
            -1.0,
            4503599627370496.0,
            9.1e18,
            -9.3e18,
            1e300,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
        ];
        let mut s = 1u64;
        for _ in 0..100_000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            xs.push((u - 0.5) * 1e4);
            xs.push(f64::from_bits(s)); // any bit pattern
        }
        for x in xs {
            if x.is_nan() {
                assert!(floor(x).is_nan() && round(x).is_nan());
                continue;
            }
            assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "floor {x:e}");
            assert_eq!(round(x).to_bits(), x.round().to_bits(), "round {x:e}");
        }
    }
}
