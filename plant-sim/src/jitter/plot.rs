//! `jitter.png`: the latency histograms, log–log and linear (1 µs bins, log counts: the OSADL form).

use super::*;

// ---------------------------------------------------------------- the PNG

pub(super) fn colour(k: &str) -> plotters::style::RGBColor {
    use plotters::style::RGBColor;
    match k {
        "empty_loop" => RGBColor(110, 110, 110),
        "iceoryx2_busy" => RGBColor(0, 114, 178),
        "iceoryx2_event" => RGBColor(0, 158, 115),
        "udp" => RGBColor(213, 94, 0),
        "zenoh" => RGBColor(230, 159, 0),
        "cyclictest" => RGBColor(0, 0, 0),
        _ => RGBColor(204, 121, 167),
    }
}

/// One histogram bin: lower edge (µs), upper edge (µs), count.
pub(super) type Bin = (f64, f64, u64);

/// Per quantity (lateness, round trip, compute) a log–log histogram and,
/// beside it, a linear one of 1 µs bins with a log count axis (its right
/// end the maximum observed), one line per phase.
pub fn plot(r: &Report, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    crate::plot::register_fonts();
    let root = BitMapBackend::new(path, (2200, 1500)).into_drawing_area();
    root.fill(&WHITE)?;
    let st = &r.json["settings"];
    let m = &r.json["machine"];
    let (title, body) = root.split_vertically(70);
    title.draw(&Text::new(
        format!(
            "plant-sim jitter — period {} µs, {} cycles ({} s) per phase, {} × {}",
            st["period_us"],
            st["cycles_per_phase"],
            st["duration_s"],
            m["cpus_online"],
            m["cpu_model"].as_str().unwrap_or("?")
        ),
        (20, 10),
        ("sans-serif", 22).into_font().style(FontStyle::Bold),
    ))?;
    title.draw(&Text::new(
        format!(
            "{} · {} · {} · load {} → {}",
            m["kernel"].as_str().unwrap_or("?"),
            m["preemption"].as_str().unwrap_or("?"),
            m["scheduler"].as_str().unwrap_or("?"),
            m["load_average_start"].as_str().unwrap_or("?"),
            m["load_average_end"].as_str().unwrap_or("?")
        ),
        (20, 42),
        ("sans-serif", 16),
    ))?;
    let panels = body.split_evenly((3, 2));
    type Pick = fn(&PhaseStats) -> &Hist;
    let what: [(&str, Pick, bool); 3] = [
        ("loop wake-up lateness (actual − planned release)", |p| &p.lateness, true),
        ("round trip state → controller → command", |p| &p.round_trip, false),
        ("controller step compute time (inside the controller process)", |p| &p.compute, false),
    ];
    for (row, (name, pick, with_empty)) in what.into_iter().enumerate() {
        let area = &panels[2 * row];
        linear_panel(&panels[2 * row + 1], name, r, pick, with_empty)?;
        let series: Vec<(&str, Vec<Bin>)> = r
            .phases
            .iter()
            .filter(|(k, p, _)| (with_empty || *k != "empty_loop") && pick(p).count() > 0)
            .map(|(k, p, _)| (*k, pick(p).log_bins(-2, 20)))
            .collect();
        let lo = series.iter().flat_map(|(_, b)| b.first().map(|x| x.0)).fold(f64::INFINITY, f64::min);
        let hi = series.iter().flat_map(|(_, b)| b.last().map(|x| x.1)).fold(0.0, f64::max);
        let ymax = series.iter().flat_map(|(_, b)| b.iter().map(|x| x.2)).max().unwrap_or(1) as f64;
        let (lo, hi) = if lo.is_finite() && hi > lo { (10f64.powf(lo.log10().floor()), 10f64.powf(hi.log10().ceil())) } else { (0.01, 10.0) };
        let mut chart = ChartBuilder::on(area)
            .caption(name, ("sans-serif", 20))
            .margin(14)
            .margin_right(40)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d((lo..hi).log_scale(), (0.5f64..ymax * 3.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("µs (log scale, 20 bins per decade)")
            .y_desc("samples per bin (log)")
            .x_label_formatter(&|x| if *x >= 1.0 { format!("{x:.0}") } else { format!("{x}") })
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(("sans-serif", 15))
            .draw()?;
        for (k, bins) in series {
            let c = colour(k);
            let mut pts = Vec::with_capacity(bins.len() * 2 + 2);
            pts.push((bins[0].0, 0.5));
            for (a, b, n) in &bins {
                let y = if *n == 0 { 0.5 } else { *n as f64 };
                pts.push((*a, y));
                pts.push((*b, y));
            }
            pts.push((bins[bins.len() - 1].1, 0.5));
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
                .label(k)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// The OSADL form: 1 µs bins from 0 to the maximum, counts on a log axis.
fn linear_panel<DB: plotters::prelude::DrawingBackend>(
    area: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    name: &str,
    r: &Report,
    pick: fn(&PhaseStats) -> &Hist,
    with_empty: bool,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::*;
    type Series<'a> = (&'a str, Vec<(f64, u64)>, u64);
    let series: Vec<Series> = r
        .phases
        .iter()
        .filter(|(k, p, _)| (with_empty || (*k != "empty_loop" && *k != CYCLICTEST)) && pick(p).count() > 0)
        .map(|(k, p, _)| (*k, pick(p).linear_bins(1000), pick(p).count()))
        .collect();
    let hi = series.iter().flat_map(|(_, b, _)| b.last().map(|x| x.0 + 1.0)).fold(1.0, f64::max);
    let ymax = series.iter().flat_map(|(_, b, _)| b.iter().map(|x| x.1)).max().unwrap_or(1) as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{name} — 1 µs bins"), ("sans-serif", 20))
        .margin(14)
        .margin_right(40)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..hi, (0.5f64..ymax * 3.0).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("µs (linear, 1 µs bins; the right end is the max observed, not a bound)")
        .y_desc("samples per 1 µs bin (log)")
        .y_label_formatter(&|y| format!("{y:.0}"))
        .label_style(("sans-serif", 15))
        .draw()?;
    for (k, bins, n) in series {
        let c = colour(k);
        // Non-empty bins only (the empty ones are the baseline between them).
        let mut pts = Vec::with_capacity(bins.len() * 4 + 1);
        pts.push((0.0, 0.5));
        for (a, m) in &bins {
            let y = *m as f64;
            pts.extend([(*a, 0.5), (*a, y), (*a + 1.0, y), (*a + 1.0, 0.5)]);
        }
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(1)))?
            .label(format!("{k} (N = {n})"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}
