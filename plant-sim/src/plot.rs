//! Figures of one run or of several runs overlaid (the paper's Figures 1–6
//! compare the three methods this way), as PNG and SVG, drawn with plotters
//! and an embedded DejaVu font (no system fonts, no external tools).
//!
//! Every figure is drawn from a [`Table`]: the columns of `trajectory.csv`
//! (so `plant-sim plot DIR` redraws exactly what `--out DIR` drew) plus the
//! run's [`Context`] from `metrics.json` (method, thrust limit, faults, PAM
//! ramp times). The figures:
//!
//! | file | what |
//! |---|---|
//! | `trajectory` | overview: x–y path at equal scale, depth, distance error δ (log), heading error |
//! | `path` | x–y at equal scale and depth against time, desired vs actual |
//! | `errors` | position and attitude errors (heading included), δ on a log axis |
//! | `thrusters` | u1..u8 as small multiples, the ±limit, the fault onset and PAM ramp times |
//! | `disturbance` | ẑ2 against what it estimates, from the plant's truth (`d`, or `Γ∘d` for a method whose observer runs on S: li2019) |
//! | `current` | the Earth-frame current `v_c` |
//! | `timing` | real-time runs: release lateness and round trip, failsafe intervals shaded |
//!
//! A panel without samples, or whose values are not finite, shows a note in
//! its place: no axis range is ever built from a non-finite bound (plotters
//! loops forever on an infinite log-axis bound).

use crate::sim::Sample;
use controller::Method;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Registers the embedded font once (plotters' `ab_glyph` text backend).
pub fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// A drawing error (plotters, encoding or writing the file).
pub type DrawError = Box<dyn std::error::Error + Send + Sync>;
type DrawResult = Result<(), DrawError>;

/// Colours by component (single run).
const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Colours of the methods in overlays, by their row of the method table
/// ([`controller::METHODS`], Table 1 order); a table longer than this reuses them.
const METHOD_COLORS: [RGBColor; 6] =
    [RGBColor(31, 119, 180), RGBColor(230, 120, 0), RGBColor(44, 160, 44), RGBColor(214, 39, 40), RGBColor(148, 103, 189), RGBColor(140, 86, 75)];

/// The colour of a method in overlays (and of a run's own line); a run without a method takes the first.
pub fn method_color(m: Option<Method>) -> RGBColor {
    METHOD_COLORS[m.map_or(0, Method::index) % METHOD_COLORS.len()]
}

/// The ids of the runs' methods whose observer runs on `S` (their `ẑ2`
/// estimates `Γ∘d`, not `d`), each once, joined by `/`; `None` without one.
fn estimating_gamma_d(runs: &[Run]) -> Option<String> {
    let ids: Vec<&str> = Method::ALL.into_iter().filter(|m| m.observer_on_s() && runs.iter().any(|r| r.ctx.method == Some(*m))).map(Method::id).collect();
    (!ids.is_empty()).then(|| ids.join("/"))
}

/// The columns of a `trajectory.csv`, by name.
#[derive(Clone, Debug, Default)]
pub struct Table {
    cols: BTreeMap<String, Vec<f64>>,
    /// The seam's `link` column (`fresh`, `late`, `held`, `failsafe`), when the log has one.
    pub link: Option<Vec<String>>,
    rows: usize,
}

impl Table {
    /// A column by its CSV name.
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.cols.get(name).map(|v| v.as_slice())
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    fn c(&self, name: &str) -> &[f64] {
        self.col(name).unwrap_or(&[])
    }

    /// The samples of an in-process run.
    pub fn from_samples(s: &[Sample]) -> Self {
        let mut cols: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        let mut put = |k: String, v: f64| cols.entry(k).or_default().push(v);
        for p in s {
            put("t".into(), p.t);
            for i in 0..6 {
                put(format!("eta{i}"), p.eta[i]);
                put(format!("nu{i}"), p.nu[i]);
                put(format!("eta_d{i}"), p.eta_d[i]);
                put(format!("z2hat{i}"), p.z2hat[i]);
                put(format!("z2true{i}"), p.z2true[i]);
            }
            for i in 0..8 {
                put(format!("u{}", i + 1), p.u[i]);
            }
            for i in 0..3 {
                put(format!("vc{i}"), p.vc[i]);
            }
            put("status".into(), p.status as f64);
        }
        Self { cols, link: None, rows: s.len() }
    }

    /// Parses a `trajectory.csv` (any column order; unknown columns kept; a
    /// non-numeric cell is an error naming the file, line and column).
    pub fn parse(text: &str, source: &str) -> Result<Self, String> {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().ok_or_else(|| format!("{source}: empty file (no header)"))?.split(',').map(str::trim).collect();
        if !header.contains(&"t") {
            return Err(format!("{source}:1: no `t` column"));
        }
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
        let link_at = header.iter().position(|h| *h == "link");
        let mut link = link_at.map(|_| Vec::new());
        let mut rows = 0;
        for (n, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != header.len() {
                return Err(format!("{source}:{}: {} cells, the header has {}", n + 2, cells.len(), header.len()));
            }
            for (i, c) in cells.iter().enumerate() {
                if Some(i) == link_at {
                    link.as_mut().expect("link column").push(c.trim().to_string());
                    cols[i].push(f64::NAN);
                    continue;
                }
                // An empty cell is a value the run did not have (the timing columns of a lock-step run).
                let v = if c.trim().is_empty() {
                    f64::NAN
                } else {
                    c.trim().parse::<f64>().map_err(|e| format!("{source}:{}: column `{}`: `{c}`: {e}", n + 2, header[i]))?
                };
                cols[i].push(v);
            }
            rows += 1;
        }
        Ok(Self { cols: header.iter().map(|h| h.to_string()).zip(cols).collect(), link, rows })
    }
}

/// What the figures mark besides the samples.
#[derive(Clone, Debug, Default)]
pub struct Context {
    /// Legend / title label of the run (usually the method).
    pub label: String,
    /// The method, when known (titles and what ẑ2 estimates).
    pub method: Option<Method>,
    /// The scenario's name, when known.
    pub scenario: Option<String>,
    /// Thrust limit (N).
    pub thrust_limit_n: Option<f64>,
    /// Faults: (thruster 1-based, onset s, description).
    pub faults: Vec<(usize, f64, String)>,
    /// PAM ramp times `t1`, `t2` (s), for a method whose `k1` ramps (fteso-ftc-pam).
    pub pam_ramp_s: Option<(f64, f64)>,
    /// A real-time run's deadline after the planned release (µs; `hil`'s `deadline_us`).
    pub deadline_us: Option<f64>,
}

impl Context {
    /// Reads what `metrics.json` says (missing keys leave defaults).
    pub fn from_json(v: &Value) -> Self {
        let method = v.get("method").and_then(Value::as_str).and_then(Method::from_id);
        let faults = v
            .get("faults")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|f| {
                        Some((
                            f.get("thruster")?.as_u64()? as usize,
                            f.get("start_s")?.as_f64()?,
                            f.get("kind").and_then(Value::as_str).unwrap_or("fault").to_string(),
                        ))
                    })
                    .collect()
            })
            .unwrap_or_default();
        let pam = v.get("pam_ramp_s").and_then(Value::as_array).and_then(|a| Some((a.first()?.as_f64()?, a.get(1)?.as_f64()?)));
        Self {
            label: method.map(|m| m.id().to_string()).unwrap_or_else(|| "run".into()),
            method,
            scenario: v.get("scenario").and_then(Value::as_str).map(str::to_string),
            thrust_limit_n: v.get("thrust_limit_n").and_then(Value::as_f64),
            faults,
            pam_ramp_s: if method.is_some_and(Method::ramps_k1) { pam } else { None },
            deadline_us: v.get("deadline_us").and_then(Value::as_f64).filter(|d| d.is_finite() && *d > 0.0),
        }
    }
}

