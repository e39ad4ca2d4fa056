//! The flag that asks a run to stop: a signal handler (installed by
//! `link::rt::install_interrupt_flag`) stores the signal's number here, and
//! the closed loop (`sim`) reads it before every sample, so a run ends at a
//! sample boundary with its outputs whole. One atomic word: storing to it
//! is async-signal-safe, reading it costs one relaxed load.

use core::sync::atomic::{AtomicUsize, Ordering};

static SIGNAL: AtomicUsize = AtomicUsize::new(0);

/// Asks the run to stop because of signal `sig` (a positive number; a later
/// signal replaces an earlier one, as a signal handler storing a flag does).
#[inline]
pub fn request(sig: i32) {
    SIGNAL.store(sig.max(1) as usize, Ordering::Relaxed);
}

/// The signal (SIGINT 2, SIGTERM 15) that asked this process to stop, if any.
#[inline]
pub fn requested() -> Option<i32> {
    match SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s as i32),
    }
}

/// The conventional exit code of a process ended by signal `sig` (128 + sig:
/// 130 for SIGINT, 143 for SIGTERM).
pub fn signal_exit_code(sig: i32) -> u8 {
    (128 + sig).clamp(0, 255) as u8
}

/// A signal's name (`SIGINT`, `SIGTERM`, …), by its Linux number.
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        2 => "SIGINT",
        15 => "SIGTERM",
        9 => "SIGKILL",
        1 => "SIGHUP",
        _ => "signal",
    }
}
