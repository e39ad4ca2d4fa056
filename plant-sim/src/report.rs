//! Human-readable summaries, `sim` JSON, and the Table 1 report.

use crate::metrics::Metrics;
use crate::scenario::Scenario;
use crate::sim::RunResult;
use controller::Method;
use serde_json::{json, Map, Value};
use std::fmt::Write;

/// One method's row of the paper's Table 1: per case (mean, "mean square error", SSCS in 1e7 N²).
pub type PaperRow = (&'static str, [(f64, f64, f64); 3]);

/// The paper's Table 1: (method, case) → (mean, "mean square error", SSCS in 1e7 N²).
pub const PAPER_TABLE1: [PaperRow; 3] = [
    ("fteso-ftc-pam", [(0.0224, 0.1502, 2.77), (0.0227, 0.1522, 3.49), (0.0212, 0.1482, 2.43)]),
    ("fteso-ftc", [(0.0356, 0.1991, 2.74), (0.0367, 0.2008, 3.48), (0.0328, 0.1863, 2.34)]),
    ("li2019", [(0.0225, 0.1516, 3.81), (0.0236, 0.1527, 4.71), (0.0215, 0.1496, 3.07)]),
];

/// The paper's values for a method and case (1-based).
pub fn paper(method: Method, case: usize) -> (f64, f64, f64) {
    let row = PAPER_TABLE1.iter().find(|(m, _)| *m == method.id()).expect("all methods listed");
    row.1[case - 1]
}

/// The `sim --json` object: scenario, method, samples, wall time, every metric.
pub fn sim_json(sc: &Scenario, r: &RunResult) -> Map<String, Value> {
    let mut m = Map::new();
    m.insert("scenario".into(), json!(sc.name));
    m.insert("source".into(), json!(sc.source));
    m.insert("method".into(), json!(sc.method.id()));
    m.insert("seed".into(), json!(sc.seed));
    m.insert("k1_units".into(), json!(sc.gains.k1_units.id()));
    m.insert("wall_time_s".into(), json!(r.wall_time_s));
    m.insert("provenance".into(), provenance());
    for (k, v) in r.metrics.to_json() {
        m.insert(k, v);
    }
    m.insert("completed".into(), json!(r.aborted.is_none() && r.diverged.is_none()));
    m.insert("diverged".into(), json!(r.diverged.is_some()));
    if let Some(d) = &r.diverged {
        m.insert("divergence".into(), json!({"sample": d.sample, "t_s": d.t_s, "reason": d.reason}));
    }
    for (k, v) in run_context(sc) {
        m.insert(k, v);
    }
    m
}

/// What the figures mark and a reader needs to interpret a run: the thrust
/// limit, the faults (thruster 1-based) and the PAM ramp times.
pub fn run_context(sc: &Scenario) -> Map<String, Value> {
    let mut m = Map::new();
    m.insert("thrust_limit_n".into(), json!(sc.vehicle.params.thrust_limit));
    let faults: Vec<Value> = sc
        .faults
        .iter()
        .map(|f| {
            let (kind, extra) = match f.kind {
                crate::fault::FaultKind::Abrupt { severity } => ("abrupt", json!({"severity": severity})),
                crate::fault::FaultKind::Incipient { severity, ramp_s } => ("incipient", json!({"severity": severity, "ramp_s": ramp_s})),
                crate::fault::FaultKind::Stuck { force_n } => ("stuck", json!({"force_n": force_n})),
            };
            let mut o = json!({"thruster": f.thruster + 1, "start_s": f.start_s, "kind": kind});
            if let (Some(o), Some(e)) = (o.as_object_mut(), extra.as_object()) {
                o.extend(e.clone());
            }
            o
        })
        .collect();
    m.insert("faults".into(), json!(faults));
    m.insert("pam_ramp_s".into(), json!([sc.gains.t1, sc.gains.t2]));
    m
}

/// Provenance of an output: tool version, git commit (when the build knew
/// it), the command line and a UTC timestamp (RFC 3339).
pub fn provenance() -> Value {
    let args: Vec<String> = std::env::args().collect();
    json!({
        "tool": "plant-sim",
        "version": env!("CARGO_PKG_VERSION"),
        "git_commit": option_env!("PLANT_SIM_GIT_COMMIT").filter(|s| !s.is_empty()),
        "git_dirty": option_env!("PLANT_SIM_GIT_DIRTY").map(|s| s == "1"),
        "command_line": args,
        "timestamp_utc": utc_now(),
    })
}

/// The time now as `YYYY-MM-DDTHH:MM:SSZ` (UTC), from the system clock.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    utc_string(secs)
}

