//! Scenario and vehicle files: TOML, documented key by key in
//! `docs/scenario.md` (type, unit, default, range, the kind a key applies to).
//!
//! Every key of a scenario has a default (an empty file is Case 3); unknown
//! keys, keys that do not apply to the chosen kind, and out-of-range values
//! are rejected. A rejection names the file, the line and column, the key
//! and the reason; values are shown shortened (≤ 80 characters) with control
//! characters escaped.
//!
//! The reading is staged, one converter per section naming its own keys:
//! [`read_text`] (regular file, ≤ [`MAX_FILE_BYTES`], UTF-8) → TOML syntax
//! (line, column) → command-line overrides ([`Overrides`], applied to the
//! same table, so they are validated exactly like the file) → typed sections
//! (`serde`, unknown keys) → `timing`, `initial`, `reference`, `current`,
//! `faults`, `gains` (controller's own [`Gains`] deserialised directly),
//! `link` (the link fault injector's keys, [`crate::link_keys`]).
//!
//! Resources are bounded from the timing alone: `N = duration_s /
//! control_period_s ≤` [`MAX_SAMPLES`] control samples and `N · r ≤`
//! [`MAX_PLANT_STEPS`] plant steps (`r = control_period_s / plant_step_s ≤`
//! [`MAX_SUBSTEPS`]). A run holds `16 N` bytes of metrics (plus one
//! `sim::Sample` per sample with `--out`, for the plot) and its time is
//! proportional to `N · r`.

use crate::current::CurrentSpec;
use crate::fault::{Fault, FaultKind};
use controller::config::GainValue;
use controller::{Config, Gains, Method};
use serde::Deserialize;
use shared::reference::Reference;
use shared::vehicle::{Model, ModelError, Vehicle};
use std::io::Read;
use std::path::{Path, PathBuf};

/// The built-in ODIN stand-in vehicle file (SPEC §2).
pub const ODIN_TOML: &str = include_str!("../vehicles/odin.toml");
/// Built-in scenarios (also shipped as files under `sim/scenarios/`).
pub const BUILTIN: [(&str, &str); 3] = [
    ("case1", include_str!("../scenarios/case1.toml")),
    ("case2", include_str!("../scenarios/case2.toml")),
    ("case3", include_str!("../scenarios/case3.toml")),
];

/// Largest scenario or vehicle file (bytes).
pub const MAX_FILE_BYTES: u64 = 1 << 20;
/// Largest `duration_s` (s).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Smallest and largest `control_period_s` (s).
pub const CONTROL_PERIOD_RANGE_S: (f64, f64) = (1e-4, 1.0);
/// Smallest `plant_step_s` (s).
pub const MIN_PLANT_STEP_S: f64 = 1e-5;
/// Largest number of plant steps per control period.
pub const MAX_SUBSTEPS: u64 = 1000;
/// Largest number of control samples of a run.
pub const MAX_SAMPLES: u64 = 360_000;
/// Largest number of plant steps of a run.
pub const MAX_PLANT_STEPS: u64 = 10_000_000;
/// Largest number of `[[fault]]` tables.
pub const MAX_FAULTS: usize = 64;
/// Longest shown value, name or key in a message (characters).
pub const MAX_SHOWN: usize = 80;

/// A rejected scenario or vehicle file.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct ScenarioError {
    /// Where it came from (built-in name or path).
    pub source: String,
    /// Line and column (1-based) in `source`, when known.
    pub line: Option<(usize, usize)>,
    /// The offending key, dotted (`gains.L`, `fault[0].thruster`); empty for a syntax error.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", escape(&self.source))?;
        if let Some((l, c)) = self.line {
            write!(f, ":{l}:{c}")?;
        }
        if self.key.is_empty() {
            write!(f, ": {}", escape(&self.message))
        } else {
            write!(f, ": `{}`: {}", show(&self.key), escape(&self.message))
        }
    }
}

impl std::error::Error for ScenarioError {}

/// Control characters escaped (`\n`, `\u{1b}`, …), everything else as is.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_control() {
            o.extend(c.escape_default());
        } else {
            o.push(c);
        }
    }
    o
}

/// A value as shown in a message: control characters escaped, at most [`MAX_SHOWN`] characters.
pub fn show(s: &str) -> String {
    let e = escape(s);
    if e.chars().count() <= MAX_SHOWN {
        e
    } else {
        let mut t: String = e.chars().take(MAX_SHOWN - 1).collect();
        t.push('…');
        t
    }
}

