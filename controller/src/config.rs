//! Methods, gains, their validation, and the configuration frame.

use shared::frame::{ConfigFrame, FRAME_VERSION};
use shared::reference::Reference;
use shared::vehicle::{Model, ModelError, Vehicle};
use shared::Real;

/// The control methods (SPEC §4.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// FTESO on the integral surface S1, NFTSM law, PAM ramp on k1 (the paper's method).
    FtesoFtcPam,
    /// FTESO on S1, NFTSM law, constant `k1 = b`.
    FtesoFtc,
    /// The comparison method [23]: FTESO on the law's surface S, constant `k1 = a`.
    Li2019,
}

impl Method {
    /// All methods, in the order of the paper's Table 1.
    pub const ALL: [Method; 3] = [Method::FtesoFtcPam, Method::FtesoFtc, Method::Li2019];

    /// The method id used in files and on the command line.
    pub fn id(self) -> &'static str {
        match self {
            Method::FtesoFtcPam => "fteso-ftc-pam",
            Method::FtesoFtc => "fteso-ftc",
            Method::Li2019 => "li2019",
        }
    }
    /// Parses a method id.
    pub fn from_id(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.id() == s)
    }
    /// Code used in the configuration frame.
    pub fn code(self) -> u32 {
        match self {
            Method::FtesoFtcPam => 0,
            Method::FtesoFtc => 1,
            Method::Li2019 => 2,
        }
    }
    /// Inverse of [`Method::code`].
    pub fn from_code(c: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.code() == c)
    }
    /// True when the observer runs on the control surface S (li2019).
    pub fn observer_on_s(self) -> bool {
        matches!(self, Method::Li2019)
    }
}

/// How `k1` enters the law (SPEC §4.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize), serde(rename_all = "lowercase"))]
pub enum K1Units {
    /// `τ_η = M̂_η a* + Ĥ − Γ⁻¹∘r` (pinned default).
    Force,
    /// The literal eq. (26): `τ_η = M̂_η (a* − Γ⁻¹∘r) + Ĥ`.
    Acceleration,
}

impl K1Units {
    /// The id used in scenario files.
    pub fn id(self) -> &'static str {
        match self {
            K1Units::Force => "force",
            K1Units::Acceleration => "acceleration",
        }
    }
    /// Parses an id.
    pub fn from_id(s: &str) -> Option<Self> {
        match s {
            "force" => Some(K1Units::Force),
            "acceleration" => Some(K1Units::Acceleration),
            _ => None,
        }
    }
}

/// Every gain of SPEC §4 (names as in the scenario file's `[gains]`).
///
/// With the `serde` feature this struct *is* the `[gains]` table: every key
/// is a field (renamed where the paper's symbol is upper case), a missing
/// key takes [`Gains::paper`]'s value, an unknown key is rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize), serde(default, deny_unknown_fields, bound(deserialize = "T: serde::Deserialize<'de>")))]
pub struct Gains<T: Real> {
    /// Integral surface gain `K`.
    #[cfg_attr(feature = "serde", serde(rename = "K"))]
    pub k: T,
    /// Observer exponent `α1` (`α2 = 2α1 − 1`).
    pub alpha1: T,
    /// Observer gain `β1`.
    pub beta1: T,
    /// Observer gain `β2`.
    pub beta2: T,
    /// NFTSM `σ1`.
    pub sigma1: T,
    /// NFTSM `σ2`.
    pub sigma2: T,
    /// NFTSM `ψ`.
    pub psi: T,
    /// NFTSM `L` (positive integer).
    #[cfg_attr(feature = "serde", serde(rename = "L"))]
    pub l: T,
    /// NFTSM `p` (positive integer).
    pub p: T,
    /// Regularisation `ε` of `Γ⁻¹`.
    pub eps: T,
    /// `k2` of the `z3` integrator.
    pub k2: T,
    /// `f`.
    pub f: T,
    /// Diagonal of `a` (the large `k1`).
    pub k1_a: [T; 6],
    /// `b = k1_b_scale · M̂_η`.
    pub k1_b_scale: T,
    /// PAM ramp start.
    pub t1: T,
    /// PAM ramp end.
    pub t2: T,
    /// PAM horizon (the paper's `t3`; `k1 = b` from `t2` on).
    pub t3: T,
    /// How `k1` enters the law.
    pub k1_units: K1Units,
}