/// One run to draw.
#[derive(Clone, Debug)]
pub struct Run {
    /// Its samples.
    pub table: Table,
    /// Its context.
    pub ctx: Context,
}

impl Run {
    /// Reads `DIR/trajectory.csv` and (when present) `DIR/metrics.json`.
    pub fn load(dir: &Path) -> Result<Self, String> {
        let p = dir.join("trajectory.csv");
        let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        let table = Table::parse(&text, &p.display().to_string())?;
        let mp = dir.join("metrics.json");
        let ctx = match std::fs::read_to_string(&mp) {
            Ok(t) => Context::from_json(&serde_json::from_str(&t).map_err(|e| format!("{}: {e}", mp.display()))?),
            Err(_) => Context { label: dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(), ..Default::default() },
        };
        Ok(Self { table, ctx })
    }
}

// ---------------------------------------------------------------- helpers

/// Finite range of values with 5 % padding; `None` without a finite value.
fn range(it: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in it.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return None;
    }
    let span = hi - lo;
    let pad = if span.is_finite() && span > 0.0 { span * 0.05 } else { lo.abs().max(1e-9) * 0.05 + 1e-9 };
    let (a, b) = (lo - pad, hi + pad);
    (a.is_finite() && b.is_finite() && a < b).then_some((a, b))
}

/// Positive finite range for a log axis, widened to at least one decade.
fn log_range(it: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in it.filter(|x| x.is_finite() && *x > 0.0) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() || !hi.is_finite() || hi > 1e300 {
        return None;
    }
    let lo = (lo * 0.8).max(1e-12);
    let mut hi = hi * 1.25;
    if hi < lo * 10.0 {
        hi = lo * 10.0;
    }
    Some((lo, hi))
}

/// Min/max decimation to about `buckets` buckets: keeps the envelope of a
/// chattering series (what the eye must see) at a fraction of the points.
fn decimate(t: &[f64], y: &[f64], buckets: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n <= 2 * buckets {
        return (0..n).filter(|&i| t[i].is_finite() && y[i].is_finite()).map(|i| (t[i], y[i])).collect();
    }
    let per = n.div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for chunk in (0..n).collect::<Vec<_>>().chunks(per) {
        let (mut imin, mut imax) = (None::<usize>, None::<usize>);
        for &i in chunk {
            if !(t[i].is_finite() && y[i].is_finite()) {
                continue;
            }
            if imin.is_none_or(|j| y[i] < y[j]) {
                imin = Some(i);
            }
            if imax.is_none_or(|j| y[i] > y[j]) {
                imax = Some(i);
            }
        }
        if let (Some(a), Some(b)) = (imin, imax) {
            let (a, b) = if a <= b { (a, b) } else { (b, a) };
            out.push((t[a], y[a]));
            if b != a {
                out.push((t[b], y[b]));
            }
        }
    }
    out
}

/// Draws a note in place of a panel.
fn note<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, caption: &str, msg: &str) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (w, h) = area.dim_in_pixel();
    area.draw(&Rectangle::new([(4, 4), (w as i32 - 4, h as i32 - 4)], RGBColor(190, 190, 190).stroke_width(1)))?;
    area.draw(&Text::new(caption.to_string(), (16, 12), ("sans-serif", 18).into_font()))?;
    area.draw(&Text::new(msg.to_string(), (16, h as i32 / 2), ("sans-serif", 18).into_font().color(&RGBColor(160, 40, 40))))?;
    Ok(())
}

fn t_range(runs: &[Run]) -> Option<(f64, f64)> {
    let hi = runs
        .iter()
        .filter_map(|r| r.table.c("t").iter().copied().filter(|x| x.is_finite()).fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x)))))
        .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x))))?;
    Some((0.0, hi.max(1e-2)))
}

fn no_samples(runs: &[Run]) -> bool {
    runs.iter().all(|r| r.table.is_empty())
}

fn color_of(runs: &[Run], k: usize, component: usize) -> RGBColor {
    if runs.len() == 1 {
        COLORS[component % COLORS.len()]
    } else {
        method_color(runs[k].ctx.method)
    }
}

fn wrapped(a: f64) -> f64 {
    shared::math::wrap_pi(a)
}

/// Error series `eta_i − eta_d_i` (angles wrapped).
fn error_col(t: &Table, i: usize) -> Vec<f64> {
    let (a, b) = (t.c(&format!("eta{i}")), t.c(&format!("eta_d{i}")));
    a.iter().zip(b).map(|(x, y)| if i >= 3 { wrapped(x - y) } else { x - y }).collect()
}

/// Distance error δ.
fn delta_col(t: &Table) -> Vec<f64> {
    let e: Vec<Vec<f64>> = (0..3).map(|i| error_col(t, i)).collect();
    let n = e.iter().map(Vec::len).min().unwrap_or(0);
    (0..n).map(|k| (e[0][k] * e[0][k] + e[1][k] * e[1][k] + e[2][k] * e[2][k]).sqrt()).collect()
}

