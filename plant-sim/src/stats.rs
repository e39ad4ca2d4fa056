//! One home for the statistics the tools report: percentiles of samples
//! (nearest rank), their µs summaries as the JSON carries them, rates and
//! the µs formatting of the printed summaries.

use serde::Serialize;

/// The `p`-th percentile (nearest rank: the smallest sample with at least
/// `p` % of the samples at or below it) of `sorted`, `None` when empty.
pub fn percentile(sorted: &[u64], p: f64) -> Option<u64> {
    if sorted.is_empty() {
        return None;
    }
    let r = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    Some(sorted[r.clamp(1, sorted.len()) - 1])
}

/// Nanoseconds as microseconds.
pub fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// The `p`-th percentile of `sorted` (ns), in µs.
pub fn percentile_us(sorted: &[u64], p: f64) -> Option<f64> {
    percentile(sorted, p).map(us)
}

/// A µs summary of nanosecond samples (the JSON's `compute_us`,
/// `release_lateness_us`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UsStats {
    /// Samples.
    pub count: usize,
    /// Smallest (µs).
    pub min: Option<f64>,
    /// Median (µs).
    pub p50: Option<f64>,
    /// 99th percentile (µs).
    pub p99: Option<f64>,
    /// 99.9th percentile (µs).
    pub p999: Option<f64>,
    /// Largest (µs).
    pub max: Option<f64>,
}

impl UsStats {
    /// The summary of `ns` (any order).
    pub fn of(ns: &[u64]) -> Self {
        let mut s = ns.to_vec();
        s.sort_unstable();
        UsStats {
            count: s.len(),
            min: s.first().copied().map(us),
            p50: percentile_us(&s, 50.0),
            p99: percentile_us(&s, 99.0),
            p999: percentile_us(&s, 99.9),
            max: s.last().copied().map(us),
        }
    }
}

/// Events per second: `n` events over `span_ns` (0 when the span is empty).
pub fn rate_hz(n: u64, span_ns: u64) -> f64 {
    if span_ns == 0 {
        0.0
    } else {
        n as f64 * 1e9 / span_ns as f64
    }
}

/// A µs value in a summary line: two decimals below 100 µs, none above,
/// `—` when there is none.
pub fn fmt_us(x: Option<f64>) -> String {
    match x {
        Some(v) if v < 100.0 => format!("{v:.2}"),
        Some(v) => format!("{v:.0}"),
        None => "—".into(),
    }
}

/// A µs value in a table column: two decimals below 10 µs, one below
/// 1000 µs, none above.
pub fn fmt_us_column(x: f64) -> String {
    if x < 10.0 {
        format!("{x:.2}")
    } else if x < 1000.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.0}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(percentile(&v, 50.0), Some(50));
        assert_eq!(percentile(&v, 99.0), Some(99));
        assert_eq!(percentile(&v, 99.9), Some(100));
        assert_eq!(percentile(&v, 0.0), Some(1));
        assert_eq!(percentile(&[], 50.0), None);
        assert_eq!(UsStats::of(&[3000, 1000, 2000]).p50, Some(2.0));
        assert_eq!(rate_hz(99, 1_000_000_000), 99.0);
        assert_eq!((fmt_us(Some(12.345)), fmt_us(Some(123.4)), fmt_us(None)), ("12.35".into(), "123".into(), "—".into()));
        assert_eq!((fmt_us_column(1.234), fmt_us_column(12.34), fmt_us_column(1234.5)), ("1.23".into(), "12.3".into(), "1234".into()));
    }
}