impl<T: Real> Default for Gains<T> {
    /// The paper's gains.
    fn default() -> Self {
        Self::paper()
    }
}

impl<T: Real> Gains<T> {
    /// The paper's gains (§5.1.5, SPEC §6 defaults).
    pub fn paper() -> Self {
        let f = T::of;
        Self {
            k: f(3.0),
            alpha1: f(0.66),
            beta1: f(0.2),
            beta2: f(0.07),
            sigma1: f(1.0),
            sigma2: f(1.0),
            psi: f(7.0),
            l: f(7.0),
            p: f(6.0),
            eps: f(1e-3),
            k2: f(0.001),
            f: f(2.0),
            k1_a: [f(125.0), f(125.0), f(125.0), f(25.0), f(25.0), f(125.0)],
            k1_b_scale: f(0.3),
            t1: f(5.0),
            t2: f(60.0),
            t3: f(120.0),
            k1_units: K1Units::Force,
        }
    }

    /// Checks the constraints of SPEC §6 and basic sanity; names the key.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(x > y)` also rejects NaN, on purpose
    pub fn validate(&self) -> Result<(), GainError> {
        let z = T::zero();
        let named: [(&'static str, T); 16] = [
            ("K", self.k),
            ("alpha1", self.alpha1),
            ("beta1", self.beta1),
            ("beta2", self.beta2),
            ("sigma1", self.sigma1),
            ("sigma2", self.sigma2),
            ("psi", self.psi),
            ("L", self.l),
            ("p", self.p),
            ("eps", self.eps),
            ("k2", self.k2),
            ("f", self.f),
            ("k1_b_scale", self.k1_b_scale),
            ("t1", self.t1),
            ("t2", self.t2),
            ("t3", self.t3),
        ];
        let big = T::of(MAX_GAIN);
        for (key, v) in named {
            if !v.finite() {
                return Err(GainError { key, reason: "must be a finite number" });
            }
            if v.abs_() > big {
                return Err(GainError { key, reason: "must lie within ±1e6" });
            }
        }
        for a in self.k1_a {
            if !a.finite() || a < z || a > big {
                return Err(GainError { key: "k1_a", reason: "must be six finite numbers in [0, 1e6]" });
            }
        }
        let is_pos_int = |x: T| x >= T::one() && nalgebra::ComplexField::floor(x) == x;
        if !is_pos_int(self.l) {
            return Err(GainError { key: "L", reason: "must be a positive integer" });
        }
        if !is_pos_int(self.p) {
            return Err(GainError { key: "p", reason: "must be a positive integer" });
        }
        let lp = self.l / self.p;
        if !(lp > T::one() && lp < T::of(2.0)) {
            return Err(GainError { key: "L", reason: "L/p must lie in (1, 2)" });
        }
        if !(self.psi > lp) {
            return Err(GainError { key: "psi", reason: "must be greater than L/p" });
        }
        if !(self.alpha1 > T::of(0.5) && self.alpha1 < T::one()) {
            return Err(GainError { key: "alpha1", reason: "must lie in (0.5, 1)" });
        }
        let positive: [(&'static str, T); 7] =
            [("K", self.k), ("beta1", self.beta1), ("beta2", self.beta2), ("sigma1", self.sigma1), ("sigma2", self.sigma2), ("eps", self.eps), ("f", self.f)];
        for (key, v) in positive {
            if !(v > z) {
                return Err(GainError { key, reason: "must be > 0" });
            }
        }
        for (key, v) in [("k2", self.k2), ("k1_b_scale", self.k1_b_scale), ("t1", self.t1)] {
            if v < z {
                return Err(GainError { key, reason: "must be >= 0" });
            }
        }
        if !(self.t2 > self.t1) {
            return Err(GainError { key: "t2", reason: "must be greater than t1" });
        }
        if self.t3 < self.t2 {
            return Err(GainError { key: "t3", reason: "must be >= t2" });
        }
        Ok(())
    }

    /// Converts the scalar type.
    pub fn cast<U: Real>(&self) -> Gains<U> {
        let c = |x: T| U::of(x.to_f64());
        Gains {
            k: c(self.k),
            alpha1: c(self.alpha1),
            beta1: c(self.beta1),
            beta2: c(self.beta2),
            sigma1: c(self.sigma1),
            sigma2: c(self.sigma2),
            psi: c(self.psi),
            l: c(self.l),
            p: c(self.p),
            eps: c(self.eps),
            k2: c(self.k2),
            f: c(self.f),
            k1_a: self.k1_a.map(c),
            k1_b_scale: c(self.k1_b_scale),
            t1: c(self.t1),
            t2: c(self.t2),
            t3: c(self.t3),
            k1_units: self.k1_units,
        }
    }
}

/// Largest magnitude of any gain (and of the PAM times `t1..t3`, s).
pub const MAX_GAIN: f64 = 1e6;

/// A rejected gain: which key of `[gains]` and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GainError {
    /// The key as spelled in the scenario file's `[gains]` table.
    pub key: &'static str,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl core::fmt::Display for GainError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "gains.{}: {}", self.key, self.reason)
    }
}

/// Everything a controller needs: it never sees the plant's truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config<T: Real> {
    /// The method.
    pub method: Method,
    /// The gains.
    pub gains: Gains<T>,
    /// The model the controller assumes (already scaled, e.g. by 0.7).
    pub model: Vehicle<T>,
    /// The reference trajectory.
    pub reference: Reference<T>,
    /// Control period `h_c` (s).
    pub control_period_s: f64,
}