/// One time-series panel: several (label, colour, t, y, dashed) series.
struct Line<'a> {
    label: Option<String>,
    color: RGBColor,
    t: &'a [f64],
    y: Vec<f64>,
    dashed: bool,
    faint: bool,
    width: u32,
}

#[allow(clippy::too_many_arguments)]
fn series_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    lines: &[Line],
    t: (f64, f64),
    log: bool,
    marks: &[(f64, RGBColor)],
    hlines: &[(f64, RGBColor)],
    shade: &[(f64, f64)],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    if lines.iter().all(|l| l.t.is_empty()) {
        return note(area, caption, "no samples");
    }
    let Some((y0, y1)) = y_range(lines, hlines, log) else {
        return note(area, caption, if log { "no finite positive values to draw" } else { "no finite values to draw" });
    };
    let corner = legend_corner(area.dim_in_pixel(), lines, t, (y0, y1), log).0;
    let mut b = ChartBuilder::on(area);
    b.caption(caption, ("sans-serif", 17)).margin(8).x_label_area_size(30).y_label_area_size(62);
    macro_rules! body {
        ($c:expr) => {{
            let mut c = $c;
            // Every interval at least 0.4 % of the axis wide (a few pixels), so a short one is seen too.
            let min_w = (t.1 - t.0) * 0.004;
            for &(a, z) in shade {
                let (a, z) = if z - a < min_w { ((a + z - min_w) / 2.0, (a + z + min_w) / 2.0) } else { (a, z) };
                c.draw_series(std::iter::once(Rectangle::new([(a, y0), (z, y1)], RGBColor(255, 80, 80).mix(0.25).filled())))?;
            }
            for &(x, col) in marks {
                c.draw_series(DashedLineSeries::new(vec![(x, y0), (x, y1)], 6, 4, col.stroke_width(1)))?;
            }
            for &(y, col) in hlines {
                c.draw_series(DashedLineSeries::new(vec![(t.0, y), (t.1, y)], 8, 5, col.stroke_width(1)))?;
            }
            // The busiest series (a chattering one is a block of colour) at the back.
            let tv = |l: &Line| l.y.windows(2).map(|w| (w[1] - w[0]).abs()).filter(|x| x.is_finite()).sum::<f64>();
            let mut order: Vec<&Line> = lines.iter().collect();
            order.sort_by(|a, b| b.faint.cmp(&a.faint).then(tv(b).total_cmp(&tv(a))));
            for l in order {
                let pts: Vec<(f64, f64)> = decimate(l.t, &l.y, 1500).into_iter().filter(|p| !log || p.1 > 0.0).collect();
                let style = if l.faint { l.color.mix(0.25).stroke_width(l.width) } else { l.color.stroke_width(l.width) };
                if l.dashed {
                    c.draw_series(DashedLineSeries::new(pts, 5, 3, style))?;
                } else {
                    c.draw_series(LineSeries::new(pts, style))?;
                }
            }
            // The legend in the order the lines were given (the same in every
            // panel of a figure), whatever order they were drawn in.
            let mut labelled = false;
            for l in lines {
                if let Some(lab) = &l.label {
                    labelled = true;
                    // A faint line's swatch is faint too.
                    let col = if l.faint { l.color.mix(0.35) } else { l.color.mix(1.0) };
                    let s = c.draw_series(LineSeries::new(std::iter::empty::<(f64, f64)>(), col.stroke_width(2)))?.label(lab.clone());
                    if l.dashed {
                        // A dashed swatch for a dashed line.
                        s.legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (7, 0)], col.stroke_width(2))
                                + PathElement::new(vec![(11, 0), (18, 0)], col.stroke_width(2))
                        });
                    } else {
                        s.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
                    }
                }
            }
            if labelled {
                c.configure_series_labels()
                    .position(corner.clone())
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
        }};
    }
    if log {
        let mut c = b.build_cartesian_2d(t.0..t.1, (y0..y1).log_scale())?;
        c.configure_mesh()
            .x_desc("t (s)")
            .y_desc(y_desc)
            .y_label_formatter(&|v| fmt_log(*v))
            .label_style(("sans-serif", 13))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        body!(c);
    } else {
        let mut c = b.build_cartesian_2d(t.0..t.1, y0..y1)?;
        c.configure_mesh().x_desc("t (s)").y_desc(y_desc).label_style(("sans-serif", 13)).light_line_style(WHITE.mix(0.0)).draw()?;
        body!(c);
    }
    Ok(())
}

/// The vertical range of a panel: its lines and horizontal marks.
fn y_range(lines: &[Line], hlines: &[(f64, RGBColor)], log: bool) -> Option<(f64, f64)> {
    let all = || lines.iter().flat_map(|l| l.y.iter().copied()).chain(hlines.iter().map(|h| h.0));
    if log {
        log_range(all())
    } else {
        range(all())
    }
}

/// The corner of a panel where its legend covers the fewest data points
/// (upper right when several are equally empty), and how many it covers
/// there. The legend's size is estimated from its labels at the 13 px font
/// the panels use.
fn legend_corner(dim: (u32, u32), lines: &[Line], t: (f64, f64), y: (f64, f64), log: bool) -> (SeriesLabelPosition, usize) {
    let labels: Vec<&String> = lines.iter().filter_map(|l| l.label.as_ref()).collect();
    // The plot area inside the label areas, margins and caption of `series_panel`.
    let (pw, ph) = ((dim.0 as f64 - 62.0 - 16.0).max(1.0), (dim.1 as f64 - 30.0 - 16.0 - 26.0).max(1.0));
    // With a clearance of about 20 px around the box, so a legend does not touch the data either.
    let (bw, bh) = (labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64 * 7.0 + 70.0, labels.len() as f64 * 17.0 + 40.0);
    let (fw, fh) = ((bw / pw).min(1.0), (bh / ph).min(1.0));
    let fy = |v: f64| if log { (v.ln() - y.0.ln()) / (y.1.ln() - y.0.ln()) } else { (v - y.0) / (y.1 - y.0) };
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let mut count = [0usize; 4];
    for l in lines {
        for (a, b) in decimate(l.t, &l.y, 400) {
            if log && b <= 0.0 {
                continue;
            }
            let (x, v) = ((a - t.0) / (t.1 - t.0), fy(b));
            for (k, &(_, right, upper)) in corners.iter().enumerate() {
                let inx = if right { x >= 1.0 - fw } else { x <= fw };
                let iny = if upper { v >= 1.0 - fh } else { v <= fh };
                count[k] += usize::from(inx && iny);
            }
        }
    }
    let best = (0..4).min_by_key(|&k| count[k]).unwrap_or(0);
    (corners[best].0.clone(), count[best])
}

