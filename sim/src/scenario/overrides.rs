//! The command-line overrides (`--set KEY.PATH=VALUE`, `--method`, `--seed`, `--duration-s`), applied to the same table as the file so that they are validated exactly like it.

use super::*;

// ---------------------------------------------------------------- overrides

/// Command-line overrides of a scenario (`sim`, `hil`, `serve`), applied to
/// the scenario's TOML table before it is validated, so an override is
/// checked exactly like the same key written in the file.
#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// case1 | case2 | case3 | PATH to a scenario TOML (keys: docs/scenario.md).
    #[arg(long)]
    pub scenario: String,
    /// Override `duration_s` (s).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration_s: Option<String>,
    /// Override `seed`.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub seed: Option<String>,
    /// Override `method` (fteso-ftc-pam | fteso-ftc | li2019).
    #[arg(long)]
    pub method: Option<String>,
    /// Override any key: `--set gains.K=2.5`, `--set fault[0].start_s=10`, `--set current.kind=none`
    /// (the value is TOML; a bare word is a string). Repeatable.
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub set: Vec<String>,
}

impl Overrides {
    /// Loads the scenario with the overrides applied.
    pub fn load(&self) -> Result<Scenario, ScenarioError> {
        Scenario::load_with(&self.scenario, &self.assignments())
    }

    /// `(key path, TOML value text, origin)` for every override, in order.
    pub fn assignments(&self) -> Vec<(String, String, String)> {
        let mut v = Vec::new();
        if let Some(d) = &self.duration_s {
            v.push(("duration_s".into(), d.clone(), format!("--duration-s {d}")));
        }
        if let Some(s) = &self.seed {
            v.push(("seed".into(), s.clone(), format!("--seed {s}")));
        }
        if let Some(m) = &self.method {
            v.push(("method".into(), toml_string(m), format!("--method {m}")));
        }
        for s in &self.set {
            match s.split_once('=') {
                Some((k, val)) => v.push((k.trim().to_string(), val.trim().to_string(), format!("--set {s}"))),
                None => v.push((s.clone(), String::new(), format!("--set {s}"))),
            }
        }
        v
    }
}

pub(super) fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// Applies one `key.path = value` assignment to a table.
pub(super) fn assign(table: &mut toml::Table, key: &str, value: &str, origin: &str, source: &str) -> Result<(), ScenarioError> {
    let bad = |m: String| ScenarioError {
        source: source.to_string(),
        line: None,
        key: key.to_string(),
        message: format!("{m} (from {})", show(origin)),
        origin: Some(origin.to_string()),
    };
    if value.is_empty() && !origin.contains('=') && origin.starts_with("--set") {
        return Err(bad("expected KEY.PATH=VALUE".into()));
    }
    let segs = segments(key).ok_or_else(|| bad("not a key path (expected e.g. gains.K or fault[0].start_s)".into()))?;
    // The value is TOML (`2.5`, `"li2019"`, `[1, 2, 3]`); anything that does not parse is a string.
    let v = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) if t.len() == 1 => t.remove("v").expect("one key"),
        _ => toml::Value::String(value.to_string()),
    };
    let Seg::Key(first) = &segs[0] else { return Err(bad("a key path starts with a key".into())) };
    let mut cur: &mut toml::Value = table.entry(first.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if segs.len() == 1 {
        *cur = v;
        return Ok(());
    }
    for (i, s) in segs.iter().enumerate().skip(1) {
        let last = i + 1 == segs.len();
        cur = match (s, cur) {
            (Seg::Key(k), toml::Value::Table(t)) => {
                if last {
                    t.insert(k.clone(), v);
                    return Ok(());
                }
                t.entry(k.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            (Seg::Index(n), toml::Value::Array(a)) => {
                if *n > a.len() || *n >= MAX_FAULTS.max(64) {
                    return Err(bad(format!("index {n} is beyond the {} element(s) there", a.len())));
                }
                if *n == a.len() {
                    a.push(toml::Value::Table(toml::Table::new()));
                }
                if last {
                    a[*n] = v;
                    return Ok(());
                }
                &mut a[*n]
            }
            (Seg::Index(n), c @ toml::Value::Table(_)) if c.as_table().is_some_and(|t| t.is_empty()) && *n == 0 => {
                // `fault[0].x` on a file without faults: start the array.
                *c = toml::Value::Array(vec![toml::Value::Table(toml::Table::new())]);
                match c {
                    toml::Value::Array(a) => {
                        if last {
                            a[0] = v;
                            return Ok(());
                        }
                        &mut a[0]
                    }
                    _ => unreachable!(),
                }
            }
            _ => return Err(bad("the path does not lead through a table or an array here".into())),
        };
    }
    Ok(())
}
