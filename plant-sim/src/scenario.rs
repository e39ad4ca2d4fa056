//! Scenario and vehicle files (SPEC §6): TOML, every key of a scenario has
//! the paper's default (an empty file is Case 3), unknown keys are rejected
//! at every level, and every rejection names the key.

use crate::current::CurrentSpec;
use crate::fault::{Fault, FaultKind};
use controller::{Config, Gains, K1Units, Method};
use serde::Deserialize;
use shared::reference::Reference;
use shared::vehicle::{Model, ModelError, Vehicle};
use std::path::{Path, PathBuf};

/// The built-in ODIN stand-in vehicle file (SPEC §2).
pub const ODIN_TOML: &str = include_str!("../vehicles/odin.toml");
/// Built-in scenarios (also shipped as files under `plant-sim/scenarios/`).
pub const BUILTIN: [(&str, &str); 3] = [
    ("case1", include_str!("../scenarios/case1.toml")),
    ("case2", include_str!("../scenarios/case2.toml")),
    ("case3", include_str!("../scenarios/case3.toml")),
];

/// A rejected scenario or vehicle file.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    /// Where it came from (built-in name or path).
    pub source: String,
    /// The offending key, dotted (`gains.L`, `fault[0].thruster`); empty for a syntax error.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.source, self.message)
        } else {
            write!(f, "{}: `{}`: {}", self.source, self.key, self.message)
        }
    }
}

impl std::error::Error for ScenarioError {}

fn err(source: &str, key: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError { source: source.to_string(), key: key.into(), message: message.into() }
}

// ---------------------------------------------------------------- file model

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
struct ScenarioFile {
    name: String,
    duration_s: f64,
    control_period_s: f64,
    plant_step_s: f64,
    seed: u64,
    method: String,
    model_scale: f64,
    vehicle: String,
    initial: InitialFile,
    reference: ReferenceFile,
    current: CurrentFile,
    fault: Vec<FaultFile>,
    gains: GainsFile,
    link: Option<toml::Value>,
}

