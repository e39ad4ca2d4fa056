//! `trajectory.png`: what a run did, at a glance — the path against the
//! reference, the distance error, the thrust commands and the observer's
//! disturbance estimate. Drawn with plotters' bitmap backend and an embedded
//! DejaVu font (no system fonts needed).

use crate::sim::Sample;
use plotters::prelude::*;
use std::path::Path;

/// Registers the embedded font once (plotters' `ab_glyph` text backend).
pub fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn range(it: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in it.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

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

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Draws the four panels of a run into `path` (PNG).
pub fn trajectory_png(path: &Path, title: &str, s: &[Sample]) -> DrawResult {
    register_fonts();
    let root = BitMapBackend::new(path, (1600, 1100)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26).into_font().style(FontStyle::Bold))?;
    let panels = root.split_evenly((2, 2));
    let t_end = s.last().map(|x| x.t).unwrap_or(1.0).max(1e-3);

    // 1. Horizontal path and reference.
    {
        let (x0, x1) = range(s.iter().flat_map(|p| [p.eta[0], p.eta_d[0]]));
        let (y0, y1) = range(s.iter().flat_map(|p| [p.eta[1], p.eta_d[1]]));
        let mut c = ChartBuilder::on(&panels[0])
            .caption("path in the horizontal plane", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(y0..y1, x0..x1)?;
        c.configure_mesh().x_desc("y (m, east)").y_desc("x (m, north)").draw()?;
        c.draw_series(LineSeries::new(s.iter().map(|p| (p.eta_d[1], p.eta_d[0])), BLACK.stroke_width(1)))?
            .label("reference")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        c.draw_series(LineSeries::new(s.iter().map(|p| (p.eta[1], p.eta[0])), COLORS[0].stroke_width(2)))?
            .label("vehicle")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], COLORS[0]));
        c.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    // 2. Distance error, log scale.
    {
        let d: Vec<(f64, f64)> = s
            .iter()
            .map(|p| {
                let e = ((p.eta[0] - p.eta_d[0]).powi(2) + (p.eta[1] - p.eta_d[1]).powi(2) + (p.eta[2] - p.eta_d[2]).powi(2)).sqrt();
                (p.t, e.max(1e-6))
            })
            .collect();
        let (_, hi) = range(d.iter().map(|x| x.1));
        let lo = d.iter().map(|x| x.1).fold(f64::INFINITY, f64::min).max(1e-6);
        let mut c = ChartBuilder::on(&panels[1])
            .caption("distance error δ", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_end, (lo * 0.8..hi * 1.2).log_scale())?;
        c.configure_mesh().x_desc("t (s)").y_desc("δ (m)").y_label_formatter(&|v| format!("{v:.0e}")).draw()?;
        c.draw_series(LineSeries::new(d, COLORS[3].stroke_width(1)))?;
    }
    // 3. Thrust commands.
    {
        let (u0, u1) = range(s.iter().flat_map(|p| p.u));
        let mut c = ChartBuilder::on(&panels[2])
            .caption("thrust commands u1..u8", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, u0..u1)?;
        c.configure_mesh().x_desc("t (s)").y_desc("u (N)").draw()?;
        for (i, &colour) in COLORS.iter().enumerate().take(8) {
            c.draw_series(LineSeries::new(s.iter().map(|p| (p.t, p.u[i])), colour.stroke_width(1)))?
                .label(format!("u{}", i + 1))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        c.configure_series_labels().position(SeriesLabelPosition::UpperRight).background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    // 4. Observer estimate.
    {
        let (z0, z1) = range(s.iter().flat_map(|p| p.z2hat));
        let mut c = ChartBuilder::on(&panels[3])
            .caption("observer estimate ẑ2 (lumped disturbance)", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, z0..z1)?;
        c.configure_mesh().x_desc("t (s)").y_desc("ẑ2").draw()?;
        let names = ["x", "y", "z", "φ", "θ", "ψ"];
        for i in 0..6 {
            c.draw_series(LineSeries::new(s.iter().map(|p| (p.t, p.z2hat[i])), COLORS[i].stroke_width(1)))?
                .label(names[i])
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], COLORS[i]));
        }
        c.configure_series_labels().position(SeriesLabelPosition::UpperRight).background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    root.present()?;
    Ok(())
}