/// Why a configuration was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigError {
    /// A gain is out of range.
    Gain(GainError),
    /// The assumed model cannot be used.
    Model(ModelError),
    /// The thrust limit is not a positive finite number.
    ThrustLimit,
    /// The control period is not a positive finite number.
    Period,
    /// The reference has a non-finite parameter.
    Reference,
    /// Configuration frame: unknown method code.
    UnknownMethod(u32),
    /// Configuration frame: unknown `k1_units` code.
    UnknownK1Units(u32),
    /// Configuration frame: unknown reference kind.
    UnknownReference(u32),
    /// Configuration frame: layout version mismatch (found, expected).
    Version(u32, u32),
    /// Configuration frame: checksum mismatch (corrupted or truncated).
    Checksum,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigError::Gain(g) => write!(f, "{g}"),
            ConfigError::Model(ModelError::SingularMass) => write!(f, "model: mass matrix is singular or not positive"),
            ConfigError::Model(ModelError::RankDeficientThrusters) => {
                write!(f, "model: thrusters do not span all six degrees of freedom (rank B < 6)")
            }
            ConfigError::Model(ModelError::NonFinite) => write!(f, "model: a parameter is NaN or infinite"),
            ConfigError::ThrustLimit => write!(f, "model: thrust limit must be a positive finite number"),
            ConfigError::Period => write!(f, "control_period_s: must be a positive finite number"),
            ConfigError::Reference => write!(f, "reference: parameters must be finite"),
            ConfigError::UnknownMethod(c) => write!(f, "method: unknown method code {c}"),
            ConfigError::UnknownK1Units(c) => write!(f, "gains.k1_units: unknown code {c}"),
            ConfigError::UnknownReference(c) => write!(f, "reference.kind: unknown code {c}"),
            ConfigError::Version(a, b) => write!(f, "frame version {a}, this controller speaks {b}"),
            ConfigError::Checksum => write!(f, "configuration frame checksum mismatch (corrupted)"),
        }
    }
}

