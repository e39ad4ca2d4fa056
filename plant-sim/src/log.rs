//! The per-sample CSV log (`trajectory.csv`).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::sim::Sample;

/// The CSV header (one row per control sample).
pub fn header() -> String {
    let mut h = vec!["t".to_string()];
    h.extend((0..6).map(|i| format!("eta{i}")));
    h.extend((0..6).map(|i| format!("nu{i}")));
    h.extend((0..6).map(|i| format!("eta_d{i}")));
    h.extend((1..=8).map(|i| format!("u{i}")));
    h.extend((0..6).map(|i| format!("z2hat{i}")));
    h.push("status".into());
    // Issue 11: what ẑ2 estimates, from the plant's truth, and the current.
    h.extend((0..6).map(|i| format!("z2true{i}")));
    h.extend((0..3).map(|i| format!("vc{i}")));
    h.join(",")
}

/// Writes `trajectory.csv` row by row; floats in shortest round-trip form,
/// so the file is lossless and bit-for-bit reproducible.
pub struct CsvLog {
    w: BufWriter<File>,
    rows: u64,
}

impl CsvLog {
    /// Creates the file and writes the header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut w = BufWriter::with_capacity(1 << 16, File::create(path)?);
        writeln!(w, "{}", header())?;
        Ok(Self { w, rows: 0 })
    }

    /// Appends one sample.
    pub fn row(&mut self, s: &Sample) -> std::io::Result<()> {
        write!(self.w, "{}", s.t)?;
        for x in s.eta.iter().chain(&s.nu).chain(&s.eta_d).chain(&s.u).chain(&s.z2hat) {
            write!(self.w, ",{x}")?;
        }
        write!(self.w, ",{}", s.status)?;
        for x in s.z2true.iter().chain(&s.vc) {
            write!(self.w, ",{x}")?;
        }
        writeln!(self.w)?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes everything to the file (also done on drop, but errors are reported here).
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.w.flush()?;
        self.w.get_ref().sync_data()
    }
}
