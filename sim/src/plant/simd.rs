//! The lane types of [`super::lanes`]: two plants per SSE2 register
//! ([`F64x2`], every x86-64 CPU) and four per AVX register ([`F64x4`], used
//! only after the CPU says it has AVX), each a plain array elsewhere.
//!
//! Only IEEE-754 element operations are used (add, sub, mul, div, sign bit
//! flips), so a lane's results are the same bits as the scalar `f64`
//! operations on it, on every machine and for every lane width.

use super::lanes::Lane;
use core::ops::{Add, Div, Mul, Neg, Sub};
use shared::math::Lanes;

/// `2⁻²⁷√2 ≤ |x| ≤ π/4` (by the high word, as libm tests it): where libm's
/// `sincos(x)` is `(k_sin(x, 0, 0), k_cos(x, 0))` with no argument
/// reduction. Roll and pitch, and the yaw of the built-in cases, live there.
#[inline(always)]
pub fn kernel_range(x: f64) -> bool {
    let ix = ((x.to_bits() >> 32) as u32) & 0x7fff_ffff;
    (0x3e46_a09e..=0x3fe9_21fb).contains(&ix)
}

/// libm's `sincos` on lane values all in [`kernel_range`], every lane at
/// once: the fdlibm kernels `__kernel_sin(x, 0, 0)` and `__kernel_cos(x, 0)`
/// (Sun Microsystems, 1993, freely redistributable; the coefficients are
/// fdlibm's), operation for operation as libm evaluates them.
/// `lanes::tests::vector_sincos_is_libm_bit_for_bit` compares it with libm.
#[inline(always)]
pub fn sincos_kernel<L: Lanes<Scalar = f64>>(x: L) -> (L, L) {
    const S1: f64 = f64::from_bits(0xBFC5_5555_5555_5549);
    const S2: f64 = f64::from_bits(0x3F81_1111_1110_F8A6);
    const S3: f64 = f64::from_bits(0xBF2A_01A0_19C1_61D5);
    const S4: f64 = f64::from_bits(0x3EC7_1DE3_57B1_FE7D);
    const S5: f64 = f64::from_bits(0xBE5A_E5E6_8A2B_9CEB);
    const S6: f64 = f64::from_bits(0x3DE5_D93A_5ACF_D57C);
    const C1: f64 = f64::from_bits(0x3FA5_5555_5555_554C);
    const C2: f64 = f64::from_bits(0xBF56_C16C_16C1_5177);
    const C3: f64 = f64::from_bits(0x3EFA_01A0_19CB_1590);
    const C4: f64 = f64::from_bits(0xBE92_7E4F_809C_52AD);
    const C5: f64 = f64::from_bits(0x3E21_EE9E_BDB4_B1C4);
    const C6: f64 = f64::from_bits(0xBDA8_FAE9_BE88_38D4);
    let c = L::splat;
    let z = x * x;
    let w = z * z;
    // __kernel_sin(x, 0, 0)
    let r = (c(S2) + z * (c(S3) + z * c(S4))) + z * w * (c(S5) + z * c(S6));
    let v = z * x;
    let sin = x + v * (c(S1) + z * r);
    // __kernel_cos(x, 0)
    let r = z * (c(C1) + z * (c(C2) + z * c(C3))) + w * w * (c(C4) + z * (c(C5) + z * c(C6)));
    let hz = c(0.5) * z;
    let w = c(1.0) - hz;
    let cos = w + (((c(1.0) - w) - hz) + (z * r - x * c(0.0)));
    (sin, cos)
}

macro_rules! lane_type {
    ($name:ident, $n:literal, $imp:ident, $doc:literal) => {
        #[doc = $doc]
        #[derive(Clone, Copy, Debug)]
        pub struct $name($imp::V);

        impl $name {
            /// The lanes.
            #[inline(always)]
            pub fn to_array(self) -> [f64; $n] {
                $imp::to_array(self.0)
            }
            /// From lanes.
            #[inline(always)]
            pub fn from_array(a: [f64; $n]) -> Self {
                Self($imp::from_array(a))
            }
        }

        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                Self($imp::add(self.0, o.0))
            }
        }
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                Self($imp::sub(self.0, o.0))
            }
        }
        impl Mul for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                Self($imp::mul(self.0, o.0))
            }
        }
        impl Div for $name {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                Self($imp::div(self.0, o.0))
            }
        }
        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                Self($imp::neg(self.0))
            }
        }

        impl Lanes for $name {
            type Scalar = f64;
            #[inline(always)]
            fn splat(v: f64) -> Self {
                Self($imp::splat(v))
            }
            #[inline(always)]
            fn abs(self) -> Self {
                Self($imp::abs(self.0))
            }
            /// The vector kernel when every lane is in its range, else libm per lane.
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                let a = self.to_array();
                if a.iter().all(|&x| kernel_range(x)) {
                    return sincos_kernel(self);
                }
                let (mut s, mut c) = ([0.0; $n], [0.0; $n]);
                for i in 0..$n {
                    (s[i], c[i]) = libm::sincos(a[i]);
                }
                (Self::from_array(s), Self::from_array(c))
            }
        }

        impl Lane for $name {
            const WIDTH: usize = $n;
            #[inline(always)]
            fn from_fn(f: impl Fn(usize) -> f64) -> Self {
                Self::from_array(core::array::from_fn(f))
            }
            #[inline(always)]
            fn each(self, mut f: impl FnMut(usize, f64)) {
                for (i, v) in self.to_array().into_iter().enumerate() {
                    f(i, v);
                }
            }
        }
    };
}