/// A Unix time as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian calendar).
pub fn utc_string(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil-from-days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", rem / 3600, (rem / 60) % 60, rem % 60)
}

/// The readable summary of one run.
pub fn sim_summary(sc: &Scenario, r: &RunResult) -> String {
    let m = &r.metrics;
    let mut s = String::new();
    let _ = writeln!(s, "scenario {} ({}), method {}, seed {}, k1 as {}", sc.name, sc.source, sc.method.id(), sc.seed, sc.gains.k1_units.id());
    let _ = writeln!(s, "  samples            {} ({} s at {} s, plant step {} s)", m.samples, sc.duration_s, sc.control_period_s, sc.plant_step_s);
    let _ =
        writeln!(s, "  distance error     mean {:.4} m   rms {:.4} m   std {:.4} m", m.mean_distance_error_m, m.rms_distance_error_m, m.std_distance_error_m);
    match (m.mean_distance_error_after_20s_m, m.max_distance_error_after_20s_m) {
        (Some(mean), Some(max)) => {
            let _ = writeln!(s, "  after 20 s         mean {mean:.4} m   max {max:.4} m   final {:.4} m", m.final_distance_error_m);
            let _ = writeln!(
                s,
                "  heading after 20 s max |ψ−ψd| {:.4} rad ({:.1}°)   mean {:.4} rad",
                m.max_abs_yaw_error_after_20s_rad,
                m.max_abs_yaw_error_after_20s_rad.to_degrees(),
                m.mean_abs_yaw_error_after_20s_rad
            );
        }
        _ => {
            let _ =
                writeln!(s, "  after 20 s         no sample (the run logged {} samples, all before 20 s)   final {:.4} m", m.samples, m.final_distance_error_m);
        }
    }
    if let Some(d) = &r.diverged {
        let _ = writeln!(s, "  DIVERGED           {d}; the metrics cover the {} samples before", m.samples);
    }
    let _ = writeln!(s, "  SSCS               {:.4} ×1e7 N²", m.sscs_n2 / 1e7);
    let _ =
        writeln!(s, "  chattering         {:.1} N   saturated {:.2} %   singular samples {}", m.chattering_n, 100.0 * m.saturated_fraction, m.singular_samples);
    let _ = writeln!(s, "  wall time          {:.1} ms", r.wall_time_s * 1e3);
    s
}

/// Relative change `(ours − base)/base` in percent.
fn rel(a: f64, b: f64) -> f64 {
    100.0 * (a - b) / b
}

/// The rows of our Table 1: label and metric index (see [`table_value`]).
pub const TABLE_ROWS: [(&str, usize); 5] =
    [("mean δ (m)", 0), ("rms δ (m) vs paper MSE", 1), ("SSCS (1e7 N²)", 2), ("max |ψ−ψd| after 20 s (rad)", 3), ("mean |ψ−ψd| after 20 s (rad)", 4)];

/// A metric of Table 1 by index: mean δ, rms δ, SSCS (1e7 N²), max and mean |yaw error| after 20 s.
pub fn table_value(m: &Metrics, idx: usize) -> f64 {
    match idx {
        0 => m.mean_distance_error_m,
        1 => m.rms_distance_error_m,
        2 => m.sscs_n2 / 1e7,
        3 => m.max_abs_yaw_error_after_20s_rad,
        _ => m.mean_abs_yaw_error_after_20s_rad,
    }
}

/// A 95 % interval `(lo, hi)` of a metric over seeds, for `table1 --runs N`.
pub type Interval = (f64, f64);

fn cell(x: &Metrics, idx: usize, ci: Option<Interval>) -> String {
    let v = table_value(x, idx);
    match ci {
        Some((lo, hi)) => format!("{v:.4} [{lo:.4}, {hi:.4}]"),
        None => format!("{v:.4}"),
    }
}

/// Table 1: the 3 × 3 metrics beside the paper's, as markdown and JSON.
pub fn table1(results: &[(usize, Method, Metrics)]) -> (String, Value) {
    table1_with(results, None)
}

