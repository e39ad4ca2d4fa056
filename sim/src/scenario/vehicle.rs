//! Vehicle files (`vehicles/odin.toml` is the built-in one): keys and ranges in `docs/scenario.md`.

use super::*;

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct VehicleFile {
    pub(super) name: String,
    pub(super) g_m_s2: f64,
    pub(super) mass_kg: f64,
    pub(super) buoyancy_n: f64,
    pub(super) inertia_kg_m2: [f64; 3],
    pub(super) r_g_m: [f64; 3],
    pub(super) r_b_m: [f64; 3],
    pub(super) added_mass: [f64; 6],
    pub(super) linear_damping: [f64; 6],
    pub(super) quadratic_damping: [f64; 6],
    pub(super) thrust_limit_n: f64,
    pub(super) thruster: Vec<ThrusterFile>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct ThrusterFile {
    pub(super) position_m: [f64; 3],
    pub(super) direction: [f64; 3],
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

/// Parses and validates a vehicle file (keys and ranges: `docs/scenario.md`).
pub fn parse_vehicle(text: &str, source: &str) -> Result<VehicleSpec, ScenarioError> {
    let (table, spans) = parse_table(text, source)?;
    let doc = Doc { source, text, spans: Some(spans), overridden: Vec::new() };
    let v: VehicleFile = typed(table, &doc)?;
    let d = &doc;
    let name = name_ok(d, "name", &v.name)?;
    positive(d, "g_m_s2", v.g_m_s2, 100.0, " m/s²")?;
    positive(d, "mass_kg", v.mass_kg, 1e6, " kg")?;
    in_range(d, "buoyancy_n", v.buoyancy_n, 0.0, 1e8, " N")?;
    positive(d, "thrust_limit_n", v.thrust_limit_n, 1e6, " N")?;
    for (i, x) in v.inertia_kg_m2.iter().enumerate() {
        positive(d, &format!("inertia_kg_m2[{i}]"), *x, 1e6, " kg m²")?;
    }
    for (key, arr) in [("r_g_m", &v.r_g_m), ("r_b_m", &v.r_b_m)] {
        for (i, x) in arr.iter().enumerate() {
            in_range(d, &format!("{key}[{i}]"), *x, -10.0, 10.0, " m")?;
        }
    }
    for (key, arr) in [("added_mass", &v.added_mass), ("linear_damping", &v.linear_damping), ("quadratic_damping", &v.quadratic_damping)] {
        for (i, x) in arr.iter().enumerate() {
            if !x.is_finite() {
                return Err(d.err(format!("{key}[{i}]"), "must be finite"));
            }
            if *x > 0.0 {
                return Err(d.err(format!("{key}[{i}]"), "must be <= 0 (Fossen's sign convention: hydrodynamic derivatives are negative)"));
            }
            in_range(d, &format!("{key}[{i}]"), *x, -1e6, 0.0, "")?;
        }
    }
    if v.thruster.len() != shared::N_THRUSTERS {
        return Err(d.err("thruster", format!("exactly {} [[thruster]] tables are needed, found {}", shared::N_THRUSTERS, v.thruster.len())));
    }
    let mut pos = [[0.0; 3]; 8];
    let mut dir = [[0.0; 3]; 8];
    for (i, t) in v.thruster.iter().enumerate() {
        for (k, x) in t.position_m.iter().enumerate() {
            in_range(d, &format!("thruster[{i}].position_m[{k}]"), *x, -100.0, 100.0, " m")?;
        }
        for (k, x) in t.direction.iter().enumerate() {
            if !x.is_finite() {
                return Err(d.err(format!("thruster[{i}].direction[{k}]"), "must be finite"));
            }
        }
        let n = t.direction.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (n - 1.0).abs().is_nan() || (n - 1.0).abs() > 1e-6 {
            return Err(d.err(format!("thruster[{i}].direction"), format!("must be a unit vector (its norm is {})", num(n))));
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
        Err(ModelError::SingularMass) => return Err(d.err("added_mass", "mass matrix M = M_RB + M_A is not positive definite")),
        Err(ModelError::RankDeficientThrusters) => return Err(d.err("thruster", "the thrusters do not span all six degrees of freedom (rank B < 6)")),
        Err(ModelError::NonFinite) => return Err(d.err("", "a parameter is not finite")),
    }
    Ok(VehicleSpec { name, params })
}

/// The built-in ODIN stand-in.
pub fn odin() -> VehicleSpec {
    parse_vehicle(ODIN_TOML, "built-in vehicle odin").expect("the shipped odin.toml is valid")
}

/// The `vehicle` key: `"odin"` or a path (relative to the scenario file's directory).
pub(super) fn vehicle(doc: &Doc<'_>, v: Option<&str>, base: Option<&Path>) -> Result<(VehicleSpec, Option<PathBuf>), ScenarioError> {
    let v = v.unwrap_or("odin");
    if v == "odin" {
        return Ok((odin(), None));
    }
    if v.is_empty() || v.len() > 4096 || v.contains('\0') {
        return Err(doc.err("vehicle", format!("must be \"odin\" or a path of 1 to 4096 bytes, found \"{}\"", show(v))));
    }
    let p = Path::new(v);
    let full: PathBuf = match base {
        Some(b) if p.is_relative() => b.join(p),
        _ => p.to_path_buf(),
    };
    let text = read_text(&full, "vehicle file").map_err(|m| doc.err("vehicle", format!("{} (built-in: odin)", m)))?;
    let spec = parse_vehicle(&text, &full.display().to_string()).map_err(|x| ScenarioError {
        key: if x.key.is_empty() { "vehicle".to_string() } else { format!("vehicle.{}", x.key) },
        message: format!("{} (vehicle file named in {})", x.message, doc.source),
        ..x
    })?;
    Ok((spec, Some(std::fs::canonicalize(&full).unwrap_or(full))))
}