lane_type!(F64x2, 2, imp2, "Two plants' values: one SSE2 register on x86-64 (SSE2 is part of its baseline), two `f64` elsewhere.");
lane_type!(
    F64x4,
    4,
    imp4,
    "Four plants' values: one AVX register on x86-64, four `f64` elsewhere. On x86-64 only code compiled with AVX enabled may use it ([`super::lanes::step_all`] checks the CPU first)."
);

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)] // SSE2 intrinsics; see SAFETY
mod imp2 {
    // SAFETY (every `unsafe` below): SSE2 is part of the x86-64 baseline
    // (every x86-64 target enables it); no intrinsic here touches memory.
    use core::arch::x86_64::*;
    pub type V = __m128d;
    #[inline(always)]
    pub fn splat(v: f64) -> V {
        unsafe { _mm_set1_pd(v) }
    }
    #[inline(always)]
    pub fn add(a: V, b: V) -> V {
        unsafe { _mm_add_pd(a, b) }
    }
    #[inline(always)]
    pub fn sub(a: V, b: V) -> V {
        unsafe { _mm_sub_pd(a, b) }
    }
    #[inline(always)]
    pub fn mul(a: V, b: V) -> V {
        unsafe { _mm_mul_pd(a, b) }
    }
    #[inline(always)]
    pub fn div(a: V, b: V) -> V {
        unsafe { _mm_div_pd(a, b) }
    }
    #[inline(always)]
    pub fn neg(a: V) -> V {
        unsafe { _mm_xor_pd(a, _mm_set1_pd(-0.0)) }
    }
    #[inline(always)]
    pub fn abs(a: V) -> V {
        unsafe { _mm_andnot_pd(_mm_set1_pd(-0.0), a) }
    }
    #[inline(always)]
    pub fn to_array(a: V) -> [f64; 2] {
        unsafe { [_mm_cvtsd_f64(a), _mm_cvtsd_f64(_mm_unpackhi_pd(a, a))] }
    }
    #[inline(always)]
    pub fn from_array(a: [f64; 2]) -> V {
        unsafe { _mm_set_pd(a[1], a[0]) }
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)] // AVX intrinsics; see SAFETY
mod imp4 {
    // SAFETY (every `unsafe` below): these are only reached from inside
    // `lanes::step_avx`, a `#[target_feature(enable = "avx")]` function that
    // `lanes::step_all` calls only after `is_x86_feature_detected!("avx")`;
    // everything here is `#[inline(always)]` into it. No intrinsic here
    // touches memory.
    use core::arch::x86_64::*;
    pub type V = __m256d;
    #[inline(always)]
    pub fn splat(v: f64) -> V {
        unsafe { _mm256_set1_pd(v) }
    }
    #[inline(always)]
    pub fn add(a: V, b: V) -> V {
        unsafe { _mm256_add_pd(a, b) }
    }
    #[inline(always)]
    pub fn sub(a: V, b: V) -> V {
        unsafe { _mm256_sub_pd(a, b) }
    }
    #[inline(always)]
    pub fn mul(a: V, b: V) -> V {
        unsafe { _mm256_mul_pd(a, b) }
    }
    #[inline(always)]
    pub fn div(a: V, b: V) -> V {
        unsafe { _mm256_div_pd(a, b) }
    }
    #[inline(always)]
    pub fn neg(a: V) -> V {
        unsafe { _mm256_xor_pd(a, _mm256_set1_pd(-0.0)) }
    }
    #[inline(always)]
    pub fn abs(a: V) -> V {
        unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), a) }
    }
    #[inline(always)]
    pub fn to_array(a: V) -> [f64; 4] {
        unsafe {
            let (lo, hi) = (_mm256_castpd256_pd128(a), _mm256_extractf128_pd::<1>(a));
            [_mm_cvtsd_f64(lo), _mm_cvtsd_f64(_mm_unpackhi_pd(lo, lo)), _mm_cvtsd_f64(hi), _mm_cvtsd_f64(_mm_unpackhi_pd(hi, hi))]
        }
    }
    #[inline(always)]
    pub fn from_array(a: [f64; 4]) -> V {
        unsafe { _mm256_set_pd(a[3], a[2], a[1], a[0]) }
    }
}

macro_rules! plain_imp {
    ($name:ident, $n:literal) => {
        #[cfg(not(target_arch = "x86_64"))]
        mod $name {
            pub type V = [f64; $n];
            #[inline(always)]
            pub fn splat(v: f64) -> V {
                [v; $n]
            }
            #[inline(always)]
            pub fn add(a: V, b: V) -> V {
                core::array::from_fn(|i| a[i] + b[i])
            }
            #[inline(always)]
            pub fn sub(a: V, b: V) -> V {
                core::array::from_fn(|i| a[i] - b[i])
            }
            #[inline(always)]
            pub fn mul(a: V, b: V) -> V {
                core::array::from_fn(|i| a[i] * b[i])
            }
            #[inline(always)]
            pub fn div(a: V, b: V) -> V {
                core::array::from_fn(|i| a[i] / b[i])
            }
            #[inline(always)]
            pub fn neg(a: V) -> V {
                a.map(|x| -x)
            }
            #[inline(always)]
            pub fn abs(a: V) -> V {
                a.map(f64::abs)
            }
            #[inline(always)]
            pub fn to_array(a: V) -> V {
                a
            }
            #[inline(always)]
            pub fn from_array(a: V) -> V {
                a
            }
        }
    };
}
plain_imp!(imp2, 2);
plain_imp!(imp4, 4);
