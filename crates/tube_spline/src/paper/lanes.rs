//! The SIMD register that holds one row of a block (`W` interleaved
//! components), with the handful of operations the step kernel needs.
//!
//! [`Portable`] works everywhere; on x86-64 the step dispatches at run time
//! to AVX2+FMA registers (`__m256d`, four lanes). The x86 types are only ever built inside the
//! `#[target_feature(enable = "avx2,fma")]` kernel, after detection.

/// One row of `W` lanes.
pub(crate) trait Lane<const W: usize>: Copy {
    fn zero() -> Self;
    fn splat(x: f64) -> Self;
    fn load(r: &[f64; W]) -> Self;
    /// `[r0, r1, r0, r1, ...]`.
    fn load_pair(r: &[f64; 2]) -> Self;
    fn store(self, r: &mut [f64; W]);
    /// `a * b + c`.
    fn madd(a: Self, b: Self, c: Self) -> Self;
    /// `c - a * b`.
    fn nmadd(a: Self, b: Self, c: Self) -> Self;
    fn mul(a: Self, b: Self) -> Self;
}

/// Plain `f64` arithmetic, no fused multiply-add (identical on every CPU).
#[derive(Clone, Copy)]
pub(crate) struct Portable<const W: usize>([f64; W]);

impl<const W: usize> Lane<W> for Portable<W> {
    #[inline(always)]
    fn zero() -> Self {
        Self([0.0; W])
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; W])
    }
    #[inline(always)]
    fn load(r: &[f64; W]) -> Self {
        Self(*r)
    }
    #[inline(always)]
    fn load_pair(r: &[f64; 2]) -> Self {
        Self(std::array::from_fn(|l| r[l % 2]))
    }
    #[inline(always)]
    fn store(self, r: &mut [f64; W]) {
        *r = self.0;
    }
    #[inline(always)]
    fn madd(a: Self, b: Self, c: Self) -> Self {
        Self(std::array::from_fn(|l| a.0[l] * b.0[l] + c.0[l]))
    }
    #[inline(always)]
    fn nmadd(a: Self, b: Self, c: Self) -> Self {
        Self(std::array::from_fn(|l| c.0[l] - a.0[l] * b.0[l]))
    }
    #[inline(always)]
    fn mul(a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|l| a.0[l] * b.0[l]))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    //! AVX2 + FMA registers. Every intrinsic here needs those features:
    //! these types are constructed only inside the kernel compiled with
    //! `#[target_feature(enable = "avx2,fma")]`, which runs only after
    //! `is_x86_feature_detected!` said yes, and their methods are inlined
    //! into it.
    use super::Lane;
    use std::arch::x86_64::*;

    #[derive(Clone, Copy)]
    pub(crate) struct F64x4(__m256d);
    impl Lane<4> for F64x4 {
        #[inline(always)]
        fn zero() -> Self {
            // SAFETY (all methods): AVX2 and FMA are available, see the module docs.
            Self(unsafe { _mm256_setzero_pd() })
        }
        #[inline(always)]
        fn splat(x: f64) -> Self {
            Self(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn load(r: &[f64; 4]) -> Self {
            Self(unsafe { _mm256_loadu_pd(r.as_ptr()) })
        }
        #[inline(always)]
        fn load_pair(r: &[f64; 2]) -> Self {
            // [r0, r1, r0, r1]: an unaligned 128-bit load duplicated (LLVM
            // emits one vbroadcastf128).
            Self(unsafe {
                let x = _mm_loadu_pd(r.as_ptr());
                _mm256_set_m128d(x, x)
            })
        }
        #[inline(always)]
        fn store(self, r: &mut [f64; 4]) {
            unsafe { _mm256_storeu_pd(r.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn madd(a: Self, b: Self, c: Self) -> Self {
            Self(unsafe { _mm256_fmadd_pd(a.0, b.0, c.0) })
        }
        #[inline(always)]
        fn nmadd(a: Self, b: Self, c: Self) -> Self {
            Self(unsafe { _mm256_fnmadd_pd(a.0, b.0, c.0) })
        }
        #[inline(always)]
        fn mul(a: Self, b: Self) -> Self {
            Self(unsafe { _mm256_mul_pd(a.0, b.0) })
        }
    }
}