impl Default for ScenarioFile {
    fn default() -> Self {
        Self {
            name: "case3".into(),
            duration_s: 120.0,
            control_period_s: 0.01,
            plant_step_s: 0.001,
            seed: 1,
            method: "fteso-ftc-pam".into(),
            model_scale: 0.7,
            vehicle: "odin".into(),
            initial: InitialFile::default(),
            reference: ReferenceFile::default(),
            current: CurrentFile::default(),
            fault: Vec::new(),
            gains: GainsFile::default(),
            link: None,
        }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
struct InitialFile {
    eta: [f64; 6],
    eta_dot: [f64; 6],
}

impl Default for InitialFile {
    fn default() -> Self {
        let d = std::f64::consts::PI;
        Self { eta: [1.0, 1.0, -1.0, d / 18.0, d / 18.0, 2.0 * d / 9.0], eta_dot: [0.2; 6] }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
struct ReferenceFile {
    kind: String,
    radius_m: f64,
    omega_rad_s: f64,
    vz_m_s: f64,
    eta: Option<[f64; 6]>,
}

impl Default for ReferenceFile {
    fn default() -> Self {
        Self { kind: "spiral".into(), radius_m: 3.0, omega_rad_s: 0.15, vz_m_s: 0.2, eta: None }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
struct CurrentFile {
    kind: String,
    speed_m_s: f64,
    beta_deg: f64,
    alpha_deg: f64,
}

impl Default for CurrentFile {
    fn default() -> Self {
        Self { kind: "gauss-markov".into(), speed_m_s: 0.5, beta_deg: 0.0, alpha_deg: 0.0 }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
struct FaultFile {
    thruster: i64,
    kind: String,
    start_s: f64,
    severity: f64,
    ramp_s: f64,
    force_n: f64,
}

impl Default for FaultFile {
    fn default() -> Self {
        Self { thruster: 1, kind: "abrupt".into(), start_s: 20.0, severity: 0.3, ramp_s: 10.0, force_n: 0.0 }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
struct GainsFile {
    #[serde(rename = "K")]
    k: f64,
    alpha1: f64,
    beta1: f64,
    beta2: f64,
    sigma1: f64,
    sigma2: f64,
    psi: f64,
    #[serde(rename = "L")]
    l: f64,
    p: f64,
    eps: f64,
    k2: f64,
    f: f64,
    k1_a: [f64; 6],
    k1_b_scale: f64,
    t1: f64,
    t2: f64,
    t3: f64,
    k1_units: String,
}

impl Default for GainsFile {
    fn default() -> Self {
        let g = Gains::<f64>::paper();
        Self {
            k: g.k,
            alpha1: g.alpha1,
            beta1: g.beta1,
            beta2: g.beta2,
            sigma1: g.sigma1,
            sigma2: g.sigma2,
            psi: g.psi,
            l: g.l,
            p: g.p,
            eps: g.eps,
            k2: g.k2,
            f: g.f,
            k1_a: g.k1_a,
            k1_b_scale: g.k1_b_scale,
            t1: g.t1,
            t2: g.t2,
            t3: g.t3,
            k1_units: "force".into(),
        }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct VehicleFile {
    name: String,
    g_m_s2: f64,
    mass_kg: f64,
    buoyancy_n: f64,
    inertia_kg_m2: [f64; 3],
    r_g_m: [f64; 3],
    r_b_m: [f64; 3],
    added_mass: [f64; 6],
    linear_damping: [f64; 6],
    quadratic_damping: [f64; 6],
    thrust_limit_n: f64,
    thruster: Vec<ThrusterFile>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct ThrusterFile {
    position_m: [f64; 3],
    direction: [f64; 3],
}

/// Parses TOML into `T`, naming the key of any type or unknown-field error.
fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, source: &str) -> Result<T, ScenarioError> {
    let table: toml::Table = toml::from_str(text).map_err(|e| err(source, "", format!("TOML syntax: {}", e.message())))?;
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let path = e.path().to_string();
        let key = if path == "." { String::new() } else { path };
        // toml appends "in `key`" on a second line; the key is named already.
        let inner = e.into_inner().to_string().lines().next().unwrap_or_default().trim().to_string();
        // For an unknown field, name the field itself.
        let key = match inner.strip_prefix("unknown field `").and_then(|r| r.split('`').next()) {
            Some(field) if key.is_empty() => field.to_string(),
            Some(field) if !key.ends_with(field) => format!("{key}.{field}"),
            _ => key,
        };
        err(source, key, inner)
    })
}

// ---------------------------------------------------------------- validated model

/// A validated vehicle file.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleSpec {
    /// Its `name`.
    pub name: String,
    /// The parameters.
    pub params: Vehicle<f64>,
}

/// Parses and validates a vehicle file.
pub fn parse_vehicle(text: &str, source: &str) -> Result<VehicleSpec, ScenarioError> {
    let v: VehicleFile = parse_toml(text, source)?;
    let pos_finite = |key: &str, x: f64, strictly: bool| {
        if !x.is_finite() || x < 0.0 || (strictly && x == 0.0) {
            Err(err(source, key, if strictly { "must be a positive finite number" } else { "must be a finite number >= 0" }))
        } else {
            Ok(())
        }
    };
    pos_finite("g_m_s2", v.g_m_s2, true)?;
    pos_finite("mass_kg", v.mass_kg, true)?;
    pos_finite("buoyancy_n", v.buoyancy_n, false)?;
    pos_finite("thrust_limit_n", v.thrust_limit_n, true)?;
    for (i, x) in v.inertia_kg_m2.iter().enumerate() {
        pos_finite(&format!("inertia_kg_m2[{i}]"), *x, true)?;
    }
    for (key, arr) in [
        ("r_g_m", &v.r_g_m[..]),
        ("r_b_m", &v.r_b_m[..]),
        ("added_mass", &v.added_mass[..]),
        ("linear_damping", &v.linear_damping[..]),
        ("quadratic_damping", &v.quadratic_damping[..]),
    ] {
        for (i, x) in arr.iter().enumerate() {
            if !x.is_finite() {
                return Err(err(source, format!("{key}[{i}]"), "must be finite"));
            }
        }
    }
    for (key, arr) in [("linear_damping", &v.linear_damping), ("quadratic_damping", &v.quadratic_damping)] {
        if let Some(i) = arr.iter().position(|&x| x > 0.0) {
            return Err(err(source, format!("{key}[{i}]"), "must be <= 0 (Fossen's sign convention: damping derivatives are negative)"));
        }
    }
    if v.thruster.len() != shared::N_THRUSTERS {
        return Err(err(source, "thruster", format!("exactly {} [[thruster]] tables are needed, found {}", shared::N_THRUSTERS, v.thruster.len())));
    }
    let mut pos = [[0.0; 3]; 8];
    let mut dir = [[0.0; 3]; 8];
    for (i, t) in v.thruster.iter().enumerate() {
        if t.position_m.iter().chain(t.direction.iter()).any(|x| !x.is_finite()) {
            return Err(err(source, format!("thruster[{i}]"), "position_m and direction must be finite"));
        }
        let n = t.direction.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (n - 1.0).abs() > 1e-6 {
            return Err(err(source, format!("thruster[{i}].direction"), format!("must be a unit vector (its norm is {n})")));
        }
        pos[i] = t.position_m;
        dir[i] = t.direction;
    }
    let params = Vehicle {
        g: v.g_m_s2,
        mass: v.mass_kg,
        buoyancy: v.buoyancy_n,
        inertia: v.inertia_kg_m2,
        r_g: v.r_g_m,
        r_b: v.r_b_m,
        added_mass: v.added_mass,
        linear_damping: v.linear_damping,
        quadratic_damping: v.quadratic_damping,
        thrust_limit: v.thrust_limit_n,
        thruster_pos: pos,
        thruster_dir: dir,
    };
    match Model::new(&params) {
        Ok(_) => {}
        Err(ModelError::SingularMass) => return Err(err(source, "added_mass", "mass matrix M = M_RB + M_A is not positive definite")),
        Err(ModelError::RankDeficientThrusters) => return Err(err(source, "thruster", "the thrusters do not span all six degrees of freedom (rank B < 6)")),
        Err(ModelError::NonFinite) => return Err(err(source, "", "a parameter is not finite")),
    }
    Ok(VehicleSpec { name: v.name, params })
}

/// The built-in ODIN stand-in.
pub fn odin() -> VehicleSpec {
    parse_vehicle(ODIN_TOML, "built-in vehicle odin").expect("the shipped odin.toml is valid")
}

/// A validated scenario, ready to run.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Built-in name or file path it came from.
    pub source: String,
    /// `name`.
    pub name: String,
    /// `duration_s`.
    pub duration_s: f64,
    /// `control_period_s`.
    pub control_period_s: f64,
    /// `plant_step_s`.
    pub plant_step_s: f64,
    /// `seed`.
    pub seed: u64,
    /// `method`.
    pub method: Method,
    /// `model_scale`.
    pub model_scale: f64,
    /// The true vehicle.
    pub vehicle: VehicleSpec,
    /// `initial.eta`.
    pub eta0: [f64; 6],
    /// `initial.eta_dot`.
    pub eta_dot0: [f64; 6],
    /// `reference`.
    pub reference: Reference<f64>,
    /// `current`.
    pub current: CurrentSpec,
    /// `[[fault]]`.
    pub faults: Vec<Fault>,
    /// `[gains]`.
    pub gains: Gains<f64>,
    /// `[link]`: the link fault injector's configuration (`docs/link-faults.md`).
    pub link: crate::link_faults::LinkFaults,
}

fn multiple_of(a: f64, b: f64) -> Option<u64> {
    let r = a / b;
    let n = r.round();
    if n >= 1.0 && (r - n).abs() <= 1e-9 * n.max(1.0) {
        Some(n as u64)
    } else {
        None
    }
}

impl Scenario {
    /// Loads `case1|case2|case3` or a file path.
    pub fn load(arg: &str) -> Result<Self, ScenarioError> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == arg) {
            return Self::from_str(text, arg, None);
        }
        let path = Path::new(arg);
        let text = std::fs::read_to_string(path).map_err(|e| {
            let hint = if !arg.contains('/') && !arg.ends_with(".toml") { " (built-in scenarios: case1, case2, case3)" } else { "" };
            err(arg, "", format!("cannot read scenario file: {e}{hint}"))
        })?;
        Self::from_str(&text, arg, path.parent())
    }

    /// Parses and validates scenario text; `base` resolves a relative vehicle path.
    pub fn from_str(text: &str, source: &str, base: Option<&Path>) -> Result<Self, ScenarioError> {
        let f: ScenarioFile = parse_toml(text, source)?;
        let e = |k: &str, m: &str| err(source, k, m);
        let positive = |k: &str, x: f64| if x.is_finite() && x > 0.0 { Ok(()) } else { Err(e(k, "must be a positive finite number")) };
        positive("duration_s", f.duration_s)?;
        positive("control_period_s", f.control_period_s)?;
        positive("plant_step_s", f.plant_step_s)?;
        positive("model_scale", f.model_scale)?;
        if multiple_of(f.control_period_s, f.plant_step_s).is_none() {
            return Err(e("control_period_s", "must be an integer multiple (>= 1) of plant_step_s"));
        }
        if multiple_of(f.duration_s, f.control_period_s).is_none() {
            return Err(e("duration_s", "must be an integer multiple (>= 1) of control_period_s"));
        }
        let method = Method::from_id(&f.method)
            .ok_or_else(|| e("method", &format!("unknown method `{}` (expected one of: {})", f.method, Method::ALL.map(|m| m.id()).join(", "))))?;
        let vehicle = if f.vehicle == "odin" {
            odin()
        } else {
            let p = Path::new(&f.vehicle);
            let full: PathBuf = match base {
                Some(b) if p.is_relative() => b.join(p),
                _ => p.to_path_buf(),
            };
            let text =
                std::fs::read_to_string(&full).map_err(|x| e("vehicle", &format!("cannot read vehicle file {}: {x} (built-in: odin)", full.display())))?;
            parse_vehicle(&text, &full.display().to_string()).map_err(|x| {
                err(source, if x.key.is_empty() { "vehicle".to_string() } else { format!("vehicle.{}", x.key) }, format!("in {}: {}", x.source, x.message))
            })?
        };
        let limit = vehicle.params.thrust_limit;
        for (i, x) in f.initial.eta.iter().chain(f.initial.eta_dot.iter()).enumerate() {
            if !x.is_finite() {
                let k = if i < 6 { format!("initial.eta[{i}]") } else { format!("initial.eta_dot[{}]", i - 6) };
                return Err(err(source, k, "must be finite"));
            }
        }
        if (f.initial.eta[4].cos()).abs() < 1e-3 {
            return Err(e("initial.eta", "pitch is too close to ±90° (Euler kinematics singular)"));
        }
        let reference = match f.reference.kind.as_str() {
            "spiral" => {
                for (k, x) in
                    [("reference.radius_m", f.reference.radius_m), ("reference.omega_rad_s", f.reference.omega_rad_s), ("reference.vz_m_s", f.reference.vz_m_s)]
                {
                    if !x.is_finite() {
                        return Err(e(k, "must be finite"));
                    }
                }
                if f.reference.eta.is_some() {
                    return Err(e("reference.eta", "only used with kind = \"hold\""));
                }
                Reference::Spiral { radius: f.reference.radius_m, omega: f.reference.omega_rad_s, vz: f.reference.vz_m_s }
            }
            "hold" => {
                let eta = f.reference.eta.unwrap_or(f.initial.eta);
                if eta.iter().any(|x| !x.is_finite()) {
                    return Err(e("reference.eta", "must be finite"));
                }
                Reference::Hold { eta }
            }
            other => return Err(e("reference.kind", &format!("unknown reference kind `{other}` (expected spiral or hold)"))),
        };
        let current = match f.current.kind.as_str() {
            "none" => CurrentSpec::None,
            "constant" => {
                for (k, x) in [("current.speed_m_s", f.current.speed_m_s), ("current.beta_deg", f.current.beta_deg), ("current.alpha_deg", f.current.alpha_deg)]
                {
                    if !x.is_finite() {
                        return Err(e(k, "must be finite"));
                    }
                }
                CurrentSpec::Constant { speed: f.current.speed_m_s, beta_deg: f.current.beta_deg, alpha_deg: f.current.alpha_deg }
            }
            "gauss-markov" => CurrentSpec::GaussMarkov { v0: crate::current::OMEGA_MEAN / crate::current::MU, beta0_deg: 0.0 },
            other => return Err(e("current.kind", &format!("unknown current kind `{other}` (expected none, constant or gauss-markov)"))),
        };
        let mut faults = Vec::new();
        for (i, ff) in f.fault.iter().enumerate() {
            let k = |s: &str| format!("fault[{i}].{s}");
            if !(1..=8).contains(&ff.thruster) {
                return Err(err(source, k("thruster"), format!("must be 1..8, found {}", ff.thruster)));
            }
            if !(ff.start_s.is_finite() && ff.start_s >= 0.0) {
                return Err(err(source, k("start_s"), "must be a finite number >= 0"));
            }
            let sev = |x: f64| if (0.0..=1.0).contains(&x) { Ok(x) } else { Err(err(source, k("severity"), format!("must lie in [0, 1], found {x}"))) };
            let kind = match ff.kind.as_str() {
                "abrupt" => FaultKind::Abrupt { severity: sev(ff.severity)? },
                "incipient" => {
                    if !(ff.ramp_s.is_finite() && ff.ramp_s > 0.0) {
                        return Err(err(source, k("ramp_s"), "must be a positive finite number"));
                    }
                    FaultKind::Incipient { severity: sev(ff.severity)?, ramp_s: ff.ramp_s }
                }
                "stuck" => {
                    if !(ff.force_n.is_finite() && ff.force_n.abs() <= limit) {
                        return Err(err(source, k("force_n"), format!("must lie within the thrust limit ±{limit} N, found {}", ff.force_n)));
                    }
                    FaultKind::Stuck { force_n: ff.force_n }
                }
                other => return Err(err(source, k("kind"), format!("unknown fault kind `{other}` (expected abrupt, incipient or stuck)"))),
            };
            faults.push(Fault { thruster: (ff.thruster - 1) as usize, start_s: ff.start_s, kind });
        }
        let g = &f.gains;
        let k1_units =
            K1Units::from_id(&g.k1_units).ok_or_else(|| e("gains.k1_units", &format!("unknown value `{}` (expected force or acceleration)", g.k1_units)))?;
        let gains = Gains {
            k: g.k,
            alpha1: g.alpha1,
            beta1: g.beta1,
            beta2: g.beta2,
            sigma1: g.sigma1,
            sigma2: g.sigma2,
            psi: g.psi,
            l: g.l,
            p: g.p,
            eps: g.eps,
            k2: g.k2,
            f: g.f,
            k1_a: g.k1_a,
            k1_b_scale: g.k1_b_scale,
            t1: g.t1,
            t2: g.t2,
            t3: g.t3,
            k1_units,
        };
        gains.validate().map_err(|ge| err(source, format!("gains.{}", ge.key), ge.reason))?;
        let sc = Scenario {
            source: source.to_string(),
            name: f.name,
            duration_s: f.duration_s,
            control_period_s: f.control_period_s,
            plant_step_s: f.plant_step_s,
            seed: f.seed,
            method,
            model_scale: f.model_scale,
            vehicle,
            eta0: f.initial.eta,
            eta_dot0: f.initial.eta_dot,
            reference,
            current,
            faults,
            gains,
            link: crate::link_faults::LinkFaults::from_toml(f.link.as_ref(), source)?,
        };
        sc.controller_config().validate().map_err(|x| err(source, "model_scale", format!("the scaled model is unusable: {x}")))?;
        Ok(sc)
    }

    /// Number of control samples `N = duration / h_c`.
    pub fn samples(&self) -> u64 {
        multiple_of(self.duration_s, self.control_period_s).expect("validated")
    }

    /// Plant steps per control period.
    pub fn substeps(&self) -> u64 {
        multiple_of(self.control_period_s, self.plant_step_s).expect("validated")
    }

    /// What the controller is told: method, gains, the scaled model, reference, period.
    pub fn controller_config(&self) -> Config<f64> {
        Config {
            method: self.method,
            gains: self.gains,
            model: self.vehicle.params.scaled(self.model_scale),
            reference: self.reference,
            control_period_s: self.control_period_s,
        }
    }

    /// The same scenario with another method.
    pub fn with_method(mut self, m: Method) -> Self {
        self.method = m;
        self
    }
}
