//! Standard output that never panics (issue 20 item 11).
//!
//! `println!` panics when stdout is closed (`plant-sim sim --json | true`:
//! exit 101). Every subcommand prints through [`out!`](crate::out) /
//! [`outln!`](crate::outln) instead: the first error is kept and later
//! output dropped. At exit, [`finish`] decides: a closed pipe (`EPIPE`) is
//! not an error — the command ends as it would have (its files are written
//! before its stdout), as ripgrep does; any other error (a full disk,
//! `> /dev/full`) is exit 10 `OUTPUT_FAILED` naming stdout.

use std::io::Write;
use std::process::ExitCode;
use std::sync::Mutex;

/// The first error writing stdout, if any.
static FIRST_ERROR: Mutex<Option<std::io::Error>> = Mutex::new(None);

/// Writes `args` to stdout; after a first error, nothing more is written.
pub fn write(args: std::fmt::Arguments<'_>) {
    let mut first = FIRST_ERROR.lock().unwrap_or_else(|e| e.into_inner());
    if first.is_some() {
        return;
    }
    let mut o = std::io::stdout().lock();
    if let Err(e) = o.write_fmt(args).and_then(|()| o.flush()) {
        *first = Some(e);
    }
}

/// Prints to stdout like `print!`, never panicking ([`write`]).
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::stdout::write(format_args!($($t)*)) };
}

/// Prints a line to stdout like `println!`, never panicking ([`write`]).
#[macro_export]
macro_rules! outln {
    () => { $crate::stdout::write(format_args!("\n")) };
    ($($t:tt)*) => { $crate::stdout::write(format_args!("{}\n", format_args!($($t)*))) };
}

/// How stdout ended: `None` fine (or a closed pipe), else the error's message.
pub fn failure() -> Option<String> {
    let _ = std::io::stdout().lock().flush().map_err(|e| {
        let mut first = FIRST_ERROR.lock().unwrap_or_else(|e| e.into_inner());
        first.get_or_insert(e);
    });
    let first = FIRST_ERROR.lock().unwrap_or_else(|e| e.into_inner());
    match first.as_ref() {
        None => None,
        Some(e) if e.kind() == std::io::ErrorKind::BrokenPipe => None,
        Some(e) => Some(format!("cannot write stdout: {e}")),
    }
}

/// The process's exit code given the command's own `code`: a stdout error
/// other than a closed pipe turns success into exit 10 (and is said on
/// stderr whatever the code).
pub fn finish(code: ExitCode) -> ExitCode {
    match failure() {
        None => code,
        Some(m) => {
            eprintln!("error: {m}");
            if code == ExitCode::SUCCESS {
                ExitCode::from(crate::exit::OUTPUT_FAILED)
            } else {
                code
            }
        }
    }
}
