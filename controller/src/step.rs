//! One control step in the order SPEC §4.6 pins.

use crate::config::{Config, ConfigError, K1Units, Method};
use crate::law::{reaching_dir, z3_rate, LawConsts, Surface};
use crate::observer::{Fteso, FtesoGains};
use crate::pam::ramp;
use shared::frame::status;
use shared::kinematics::Kin;
use shared::math::wrap_pi;
use shared::vehicle::Model;
use shared::{Real, Vec6, N_THRUSTERS};

/// Inputs whose magnitude exceeds this are treated as invalid (zero thrust).
pub const MAX_ABS_INPUT: f64 = 1e6;

/// What the controller reads at one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInput<T: Real> {
    /// Sample index `k`; the controller's time is `t_k = k h_c`.
    pub k: u64,
    /// Pose `η`.
    pub eta: [T; 6],
    /// Body velocity `ν`.
    pub nu: [T; 6],
}

/// What one step produces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output<T: Real> {
    /// Saturated thruster forces (N); all zero when a zero-thrust flag is set.
    pub u: [T; N_THRUSTERS],
    /// [`shared::frame::status`] bits.
    pub status: u32,
    /// The observer's `ẑ2` used by the law at this step (the lumped disturbance; `Γ∘d` for li2019).
    pub z2hat: [T; 6],
}

/// The controller: configuration, precomputed constants and the states
/// `ẑ1`, `ẑ2`, `z3`, `∫e`.
#[derive(Clone, Debug)]
pub struct Controller<T: Real> {
    cfg: Config<T>,
    model: Model<T>,
    law: LawConsts<T>,
    obs_gains: FtesoGains<T>,
    h: T,
    obs: Fteso<T>,
    z3: Vec6<T>,
    integral: Vec6<T>,
    started: bool,
}