/// One small multiple's lines and horizontal marks.
type Panel<'a> = (Vec<Line<'a>>, Vec<(f64, RGBColor)>);

/// Small multiples share one legend: it goes to the panel whose best corner
/// covers the fewest points, and the labels of every other panel are
/// dropped. `panels` are each panel's lines (all labelled alike) and
/// horizontal marks.
fn one_legend(dim: (u32, u32), panels: &mut [Panel], t: (f64, f64)) {
    let score = |(lines, hl): &Panel| match y_range(lines, hl, false) {
        Some(y) if lines.iter().any(|l| l.label.is_some()) => legend_corner(dim, lines, t, y, false).1,
        _ => usize::MAX,
    };
    let best = (0..panels.len()).min_by_key(|&k| score(&panels[k])).unwrap_or(0);
    for (k, (lines, _)) in panels.iter_mut().enumerate() {
        if k != best {
            for l in lines.iter_mut() {
                l.label = None;
            }
        }
    }
}

/// Log-axis labels readable on short runs too ("0.002", "0.05", "3", "1e-5").
fn fmt_log(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e4).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

fn fault_marks(runs: &[Run]) -> Vec<(f64, RGBColor)> {
    let mut m: Vec<(f64, RGBColor)> = Vec::new();
    for r in runs {
        for f in &r.ctx.faults {
            if !m.iter().any(|x| x.0 == f.1) {
                m.push((f.1, RGBColor(200, 0, 0)));
            }
        }
    }
    m
}

fn pam_marks(runs: &[Run]) -> Vec<(f64, RGBColor)> {
    runs.iter().filter_map(|r| r.ctx.pam_ramp_s).take(1).flat_map(|(a, b)| [(a, RGBColor(90, 90, 90)), (b, RGBColor(90, 90, 90))]).collect()
}

fn legend_line(runs: &[Run]) -> String {
    let mut s = Vec::new();
    if runs.iter().any(|r| !r.ctx.faults.is_empty()) {
        let f: Vec<String> = runs[0].ctx.faults.iter().map(|(i, t, k)| format!("T{i} {k} at {t} s")).collect();
        s.push(format!("red dashed: fault onset ({})", f.join(", ")));
    }
    s.join("   ·   ")
}

fn pam_legend(runs: &[Run]) -> Option<String> {
    runs.iter().find_map(|r| r.ctx.pam_ramp_s).map(|(a, b)| format!("grey dashed: PAM ramp of k1, t1 = {a} s to t2 = {b} s"))
}

fn footer<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, text: &str) -> Result<DrawingArea<DB, Shift>, DrawError>
where
    DB::ErrorType: 'static,
{
    if text.is_empty() {
        return Ok(root.clone());
    }
    let (_, h) = root.dim_in_pixel();
    let (top, bottom) = root.split_vertically(h - 26);
    bottom.draw(&Text::new(text.to_string(), (14, 4), ("sans-serif", 15).into_font().color(&RGBColor(60, 60, 60))))?;
    Ok(top)
}

// ---------------------------------------------------------------- figures

/// Horizontal path at equal scale, desired vs actual.
fn xy_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, runs: &[Run]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let caption = "path, horizontal plane (equal scale)";
    if no_samples(runs) {
        return note(area, caption, "no samples");
    }
    let xs = runs.iter().flat_map(|r| r.table.c("eta0").iter().chain(r.table.c("eta_d0")).copied().collect::<Vec<_>>());
    let ys = runs.iter().flat_map(|r| r.table.c("eta1").iter().chain(r.table.c("eta_d1")).copied().collect::<Vec<_>>());
    let (Some((x0, x1)), Some((y0, y1))) = (range(xs), range(ys)) else {
        return note(area, caption, "no finite positions to draw");
    };
    // Equal scale: widen the shorter span to the plot area's aspect ratio.
    let (w, h) = area.dim_in_pixel();
    let (pw, ph) = ((w as f64 - 62.0 - 16.0).max(10.0), (h as f64 - 30.0 - 16.0 - 26.0).max(10.0));
    // horizontal axis: y (east), vertical axis: x (north)
    let (mut a0, mut a1, mut b0, mut b1) = (y0, y1, x0, x1);
    let per_px = ((a1 - a0) / pw).max((b1 - b0) / ph);
    let (ca, cb) = ((a0 + a1) / 2.0, (b0 + b1) / 2.0);
    a0 = ca - per_px * pw / 2.0;
    a1 = ca + per_px * pw / 2.0;
    b0 = cb - per_px * ph / 2.0;
    b1 = cb + per_px * ph / 2.0;
    let mut c =
        ChartBuilder::on(area).caption(caption, ("sans-serif", 17)).margin(8).x_label_area_size(30).y_label_area_size(62).build_cartesian_2d(a0..a1, b0..b1)?;
    c.configure_mesh().x_desc("y (m, east)").y_desc("x (m, north)").label_style(("sans-serif", 13)).light_line_style(WHITE.mix(0.0)).draw()?;
    let r0 = &runs[0].table;
    let reference: Vec<(f64, f64)> = r0.c("eta_d1").iter().zip(r0.c("eta_d0")).map(|(a, b)| (*a, *b)).filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
    c.draw_series(DashedLineSeries::new(reference, 6, 4, BLACK.stroke_width(1)))?.label("reference").legend(|(x, y)| {
        EmptyElement::at((x, y))
            + PathElement::new(vec![(0, 0), (7, 0)], BLACK.stroke_width(2))
            + PathElement::new(vec![(11, 0), (18, 0)], BLACK.stroke_width(2))
    });
    for (k, r) in runs.iter().enumerate() {
        let col = if runs.len() == 1 { COLORS[0] } else { color_of(runs, k, 0) };
        let pts: Vec<(f64, f64)> =
            r.table.c("eta1").iter().zip(r.table.c("eta0")).map(|(a, b)| (*a, *b)).filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
        if let Some(&p0) = pts.first() {
            c.draw_series(std::iter::once(Circle::new(p0, 4, col.filled())))?;
        }
        c.draw_series(LineSeries::new(pts, col.stroke_width(2)))?
            .label(r.ctx.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

fn depth_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, runs: &[Run], t: (f64, f64)) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let mut lines = vec![Line {
        label: Some("reference".into()),
        color: BLACK,
        t: runs[0].table.c("t"),
        y: runs[0].table.c("eta_d2").to_vec(),
        dashed: true,
        faint: false,
        width: 1,
    }];
    for (k, r) in runs.iter().enumerate() {
        lines.push(Line {
            label: Some(r.ctx.label.clone()),
            color: if runs.len() == 1 { COLORS[0] } else { color_of(runs, k, 0) },
            t: r.table.c("t"),
            y: r.table.c("eta2").to_vec(),
            dashed: false,
            faint: false,
            width: 2,
        });
    }
    series_panel(area, "depth z (positive down)", "z (m)", &lines, t, false, &[], &[], &[])
}