/// Table 1 with optional 95 % intervals per (case, method, metric index) beside our values.
pub fn table1_with(results: &[(usize, Method, Metrics)], intervals: Option<&dyn Fn(usize, Method, usize) -> Option<Interval>>) -> (String, Value) {
    let get = |case: usize, m: Method| results.iter().find(|(c, mm, _)| *c == case && *mm == m).map(|x| &x.2);
    let mut md = String::new();
    let _ = writeln!(md, "| method | metric | Case 1 ours | Case 1 paper | Case 2 ours | Case 2 paper | Case 3 ours | Case 3 paper |");
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|");
    for m in Method::ALL {
        for (label, idx) in TABLE_ROWS.iter().map(|r| (r.0, r.1)) {
            let _ = write!(md, "| {} | {} |", m.id(), label);
            for case in 1..=3 {
                let p = paper(m, case);
                let pv = match idx {
                    0 => format!("{}", p.0),
                    1 => format!("{}", p.1),
                    2 => format!("{}", p.2),
                    _ => "—".into(),
                };
                match get(case, m) {
                    Some(x) => {
                        let _ = write!(md, " {} | {pv} |", cell(x, idx, intervals.and_then(|f| f(case, m, idx))));
                    }
                    None => {
                        let _ = write!(md, " — | {pv} |");
                    }
                }
            }
            let _ = writeln!(md);
        }
    }
    // §5.2's relative changes, ours per case beside the paper's Case 1 figures.
    let _ = writeln!(md, "\nRelative changes discussed in the paper's §5.2 (paper: Case 1):\n");
    let _ = writeln!(md, "| comparison | metric | paper Case 1 | ours Case 1 | ours Case 2 | ours Case 3 |");
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|");
    let comps: [(&str, Method, Method, &str, usize, f64); 6] = [
        ("fteso-ftc vs li2019", Method::FtesoFtc, Method::Li2019, "mean δ", 0, 58.22),
        ("fteso-ftc vs li2019", Method::FtesoFtc, Method::Li2019, "MSE/rms δ", 1, 31.33),
        ("fteso-ftc vs li2019", Method::FtesoFtc, Method::Li2019, "SSCS", 2, -28.08),
        ("fteso-ftc-pam vs fteso-ftc", Method::FtesoFtcPam, Method::FtesoFtc, "mean δ", 0, -37.07),
        ("fteso-ftc-pam vs fteso-ftc", Method::FtesoFtcPam, Method::FtesoFtc, "MSE/rms δ", 1, -24.56),
        ("fteso-ftc-pam vs li2019", Method::FtesoFtcPam, Method::Li2019, "SSCS", 2, -29.92),
    ];
    let mut rel_json = Vec::new();
    for (name, a, b, metric, idx, paper_pct) in comps {
        let _ = write!(md, "| {name} | {metric} | {paper_pct:+.2} % |");
        let mut ours = Map::new();
        for case in 1..=3 {
            let v = match (get(case, a), get(case, b)) {
                (Some(x), Some(y)) => {
                    let f = |m: &Metrics| [m.mean_distance_error_m, m.rms_distance_error_m, m.sscs_n2][idx];
                    Some(rel(f(x), f(y)))
                }
                _ => None,
            };
            match v {
                Some(v) => {
                    let _ = write!(md, " {v:+.2} % |");
                }
                None => {
                    let _ = write!(md, " — |");
                }
            }
            ours.insert(format!("case{case}"), json!(v));
        }
        let _ = writeln!(md);
        rel_json.push(json!({"comparison": name, "metric": metric, "paper_case1_pct": paper_pct, "ours_pct": ours}));
    }
    let mut rows = Vec::new();
    let mut cases = Map::new();
    for (case, m, x) in results {
        let p = paper(*m, *case);
        let mut o = x.to_json();
        o.insert("case".into(), json!(case));
        o.insert("method".into(), json!(m.id()));
        o.insert("paper_mean_distance_error_m".into(), json!(p.0));
        o.insert("paper_mse_distance_error_m".into(), json!(p.1));
        o.insert("paper_sscs_1e7_n2".into(), json!(p.2));
        if let Some(f) = intervals {
            let mut ci = Map::new();
            for (label, idx) in TABLE_ROWS {
                let key =
                    ["mean_distance_error_m", "rms_distance_error_m", "sscs_1e7_n2", "max_abs_yaw_error_after_20s_rad", "mean_abs_yaw_error_after_20s_rad"]
                        [idx];
                let _ = label;
                if let Some((lo, hi)) = f(*case, *m, idx) {
                    ci.insert(key.into(), json!([lo, hi]));
                }
            }
            o.insert("ci95".into(), Value::Object(ci));
        }
        let entry = cases.entry(format!("case{case}")).or_insert_with(|| Value::Object(Map::new()));
        if let Some(e) = entry.as_object_mut() {
            e.insert(m.id().into(), Value::Object(o.clone()));
        }
        rows.push(Value::Object(o));
    }
    (md, json!({"provenance": provenance(), "cases": cases, "results": rows, "relative_changes": rel_json}))
}