impl<T: Real> Controller<T> {
    /// Validates a configuration and builds a controller in its initial state.
    pub fn new(cfg: Config<T>) -> Result<Self, ConfigError> {
        let model = cfg.validate()?;
        let g = &cfg.gains;
        Ok(Self {
            law: LawConsts::new(g),
            obs_gains: FtesoGains { alpha1: g.alpha1, beta1: g.beta1, beta2: g.beta2 },
            h: T::of(cfg.control_period_s),
            model,
            cfg,
            obs: Fteso::new(Vec6::zeros()),
            z3: Vec6::zeros(),
            integral: Vec6::zeros(),
            started: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config<T> {
        &self.cfg
    }

    /// The assumed model with its precomputed matrices.
    pub fn model(&self) -> &Model<T> {
        &self.model
    }

    /// Back to the initial state (`ẑ1` re-initialised at the next step).
    pub fn reset(&mut self) {
        self.obs = Fteso::new(Vec6::zeros());
        self.z3 = Vec6::zeros();
        self.integral = Vec6::zeros();
        self.started = false;
    }

    /// The observer state.
    pub fn observer(&self) -> &Fteso<T> {
        &self.obs
    }

    #[inline]
    fn zero(&self, st: u32) -> Output<T> {
        Output { u: [T::zero(); N_THRUSTERS], status: st, z2hat: self.obs.z2.into() }
    }

    /// One control step: reads `η_k`, `ν_k`, returns `u_k`, advances the states.
    pub fn step(&mut self, inp: &StepInput<T>) -> Output<T> {
        let lim = T::of(MAX_ABS_INPUT);
        if !inp.eta.iter().chain(inp.nu.iter()).all(|x| x.finite() && x.abs_() <= lim) {
            return self.zero(status::INVALID_INPUT);
        }
        let eta = Vec6::from(inp.eta);
        let nu = Vec6::from(inp.nu);
        let Some(kin) = Kin::new(&eta) else {
            return self.zero(status::SINGULAR_PITCH);
        };
        let g = self.cfg.gains;
        let m = &self.model;
        let method = self.cfg.method;
        let on_s = method.observer_on_s();

        // Reference and tracking errors (angles wrapped).
        let t = T::of(inp.k as f64 * self.cfg.control_period_s);
        let rf = self.cfg.reference.eval(t);
        let eta_dot = kin.j_mul(&nu);
        let mut e = eta - rf.eta;
        for i in 3..6 {
            e[i] = wrap_pi(e[i]);
        }
        let ed = eta_dot - rf.eta_dot;

        // Nominal model terms (SPEC §4.1): n̂ in the body frame; the controller
        // uses ν for ν_r. M̂_η⁻¹ Ĥ = J M̂⁻¹ n̂ − J̇ν exactly.
        let n = m.c_rb_mul(&nu) + m.c_a_mul(&nu) + m.d_mul(&nu) + m.restoring_trig(kin.sphi, kin.cphi, kin.sth, kin.cth);
        let jdn = kin.jdot_nu(&nu);
        let minv_h = kin.j_mul(&(m.m_inv * n)) - jdn;

        // Surfaces.
        let sf = Surface::eval(&g, &self.law, &e, &ed);
        let s1 = ed + self.integral * g.k;
        if !self.started {
            self.obs = Fteso::new(if on_s { sf.s } else { s1 });
            self.started = true;
        }
        let z2 = self.obs.z2;

        // Equivalent part a*.
        let dist = if on_s { sf.gamma_inv.component_mul(&z2) } else { z2 };
        let a_star = rf.eta_ddot - dist - sf.gamma_inv_de_term + sf.gamma_inv.component_mul(&self.z3);

        // Reaching term r = k1 f^{2/3} sig^{1/3}(S), k1 per method (PAM §4.4).
        let v = reaching_dir(&self.law, &sf.s);
        let av = Vec6::from(g.k1_a).component_mul(&v);
        let bv = || kin.j_inv_t_mul(&(m.m * kin.j_inv_mul(&v))) * g.k1_b_scale; // 0.3 M̂_η v
        let k1v = match method {
            Method::FtesoFtcPam => {
                let lam = ramp(t, g.t1, g.t2);
                if lam == T::zero() {
                    av
                } else if lam == T::one() {
                    bv()
                } else {
                    av - (av - bv()) * lam
                }
            }
            Method::FtesoFtc => bv(),
            Method::Li2019 => av,
        };
        let gr = sf.gamma_inv.component_mul(&k1v);

        // Body-frame wrench Jᵀ τ_η, with Jᵀ M̂_η x = M̂ J⁻¹ x and Jᵀ Ĥ = n̂ − M̂ J⁻¹ J̇ν.
        let body = match g.k1_units {
            K1Units::Force => m.m * kin.j_inv_mul(&(a_star - jdn)) + n - kin.jt_mul(&gr),
            K1Units::Acceleration => m.m * kin.j_inv_mul(&(a_star - gr - jdn)) + n,
        };
        let u_raw = m.b_pinv * body;
        if !u_raw.iter().all(|x| x.finite()) {
            return self.zero(status::NONFINITE_OUTPUT);
        }
        let limit = m.p.thrust_limit;
        let mut st = status::OK;
        let u = u_raw.map(|x| {
            if x.abs_() >= limit {
                st |= status::SATURATED;
            }
            x.clamp_sym(limit)
        });

        // Advance the states by forward Euler from step-k values.
        let ru = kin.j_mul(&(m.m_inv * (m.b * u))); // M̂_η⁻¹ J⁻ᵀ B u = J M̂⁻¹ B u
        let base = -minv_h - rf.eta_ddot;
        let drift = if on_s { sf.de_term + sf.gamma.component_mul(&(base + ru)) } else { base + e * g.k + ru };
        let z1_meas = if on_s { sf.s } else { s1 };
        let h = self.h;
        self.obs.advance(&self.obs_gains, h, &z1_meas, &drift);
        self.z3 += z3_rate(&g, &sf.s) * h;
        self.integral += e * h;

        let healthy = self.obs.z1.iter().chain(self.obs.z2.iter()).chain(self.z3.iter()).chain(self.integral.iter()).all(|x| x.finite());
        if !healthy {
            self.reset();
            st |= status::STATE_RESET;
        }
        Output { u: u.into(), status: st, z2hat: z2.into() }
    }
}
