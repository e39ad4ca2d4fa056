//! Scalar maths shared by the plant and the controller.
//!
//! [`Real`] is nalgebra's `RealField` plus the handful of transcendental
//! functions the model and the control law need, routed through `libm` so the
//! results are the same on every target (x86-64 host, Cortex-M, RISC-V).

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
    ($t:ty, $pow:ident, $sqrt:ident, $cbrt:ident, $sin:ident, $cos:ident, $sincos:ident, $exp:ident, $fabs:ident) => {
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
                libm::$pow(self, e)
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
                libm::$sqrt(self)
            }
            #[inline(always)]
            fn cbrt_(self) -> Self {
                libm::$cbrt(self)
            }
            #[inline(always)]
            fn sin_(self) -> Self {
                libm::$sin(self)
            }
            #[inline(always)]
            fn cos_(self) -> Self {
                libm::$cos(self)
            }
            #[inline(always)]
            fn sin_cos_(self) -> (Self, Self) {
                libm::$sincos(self)
            }
            #[inline(always)]
            fn exp_(self) -> Self {
                libm::$exp(self)
            }
            #[inline(always)]
            fn abs_(self) -> Self {
                libm::$fabs(self)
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

impl_real!(f64, pow, sqrt, cbrt, sin, cos, sincos, exp, fabs);
impl_real!(f32, powf, sqrtf, cbrtf, sinf, cosf, sincosf, expf, fabsf);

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
    crate::Vec3::new(
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )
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