fn delta_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, runs: &[Run], t: (f64, f64)) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let lines = per_run(runs, COLORS[3], |r| delta_col(&r.table));
    series_panel(area, "distance error δ = |p − p_d| (log)", "δ (m)", &lines, t, true, &fault_marks(runs), &[], &[])
}

fn angle_error_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, runs: &[Run], t: (f64, f64), i: usize, caption: &str) -> DrawResult
where
    DB::ErrorType: 'static,
{
    error_panel(area, runs, t, i, caption, &error_lines(runs, i))
}

/// The zero line of an error panel.
const ZERO_LINE: (f64, RGBColor) = (0.0, RGBColor(150, 150, 150));

fn error_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, runs: &[Run], t: (f64, f64), i: usize, caption: &str, lines: &[Line]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    series_panel(area, caption, if i >= 3 { "error (deg)" } else { "error (m)" }, lines, t, false, &fault_marks(runs), &[ZERO_LINE], &[])
}

/// The error of pose component `i` (m, or degrees for the angles), one line per run.
fn error_lines(runs: &[Run], i: usize) -> Vec<Line<'_>> {
    per_run(runs, COLORS[i], |r| error_col(&r.table, i).iter().map(|x| if i >= 3 { x.to_degrees() } else { *x }).collect())
}

/// One thin line per run: `y` of each, labelled by its method when several
/// are overlaid (one run alone is drawn in `single`).
fn per_run<'a>(runs: &'a [Run], single: RGBColor, y: impl Fn(&'a Run) -> Vec<f64>) -> Vec<Line<'a>> {
    runs.iter()
        .enumerate()
        .map(|(k, r)| Line {
            label: (runs.len() > 1).then(|| r.ctx.label.clone()),
            color: if runs.len() == 1 { single } else { color_of(runs, k, 0) },
            t: r.table.c("t"),
            y: y(r),
            dashed: false,
            faint: false,
            width: 1,
        })
        .collect()
}

fn title_root<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str) -> Result<DrawingArea<DB, Shift>, DrawError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    Ok(root.titled(title, ("sans-serif", 22).into_font().style(FontStyle::Bold))?)
}

fn draw_trajectory<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, runs: &[Run]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = title_root(root, title)?;
    let root = footer(&root, &legend_line(runs))?;
    let p = root.split_evenly((2, 2));
    let Some(t) = t_range(runs) else {
        for (a, c) in p.iter().zip(["path", "depth", "distance error δ", "heading error"]) {
            note(a, c, "no samples")?;
        }
        return Ok(());
    };
    xy_panel(&p[0], runs)?;
    depth_panel(&p[1], runs, t)?;
    delta_panel(&p[2], runs, t)?;
    angle_error_panel(&p[3], runs, t, 5, "heading (yaw) error ψ − ψ_d")?;
    Ok(())
}

fn draw_path<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, runs: &[Run]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = title_root(root, title)?;
    let (a, b) = root.split_horizontally((root.dim_in_pixel().0 as f64 * 0.55) as u32);
    xy_panel(&a, runs)?;
    match t_range(runs) {
        Some(t) => depth_panel(&b, runs, t),
        None => note(&b, "depth", "no samples"),
    }
}

fn draw_errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, runs: &[Run]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = title_root(root, title)?;
    let root = footer(&root, &legend_line(runs))?;
    let (top, bottom) = root.split_vertically((root.dim_in_pixel().1 as f64 * 0.68) as u32);
    let p = top.split_evenly((2, 3));
    let names = ["x − x_d", "y − y_d", "z − z_d", "roll φ − φ_d", "pitch θ − θ_d", "heading (yaw) ψ − ψ_d"];
    let Some(t) = t_range(runs) else {
        for (a, c) in p.iter().zip(names) {
            note(a, c, "no samples")?;
        }
        return note(&bottom, "distance error δ", "no samples");
    };
    let mut panels: Vec<Panel> = (0..6).map(|i| (error_lines(runs, i), vec![ZERO_LINE])).collect();
    one_legend(p[0].dim_in_pixel(), &mut panels, t);
    for (i, (lines, _)) in panels.iter().enumerate() {
        error_panel(&p[i], runs, t, i, names[i], lines)?;
    }
    delta_panel(&bottom, runs, t)
}

fn draw_thrusters<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, runs: &[Run]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = title_root(root, title)?;
    let root = footer(&root, &{
        let mut s = legend_line(runs);
        if let Some(l) = runs.iter().find_map(|r| r.ctx.thrust_limit_n) {
            s = format!("black dashed: ±{l} N limit   ·   {s}");
        }
        if let Some(p) = pam_legend(runs) {
            s = format!("{s}   ·   {p}");
        }
        s
    })?;
    let p = root.split_evenly((4, 2));
    let limit = runs.iter().find_map(|r| r.ctx.thrust_limit_n);
    let pam = pam_marks(runs);
    let faulted = |i: usize| -> Vec<&(usize, f64, String)> { runs.first().map(|r| r.ctx.faults.iter().filter(|f| f.0 == i + 1).collect()).unwrap_or_default() };
    let caption = |i: usize| {
        let f = faulted(i);
        if f.is_empty() {
            format!("thruster T{}", i + 1)
        } else {
            format!("thruster T{} — {} from {} s", i + 1, f[0].2, f[0].1)
        }
    };
    let Some(t) = t_range(runs) else {
        for (i, panel) in p.iter().enumerate().take(8) {
            note(panel, &caption(i), "no samples")?;
        }
        return Ok(());
    };
    let hl: Vec<(f64, RGBColor)> = limit.map(|l| vec![(l, BLACK), (-l, BLACK)]).unwrap_or_default();
    let mut panels: Vec<Panel> = (0..8)
        .map(|i| {
            let name = format!("u{}", i + 1);
            (per_run(runs, COLORS[0], |r| r.table.c(&name).to_vec()), hl.clone())
        })
        .collect();
    one_legend(p[0].dim_in_pixel(), &mut panels, t);
    for (i, (panel, (lines, hl))) in p.iter().zip(&panels).enumerate() {
        let mut marks: Vec<(f64, RGBColor)> = faulted(i).iter().map(|f| (f.1, RGBColor(200, 0, 0))).collect();
        marks.extend(pam.iter().copied());
        series_panel(panel, &caption(i), "u (N)", lines, t, false, &marks, hl, &[])?;
    }
    Ok(())
}