/// A number as shown in a message (short exponent form for large or tiny values).
fn num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Shortens the quoted part of a serde message (`invalid type: string "…"`).
fn shorten_quoted(msg: &str) -> String {
    match (msg.find('"'), msg.rfind('"')) {
        (Some(a), Some(b)) if b > a => format!("{}\"{}\"{}", escape(&msg[..a]), show(&msg[a + 1..b]), show(&msg[b + 1..])),
        _ => show(msg),
    }
}

// ---------------------------------------------------------------- reading

/// Reads a scenario or vehicle file: a regular file (not a FIFO, device or
/// directory; a symlink to one is followed and checked), at most
/// [`MAX_FILE_BYTES`], valid UTF-8. `what` names it in the message.
pub fn read_text(path: &Path, what: &str) -> Result<String, String> {
    use std::os::unix::fs::OpenOptionsExt;
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{what} {} is not a regular file ({})", path.display(), file_kind(&meta)));
    }
    // O_NONBLOCK: a FIFO swapped in after the check does not block the open.
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    let meta = f.metadata().map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{what} {} is not a regular file ({})", path.display(), file_kind(&meta)));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(format!("{what} {} is {} bytes, more than the limit of {MAX_FILE_BYTES} bytes (1 MiB)", path.display(), meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(format!("{what} {} grew beyond the limit of {MAX_FILE_BYTES} bytes while being read", path.display()));
    }
    String::from_utf8(bytes).map_err(|e| {
        let ok = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let ok = std::str::from_utf8(ok).unwrap_or_default();
        let (l, c) = line_col(ok, ok.len());
        format!("{what} {}: line {l}, column {c}: invalid UTF-8 (byte 0x{:02x})", path.display(), e.as_bytes()[ok.len()])
    })
}

fn file_kind(m: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = m.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a named pipe"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// 1-based line and column (in characters) of byte offset `at`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let mut at = at;
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map(|l| l.chars().count()).unwrap_or(0) + 1;
    (line, col)
}

/// One parsed document: its text, its spans, and the keys overridden on the command line.
struct Doc<'a> {
    source: &'a str,
    text: &'a str,
    spans: Option<toml_edit::ImDocument<&'a str>>,
    overridden: Vec<(String, String)>,
}

#[derive(Clone, Debug, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// `a.b[2].c` → `[Key a, Key b, Index 2, Key c]`.
fn segments(path: &str) -> Option<Vec<Seg>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() {
            return None;
        }
        out.push(Seg::Key(name.to_string()));
        while let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']')?;
            out.push(Seg::Index(r[..end].parse().ok()?));
            rest = &r[end + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
    }
    Some(out)
}

impl Doc<'_> {
    fn err(&self, key: impl Into<String>, message: impl Into<String>) -> ScenarioError {
        let key = key.into();
        let mut message = message.into();
        let under = |a: &str, b: &str| a == b || a.starts_with(&format!("{b}.")) || a.starts_with(&format!("{b}["));
        if let Some((_, origin)) = self.overridden.iter().find(|(k, _)| !key.is_empty() && (under(&key, k) || under(k, &key))) {
            message = format!("{message} (set on the command line: {})", show(origin));
            return ScenarioError { source: self.source.to_string(), line: None, key, message };
        }
        let line = self.locate(&key).map(|at| line_col(self.text, at));
        ScenarioError { source: self.source.to_string(), line, key, message }
    }

    /// Byte offset of a key's value (or, failing that, of the deepest table or key on its path).
    fn locate(&self, key: &str) -> Option<usize> {
        use toml_edit::{Item, Value};
        fn kv<'b>(kv: Option<(&'b toml_edit::Key, &'b Item)>) -> Option<(Option<std::ops::Range<usize>>, Node<'b>)> {
            kv.map(|(k, v)| (v.span().or(k.span()), Node::Item(v)))
        }
        enum Node<'a> {
            Item(&'a Item),
            Table(&'a toml_edit::Table),
            Value(&'a Value),
        }
        let doc = self.spans.as_ref()?;
        let mut best = None;
        let mut cur = Node::Item(doc.as_item());
        for s in segments(key)? {
            let next = match (&s, cur) {
                (Seg::Key(k), Node::Item(Item::Table(t))) | (Seg::Key(k), Node::Table(t)) => kv(t.get_key_value(k)),
                (Seg::Key(k), Node::Item(Item::Value(Value::InlineTable(t)))) | (Seg::Key(k), Node::Value(Value::InlineTable(t))) => kv(t.get_key_value(k)),
                (Seg::Index(i), Node::Item(Item::ArrayOfTables(a))) => a.get(*i).map(|t| (t.span(), Node::Table(t))),
                (Seg::Index(i), Node::Item(Item::Value(Value::Array(a)))) | (Seg::Index(i), Node::Value(Value::Array(a))) => {
                    a.get(*i).map(|v| (v.span(), Node::Value(v)))
                }
                _ => None,
            };
            match next {
                Some((span, n)) => {
                    best = span.map(|r| r.start).or(best);
                    cur = n;
                }
                None => break,
            }
        }
        best
    }
}

