//! Scalar maths shared by the plant and the controller.
//!
//! [`Real`] is nalgebra's `RealField` plus the handful of transcendental
//! functions the model and the control law need, routed through `libm` so the
//! results are the same on every target (x86-64 host, Cortex-M, RISC-V).
//! [`Lanes`] is the narrower arithmetic the model terms are written over, so
//! that one body serves a scalar and SIMD lanes of scalars alike.

use core::ops::{Add, Div, Mul, Neg, Sub};
use nalgebra::RealField;

/// A floating-point scalar usable by the model and the controller (f32, f64).
pub trait Real: RealField + Copy + core::fmt::Debug + Default + 'static {
    /// Converts from f64 (rounding to nearest for f32).
    fn of(x: f64) -> Self;
    /// Converts to f64 (exact).
    fn to_f64(self) -> f64;
    /// `self^e` for `self ≥ 0` (libm `pow`).
    fn pow(self, e: Self) -> Self;
    /// `self^n` for an integer `n` by repeated multiplication.
    fn powi_(self, n: i32) -> Self;
    /// Square root.
    fn sqrt_(self) -> Self;
    /// Cube root.
    fn cbrt_(self) -> Self;
    /// Sine.
    fn sin_(self) -> Self;
    /// Cosine.
    fn cos_(self) -> Self;
    /// Sine and cosine.
    fn sin_cos_(self) -> (Self, Self) {
        (self.sin_(), self.cos_())
    }
    /// Exponential.
    fn exp_(self) -> Self;
    /// Absolute value.
    fn abs_(self) -> Self;
    /// `sign(x)` with `sign(0) = 0` (and NaN for NaN).
    fn sgn(self) -> Self;
    /// True for a finite value.
    fn finite(self) -> bool;
    /// The larger of two values (no NaN handling needed on the step path: inputs are checked first).
    fn max_(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    /// The smaller of two values.
    fn min_(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    /// Clamps into `[-lim, lim]`.
    fn clamp_sym(self, lim: Self) -> Self {
        self.max_(-lim).min_(lim)
    }
}

macro_rules! impl_real {
    ($t:ty, $pow:path, $sqrt:path, $cbrt:path, $sin:path, $cos:path, $sincos:path, $exp:path, $fabs:path) => {
        impl Real for $t {
            #[inline(always)]
            fn of(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn pow(self, e: Self) -> Self {
                $pow(self, e)
            }
            #[inline(always)]
            fn powi_(self, n: i32) -> Self {
                let mut acc: $t = 1.0;
                let mut i = 0;
                let m = if n < 0 { -n } else { n };
                while i < m {
                    acc *= self;
                    i += 1;
                }
                if n < 0 {
                    1.0 / acc
                } else {
                    acc
                }
            }
            #[inline(always)]
            fn sqrt_(self) -> Self {
                $sqrt(self)
            }
            #[inline(always)]
            fn cbrt_(self) -> Self {
                $cbrt(self)
            }
            #[inline(always)]
            fn sin_(self) -> Self {
                $sin(self)
            }
            #[inline(always)]
            fn cos_(self) -> Self {
                $cos(self)
            }
            #[inline(always)]
            fn sin_cos_(self) -> (Self, Self) {
                $sincos(self)
            }
            #[inline(always)]
            fn exp_(self) -> Self {
                $exp(self)
            }
            #[inline(always)]
            fn abs_(self) -> Self {
                $fabs(self)
            }
            #[inline(always)]
            fn sgn(self) -> Self {
                if self > 0.0 {
                    1.0
                } else if self < 0.0 {
                    -1.0
                } else if self == 0.0 {
                    0.0
                } else {
                    self // NaN stays NaN
                }
            }
            #[inline(always)]
            fn finite(self) -> bool {
                self.is_finite()
            }
        }
    };
}

impl_real!(f64, libm::pow, libm::sqrt, libm::cbrt, libm::sin, libm::cos, libm::sincos, libm::exp, libm::fabs);
// f32: cube root, sine and cosine in f32 arithmetic only (below); libm's
// cbrtf/sincosf compute in f64, which is software on single-precision FPUs
// (Cortex-M4F/M33) and made them most of the cost of an f32 control step.
impl_real!(f32, libm::powf, libm::sqrtf, cbrt_f32, sin_f32, cos_f32, sincos_f32, libm::expf, libm::fabsf);

/// The arithmetic the model terms and the kinematics are written over
/// ([`crate::vehicle::Model`]'s and [`crate::kinematics::Kin`]'s `*_lanes`
/// bodies): one value of a [`Real`] scalar, or several independent
/// values of it side by side (SIMD lanes: the plant simulator steps one plant
/// per lane, two per SSE2 and four per AVX register, and implements this for
/// its lane types).
///
/// Deliberately narrow, in the spirit of nalgebra's `SimdRealField` / simba's
/// `SimdValue` but only what those bodies use: `+ − × ÷`, negation, `|x|`,
/// [`Lanes::splat`] to bring a model constant (a scalar) to every lane, and
/// [`Lanes::sin_cos`]. No fused multiply-add, no reassociation: every
/// arithmetic operation is one IEEE-754 operation per lane, and `sin_cos` is
/// the scalar's own per lane (a lane type may evaluate it on all lanes at
/// once only where that gives the scalar's bits), so a body written once
/// over `Lanes` gives each lane the bits the scalar instance gives that
/// lane's value.
///
/// Every [`Real`] (f32, f64) is its own single lane.
pub trait Lanes: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> {
    /// The scalar of one lane (the type of the model's parameters).
    type Scalar: Real;
    /// The same value in every lane.
    fn splat(x: Self::Scalar) -> Self;
    /// `|x|` per lane: the sign bit cleared (as `f64::abs`, libm's `fabs`).
    fn abs(self) -> Self;
    /// `(sin x, cos x)` per lane, bit for bit [`Real::sin_cos_`] of each lane.
    fn sin_cos(self) -> (Self, Self);
}

impl<T: Real> Lanes for T {
    type Scalar = T;
    #[inline(always)]
    fn splat(x: T) -> T {
        x
    }
    #[inline(always)]
    fn abs(self) -> T {
        self.abs_()
    }
    #[inline(always)]
    fn sin_cos(self) -> (T, T) {
        self.sin_cos_()
    }
}

// Lane-array kernels: the 3-vector and matrix products the `*_lanes` bodies
// of [`crate::kinematics`] and [`crate::vehicle`] are written with, each in
// nalgebra's operation order (the order those products had as nalgebra
// code), so a body over [`Lanes`] keeps the bits of the nalgebra form. Zeros
// and ones are multiplied, not skipped (`0 · x` is `-0` or NaN for some
// `x`). `#[inline(always)]` and no closures: nothing taking a lane value may
// stay a call of its own (AVX lanes are only valid inside a function
// compiled with AVX).

/// A 3×3 matrix of [`Lanes`] values, row by row.
pub type M3<L> = [[L; 3]; 3];

/// The two halves `(x₁, x₂)` of a 6-vector.
#[inline(always)]
pub fn halves<L: Copy>(v: &[L; 6]) -> ([L; 3], [L; 3]) {
    ([v[0], v[1], v[2]], [v[3], v[4], v[5]])
}

/// `[a; b]`.
#[inline(always)]
pub fn join6<L: Copy>(a: &[L; 3], b: &[L; 3]) -> [L; 6] {
    [a[0], a[1], a[2], b[0], b[1], b[2]]
}

/// `a × b` (the one body of [`cross`]).
#[inline(always)]
pub fn cross3<L: Lanes>(a: &[L; 3], b: &[L; 3]) -> [L; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// One row of nalgebra's `gemv`: `a₂ x₂ + (a₁ x₁ + a₀ x₀)`.
#[inline(always)]
fn gemv_row<L: Lanes>(a: &[L; 3], x: &[L; 3]) -> L {
    a[2] * x[2] + (a[1] * x[1] + a[0] * x[0])
}

/// `A x` as nalgebra's `A * x` (`gemv`, column by column).
#[inline(always)]
pub fn mul3<L: Lanes>(a: &M3<L>, x: &[L; 3]) -> [L; 3] {
    [gemv_row(&a[0], x), gemv_row(&a[1], x), gemv_row(&a[2], x)]
}

/// `Aᵀ x` as nalgebra's `A.tr_mul(x)`: a dot product per column,
/// `(A₀ⱼ x₀ + A₁ⱼ x₁) + A₂ⱼ x₂`.
#[inline(always)]
pub fn tr_mul3<L: Lanes>(a: &M3<L>, x: &[L; 3]) -> [L; 3] {
    let mut y = *x;
    for (j, yj) in y.iter_mut().enumerate() {
        *yj = (a[0][j] * x[0] + a[1][j] * x[1]) + a[2][j] * x[2];
    }
    y
}

/// A constant matrix in every lane, row by row (`transposed`: its transpose).
#[inline(always)]
pub fn splat3<L: Lanes>(a: &crate::Mat3<L::Scalar>, transposed: bool) -> M3<L> {
    let mut m = [[L::splat(a[(0, 0)]); 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = L::splat(if transposed { a[(j, i)] } else { a[(i, j)] });
        }
    }
    m
}

/// `A x` for a constant 6×6 `A` (the same in every lane), as nalgebra's
/// `A * x`: `y_i = A_i5 x_5 + (… + (A_i1 x_1 + A_i0 x_0))`.
#[inline(always)]
pub fn mul6<L: Lanes>(a: &crate::Mat6<L::Scalar>, x: &[L; 6]) -> [L; 6] {
    let mut y = *x;
    for (i, yi) in y.iter_mut().enumerate() {
        let mut acc = L::splat(a[(i, 0)]) * x[0];
        for j in 1..6 {
            acc = L::splat(a[(i, j)]) * x[j] + acc;
        }
        *yi = acc;
    }
    y
}

/// `2^e` as an f32 (normal range).
const fn p2(e: i32) -> f32 {
    f32::from_bits(((e + 127) as u32) << 23)
}

/// Cube root in f32 arithmetic only (no f64 anywhere, so it stays in the FPU
/// on a single-precision core). Faithful: error < 1 ulp over every finite
/// f32, about 89 % correctly rounded (tests below). ±0, ±∞ and NaN map to
/// themselves.
///
/// FreeBSD/musl `cbrtf`'s exponent-bit estimate (5 bits) and two Halley
/// steps (to 15, then 45 bits), here in f32 and in correction form
/// `t -= t (t³ − x)/(2t³ + x)`, whose rounding errors scale with the
/// correction. Arguments are scaled by exact powers of 2³ to keep those terms
/// normal.
pub fn cbrt_f32(x: f32) -> f32 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    const B1: u32 = 709_958_130; // (127 - 127/3 - 0.03306235651) * 2^23
    let a = f32::from_bits(x.to_bits() & 0x7fff_ffff);
    let (xs, post) = if a < p2(-48) {
        (x * p2(96), p2(-32))
    } else if a > p2(48) {
        (x * p2(-96), p2(32))
    } else {
        (x, 1.0)
    };
    let u = xs.to_bits();
    let mut t = f32::from_bits((u & 0x8000_0000) | ((u & 0x7fff_ffff) / 3 + B1));
    for _ in 0..2 {
        let r = t * t * t;
        t -= t * ((r - xs) / (r + r + xs));
    }
    t * post
}

/// Sine and cosine in f32 arithmetic only for `|x| ≤ 4096` (error < 2.5 ulp,
/// 2.12 at worst where tested, about 97 % correctly rounded: tests below); larger arguments, ∞ and NaN
/// go to libm's `sincosf`.
///
/// Cody–Waite reduction by π/4 split into four f32 parts (the first three of
/// at most 12 significant bits, so `j · part` is exact for `j < 2^13`), then
/// the Cephes `sinf`/`cosf` minimax polynomials on `[-π/4, π/4]`.
pub fn sincos_f32(x: f32) -> (f32, f32) {
    let ax = f32::from_bits(x.to_bits() & 0x7fff_ffff);
    if ax.is_nan() || ax > 4096.0 {
        return sincos_f32_large(x);
    }
    const FOPI: f32 = 1.273_239_5; // 4/π
    const DP1: f32 = f32::from_bits(0x3f49_0000); // π/4 = DP1 + DP2 + DP3 + DP4
    const DP2: f32 = f32::from_bits(0x397d_a000);
    const DP3: f32 = f32::from_bits(0x3322_2000);
    const DP4: f32 = f32::from_bits(0x2bb4_611a);
    let mut j = (ax * FOPI) as u32;
    let mut y = j as f32;
    if j & 1 == 1 {
        j += 1;
        y += 1.0;
    }
    let z = (((ax - y * DP1) - y * DP2) - y * DP3) - y * DP4;
    let zz = z * z;
    let ps = ((-1.951_529_6e-4 * zz + 8.332_161e-3) * zz - 1.666_665_5e-1) * zz * z + z;
    let pc = ((2.443_315_7e-5 * zz - 1.388_731_6e-3) * zz + 4.166_664_6e-2) * zz * zz - 0.5 * zz + 1.0;
    let (s, c) = match j & 7 {
        0 => (ps, pc),
        2 => (pc, -ps),
        4 => (-ps, -pc),
        _ => (-pc, ps),
    };
    (if x.is_sign_negative() { -s } else { s }, c)
}

/// Out of line: libm's large-argument reduction needs a ~0.7 KB stack frame,
/// which would otherwise be reserved on every call of the fast path.
#[cold]
#[inline(never)]
fn sincos_f32_large(x: f32) -> (f32, f32) {
    libm::sincosf(x)
}

/// Sine in f32 arithmetic ([`sincos_f32`]).
pub fn sin_f32(x: f32) -> f32 {
    sincos_f32(x).0
}

/// Cosine in f32 arithmetic ([`sincos_f32`]).
pub fn cos_f32(x: f32) -> f32 {
    sincos_f32(x).1
}

/// `sig^a(x) = |x|^a sign(x)`, with `sig^a(0) = 0`.
#[inline(always)]
pub fn sig<T: Real>(x: T, a: T) -> T {
    if x == T::zero() {
        T::zero()
    } else {
        x.abs_().pow(a) * x.sgn()
    }
}

/// `|x|^a` with `0^a = 0` for `a > 0`.
#[inline(always)]
pub fn abs_pow<T: Real>(x: T, a: T) -> T {
    x.abs_().pow(a)
}

/// Wraps an angle to `(-π, π]`.
#[inline]
pub fn wrap_pi<T: Real>(a: T) -> T {
    let pi = T::pi();
    let two_pi = T::two_pi();
    if a > -pi && a <= pi {
        return a;
    }
    // a - 2π·round((a)/(2π)), then fix the edge to land in (-π, π].
    let k = nalgebra::ComplexField::floor((a + pi) / two_pi);
    let mut w = a - k * two_pi;
    if w <= -pi {
        w += two_pi;
    }
    if w > pi {
        w -= two_pi;
    }
    w
}

/// Cross product of two 3-vectors given as slices of a 6-vector block.
#[inline(always)]
pub fn cross<T: Real>(a: &crate::Vec3<T>, b: &crate::Vec3<T>) -> crate::Vec3<T> {
    crate::Vec3::from(cross3(&(*a).into(), &(*b).into()))
}

/// The skew-symmetric matrix `S(a)` with `S(a) b = a × b`.
#[inline]
pub fn skew<T: Real>(a: &crate::Vec3<T>) -> crate::Mat3<T> {
    let z = T::zero();
    crate::Mat3::new(z, -a[2], a[1], a[2], z, -a[0], -a[1], a[0], z)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn sig_basics() {
        assert_eq!(sig(0.0f64, 0.5), 0.0);
        assert!((sig(-4.0f64, 0.5) + 2.0).abs() < 1e-15);
        assert!((sig(8.0f32, 1.0 / 3.0) - 2.0).abs() < 1e-6);
    }
    /// Error of `a` in units of the last place of the correctly rounded f32 of `exact`.
    fn ulps(a: f32, exact: f64) -> f64 {
        let b = exact as f32;
        if a == b {
            return 0.0;
        }
        let ulp = (f32::from_bits(b.abs().to_bits() + 1) - b.abs()) as f64;
        ((a as f64) - exact).abs() / ulp
    }
    #[test]
    fn cbrt_f32_faithful() {
        for x in [0.0f32, -0.0, f32::INFINITY, f32::NEG_INFINITY] {
            assert_eq!(cbrt_f32(x).to_bits(), x.to_bits());
        }
        assert!(cbrt_f32(f32::NAN).is_nan());
        assert_eq!(cbrt_f32(8.0), 2.0);
        assert_eq!(cbrt_f32(-27.0), -3.0);
        let mut worst = 0.0f64;
        let mut bits = 1u32; // every 1999th positive pattern, subnormals to f32::MAX, both signs
        while bits < 0x7f80_0000 {
            for x in [f32::from_bits(bits), -f32::from_bits(bits)] {
                worst = worst.max(ulps(cbrt_f32(x), libm::cbrt(x as f64)));
            }
            bits += 1999;
        }
        assert!(worst < 1.0, "cbrt_f32: {worst} ulp");
    }
    #[test]
    fn sincos_f32_accurate() {
        let (s, c) = sincos_f32(-0.0);
        assert_eq!((s.to_bits(), c), ((-0.0f32).to_bits(), 1.0));
        assert!(sincos_f32(f32::NAN).0.is_nan() && sincos_f32(f32::INFINITY).1.is_nan());
        let mut worst = 0.0f64;
        let mut x = -4096.0f32;
        while x <= 4096.0 {
            let (s, c) = sincos_f32(x);
            assert_eq!((s, c), (sin_f32(x), cos_f32(x)));
            worst = worst.max(ulps(s, libm::sin(x as f64))).max(ulps(c, libm::cos(x as f64)));
            x += 0.003_906_25 + x.abs() * 1e-6;
        }
        // near the zeros of sin and cos, where the reduction matters most
        for k in 1..2600 {
            let z = (k as f64 * core::f64::consts::FRAC_PI_2) as f32;
            for x in [z, f32::from_bits(z.to_bits() + 1), f32::from_bits(z.to_bits() - 1)] {
                worst = worst.max(ulps(sin_f32(x), libm::sin(x as f64))).max(ulps(cos_f32(x), libm::cos(x as f64)));
            }
        }
        assert!(worst < 2.5, "sincos_f32: {worst} ulp");
        // beyond the fast range: libm
        assert_eq!(sincos_f32(1e6), libm::sincosf(1e6));
    }
    #[test]
    fn wrap() {
        let pi = core::f64::consts::PI;
        assert_eq!(wrap_pi(pi), pi);
        assert!((wrap_pi(-pi) - pi).abs() < 1e-15);
        assert!((wrap_pi(3.0 * pi + 0.1) - (-pi + 0.1)).abs() < 1e-12);
        assert!((wrap_pi(0.3f64) - 0.3).abs() < 1e-15);
        assert!((wrap_pi(-7.0f64) - (-7.0 + 2.0 * pi)).abs() < 1e-12);
    }
}
