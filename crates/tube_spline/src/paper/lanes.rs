//! The SIMD register that holds one row of a block (`W` interleaved
//! components), with the handful of operations the step kernel needs.
//!
//! [`Portable`] works everywhere; on x86-64 the step dispatches at run time
//! to AVX2+FMA registers (`__m256d` for 4 lanes, `__m128d` for 2, FMA on
//! `f64` for 1). The x86 types are only ever built inside the
//! `#[target_feature(enable = "avx2,fma")]` kernel, after detection.

/// One row of `W` lanes.
pub(crate) trait Lane<const W: usize>: Copy {
    fn zero() -> Self;
    fn splat(x: f64) -> Self;
    fn load(r: &[f64; W]) -> Self;
    fn store(self, r: &mut [f64; W]);
    /// `a * b + c`.
    fn madd(a: Self, b: Self, c: Self) -> Self;
    /// `c - a * b`.
    fn nmadd(a: Self, b: Self, c: Self) -> Self;
    fn add(a: Self, b: Self) -> Self;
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
    fn add(a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|l| a.0[l] + b.0[l]))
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
    #[derive(Clone, Copy)]
    pub(crate) struct F64x2(__m128d);
    #[derive(Clone, Copy)]
    pub(crate) struct F64x1(f64);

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
        fn add(a: Self, b: Self) -> Self {
            Self(unsafe { _mm256_add_pd(a.0, b.0) })
        }
        #[inline(always)]
        fn mul(a: Self, b: Self) -> Self {
            Self(unsafe { _mm256_mul_pd(a.0, b.0) })
        }
    }

    impl Lane<2> for F64x2 {
        #[inline(always)]
        fn zero() -> Self {
            Self(unsafe { _mm_setzero_pd() })
        }
        #[inline(always)]
        fn splat(x: f64) -> Self {
            Self(unsafe { _mm_set1_pd(x) })
        }
        #[inline(always)]
        fn load(r: &[f64; 2]) -> Self {
            Self(unsafe { _mm_loadu_pd(r.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, r: &mut [f64; 2]) {
            unsafe { _mm_storeu_pd(r.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn madd(a: Self, b: Self, c: Self) -> Self {
            Self(unsafe { _mm_fmadd_pd(a.0, b.0, c.0) })
        }
        #[inline(always)]
        fn nmadd(a: Self, b: Self, c: Self) -> Self {
            Self(unsafe { _mm_fnmadd_pd(a.0, b.0, c.0) })
        }
        #[inline(always)]
        fn add(a: Self, b: Self) -> Self {
            Self(unsafe { _mm_add_pd(a.0, b.0) })
        }
        #[inline(always)]
        fn mul(a: Self, b: Self) -> Self {
            Self(unsafe { _mm_mul_pd(a.0, b.0) })
        }
    }

    impl Lane<1> for F64x1 {
        #[inline(always)]
        fn zero() -> Self {
            Self(0.0)
        }
        #[inline(always)]
        fn splat(x: f64) -> Self {
            Self(x)
        }
        #[inline(always)]
        fn load(r: &[f64; 1]) -> Self {
            Self(r[0])
        }
        #[inline(always)]
        fn store(self, r: &mut [f64; 1]) {
            r[0] = self.0;
        }
        #[inline(always)]
        fn madd(a: Self, b: Self, c: Self) -> Self {
            // Compiles to vfmadd inside the FMA kernel.
            Self(a.0.mul_add(b.0, c.0))
        }
        #[inline(always)]
        fn nmadd(a: Self, b: Self, c: Self) -> Self {
            Self((-a.0).mul_add(b.0, c.0))
        }
        #[inline(always)]
        fn add(a: Self, b: Self) -> Self {
            Self(a.0 + b.0)
        }
        #[inline(always)]
        fn mul(a: Self, b: Self) -> Self {
            Self(a.0 * b.0)
        }
    }
}
