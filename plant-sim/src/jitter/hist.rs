//! Latency histograms (HdrHistogram, preallocated, plus exact min and max) and their summaries.

use super::*;

// ---------------------------------------------------------------- histograms

/// A latency histogram: HdrHistogram (1 ns – 100 s, 3 significant digits,
/// allocated up front, so recording never allocates) plus exact min and max.
pub struct Hist {
    h: Histogram<u64>,
    min: u64,
    max: u64,
}

impl Default for Hist {
    fn default() -> Self {
        Self::new()
    }
}

impl Hist {
    /// An empty histogram.
    pub fn new() -> Self {
        Self { h: Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid bounds"), min: u64::MAX, max: 0 }
    }
    /// Records one value (ns).
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.h.saturating_record(ns);
        self.min = self.min.min(ns);
        self.max = self.max.max(ns);
    }
    /// Records `n` samples of one value (ns): a histogram read from another
    /// tool (cyclictest's 1 µs bins).
    pub fn record_n(&mut self, ns: u64, n: u64) {
        if n == 0 {
            return;
        }
        self.h.saturating_record_n(ns, n);
        self.min = self.min.min(ns);
        self.max = self.max.max(ns);
    }
    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.h.len()
    }
    /// Summary in µs (`None` when empty).
    pub fn summary(&self) -> Option<Summary> {
        if self.count() == 0 {
            return None;
        }
        let q = |x: f64| self.h.value_at_quantile(x).clamp(self.min, self.max) as f64 / 1e3;
        Some(Summary {
            min: self.min as f64 / 1e3,
            p50: q(0.50),
            p90: q(0.90),
            p99: q(0.99),
            p999: q(0.999),
            p9999: q(0.9999),
            max: self.max as f64 / 1e3,
            count: self.count(),
        })
    }
    /// Counts in linear bins of `width_ns` from 0 (the OSADL form: 1 µs
    /// bins, read on a log count axis): `(lower edge µs, count)` for every
    /// non-empty bin, in order (the last holds the maximum); a value sits in
    /// the bin of its HdrHistogram-equivalent value (exact below 2 048 ns,
    /// within 0.1 % above). Sparse: its size is bounded by the histogram's
    /// distinct values, not by the maximum.
    pub fn linear_bins(&self, width_ns: u64) -> Vec<(f64, u64)> {
        let width_ns = width_ns.max(1);
        let mut out: Vec<(u64, u64)> = Vec::new();
        for v in self.h.iter_recorded() {
            let ns = self.h.median_equivalent(v.value_iterated_to()).clamp(self.min, self.max);
            let i = ns / width_ns;
            match out.last_mut() {
                Some((j, c)) if *j == i => *c += v.count_at_value(),
                _ => out.push((i, v.count_at_value())),
            }
        }
        out.into_iter().map(|(i, c)| ((i * width_ns) as f64 / 1e3, c)).collect()
    }
    /// Counts in log-spaced bins of `per_decade` bins per decade of µs,
    /// starting at 10^`lo_exp` µs: `(lower edge µs, upper edge µs, count)`
    /// for every bin from the first to the last non-empty one.
    pub fn log_bins(&self, lo_exp: i32, per_decade: u32) -> Vec<(f64, f64, u64)> {
        let mut counts: Vec<u64> = Vec::new();
        for v in self.h.iter_recorded() {
            let us = (self.h.median_equivalent(v.value_iterated_to()) as f64 / 1e3).max(1e-12);
            let i = (((us.log10() - lo_exp as f64) * per_decade as f64).floor()).max(0.0) as usize;
            if counts.len() <= i {
                counts.resize(i + 1, 0);
            }
            counts[i] += v.count_at_value();
        }
        let edge = |i: usize| 10f64.powf(lo_exp as f64 + i as f64 / per_decade as f64);
        let first = counts.iter().position(|&c| c > 0).unwrap_or(0);
        counts.iter().enumerate().skip(first).map(|(i, &c)| (edge(i), edge(i + 1), c)).collect()
    }
}

/// min / p50 / p90 / p99 / p99.9 / p99.99 / max (µs) and the sample count.
/// `max` is the largest of `count` values observed, not a bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Smallest value (exact).
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// 99.99th percentile.
    pub p9999: f64,
    /// Largest value (exact).
    pub max: f64,
    /// Samples.
    pub count: u64,
}

impl Summary {
    pub(super) fn json(&self) -> Value {
        let r = |x: f64| (x * 1000.0).round() / 1000.0;
        json!({
            "min": r(self.min),
            "p50": r(self.p50),
            "p90": r(self.p90),
            "p99": r(self.p99),
            "p999": r(self.p999),
            "p9999": r(self.p9999),
            "max": r(self.max),
            "count": self.count
        })
    }
}