/// TOML text → a table, with line and column for a syntax error.
fn parse_table<'a>(text: &'a str, source: &str) -> Result<(toml::Table, toml_edit::ImDocument<&'a str>), ScenarioError> {
    let syntax = |at: Option<usize>, m: String| ScenarioError {
        source: source.to_string(),
        line: at.map(|a| line_col(text, a)),
        key: String::new(),
        message: format!("TOML syntax: {m}"),
    };
    // TOML forbids control characters other than tab outside strings too; name them.
    if let Some((i, c)) = text.char_indices().find(|(_, c)| c.is_control() && !matches!(c, '\t' | '\n' | '\r')) {
        return Err(syntax(Some(i), format!("control character {} is not allowed", c.escape_default())));
    }
    let doc = toml_edit::ImDocument::parse(text).map_err(|e| {
        let m = e.message().trim().to_string();
        syntax(e.span().map(|s| s.start), if m.is_empty() { "invalid TOML".into() } else { show(&m.replace('\n', "; ")) })
    })?;
    let table: toml::Table = toml::from_str(text).map_err(|e| syntax(e.span().map(|s| s.start), show(e.message().trim())))?;
    Ok((table, doc))
}

/// Deserialises `T` from a table, naming the key of any type or unknown-field error.
fn typed<T: serde::de::DeserializeOwned>(table: toml::Table, doc: &Doc<'_>) -> Result<T, ScenarioError> {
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
        doc.err(key, shorten_quoted(&inner))
    })
}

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

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// Applies one `key.path = value` assignment to a table.
fn assign(table: &mut toml::Table, key: &str, value: &str, origin: &str, source: &str) -> Result<(), ScenarioError> {
    let bad = |m: String| ScenarioError { source: source.to_string(), line: None, key: key.to_string(), message: format!("{m} (from {})", show(origin)) };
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

// ---------------------------------------------------------------- file model

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Option<String>,
    duration_s: Option<f64>,
    control_period_s: Option<f64>,
    plant_step_s: Option<f64>,
    seed: Option<u64>,
    method: Option<String>,
    model_scale: Option<f64>,
    vehicle: Option<String>,
    #[serde(default)]
    initial: InitialFile,
    #[serde(default)]
    reference: ReferenceFile,
    #[serde(default)]
    current: CurrentFile,
    #[serde(default)]
    fault: Vec<FaultFile>,
    #[serde(default)]
    gains: Gains<f64>,
    /// `[link]`: validated by [`link`] (`crate::link_keys`).
    link: Option<toml::Table>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct InitialFile {
    eta: Option<[f64; 6]>,
    eta_dot: Option<[f64; 6]>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct ReferenceFile {
    kind: Option<String>,
    radius_m: Option<f64>,
    omega_rad_s: Option<f64>,
    vz_m_s: Option<f64>,
    eta: Option<[f64; 6]>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct CurrentFile {
    kind: Option<String>,
    speed_m_s: Option<f64>,
    beta_deg: Option<f64>,
    alpha_deg: Option<f64>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct FaultFile {
    thruster: Option<i64>,
    kind: Option<String>,
    start_s: Option<f64>,
    severity: Option<f64>,
    ramp_s: Option<f64>,
    force_n: Option<f64>,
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

// ---------------------------------------------------------------- checks

/// `x` finite and within `[lo, hi]` (the message names the range and unit).
fn in_range(doc: &Doc<'_>, key: &str, x: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, ScenarioError> {
    if x.is_finite() && x >= lo && x <= hi {
        Ok(x)
    } else {
        Err(doc.err(key, format!("must be a finite number in [{}, {}]{unit}, found {}", num(lo), num(hi), num(x))))
    }
}

/// `x` finite and within `(0, hi]`.
fn positive(doc: &Doc<'_>, key: &str, x: f64, hi: f64, unit: &str) -> Result<f64, ScenarioError> {
    if x.is_finite() && x > 0.0 && x <= hi {
        Ok(x)
    } else {
        Err(doc.err(key, format!("must be a positive finite number, at most {}{unit}, found {}", num(hi), num(x))))
    }
}

/// A name: 1–80 characters, no control characters.
fn name_ok(doc: &Doc<'_>, key: &str, s: &str) -> Result<String, ScenarioError> {
    if s.is_empty() || s.chars().count() > MAX_SHOWN || s.chars().any(char::is_control) {
        Err(doc.err(key, format!("must be 1 to {MAX_SHOWN} characters without control characters, found \"{}\"", show(s))))
    } else {
        Ok(s.to_string())
    }
}

/// Rejects the keys (present, i.e. `Some`) that do not apply to a kind.
fn not_for(doc: &Doc<'_>, section: &str, kind: &str, keys: &[(&str, bool)]) -> Result<(), ScenarioError> {
    match keys.iter().find(|(_, present)| *present) {
        Some((k, _)) => Err(doc.err(format!("{section}.{k}"), format!("does not apply to kind = \"{}\"", show(kind)))),
        None => Ok(()),
    }
}

/// Bounds of a pose (`initial.eta`, `reference.eta`): position within ±1e4 m,
/// angles within ±2π, pitch away from ±90°.
fn pose(doc: &Doc<'_>, key: &str, eta: [f64; 6]) -> Result<[f64; 6], ScenarioError> {
    for (i, x) in eta.iter().enumerate() {
        let (lim, unit) = if i < 3 { (1e4, " m") } else { (2.0 * std::f64::consts::PI, " rad") };
        if !x.is_finite() {
            return Err(doc.err(format!("{key}[{i}]"), "must be finite"));
        }
        if x.abs() > lim {
            return Err(doc.err(format!("{key}[{i}]"), format!("must lie within ±{}{unit}, found {}", num(lim), num(*x))));
        }
    }
    if eta[4].cos().abs() < 1e-3 {
        return Err(doc.err(key, "pitch is too close to ±90° (Euler kinematics singular; |cos θ| must be >= 1e-3)"));
    }
    Ok(eta)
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
    /// The vehicle file it was read from (`None`: the built-in `odin`).
    pub vehicle_path: Option<PathBuf>,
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
    /// `[link]`: the link fault injector of `hil`/`serve` (`docs/link-faults.md`; none by default).
    pub link: shared::link_faults::LinkFaults,
    /// The `[link]` keys [`Scenario::link`] was parsed from (printed back by
    /// [`Scenario::to_toml`]).
    pub link_keys: toml::Table,
}

/// `a / b` when it is an integer `n >= 1` (to 1e-9 relative).
fn multiple_of(a: f64, b: f64) -> Option<u64> {
    let r = a / b;
    let n = r.round();
    if (1.0..1e15).contains(&n) && (r - n).abs() <= 1e-9 * n.max(1.0) {
        Some(n as u64)
    } else {
        None
    }
}

/// The paper's initial pose (SPEC §6).
fn default_eta0() -> [f64; 6] {
    let d = std::f64::consts::PI;
    [1.0, 1.0, -1.0, d / 18.0, d / 18.0, 2.0 * d / 9.0]
}

struct Timing {
    duration_s: f64,
    control_period_s: f64,
    plant_step_s: f64,
}

/// `duration_s`, `control_period_s`, `plant_step_s` and the bounds on the counts they imply.
fn timing(doc: &Doc<'_>, f: &ScenarioFile) -> Result<Timing, ScenarioError> {
    let duration_s = positive(doc, "duration_s", f.duration_s.unwrap_or(120.0), MAX_DURATION_S, " s")?;
    let (lo, hi) = CONTROL_PERIOD_RANGE_S;
    let control_period_s = in_range(doc, "control_period_s", f.control_period_s.unwrap_or(0.01), lo, hi, " s")?;
    let plant_step_s = in_range(doc, "plant_step_s", f.plant_step_s.unwrap_or(0.001), MIN_PLANT_STEP_S, hi, " s")?;
    let r = multiple_of(control_period_s, plant_step_s)
        .ok_or_else(|| doc.err("control_period_s", format!("must be an integer multiple (>= 1) of plant_step_s = {}", num(plant_step_s))))?;
    if r > MAX_SUBSTEPS {
        return Err(doc.err("plant_step_s", format!("gives {r} plant steps per control period, more than {MAX_SUBSTEPS}")));
    }
    let n = multiple_of(duration_s, control_period_s)
        .ok_or_else(|| doc.err("duration_s", format!("must be an integer multiple (>= 1) of control_period_s = {}", num(control_period_s))))?;
    if n > MAX_SAMPLES {
        return Err(doc.err("duration_s", format!("gives {n} control samples, more than {MAX_SAMPLES} (raise control_period_s or shorten the run)")));
    }
    if n.saturating_mul(r) > MAX_PLANT_STEPS {
        return Err(doc.err("duration_s", format!("gives {} plant steps, more than {MAX_PLANT_STEPS} (raise plant_step_s or shorten the run)", n * r)));
    }
    Ok(Timing { duration_s, control_period_s, plant_step_s })
}

/// `[initial]`.
fn initial(doc: &Doc<'_>, f: &InitialFile) -> Result<([f64; 6], [f64; 6]), ScenarioError> {
    let eta = pose(doc, "initial.eta", f.eta.unwrap_or_else(default_eta0))?;
    let eta_dot = f.eta_dot.unwrap_or([0.2; 6]);
    for (i, x) in eta_dot.iter().enumerate() {
        if !x.is_finite() {
            return Err(doc.err(format!("initial.eta_dot[{i}]"), "must be finite"));
        }
        in_range(doc, &format!("initial.eta_dot[{i}]"), *x, -10.0, 10.0, if i < 3 { " m/s" } else { " rad/s" })?;
    }
    // The initial state must lie within the divergence bounds.
    let nu = crate::plant::nu_from_eta_dot(&eta.into(), &eta_dot.into()).ok_or_else(|| doc.err("initial.eta", "pitch singular"))?;
    if let Some(why) = crate::divergence::Bounds::default().violation(&eta, &nu.into(), &eta) {
        return Err(doc.err("initial.eta_dot", format!("the initial body velocity is outside the divergence bounds: {why}")));
    }
    Ok((eta, eta_dot))
}

/// `[reference]`.
fn reference(doc: &Doc<'_>, f: &ReferenceFile, eta0: [f64; 6]) -> Result<Reference<f64>, ScenarioError> {
    let kind = f.kind.as_deref().unwrap_or("spiral");
    match kind {
        "spiral" => {
            not_for(doc, "reference", kind, &[("eta", f.eta.is_some())])?;
            Ok(Reference::Spiral {
                radius: in_range(doc, "reference.radius_m", f.radius_m.unwrap_or(3.0), 0.0, 1000.0, " m")?,
                omega: in_range(doc, "reference.omega_rad_s", f.omega_rad_s.unwrap_or(0.15), -10.0, 10.0, " rad/s")?,
                vz: in_range(doc, "reference.vz_m_s", f.vz_m_s.unwrap_or(0.2), -10.0, 10.0, " m/s")?,
            })
        }
        "hold" => {
            not_for(doc, "reference", kind, &[("radius_m", f.radius_m.is_some()), ("omega_rad_s", f.omega_rad_s.is_some()), ("vz_m_s", f.vz_m_s.is_some())])?;
            Ok(Reference::Hold { eta: pose(doc, "reference.eta", f.eta.unwrap_or(eta0))? })
        }
        other => Err(doc.err("reference.kind", format!("unknown reference kind \"{}\" (expected spiral or hold)", show(other)))),
    }
}

/// `[current]`.
fn current(doc: &Doc<'_>, f: &CurrentFile) -> Result<CurrentSpec, ScenarioError> {
    let kind = f.kind.as_deref().unwrap_or("gauss-markov");
    let constant_keys = [("speed_m_s", f.speed_m_s.is_some()), ("beta_deg", f.beta_deg.is_some()), ("alpha_deg", f.alpha_deg.is_some())];
    match kind {
        "none" => {
            not_for(doc, "current", kind, &constant_keys)?;
            Ok(CurrentSpec::None)
        }
        "constant" => Ok(CurrentSpec::Constant {
            speed: in_range(doc, "current.speed_m_s", f.speed_m_s.unwrap_or(0.5), 0.0, 5.0, " m/s")?,
            beta_deg: in_range(doc, "current.beta_deg", f.beta_deg.unwrap_or(0.0), -360.0, 360.0, "°")?,
            alpha_deg: in_range(doc, "current.alpha_deg", f.alpha_deg.unwrap_or(0.0), -90.0, 90.0, "°")?,
        }),
        "gauss-markov" => {
            not_for(doc, "current", kind, &constant_keys)?;
            Ok(CurrentSpec::GaussMarkov { v0: crate::current::OMEGA_MEAN / crate::current::MU, beta0_deg: 0.0 })
        }
        other => Err(doc.err("current.kind", format!("unknown current kind \"{}\" (expected none, constant or gauss-markov)", show(other)))),
    }
}

/// `[[fault]]`, checked against the vehicle's thrust limit.
fn faults(doc: &Doc<'_>, list: &[FaultFile], limit: f64) -> Result<Vec<Fault>, ScenarioError> {
    if list.len() > MAX_FAULTS {
        return Err(doc.err("fault", format!("at most {MAX_FAULTS} [[fault]] tables, found {}", list.len())));
    }
    let mut out = Vec::with_capacity(list.len());
    for (i, ff) in list.iter().enumerate() {
        let k = |s: &str| format!("fault[{i}].{s}");
        if ff.thruster.is_none() && ff.kind.is_none() && ff.start_s.is_none() && ff.severity.is_none() && ff.ramp_s.is_none() && ff.force_n.is_none() {
            return Err(doc.err(format!("fault[{i}]"), "an empty [[fault]] table (write at least its thruster and kind)"));
        }
        let thruster = ff.thruster.unwrap_or(1);
        if !(1..=8).contains(&thruster) {
            return Err(doc.err(k("thruster"), format!("must be 1..8, found {thruster}")));
        }
        let start_s = in_range(doc, &k("start_s"), ff.start_s.unwrap_or(20.0), 0.0, MAX_DURATION_S, " s")?;
        let sev = |x: Option<f64>| -> Result<f64, ScenarioError> {
            let x = x.unwrap_or(0.3);
            if (0.0..=1.0).contains(&x) {
                Ok(x)
            } else {
                Err(doc.err(k("severity"), format!("must lie in [0, 1], found {}", num(x))))
            }
        };
        let kind = ff.kind.as_deref().unwrap_or("abrupt");
        let kind = match kind {
            "abrupt" => {
                not_for(doc, &format!("fault[{i}]"), kind, &[("ramp_s", ff.ramp_s.is_some()), ("force_n", ff.force_n.is_some())])?;
                FaultKind::Abrupt { severity: sev(ff.severity)? }
            }
            "incipient" => {
                not_for(doc, &format!("fault[{i}]"), kind, &[("force_n", ff.force_n.is_some())])?;
                let severity = sev(ff.severity)?;
                let ramp_s = positive(doc, &k("ramp_s"), ff.ramp_s.unwrap_or(10.0), MAX_DURATION_S, " s")?;
                FaultKind::Incipient { severity, ramp_s }
            }
            "stuck" => {
                not_for(doc, &format!("fault[{i}]"), kind, &[("severity", ff.severity.is_some()), ("ramp_s", ff.ramp_s.is_some())])?;
                let f = ff.force_n.unwrap_or(0.0);
                if !(f.is_finite() && f.abs() <= limit) {
                    return Err(doc.err(k("force_n"), format!("must lie within the thrust limit ±{} N, found {}", num(limit), num(f))));
                }
                FaultKind::Stuck { force_n: f }
            }
            other => return Err(doc.err(k("kind"), format!("unknown fault kind \"{}\" (expected abrupt, incipient or stuck)", show(other)))),
        };
        out.push(Fault { thruster: (thruster - 1) as usize, start_s, kind });
    }
    Ok(out)
}

/// `[link]`: the link fault injector's keys (`docs/link-faults.md`).
fn link(doc: &Doc<'_>, t: Option<&toml::Table>) -> Result<shared::link_faults::LinkFaults, ScenarioError> {
    match t {
        None => Ok(shared::link_faults::LinkFaults::default()),
        Some(t) => crate::link_keys::from_table(t).map_err(|e| doc.err(format!("link.{}", e.key), e.message)),
    }
}

/// The `vehicle` key: `"odin"` or a path (relative to the scenario file's directory).
fn vehicle(doc: &Doc<'_>, v: Option<&str>, base: Option<&Path>) -> Result<(VehicleSpec, Option<PathBuf>), ScenarioError> {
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

impl Scenario {
    /// Loads `case1|case2|case3` or a file path.
    pub fn load(arg: &str) -> Result<Self, ScenarioError> {
        Self::load_with(arg, &[])
    }

    /// Loads `case1|case2|case3` or a file path, with `(key path, TOML value, origin)` overrides.
    pub fn load_with(arg: &str, overrides: &[(String, String, String)]) -> Result<Self, ScenarioError> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == arg) {
            return Self::parse(text, arg, None, overrides);
        }
        let path = Path::new(arg);
        let text = read_text(path, "scenario file").map_err(|m| {
            let hint = if !arg.contains('/') && !arg.ends_with(".toml") { " (built-in scenarios: case1, case2, case3)" } else { "" };
            ScenarioError { source: arg.to_string(), line: None, key: String::new(), message: format!("{m}{hint}") }
        })?;
        Self::parse(&text, arg, path.parent(), overrides)
    }

    /// Parses and validates scenario text; `base` resolves a relative vehicle path.
    pub fn from_str(text: &str, source: &str, base: Option<&Path>) -> Result<Self, ScenarioError> {
        Self::parse(text, source, base, &[])
    }

    /// [`Scenario::from_str`] with overrides (see [`Overrides`]).
    pub fn parse(text: &str, source: &str, base: Option<&Path>, overrides: &[(String, String, String)]) -> Result<Self, ScenarioError> {
        if text.len() as u64 > MAX_FILE_BYTES {
            return Err(ScenarioError { source: source.into(), line: None, key: String::new(), message: format!("more than {MAX_FILE_BYTES} bytes") });
        }
        let (mut table, spans) = parse_table(text, source)?;
        for (k, v, origin) in overrides {
            assign(&mut table, k, v, origin, source)?;
        }
        let doc = Doc { source, text, spans: Some(spans), overridden: overrides.iter().map(|(k, _, o)| (k.clone(), o.clone())).collect() };
        let f: ScenarioFile = typed(table, &doc)?;
        let t = timing(&doc, &f)?;
        let default_name = Path::new(source).file_stem().and_then(|s| s.to_str()).unwrap_or("scenario").chars().take(MAX_SHOWN).collect::<String>();
        let name = match &f.name {
            Some(n) => name_ok(&doc, "name", n)?,
            None => name_ok(&doc, "name", &default_name).unwrap_or_else(|_| "scenario".into()),
        };
        let seed = f.seed.unwrap_or(1);
        if seed > i64::MAX as u64 {
            return Err(doc.err("seed", "must be an integer in [0, 2^63 - 1]"));
        }
        let m = f.method.as_deref().unwrap_or("fteso-ftc-pam");
        let method = Method::from_id(m)
            .ok_or_else(|| doc.err("method", format!("unknown method \"{}\" (expected one of: {})", show(m), Method::ALL.map(|m| m.id()).join(", "))))?;
        let model_scale = in_range(&doc, "model_scale", f.model_scale.unwrap_or(0.7), 0.1, 10.0, "")?;
        let (vehicle, vehicle_path) = vehicle(&doc, f.vehicle.as_deref(), base)?;
        let (eta0, eta_dot0) = initial(&doc, &f.initial)?;
        let reference = reference(&doc, &f.reference, eta0)?;
        let current = current(&doc, &f.current)?;
        let faults = faults(&doc, &f.fault, vehicle.params.thrust_limit)?;
        let link = link(&doc, f.link.as_ref())?;
        let link_keys = f.link.clone().unwrap_or_default();
        let gains = f.gains;
        gains.validate().map_err(|ge| doc.err(format!("gains.{}", ge.key), ge.reason))?;
        let sc = Scenario {
            source: source.to_string(),
            name,
            duration_s: t.duration_s,
            control_period_s: t.control_period_s,
            plant_step_s: t.plant_step_s,
            seed,
            method,
            model_scale,
            vehicle,
            vehicle_path,
            eta0,
            eta_dot0,
            reference,
            current,
            faults,
            gains,
            link,
            link_keys,
        };
        sc.controller_config().validate().map_err(|x| doc.err("model_scale", format!("the scaled model is unusable: {x}")))?;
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

    /// The resolved scenario as TOML, every default filled in (`plant-sim scenario PATH`).
    /// Reading it back gives the same scenario.
    pub fn to_toml(&self) -> String {
        use std::fmt::Write;
        let a = |x: &[f64]| format!("[{}]", x.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(", "));
        let q = toml_string;
        let mut s = String::new();
        let _ = writeln!(s, "# Resolved scenario from {} (every key, defaults filled in; docs/scenario.md)", escape(&self.source));
        let _ = writeln!(s, "# {} control samples, {} plant steps per sample", self.samples(), self.substeps());
        let _ = writeln!(s, "name = {}", q(&self.name));
        let _ = writeln!(s, "duration_s = {:?}", self.duration_s);
        let _ = writeln!(s, "control_period_s = {:?}", self.control_period_s);
        let _ = writeln!(s, "plant_step_s = {:?}", self.plant_step_s);
        let _ = writeln!(s, "seed = {}", self.seed);
        let _ = writeln!(s, "method = {}", q(self.method.id()));
        let _ = writeln!(s, "model_scale = {:?}", self.model_scale);
        match &self.vehicle_path {
            None => {
                let _ = writeln!(s, "vehicle = \"odin\"");
            }
            Some(p) => {
                let _ = writeln!(s, "vehicle = {}  # name = {}", q(&p.display().to_string()), q(&self.vehicle.name));
            }
        }
        let _ = writeln!(s, "\n[initial]\neta = {}\neta_dot = {}", a(&self.eta0), a(&self.eta_dot0));
        match self.reference {
            Reference::Spiral { radius, omega, vz } => {
                let _ = writeln!(s, "\n[reference]\nkind = \"spiral\"\nradius_m = {radius:?}\nomega_rad_s = {omega:?}\nvz_m_s = {vz:?}");
            }
            Reference::Hold { eta } => {
                let _ = writeln!(s, "\n[reference]\nkind = \"hold\"\neta = {}", a(&eta));
            }
        }
        match self.current {
            CurrentSpec::None => {
                let _ = writeln!(s, "\n[current]\nkind = \"none\"");
            }
            CurrentSpec::Constant { speed, beta_deg, alpha_deg } => {
                let _ = writeln!(s, "\n[current]\nkind = \"constant\"\nspeed_m_s = {speed:?}\nbeta_deg = {beta_deg:?}\nalpha_deg = {alpha_deg:?}");
            }
            CurrentSpec::GaussMarkov { .. } => {
                let _ = writeln!(s, "\n[current]\nkind = \"gauss-markov\"");
            }
        }
        for f in &self.faults {
            let _ = write!(s, "\n[[fault]]\nthruster = {}\nstart_s = {:?}\n", f.thruster + 1, f.start_s);
            let _ = match f.kind {
                FaultKind::Abrupt { severity } => writeln!(s, "kind = \"abrupt\"\nseverity = {severity:?}"),
                FaultKind::Incipient { severity, ramp_s } => writeln!(s, "kind = \"incipient\"\nseverity = {severity:?}\nramp_s = {ramp_s:?}"),
                FaultKind::Stuck { force_n } => writeln!(s, "kind = \"stuck\"\nforce_n = {force_n:?}"),
            };
        }
        let g = &self.gains;
        let _ = writeln!(s, "\n[gains]");
        for (k, v) in g.values() {
            let _ = match v {
                GainValue::One(v) => writeln!(s, "{k} = {v:?}"),
                GainValue::Six(v) => writeln!(s, "{k} = {}", a(&v)),
            };
        }
        let _ = writeln!(s, "k1_units = {}", q(g.k1_units.id()));
        if !self.link_keys.is_empty() {
            let _ = writeln!(s, "\n[link]  # hil/serve only: the link fault injector (docs/link-faults.md)");
            for (k, v) in &self.link_keys {
                let _ = writeln!(s, "{k} = {v}");
            }
        }
        s
    }
}
