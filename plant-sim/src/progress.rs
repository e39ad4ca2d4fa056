//! Progress on stderr for the long commands (real-time `hil`, `table1
//! --runs`, `report`; `montecarlo` can share it): one line, redrawn in
//! place, only when stderr is a terminal and the user did not ask for
//! `--quiet`. Piped or redirected stderr gets nothing, so logs and tests
//! see only what the command says on purpose.
//!
//! A [`Progress`] is shared by reference between worker threads: the count
//! is an atomic, and a redraw happens at most every [`REDRAW`] (the thread
//! that crosses the interval draws; the others return at once). Nothing here
//! runs on the controller's step path.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The shortest interval between two redraws.
pub const REDRAW: Duration = Duration::from_millis(200);

/// Whether progress is shown: stderr is a terminal and `--quiet` was not given.
pub fn wanted(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

/// One progress line: `LABEL: DONE/TOTAL UNIT (P %), E s elapsed, about R s left`.
#[derive(Debug)]
pub struct Progress {
    label: String,
    unit: &'static str,
    total: u64,
    done: AtomicU64,
    /// Nanoseconds after `start` of the last redraw (`u64::MAX`: never drawn).
    drawn_ns: AtomicU64,
    start: Instant,
    enabled: bool,
    finished: AtomicBool,
}

impl Progress {
    /// A progress line over `total` `unit`s, drawn only if `enabled`
    /// (normally [`wanted`]`(quiet)`).
    pub fn new(label: impl Into<String>, total: u64, unit: &'static str, enabled: bool) -> Self {
        Progress {
            label: label.into(),
            unit,
            total,
            done: AtomicU64::new(0),
            drawn_ns: AtomicU64::new(u64::MAX),
            start: Instant::now(),
            enabled,
            finished: AtomicBool::new(false),
        }
    }

    /// Whether anything is drawn at all.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// `n` more units done.
    pub fn advance(&self, n: u64) {
        let d = self.done.fetch_add(n, Ordering::Relaxed).saturating_add(n);
        self.maybe_draw(d);
    }

    /// `done` units done in all.
    pub fn set(&self, done: u64) {
        self.done.store(done, Ordering::Relaxed);
        self.maybe_draw(done);
    }

    /// Units done so far.
    pub fn done(&self) -> u64 {
        self.done.load(Ordering::Relaxed)
    }

    /// The line as it would be drawn now (without the terminal controls).
    pub fn line(&self) -> String {
        let done = self.done().min(self.total);
        let el = self.start.elapsed().as_secs_f64();
        let pct = if self.total > 0 { 100.0 * done as f64 / self.total as f64 } else { 100.0 };
        let left = if done > 0 && done < self.total { format!(", about {:.0} s left", el * (self.total - done) as f64 / done as f64) } else { String::new() };
        format!("{}: {done}/{} {} ({pct:.0} %), {el:.1} s elapsed{left}", self.label, self.total, self.unit)
    }

    fn maybe_draw(&self, done: u64) {
        if !self.enabled || self.finished.load(Ordering::Relaxed) {
            return;
        }
        let now = self.start.elapsed().as_nanos().min(u128::from(u64::MAX - 1)) as u64;
        let last = self.drawn_ns.load(Ordering::Relaxed);
        let due = last == u64::MAX || now.saturating_sub(last) >= REDRAW.as_nanos() as u64 || done >= self.total;
        if due && self.drawn_ns.compare_exchange(last, now, Ordering::Relaxed, Ordering::Relaxed).is_ok() {
            self.draw();
        }
    }

    fn draw(&self) {
        // `\r` and "erase line": the line is redrawn in place. A failed write
        // to stderr is nothing to stop a run for.
        let _ = write!(std::io::stderr().lock(), "\r\x1b[2K{}", self.line());
    }

    /// Draws the final state and ends the line (once; nothing if disabled).
    pub fn finish(&self) {
        if self.enabled && !self.finished.swap(true, Ordering::Relaxed) {
            let _ = writeln!(std::io::stderr().lock(), "\r\x1b[2K{}", self.line());
        }
    }

    /// A line of its own above the progress line (a stage of the command),
    /// only when progress is shown.
    pub fn note(&self, msg: &str) {
        if self.enabled {
            let _ = writeln!(std::io::stderr().lock(), "\r\x1b[2K{msg}");
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        // A line left half-drawn (an error, an interruption) is ended, so the
        // message that follows starts on a line of its own.
        if self.enabled && !self.finished.load(Ordering::Relaxed) && self.drawn_ns.load(Ordering::Relaxed) != u64::MAX {
            let _ = writeln!(std::io::stderr().lock());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_counts_and_estimates() {
        let p = Progress::new("hil case1", 200, "samples", false);
        assert_eq!(p.line().split(',').next().unwrap(), "hil case1: 0/200 samples (0 %)");
        p.advance(50);
        p.advance(50);
        assert_eq!(p.done(), 100);
        let l = p.line();
        assert!(l.starts_with("hil case1: 100/200 samples (50 %), "), "{l}");
        assert!(l.contains("s left"), "{l}");
        p.set(200);
        assert!(!p.line().contains("left"), "{}", p.line());
        // Past the total (a caller's overcount) is shown as the total.
        p.set(250);
        assert!(p.line().starts_with("hil case1: 200/200 samples (100 %)"), "{}", p.line());
    }

    #[test]
    fn shared_between_threads() {
        let p = Progress::new("t", 8000, "runs", false);
        std::thread::scope(|s| {
            for _ in 0..8 {
                s.spawn(|| (0..1000).for_each(|_| p.advance(1)));
            }
        });
        assert_eq!(p.done(), 8000);
    }
}