fn draw_disturbance<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, runs: &[Run]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = title_root(root, title)?;
    let on_s = estimating_gamma_d(runs);
    let li = on_s.is_some();
    let mut foot = String::from("solid: ẑ2   ·   dashed: its target from the plant's truth, 0.5 s moving mean");
    if runs.len() == 1 {
        foot.push_str("   ·   faint: per sample (follows the chattering command)");
    }
    if let Some(ids) = &on_s {
        foot.push_str(&format!("   ·   {ids} estimates Γ∘d, Γ = (7/6)|ė|^(1/6)"));
    }
    let root = footer(&root, &foot)?;
    let p = root.split_evenly((2, 3));
    let names = ["x", "y", "z", "roll φ", "pitch θ", "yaw ψ"];
    let what = if runs.len() == 1 && li { "Γ∘d" } else { "d" };
    let caption = |i: usize| format!("{}: ẑ2 vs {what}", names[i]);
    let Some(t) = t_range(runs) else {
        for (i, panel) in p.iter().enumerate() {
            note(panel, &caption(i), "no samples")?;
        }
        return Ok(());
    };
    let logged = |i: usize| runs.iter().any(|r| r.table.col(&format!("z2true{i}")).is_some() || r.table.col(&format!("z2hat{i}")).is_some());
    let mut panels: Vec<Panel> = Vec::new();
    for i in 0..6 {
        let mut lines = Vec::new();
        for (k, r) in runs.iter().enumerate() {
            if !logged(i) {
                break;
            }
            let col = if runs.len() == 1 { COLORS[0] } else { color_of(runs, k, 0) };
            let lab = |s: &str| Some(if runs.len() == 1 { s.to_string() } else { format!("{} {s}", r.ctx.label) });
            if let Some(z) = r.table.col(&format!("z2true{i}")) {
                let tc = if runs.len() == 1 { BLACK } else { col };
                if runs.len() == 1 {
                    lines.push(Line { label: lab("per sample"), color: BLACK, t: r.table.c("t"), y: z.to_vec(), dashed: false, faint: true, width: 1 });
                }
                let target = if r.ctx.method.is_some_and(Method::observer_on_s) { "Γ∘d (truth)" } else { "d (truth)" };
                lines.push(Line { label: lab(target), color: tc, t: r.table.c("t"), y: moving_mean(z, 50), dashed: true, faint: false, width: 1 });
            }
            lines.push(Line {
                label: lab("ẑ2"),
                color: col,
                t: r.table.c("t"),
                y: r.table.c(&format!("z2hat{i}")).to_vec(),
                dashed: false,
                faint: false,
                width: 2,
            });
        }
        panels.push((lines, Vec::new()));
    }
    one_legend(p[0].dim_in_pixel(), &mut panels, t);
    for (i, (lines, _)) in panels.iter().enumerate() {
        if !logged(i) {
            note(&p[i], &caption(i), "the log has no z2hat/z2true columns")?;
            continue;
        }
        let unit = if i < 3 { "m/s²" } else { "rad/s²" };
        let y_desc = if runs.len() == 1 && li { format!("Γ∘d ({unit} · Γ)") } else { unit.to_string() };
        series_panel(&p[i], &caption(i), &y_desc, lines, t, false, &fault_marks(runs), &[], &[])?;
    }
    Ok(())
}

fn draw_current<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, runs: &[Run]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = title_root(root, title)?;
    let r = &runs[0].table;
    let Some(t) = t_range(&runs[..1]) else {
        return note(&root, "current", "no samples");
    };
    if r.col("vc0").is_none() || r.col("vc1").is_none() || r.col("vc2").is_none() {
        return note(&root, "current", "the log has no vc0..vc2 columns");
    }
    let (a, b) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let names = ["north", "east", "down"];
    let lines: Vec<Line> = (0..3)
        .map(|i| Line {
            label: Some(format!("v_c {} ", names[i])),
            color: COLORS[i],
            t: r.c("t"),
            y: r.c(&format!("vc{i}")).to_vec(),
            dashed: false,
            faint: false,
            width: 1,
        })
        .collect();
    series_panel(&a, "Earth-frame current v_c (Gauss–Markov, SPEC §3)", "m/s", &lines, t, false, &[], &[], &[])?;
    let speed: Vec<f64> = (0..r.len()).map(|k| (0..3).map(|i| r.c(&format!("vc{i}"))[k].powi(2)).sum::<f64>().sqrt()).collect();
    let dir: Vec<f64> = (0..r.len()).map(|k| r.c("vc1")[k].atan2(r.c("vc0")[k]).to_degrees()).collect();
    let (b1, b2) = b.split_horizontally(b.dim_in_pixel().0 / 2);
    series_panel(
        &b1,
        "speed |v_c|",
        "m/s",
        &[Line { label: None, color: COLORS[0], t: r.c("t"), y: speed, dashed: false, faint: false, width: 1 }],
        t,
        false,
        &[],
        &[],
        &[],
    )?;
    series_panel(
        &b2,
        "direction β_c = atan2(east, north)",
        "deg",
        &[Line { label: None, color: COLORS[1], t: r.c("t"), y: dir, dashed: false, faint: false, width: 1 }],
        t,
        false,
        &[],
        &[],
        &[],
    )?;
    Ok(())
}

