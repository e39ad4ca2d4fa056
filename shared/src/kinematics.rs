//! Kinematics of SPEC §1: `η̇ = J(η) ν` with ZYX Euler angles (Fossen 2011).
//!
//! [`Kin`] evaluates the trigonometry of one attitude once and then offers
//! every product the model and the control law need (`J ν`, `J⁻¹ η̇`, `Jᵀ x`,
//! `J⁻ᵀ x`, `J̇ ν`) as 3×3 block operations, never forming a 6×6 matrix on
//! the hot path. [`Kin::j`] and [`Kin::j_inv`] give the full matrices for
//! tests and for users.

use crate::{Mat3, Mat6, Real, Vec3, Vec6};

/// Below this `|cos θ|` the Euler-angle kinematics are treated as singular.
pub const SINGULAR_COS_THETA: f64 = 1e-6;

/// The kinematic transform at one attitude `Θ = (φ, θ, ψ)`.
#[derive(Clone, Copy, Debug)]
pub struct Kin<T: Real> {
    /// `R(Θ) = Rz(ψ) Ry(θ) Rx(φ)`, body → Earth linear velocity.
    pub r: Mat3<T>,
    /// `T(Θ)`, body angular rates → Euler-angle rates.
    pub t: Mat3<T>,
    /// `T(Θ)⁻¹` (analytic; defined for every attitude).
    pub t_inv: Mat3<T>,
    /// `sin φ`.
    pub sphi: T,
    /// `cos φ`.
    pub cphi: T,
    /// `sin θ`.
    pub sth: T,
    /// `cos θ`.
    pub cth: T,
}

impl<T: Real> Kin<T> {
    /// Evaluates the transform at the attitude of pose `eta`.
    ///
    /// Returns `None` when `|cos θ| < 1e-6` (SPEC §1: `J` is singular there).
    #[inline]
    pub fn new(eta: &Vec6<T>) -> Option<Self> {
        let (sphi, cphi) = eta[3].sin_cos_();
        let (sth, cth) = eta[4].sin_cos_();
        if cth.abs_() < T::of(SINGULAR_COS_THETA) {
            return None;
        }
        let (spsi, cpsi) = eta[5].sin_cos_();
        Some(Self::from_trig(sphi, cphi, sth, cth, spsi, cpsi))
    }

    /// Builds the transform from precomputed sines and cosines.
    #[inline]
    pub fn from_trig(sphi: T, cphi: T, sth: T, cth: T, spsi: T, cpsi: T) -> Self {
        let z = T::zero();
        let o = T::one();
        let r = Mat3::new(
            cpsi * cth,
            -spsi * cphi + cpsi * sth * sphi,
            spsi * sphi + cpsi * cphi * sth,
            spsi * cth,
            cpsi * cphi + sphi * sth * spsi,
            -cpsi * sphi + sth * spsi * cphi,
            -sth,
            cth * sphi,
            cth * cphi,
        );
        let tth = sth / cth;
        let t = Mat3::new(o, sphi * tth, cphi * tth, z, cphi, -sphi, z, sphi / cth, cphi / cth);
        let t_inv = Mat3::new(o, z, -sth, z, cphi, cth * sphi, z, -sphi, cth * cphi);
        Self { r, t, t_inv, sphi, cphi, sth, cth }
    }

    /// `η̇ = J ν`.
    #[inline]
    pub fn j_mul(&self, nu: &Vec6<T>) -> Vec6<T> {
        join(self.r * top(nu), self.t * bot(nu))
    }

    /// `ν = J⁻¹ η̇`.
    #[inline]
    pub fn j_inv_mul(&self, eta_dot: &Vec6<T>) -> Vec6<T> {
        join(self.r.tr_mul(&top(eta_dot)), self.t_inv * bot(eta_dot))
    }

    /// `Jᵀ x`.
    #[inline]
    pub fn jt_mul(&self, x: &Vec6<T>) -> Vec6<T> {
        join(self.r.tr_mul(&top(x)), self.t.tr_mul(&bot(x)))
    }

    /// `J⁻ᵀ x`.
    #[inline]
    pub fn j_inv_t_mul(&self, x: &Vec6<T>) -> Vec6<T> {
        join(self.r * top(x), self.t_inv.tr_mul(&bot(x)))
    }

    /// `J̇ ν` (SPEC §1): top `R S(ν2) ν1`, bottom `(φ̇ ∂T/∂φ + θ̇ ∂T/∂θ) ν2`.
    #[inline]
    pub fn jdot_nu(&self, nu: &Vec6<T>) -> Vec6<T> {
        let nu1 = top(nu);
        let nu2 = bot(nu);
        let up = self.r * crate::math::cross(&nu2, &nu1);
        let eul_rate = self.t * nu2;
        let (phid, thd) = (eul_rate[0], eul_rate[1]);
        let (s, c, st, ct) = (self.sphi, self.cphi, self.sth, self.cth);
        let z = T::zero();
        let tt = st / ct;
        let c2 = ct * ct;
        let dphi = Mat3::new(z, c * tt, -s * tt, z, -s, -c, z, c / ct, -s / ct);
        let dth = Mat3::new(z, s / c2, c / c2, z, z, z, z, s * st / c2, c * st / c2);
        let down = (dphi * phid + dth * thd) * nu2;
        join(up, down)
    }

    /// The full `J(η)` (6×6), for tests and diagnostics.
    pub fn j(&self) -> Mat6<T> {
        let mut m = Mat6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.t);
        m
    }

    /// The full `J(η)⁻¹` (6×6), for tests and diagnostics.
    pub fn j_inv(&self) -> Mat6<T> {
        let mut m = Mat6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r.transpose());
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.t_inv);
        m
    }
}

/// Upper (linear) half of a 6-vector.
#[inline(always)]
pub fn top<T: Real>(v: &Vec6<T>) -> Vec3<T> {
    Vec3::new(v[0], v[1], v[2])
}

/// Lower (angular) half of a 6-vector.
#[inline(always)]
pub fn bot<T: Real>(v: &Vec6<T>) -> Vec3<T> {
    Vec3::new(v[3], v[4], v[5])
}

/// Joins two 3-vectors into a 6-vector.
#[inline(always)]
pub fn join<T: Real>(a: Vec3<T>, b: Vec3<T>) -> Vec6<T> {
    Vec6::new(a[0], a[1], a[2], b[0], b[1], b[2])
}
