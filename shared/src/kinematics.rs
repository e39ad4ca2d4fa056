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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::tests::{fnv, Draw};

    /// FNV-1a over the bits of every product of [`Kin`] (`J`, `J⁻¹`, `J ν`,
    /// `J⁻¹ x`, `Jᵀ x`, `J⁻ᵀ x`, `J̇ ν`, `Rᵀ v` as the top of `J⁻¹ [v; 0]`)
    /// at many attitudes, past ±π and near the pitch singularity, with zeros
    /// of both signs (f32 widened exactly to f64 first).
    fn kin_hash<T: Real>() -> u64 {
        let mut h = fnv::START;
        let mut r = Draw(5);
        let mut singular = 0;
        for k in 0..6000 {
            let pitch = if k % 16 == 0 { core::f64::consts::FRAC_PI_2 + r.value(1e-5) } else { r.value(1.5) };
            let eta = Vec6::from(core::array::from_fn(|i| T::of(if i == 4 { pitch } else { r.value(if i < 3 { 50.0 } else { 4.0 }) })));
            let nu = Vec6::from(core::array::from_fn(|i| T::of(r.value(if i < 3 { 3.0 } else { 2.0 }))));
            let x = Vec6::from(core::array::from_fn(|_| T::of(r.value(100.0))));
            let Some(kin) = Kin::new(&eta) else {
                singular += 1;
                continue;
            };
            for m in [kin.j(), kin.j_inv()] {
                fnv::eat(&mut h, m.iter().copied());
            }
            let v = Vec6::new(x[0], x[1], x[2], T::zero(), T::zero(), T::zero());
            for p in [kin.j_mul(&nu), kin.j_inv_mul(&x), kin.jt_mul(&x), kin.j_inv_t_mul(&x), kin.jdot_nu(&nu), kin.j_inv_mul(&v)] {
                fnv::eat(&mut h, p.iter().copied());
            }
        }
        assert!(singular > 50, "the draws reach the pitch singularity ({singular})");
        h
    }

    /// The kinematics' bits in f64 and f32 (the MCU's controller), pinned on
    /// the code before they were written once over [`Lanes`] (branch hc at
    /// d272658, where `Kin` was nalgebra code and the plant's lanes had their
    /// own `J ν` and `Rᵀ v_c`).
    #[test]
    fn the_kinematics_keep_their_bits() {
        let (h64, h32) = (kin_hash::<f64>(), kin_hash::<f32>());
        assert_eq!((h64, h32), (0x56d9_e242_80d3_db58, 0x6fd4_95ed_cf2d_1d08), "f64 {h64:#018x}, f32 {h32:#018x}");
    }
}