/// Centred moving mean over `w` samples (non-finite samples skipped).
fn moving_mean(y: &[f64], w: usize) -> Vec<f64> {
    let n = y.len();
    let half = w / 2;
    let mut pre = vec![(0.0, 0usize); n + 1];
    for i in 0..n {
        let (s, c) = pre[i];
        pre[i + 1] = if y[i].is_finite() { (s + y[i], c + 1) } else { (s, c) };
    }
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(n));
            let (s, c) = (pre[b].0 - pre[a].0, pre[b].1 - pre[a].1);
            if c > 0 {
                s / c as f64
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// Failsafe intervals `[start, end)` from the `link` column.
fn failsafe_intervals(t: &Table) -> Vec<(f64, f64)> {
    let (Some(link), tt) = (&t.link, t.c("t")) else { return Vec::new() };
    let dt = if tt.len() > 1 { tt[1] - tt[0] } else { 0.0 };
    let mut out = Vec::new();
    let mut start = None;
    for (k, l) in link.iter().enumerate() {
        match (l == "failsafe", start) {
            (true, None) => start = Some(tt[k]),
            (false, Some(s)) => {
                out.push((s, tt[k]));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(&e)) = (start, tt.last()) {
        out.push((s, e + dt));
    }
    out
}

/// True when the log has real-time timing: the columns, with at least one
/// value (a lock-step run leaves them empty).
pub fn has_timing(t: &Table) -> bool {
    let any = |c: &str| t.col(c).is_some_and(|v| v.iter().any(|x| x.is_finite()));
    any("round_trip_us") || any("release_lateness_us")
}

fn draw_timing<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, runs: &[Run]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = title_root(root, title)?;
    let r = &runs[0].table;
    let shade = failsafe_intervals(r);
    let deadline = runs[0].ctx.deadline_us;
    let mut foot = format!("shaded red: failsafe (zero thrust), {} interval(s)", shade.len());
    if let Some(d) = deadline {
        foot.push_str(&format!("   ·   red dashed: the deadline, {d} µs after the planned release (a later wake-up is a miss)"));
    }
    let root = footer(&root, &foot)?;
    let Some(t) = t_range(&runs[..1]) else {
        return note(&root, "timing", "no samples");
    };
    let (a, b) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let l1 = [Line { label: None, color: COLORS[0], t: r.c("t"), y: r.c("release_lateness_us").to_vec(), dashed: false, faint: false, width: 1 }];
    let hl: Vec<(f64, RGBColor)> = deadline.map(|d| vec![(d, RGBColor(200, 0, 0))]).unwrap_or_default();
    series_panel(&a, "release lateness (wake-up after the planned release, log)", "µs", &l1, t, true, &[], &hl, &shade)?;
    let l2 = [Line { label: None, color: COLORS[1], t: r.c("t"), y: r.c("round_trip_us").to_vec(), dashed: false, faint: false, width: 1 }];
    series_panel(&b, "round trip state → command (log)", "µs", &l2, t, true, &[], &[], &shade)?;
    Ok(())
}

// ---------------------------------------------------------------- files

/// The figure kinds, by file stem.
pub const FIGURES: [&str; 7] = ["trajectory", "path", "errors", "thrusters", "disturbance", "current", "timing"];

type Drawer<DB> = fn(&DrawingArea<DB, Shift>, &str, &[Run]) -> DrawResult;

fn drawer<DB: DrawingBackend>(kind: &str) -> Drawer<DB>
where
    DB::ErrorType: 'static,
{
    match kind {
        "trajectory" => draw_trajectory::<DB>,
        "path" => draw_path::<DB>,
        "errors" => draw_errors::<DB>,
        "thrusters" => draw_thrusters::<DB>,
        "disturbance" => draw_disturbance::<DB>,
        "current" => draw_current::<DB>,
        _ => draw_timing::<DB>,
    }
}

fn size_of(kind: &str) -> (u32, u32) {
    match kind {
        "path" => (1400, 700),
        "thrusters" => (1400, 1200),
        "errors" => (1400, 950),
        _ => (1400, 900),
    }
}

/// Renders one figure to PNG bytes.
pub fn render_png(kind: &str, title: &str, runs: &[Run]) -> Result<Vec<u8>, DrawError> {
    register_fonts();
    let (w, h) = size_of(kind);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        drawer::<BitMapBackend>(kind)(&root, title, runs)?;
        root.present()?;
    }
    let mut png = Vec::new();
    use image::ImageEncoder;
    image::codecs::png::PngEncoder::new(&mut png).write_image(&buf, w, h, image::ColorType::Rgb8)?;
    Ok(png)
}

/// Renders one figure to SVG text.
pub fn render_svg(kind: &str, title: &str, runs: &[Run]) -> Result<String, DrawError> {
    register_fonts();
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, size_of(kind)).into_drawing_area();
        drawer::<SVGBackend>(kind)(&root, title, runs)?;
        root.present()?;
    }
    Ok(s)
}

/// The title of a figure kind for a base title (what ẑ2 estimates depends on the method).
pub fn title_for(kind: &str, base: &str, runs: &[Run]) -> String {
    let what = match kind {
        "trajectory" => "overview",
        "path" => "path, desired vs actual",
        "errors" => "tracking errors",
        "thrusters" => "thrust commands",
        "disturbance" => match runs.first().and_then(|r| r.ctx.method).filter(|m| runs.len() == 1 && m.observer_on_s()) {
            Some(m) => return format!("{base} — observer ẑ2 vs Γ∘d ({}: estimate on S)", m.id()),
            None => "observer ẑ2 vs the true lumped disturbance d",
        },
        "current" => "ocean current",
        _ => "real-time timing",
    };
    format!("{base} — {what}")
}

/// Writes every figure that applies (PNG and SVG) into `dir`; returns the files written.
/// The timing figure is drawn only for logs with the real-time columns.
pub fn write_figures(dir: &Path, base_title: &str, runs: &[Run]) -> Result<Vec<PathBuf>, DrawError> {
    if runs.is_empty() {
        return Err("no runs to draw".into());
    }
    let mut out = Vec::new();
    for kind in FIGURES {
        if kind == "timing" && !has_timing(&runs[0].table) {
            continue;
        }
        if kind == "current" && runs.len() > 1 {
            // The current is the same for every method of a case (same seed): drawn once per run directory.
            continue;
        }
        let title = title_for(kind, base_title, runs);
        let png = dir.join(format!("{kind}.png"));
        crate::out::write_atomic(&png, &render_png(kind, &title, runs)?).map_err(|e| format!("{}: {e}", png.display()))?;
        out.push(png);
        let svg = dir.join(format!("{kind}.svg"));
        crate::out::write_atomic(&svg, render_svg(kind, &title, runs)?.as_bytes()).map_err(|e| format!("{}: {e}", svg.display()))?;
        out.push(svg);
    }
    Ok(out)
}

