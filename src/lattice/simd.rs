//! Which instruction set the stream-collide kernels, and the immersed-boundary kernels
//! (membrane forces, stencils, spreading, interpolation), are compiled for, chosen once per
//! process.
//!
//! The kernels are plain Rust that LLVM auto-vectorises; each is compiled three times (no
//! target features, AVX2 + FMA, AVX-512) and the widest the CPU has runs. All three compute
//! the same numbers to the last bit: the arithmetic is element-wise, `mul_add` is always
//! fused, and nothing is reassociated.
//!
//! `RBCFLOW_SIMD=generic|avx2|avx512` caps the choice (for A/B timing, or on CPUs where
//! 512-bit code lowers the clock); a level the CPU lacks falls back to the best it has.

use std::sync::OnceLock;

/// An instruction-set level for the kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// Whatever the build target allows (SSE2 on x86-64).
    Generic,
    /// AVX2 and FMA: 256-bit vectors.
    Avx2,
    /// AVX-512 F/VL/DQ with AVX2 and FMA: 512-bit vectors.
    Avx512,
}

impl Simd {
    pub fn name(self) -> &'static str {
        match self {
            Simd::Generic => "generic",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }

    /// The best level this CPU runs.
    pub fn detected() -> Simd {
        static DETECTED: OnceLock<Simd> = OnceLock::new();
        *DETECTED.get_or_init(Self::probe)
    }

    fn probe() -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            let has = |f: &[bool]| f.iter().all(|&b| b);
            let avx2 = has(&[
                std::is_x86_feature_detected!("avx2"),
                std::is_x86_feature_detected!("fma"),
            ]);
            let avx512 = avx2
                && has(&[
                    std::is_x86_feature_detected!("avx512f"),
                    std::is_x86_feature_detected!("avx512vl"),
                    std::is_x86_feature_detected!("avx512dq"),
                ]);
            if avx512 {
                return Simd::Avx512;
            }
            if avx2 {
                return Simd::Avx2;
            }
        }
        Simd::Generic
    }

    /// The level the kernels use: the detected one, capped by `RBCFLOW_SIMD` if set.
    pub fn active() -> Simd {
        static ACTIVE: OnceLock<Simd> = OnceLock::new();
        *ACTIVE.get_or_init(|| {
            let cap = std::env::var("RBCFLOW_SIMD").ok().and_then(|v| parse(&v));
            let best = Simd::detected();
            cap.map_or(best, |c| c.min(best))
        })
    }
}

fn parse(v: &str) -> Option<Simd> {
    match v.trim().to_ascii_lowercase().as_str() {
        "generic" | "scalar" => Some(Simd::Generic),
        "avx2" => Some(Simd::Avx2),
        "avx512" => Some(Simd::Avx512),
        _ => None,
    }
}

/// Define `$name_simd(simd, args..)`, which runs `$inner(args..)` compiled for `simd`.
///
/// The generated function has one body per level: a `#[target_feature]` copy for AVX2 and
/// one for AVX-512, so that `$inner` (which must be `#[inline(always)]`) is vectorised for
/// each.
macro_rules! dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident<$($g:ident: $b:path),*>($($a:ident: $t:ty),*) $(-> $r:ty)? => $inner:path) => {
        $(#[$m])*
        #[inline]
        $vis fn $name<$($g: $b),*>(simd: $crate::lattice::simd::Simd, $($a: $t),*) $(-> $r)? {
            #[cfg(target_arch = "x86_64")]
            {
                // Whatever the caller passes, never above what this CPU runs.
                let simd = simd.min($crate::lattice::simd::Simd::detected());
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2<$($g: $b),*>($($a: $t),*) $(-> $r)? {
                    $inner($($a),*)
                }
                #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
                unsafe fn avx512<$($g: $b),*>($($a: $t),*) $(-> $r)? {
                    $inner($($a),*)
                }
                match simd {
                    // SAFETY: `simd` is capped at the detected level just above.
                    $crate::lattice::simd::Simd::Avx512 => return unsafe { avx512($($a),*) },
                    $crate::lattice::simd::Simd::Avx2 => return unsafe { avx2($($a),*) },
                    $crate::lattice::simd::Simd::Generic => {}
                }
            }
            let _ = simd;
            $inner($($a),*)
        }
    };
}
pub(crate) use dispatch;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_parse_and_order() {
        assert_eq!(parse("AVX512"), Some(Simd::Avx512));
        assert_eq!(parse(" avx2 "), Some(Simd::Avx2));
        assert_eq!(parse("scalar"), Some(Simd::Generic));
        assert_eq!(parse("sse9"), None);
        assert!(Simd::Generic < Simd::Avx2 && Simd::Avx2 < Simd::Avx512);
        assert!(Simd::active() <= Simd::detected());
    }
}