impl<T: Real> Config<T> {
    /// Checks everything a controller needs before it may run.
    pub fn validate(&self) -> Result<Model<T>, ConfigError> {
        self.gains.validate().map_err(ConfigError::Gain)?;
        if !(self.control_period_s > 0.0 && self.control_period_s.is_finite()) {
            return Err(ConfigError::Period);
        }
        if !(self.model.thrust_limit > T::zero() && self.model.thrust_limit.finite()) {
            return Err(ConfigError::ThrustLimit);
        }
        let ok = match self.reference {
            Reference::Spiral { radius, omega, vz } => radius.finite() && omega.finite() && vz.finite(),
            Reference::Hold { eta } => eta.iter().all(|x| x.finite()),
        };
        if !ok {
            return Err(ConfigError::Reference);
        }
        Model::new(&self.model).map_err(ConfigError::Model)
    }

    /// Converts the scalar type.
    pub fn cast<U: Real>(&self) -> Config<U> {
        Config {
            method: self.method,
            gains: self.gains.cast(),
            model: self.model.cast(),
            reference: self.reference.cast(),
            control_period_s: self.control_period_s,
        }
    }
}

impl Config<f64> {
    /// Packs the configuration into a sealed frame.
    pub fn to_frame(&self, nonce: u64) -> ConfigFrame {
        let g = &self.gains;
        let mut gains = [0.0; 22];
        let head = [g.k, g.alpha1, g.beta1, g.beta2, g.sigma1, g.sigma2, g.psi, g.l, g.p, g.eps, g.k2, g.f];
        gains[..12].copy_from_slice(&head);
        gains[12..18].copy_from_slice(&g.k1_a);
        gains[18] = g.k1_b_scale;
        gains[19] = g.t1;
        gains[20] = g.t2;
        gains[21] = g.t3;
        let (kind, reference) = match self.reference {
            Reference::Spiral { radius, omega, vz } => (0, [radius, omega, vz, 0.0, 0.0, 0.0]),
            Reference::Hold { eta } => (1, eta),
        };
        ConfigFrame {
            version: FRAME_VERSION,
            method: self.method.code(),
            k1_units: match g.k1_units {
                K1Units::Force => 0,
                K1Units::Acceleration => 1,
            },
            reference_kind: kind,
            nonce,
            control_period_s: self.control_period_s,
            gains,
            reference,
            model: self.model.to_wire(),
            ..Default::default()
        }
        .seal()
    }

    /// Unpacks and validates a configuration frame.
    pub fn from_frame(fr: &ConfigFrame) -> Result<Self, ConfigError> {
        if fr.version != FRAME_VERSION {
            return Err(ConfigError::Version(fr.version, FRAME_VERSION));
        }
        if fr.compute_checksum() != fr.checksum {
            return Err(ConfigError::Checksum);
        }
        let method = Method::from_code(fr.method).ok_or(ConfigError::UnknownMethod(fr.method))?;
        let k1_units = match fr.k1_units {
            0 => K1Units::Force,
            1 => K1Units::Acceleration,
            c => return Err(ConfigError::UnknownK1Units(c)),
        };
        let reference = match fr.reference_kind {
            0 => Reference::Spiral { radius: fr.reference[0], omega: fr.reference[1], vz: fr.reference[2] },
            1 => Reference::Hold { eta: fr.reference },
            c => return Err(ConfigError::UnknownReference(c)),
        };
        let x = &fr.gains;
        let mut k1_a = [0.0; 6];
        k1_a.copy_from_slice(&x[12..18]);
        let gains = Gains {
            k: x[0],
            alpha1: x[1],
            beta1: x[2],
            beta2: x[3],
            sigma1: x[4],
            sigma2: x[5],
            psi: x[6],
            l: x[7],
            p: x[8],
            eps: x[9],
            k2: x[10],
            f: x[11],
            k1_a,
            k1_b_scale: x[18],
            t1: x[19],
            t2: x[20],
            t3: x[21],
            k1_units,
        };
        let cfg = Config { method, gains, model: Vehicle::from_wire(&fr.model), reference, control_period_s: fr.control_period_s };
        cfg.validate()?;
        Ok(cfg)
    }
}