/// The run's overview (`trajectory.png`) from samples in memory.
pub fn trajectory_png(path: &Path, title: &str, s: &[Sample]) -> Result<(), DrawError> {
    let runs = [Run { table: Table::from_samples(s), ctx: Context { label: "vehicle".into(), ..Default::default() } }];
    let png = render_png("trajectory", title, &runs)?;
    crate::out::write_atomic(path, &png)?;
    Ok(())
}

/// Draws every figure of a run directory from its `trajectory.csv` and `metrics.json`.
pub fn figures_for_dir(dir: &Path, title: &str) -> Result<Vec<PathBuf>, String> {
    let run = Run::load(dir)?;
    write_figures(dir, title, &[run]).map_err(|e| e.to_string())
}

/// `plant-sim plot DIR... [--out OUT] [--title T]`.
pub fn cmd(dirs: &[PathBuf], out: Option<&Path>, title: Option<&str>) -> Result<(), String> {
    let runs = dirs.iter().map(|d| Run::load(d)).collect::<Result<Vec<_>, _>>()?;
    let out = match (out, dirs) {
        (Some(o), _) => o.to_path_buf(),
        (None, [one]) => one.clone(),
        (None, _) => return Err("--out: required to overlay several run directories".into()),
    };
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let title = match title {
        Some(t) => t.to_string(),
        None => {
            let sc = runs.iter().find_map(|r| r.ctx.scenario.clone()).unwrap_or_else(|| "run".into());
            let labels: Vec<&str> = runs.iter().map(|r| r.ctx.label.as_str()).collect();
            format!("{sc} — {}", labels.join(" vs "))
        }
    };
    let files = write_figures(&out, &title, &runs).map_err(|e| e.to_string())?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line<'a>(t: &'a [f64], y: Vec<f64>) -> Line<'a> {
        Line { label: Some("fteso-ftc-pam".into()), color: BLACK, t, y, dashed: false, faint: false, width: 1 }
    }

    #[test]
    fn the_legend_goes_to_an_empty_corner() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 0.1).collect();
        // Data high on the left half and low on the right: only the upper right and the lower left are free.
        let y: Vec<f64> = t.iter().map(|&x| if x < 50.0 { 1.0 } else { -1.0 }).collect();
        let (pos, n) = legend_corner((700, 450), &[line(&t, y.clone())], (0.0, 99.9), (-1.0, 1.0), false);
        assert!(matches!(pos, SeriesLabelPosition::UpperRight), "{pos:?}");
        assert_eq!(n, 0);
        // Mirrored: data high on the right.
        let y: Vec<f64> = y.iter().map(|v| -v).collect();
        let (pos, n) = legend_corner((700, 450), &[line(&t, y)], (0.0, 99.9), (-1.0, 1.0), false);
        assert!(matches!(pos, SeriesLabelPosition::UpperLeft), "{pos:?}");
        assert_eq!(n, 0);
    }

    /// What the figures say and mark per method comes from its row of the
    /// method table (ramp, observer surface, colour), as it did by name.
    #[test]
    fn figures_ask_the_method_table() {
        let ctx = |m: Method| Context::from_json(&serde_json::json!({"method": m.id(), "pam_ramp_s": [5.0, 60.0]}));
        let run = |m: Method| Run { table: Table::default(), ctx: ctx(m) };
        assert_eq!(ctx(Method::FtesoFtcPam).pam_ramp_s, Some((5.0, 60.0)));
        assert_eq!((ctx(Method::FtesoFtc).pam_ramp_s, ctx(Method::Li2019).pam_ramp_s), (None, None));
        assert_eq!(title_for("disturbance", "c", &[run(Method::Li2019)]), "c — observer ẑ2 vs Γ∘d (li2019: estimate on S)");
        assert_eq!(title_for("disturbance", "c", &[run(Method::FtesoFtc)]), "c — observer ẑ2 vs the true lumped disturbance d");
        assert_eq!(title_for("disturbance", "c", &[run(Method::Li2019), run(Method::FtesoFtc)]), "c — observer ẑ2 vs the true lumped disturbance d");
        assert_eq!(estimating_gamma_d(&[run(Method::FtesoFtcPam), run(Method::Li2019)]).as_deref(), Some("li2019"));
        assert_eq!(estimating_gamma_d(&[run(Method::FtesoFtcPam), run(Method::FtesoFtc)]), None);
        let colors = Method::ALL.map(|m| method_color(Some(m)));
        assert_eq!(colors, [RGBColor(31, 119, 180), RGBColor(230, 120, 0), RGBColor(44, 160, 44)]);
        assert_eq!(method_color(None), colors[0]);
    }

    #[test]
    fn the_timing_figure_reads_the_deadline_of_a_real_time_run() {
        assert_eq!(Context::from_json(&serde_json::json!({"deadline_us": 300.0})).deadline_us, Some(300.0));
        assert_eq!(Context::from_json(&serde_json::json!({"deadline_us": null})).deadline_us, None);
        assert_eq!(Context::from_json(&serde_json::json!({})).deadline_us, None);
    }

    #[test]
    fn small_multiples_carry_one_legend_in_their_emptiest_panel() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 0.1).collect();
        // Panel 0 fills every corner (a chattering block); panel 1 stays near zero.
        let busy: Vec<f64> = (0..1000).map(|k| if k % 2 == 0 { 1.9 } else { -1.9 }).collect();
        let quiet: Vec<f64> = (0..1000).map(|k| 0.01 * (k as f64 * 0.01).sin()).collect();
        let hl = vec![(2.0, BLACK), (-2.0, BLACK)];
        let mut panels: Vec<Panel> = vec![(vec![line(&t, busy)], hl.clone()), (vec![line(&t, quiet)], hl)];
        one_legend((700, 300), &mut panels, (0.0, 99.9));
        assert!(panels[0].0[0].label.is_none(), "the busy panel keeps no legend");
        assert!(panels[1].0[0].label.is_some(), "the quiet panel carries it");
    }
}
