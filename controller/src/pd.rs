//! The baseline law (not in the paper): PD on the tracking errors with the
//! nominal model as feedforward (computed torque), the same allocation `B⁺`
//! and saturation as eq. (26), and no observer — what a reader would try
//! first, to show what the FTESO and the sliding mode buy.
//!
//! ```text
//! a       = η̈_d − K_d ė − K_p e                         (per axis, 1/s², 1/s)
//! Jᵀ τ_η  = M̂ J⁻¹ (a − J̇ν) + n̂                          (= τ_η = M̂_η a + Ĥ)
//! u       = clamp(B⁺ Jᵀ τ_η, ±u_max)                     (crate::law::allocate)
//! ```
//!
//! With the model exact and no disturbance the error obeys
//! `ë + K_d ė + K_p e = 0`; the gains of the `pd` row ([`PD_GAINS`]) put both
//! poles at `−2 rad/s` (`K_p = ω²`, `K_d = 2ζω`, `ω = 2 rad/s`, `ζ = 1`):
//! critically damped, ten times slower than the 10 ms control period allows
//! and, on Case 1, below the thrust limit except in the first second. A
//! constant disturbance `d` (an acceleration in `η`) leaves the offset
//! `e = −d / K_p` — the error the observer's `d̂` removes in the other rows.

use shared::kinematics::Kin;
use shared::vehicle::Model;
use shared::{Real, Vec6};

/// The PD gains of a `pd` row (the same on the six axes of `η`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdGains {
    /// `K_p` (1/s²).
    pub kp: f64,
    /// `K_d` (1/s).
    pub kd: f64,
}

/// The gains of the `pd` row: both poles at −2 rad/s.
pub const PD_GAINS: PdGains = PdGains { kp: 4.0, kd: 4.0 };

/// The commanded acceleration `a = η̈_d − K_d ė − K_p e`.
#[inline]
pub fn accel<T: Real>(g: &PdGains, eta_ddot_d: &Vec6<T>, e: &Vec6<T>, ed: &Vec6<T>) -> Vec6<T> {
    eta_ddot_d - ed * T::of(g.kd) - e * T::of(g.kp)
}

/// The body-frame wrench `Jᵀ τ_η = M̂ J⁻¹ (a − J̇ν) + n̂` (`jdn` is `J̇ν`, `n` is `n̂`).
#[inline]
pub fn body_wrench<T: Real>(m: &Model<T>, kin: &Kin<T>, a: &Vec6<T>, jdn: &Vec6<T>, n: &Vec6<T>) -> Vec6<T> {
    m.m * kin.j_inv_mul(&(a - jdn)) + n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accel_is_the_pd_law() {
        let g = PdGains { kp: 4.0, kd: 3.0 };
        let a = accel(&g, &Vec6::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0), &Vec6::new(0.5, 0.0, -0.25, 0.0, 0.0, 0.0), &Vec6::new(0.0, 2.0, 0.0, 0.0, 1.0, 0.0));
        assert_eq!(a, Vec6::new(-1.0, -6.0, 1.0, 0.0, -3.0, -1.0));
    }
}
