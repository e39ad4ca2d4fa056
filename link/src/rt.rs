//! Real-time helpers for the host processes (Linux): the monotonic clock,
//! sleeping to an absolute time, and waiting on a file descriptor with a
//! nanosecond timeout (`ppoll`), which — unlike iceoryx2's `timed_wait`
//! (jiffy-granular) or its WaitSet (whole milliseconds) — honours sub-ms
//! deadlines.
#![allow(unsafe_code)]

use core::time::Duration;

/// `CLOCK_MONOTONIC` in nanoseconds (system-wide, so comparable across processes).
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn ts(ns: u64) -> libc::timespec {
    libc::timespec { tv_sec: (ns / 1_000_000_000) as libc::time_t, tv_nsec: (ns % 1_000_000_000) as libc::c_long }
}

/// Sleeps until the absolute monotonic time `t_ns` (`clock_nanosleep` with
/// `TIMER_ABSTIME`; restarts after signals). Returns immediately if it has passed.
pub fn sleep_until_ns(t_ns: u64) {
    let t = ts(t_ns);
    loop {
        // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let r = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &t, core::ptr::null_mut()) };
        if r != libc::EINTR {
            return;
        }
    }
}

/// Sleeps until `t_ns − spin_ns`, then spins to `t_ns` (the sleep-then-spin
/// hybrid: wake-up lateness near zero for the price of a short busy wait).
pub fn wait_until_ns(t_ns: u64, spin_ns: u64) {
    if spin_ns == 0 {
        return sleep_until_ns(t_ns);
    }
    if t_ns > spin_ns {
        sleep_until_ns(t_ns - spin_ns);
    }
    while now_ns() < t_ns {
        core::hint::spin_loop();
    }
}

/// Waits until `fd` is readable or `timeout` passes. True when readable.
pub fn wait_readable(fd: i32, timeout: Duration) -> bool {
    let mut p = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
    let t = ts(timeout.as_nanos().min(u64::MAX as u128) as u64);
    // SAFETY: one valid pollfd, a valid timespec, no signal mask.
    let r = unsafe { libc::ppoll(&mut p, 1, &t, core::ptr::null()) };
    r > 0 && (p.revents & libc::POLLIN) != 0
}

/// Waits until `fd` is writable or `timeout` passed; true if writable.
pub fn wait_writable(fd: i32, timeout: Duration) -> bool {
    let mut p = libc::pollfd { fd, events: libc::POLLOUT, revents: 0 };
    let t = ts(timeout.as_nanos().min(u64::MAX as u128) as u64);
    // SAFETY: one valid pollfd, a valid timespec, no signal mask.
    let r = unsafe { libc::ppoll(&mut p, 1, &t, core::ptr::null()) };
    r > 0 && (p.revents & libc::POLLOUT) != 0
}

/// Sets this thread's timer slack (ns); 1 makes `clock_nanosleep` wake on time.
pub fn set_timer_slack_ns(ns: u64) -> bool {
    // SAFETY: prctl with PR_SET_TIMERSLACK takes an integer argument.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0) == 0 }
}

/// The scheduling state of a process from `/proc/<pid>/stat` (`R`, `S`, `T`
/// for stopped, `Z` for zombie, …), if readable.
pub fn process_state(pid: u32) -> Option<char> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after = s.rsplit_once(')')?.1;
    after.trim_start().chars().next()
}

/// Routes SIGINT and SIGTERM to [`shared::stop`] (through `signal-hook`)
/// instead of killing the process, so a run can stop at its next sample,
/// stop its peer and leave its outputs whole. Idempotent. Returns false if
/// the handlers could not be installed.
pub fn install_interrupt_flag() -> bool {
    static INSTALLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *INSTALLED.get_or_init(|| {
        [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM].iter().all(|&s| {
            // SAFETY: the action is one relaxed atomic store (async-signal-safe).
            unsafe { signal_hook::low_level::register(s, move || shared::stop::request(s)) }.is_ok()
        })
    })
}

pub use shared::stop::{requested as interrupted, signal_exit_code, signal_name};
