//! The non-singular fast terminal sliding mode law (paper §4.1, SPEC §4.3).
//!
//! ```text
//! S    = e + σ1 sig^ψ(e) + σ2 sig^{L/p}(ė)
//! Γ    = σ2 (L/p) |ė|^{L/p − 1}
//! Γ⁻¹  = (p/(σ2 L)) max(|ė|, ε)^{1 − L/p}
//! a*   = η̈_d − d̂ − (1 + σ1 ψ |e|^{ψ−1}) ∘ (p/(σ2 L)) sig^{2 − L/p}(ė) + Γ⁻¹ ∘ z3
//! r    = k1 f^{2/3} sig^{1/3}(S)
//! z3'  = −k2 f sign(S)
//! ```
//!
//! [`Surface::eval`] computes every element-wise power of one step from a
//! single `pow` per channel of `ė` (`|ė|^{L/p−1}`), which is exact
//! algebra: `|ė|^{L/p} = |ė|·q`, `|ė|^{2−L/p} = |ė|/q`,
//! `max(|ė|,ε)^{1−L/p} = 1/max(q, ε^{L/p−1})`.

use crate::config::Gains;
use shared::{Real, Vec6};

/// Constants of the law derived once from the gains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawConsts<T: Real> {
    /// `L/p − 1`.
    pub lp_m1: T,
    /// `σ2 L/p`.
    pub gamma_c: T,
    /// `p/(σ2 L)`.
    pub gamma_inv_c: T,
    /// `ε^{L/p − 1}`.
    pub eps_q: T,
    /// `f^{2/3}`.
    pub f23: T,
    /// `ψ` as an integer when it is one (then `e^ψ` is exact multiplication).
    pub psi_int: Option<i32>,
}

impl<T: Real> LawConsts<T> {
    /// Derives the constants.
    pub fn new(g: &Gains<T>) -> Self {
        let lp = g.l / g.p;
        let lp_m1 = lp - T::one();
        let psi_int = if nalgebra::ComplexField::floor(g.psi) == g.psi && g.psi < T::of(64.0) { Some(g.psi.to_f64() as i32) } else { None };
        Self { lp_m1, gamma_c: g.sigma2 * lp, gamma_inv_c: g.p / (g.sigma2 * g.l), eps_q: g.eps.pow(lp_m1), f23: g.f.pow(T::of(2.0) / T::of(3.0)), psi_int }
    }
}

/// Everything the law needs from the tracking errors of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface<T: Real> {
    /// The NFTSM surface `S`.
    pub s: Vec6<T>,
    /// `Γ` (unregularised; the true `∂S/∂ė` factor).
    pub gamma: Vec6<T>,
    /// `Γ⁻¹` regularised with `ε`.
    pub gamma_inv: Vec6<T>,
    /// `(1 + σ1 ψ |e|^{ψ−1}) ∘ ė` (the `ė` part of `Ṡ`).
    pub de_term: Vec6<T>,
    /// `(1 + σ1 ψ |e|^{ψ−1}) ∘ (p/(σ2 L)) sig^{2 − L/p}(ė)` (`Γ⁻¹ ∘ de_term`, exact).
    pub gamma_inv_de_term: Vec6<T>,
}

impl<T: Real> Surface<T> {
    /// Evaluates the surface and its factors.
    #[inline]
    pub fn eval(g: &Gains<T>, c: &LawConsts<T>, e: &Vec6<T>, ed: &Vec6<T>) -> Self {
        let mut out = Surface { s: Vec6::zeros(), gamma: Vec6::zeros(), gamma_inv: Vec6::zeros(), de_term: Vec6::zeros(), gamma_inv_de_term: Vec6::zeros() };
        for i in 0..6 {
            let ei = e[i];
            let ae = ei.abs_();
            // |e|^{ψ−1} and sig^ψ(e)
            let (pm1, sigpsi) = match c.psi_int {
                Some(n) => {
                    let pm1 = ae.powi_(n - 1);
                    (pm1, pm1 * ei) // |e|^{ψ−1} e = sig^ψ(e) for any integer ψ ≥ 1
                }
                None => {
                    let pm1 = if ae == T::zero() { T::zero() } else { ae.pow(g.psi - T::one()) };
                    (pm1, pm1 * ei)
                }
            };
            let lin = T::one() + g.sigma1 * g.psi * pm1;
            let x = ed[i];
            let a = x.abs_();
            let sg = x.sgn();
            let q = if a == T::zero() { T::zero() } else { a.pow(c.lp_m1) };
            let sig_lp = sg * a * q; // sig^{L/p}(ė)
            let sig_2mlp = if a == T::zero() { T::zero() } else { sg * (a / q) }; // sig^{2−L/p}(ė)
            out.s[i] = ei + g.sigma1 * sigpsi + g.sigma2 * sig_lp;
            out.gamma[i] = c.gamma_c * q;
            out.gamma_inv[i] = c.gamma_inv_c / q.max_(c.eps_q);
            out.de_term[i] = lin * x;
            out.gamma_inv_de_term[i] = lin * c.gamma_inv_c * sig_2mlp;
        }
        out
    }
}

/// The reaching direction `f^{2/3} sig^{1/3}(S)` (to be multiplied by `k1`).
#[inline]
pub fn reaching_dir<T: Real>(c: &LawConsts<T>, s: &Vec6<T>) -> Vec6<T> {
    s.map(|x| c.f23 * x.cbrt_())
}

/// `z3' = −k2 f sign(S)`.
#[inline]
pub fn z3_rate<T: Real>(g: &Gains<T>, s: &Vec6<T>) -> Vec6<T> {
    s.map(|x| -g.k2 * g.f * x.sgn())
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::math::sig;

    #[test]
    fn surface_matches_direct_powers() {
        let g = Gains::<f64>::paper();
        let c = LawConsts::new(&g);
        let e = Vec6::new(0.3, -0.2, 1e-4, 0.0, -1.5, 0.01);
        let ed = Vec6::new(-0.7, 1e-5, 0.0, 2.0, -3e-4, 0.2);
        let sf = Surface::eval(&g, &c, &e, &ed);
        for i in 0..6 {
            let s = e[i] + sig(e[i], 7.0) + sig(ed[i], 7.0 / 6.0);
            assert!((sf.s[i] - s).abs() < 1e-12, "S[{i}]");
            let gam = (7.0 / 6.0) * ed[i].abs().powf(1.0 / 6.0);
            assert!((sf.gamma[i] - gam).abs() < 1e-12);
            let gi = (6.0 / 7.0) * ed[i].abs().max(1e-3).powf(-1.0 / 6.0);
            assert!((sf.gamma_inv[i] - gi).abs() < 1e-12 * gi);
            let lin = 1.0 + 7.0 * e[i].abs().powi(6);
            let gide = lin * (6.0 / 7.0) * sig(ed[i], 2.0 - 7.0 / 6.0);
            assert!((sf.gamma_inv_de_term[i] - gide).abs() < 1e-12);
        }
    }

    #[test]
    fn reaching_dir_is_cube_root() {
        let g = Gains::<f64>::paper();
        let c = LawConsts::new(&g);
        let r = reaching_dir(&c, &Vec6::new(8.0, -27.0, 0.0, 1.0, -1.0, 1e-9));
        let f23 = 2f64.powf(2.0 / 3.0);
        assert!((r[0] - 2.0 * f23).abs() < 1e-12);
        assert!((r[1] + 3.0 * f23).abs() < 1e-12);
        assert_eq!(r[2], 0.0);
    }
}
