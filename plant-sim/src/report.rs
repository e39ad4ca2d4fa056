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
    for (k, v) in r.metrics.to_json() {
        m.insert(k, v);
    }
    m.insert("completed".into(), json!(r.aborted.is_none() && r.diverged.is_none()));
    m.insert("diverged".into(), json!(r.diverged.is_some()));
    if let Some(d) = &r.diverged {
        m.insert("divergence".into(), json!({"sample": d.sample, "t_s": d.t_s, "reason": d.reason}));
    }
    m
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

/// Table 1: the 3 × 3 metrics beside the paper's, as markdown and JSON.
pub fn table1(results: &[(usize, Method, Metrics)]) -> (String, Value) {
    let get = |case: usize, m: Method| results.iter().find(|(c, mm, _)| *c == case && *mm == m).map(|x| &x.2);
    let mut md = String::new();
    let _ = writeln!(md, "| method | metric | Case 1 ours | Case 1 paper | Case 2 ours | Case 2 paper | Case 3 ours | Case 3 paper |");
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|");
    for m in Method::ALL {
        for (label, idx) in [("mean δ (m)", 0), ("rms δ (m) vs paper MSE", 1), ("SSCS (1e7 N²)", 2)] {
            let _ = write!(md, "| {} | {} |", m.id(), label);
            for case in 1..=3 {
                let p = paper(m, case);
                let pv = [p.0, p.1, p.2][idx];
                match get(case, m) {
                    Some(x) => {
                        let ov = [x.mean_distance_error_m, x.rms_distance_error_m, x.sscs_n2 / 1e7][idx];
                        let _ = write!(md, " {ov:.4} | {pv} |");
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
        let mut ours = Vec::new();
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
            ours.push(v);
        }
        let _ = writeln!(md);
        rel_json.push(json!({"comparison": name, "metric": metric, "paper_case1_pct": paper_pct, "ours_pct": ours}));
    }
    let mut rows = Vec::new();
    for (case, m, x) in results {
        let p = paper(*m, *case);
        let mut o = x.to_json();
        o.insert("case".into(), json!(case));
        o.insert("method".into(), json!(m.id()));
        o.insert("paper_mean_distance_error_m".into(), json!(p.0));
        o.insert("paper_mse_distance_error_m".into(), json!(p.1));
        o.insert("paper_sscs_1e7_n2".into(), json!(p.2));
        rows.push(Value::Object(o));
    }
    (md, json!({"results": rows, "relative_changes": rel_json}))
}
