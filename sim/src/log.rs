//! The per-sample CSV log (`trajectory.csv`).

use std::io::Write;
use std::path::Path;

use crate::out::AtomicFile;

use crate::closed_loop::Sample;

/// The CSV header (one row per control sample).
pub fn header() -> String {
    let mut h = vec!["t".to_string()];
    h.extend((0..6).map(|i| format!("eta{i}")));
    h.extend((0..6).map(|i| format!("nu{i}")));
    h.extend((0..6).map(|i| format!("eta_d{i}")));
    h.extend((1..=8).map(|i| format!("u{i}")));
    h.extend((0..6).map(|i| format!("z2hat{i}")));
    h.push("status".into());
    // Issue 8, the link seam: what the plant applied, and the exchange's timing.
    h.extend(["link", "release_lateness_us", "round_trip_us"].map(String::from));
    // Issue 11: what ẑ2 estimates, from the plant's truth, and the current.
    h.extend((0..6).map(|i| format!("z2true{i}")));
    h.extend((0..3).map(|i| format!("vc{i}")));
    // Issue 22: what the controller received, and the force delivered.
    h.extend((0..6).map(|i| format!("meas_eta{i}")));
    h.extend((0..6).map(|i| format!("meas_nu{i}")));
    h.extend((1..=8).map(|i| format!("f{i}")));
    h.join(",")
}

/// Writes `trajectory.csv` row by row; floats in shortest round-trip form,
/// so the file is lossless and bit-for-bit reproducible.
///
/// The file is written through [`AtomicFile`]: it appears at its path, whole
/// (every row complete), only at [`CsvLog::flush`]; a process killed before
/// leaves nothing at the path.
///
/// Columns after `status`: `link` (`fresh` | `late` | `held` | `failsafe`:
/// what the plant applied over the sample), `release_lateness_us` and
/// `round_trip_us` (real-time runs; empty when not measured or when no
/// command came). Then `z2true0..5`, `vc0..2`, and (issue 22) `meas_eta0..5`,
/// `meas_nu0..5` (what the controller received: the truth without
/// `[sensors]`) and `f1..f8` (the force delivered over the first plant
/// step of the period, after dynamics, saturation and the fault; `u1..u8`
/// are the commands).
pub struct CsvLog {
    w: Option<AtomicFile>,
    rows: u64,
}

impl CsvLog {
    /// Starts the file and writes the header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut w = AtomicFile::create(path)?;
        writeln!(w, "{}", header())?;
        Ok(Self { w: Some(w), rows: 0 })
    }

    fn w(&mut self) -> std::io::Result<&mut AtomicFile> {
        self.w.as_mut().ok_or_else(|| std::io::Error::other("trajectory.csv already committed"))
    }

    /// Appends one sample.
    pub fn row(&mut self, s: &Sample) -> std::io::Result<()> {
        let w = self.w()?;
        write!(w, "{}", s.t)?;
        for x in s.eta.iter().chain(&s.nu).chain(&s.eta_d).chain(&s.u).chain(&s.z2hat) {
            write!(w, ",{x}")?;
        }
        write!(w, ",{},{}", s.status, s.link.id())?;
        for x in [s.timing.release_lateness_us, s.timing.round_trip_us] {
            match x {
                Some(v) => write!(w, ",{v}")?,
                None => write!(w, ",")?,
            }
        }
        for x in s.z2true.iter().chain(&s.vc).chain(&s.meas_eta).chain(&s.meas_nu).chain(&s.f) {
            write!(w, ",{x}")?;
        }
        writeln!(w)?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Writes everything out and puts the file in place (atomically). Later
    /// rows are refused.
    pub fn flush(&mut self) -> std::io::Result<()> {
        match self.w.take() {
            Some(w) => w.commit(),
            None => Ok(()),
        }
    }
}
