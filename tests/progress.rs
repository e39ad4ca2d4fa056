//! Issue 21, item 4: progress on stderr for the long commands — a real-time
//! `hil` (`--json` or not), `table1 --runs`, `report` — when stderr is a
//! terminal, nothing when it is not, and nothing with `--quiet`.
//!
//! The terminal is a real pseudo-terminal: util-linux `script` runs the
//! command with its stdin, stdout and stderr on a new pty and copies what
//! the command wrote to it to its own stdout.

use odin_ftc::{controller_bin, plant_sim_bin, TempDir};
use std::process::{Command, Output, Stdio};

fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// `plant-sim ARGS` with a pseudo-terminal as stdin, stdout and stderr; what
/// it wrote there, and its exit status (`script -e`).
fn on_a_terminal(args: &[&str]) -> (String, Output) {
    let cmd: Vec<String> = std::iter::once(plant_sim_bin().display().to_string()).chain(args.iter().map(|a| a.to_string())).map(|a| quote(&a)).collect();
    let o =
        Command::new("script").args(["-q", "-f", "-e", "-c", &cmd.join(" "), "/dev/null"]).stdin(Stdio::null()).output().expect("run script(1) (util-linux)");
    (String::from_utf8_lossy(&o.stdout).into_owned(), o)
}

/// `plant-sim ARGS` with stderr a pipe (not a terminal).
fn piped(args: &[&str]) -> Output {
    Command::new(plant_sim_bin()).args(args).stdin(Stdio::null()).output().unwrap()
}

fn hil_args(extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = ["hil", "--scenario", "case1", "--mode", "realtime", "--duration-s", "1", "--json"].iter().map(|s| s.to_string()).collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v.extend(["--controller-bin".to_string(), controller_bin().display().to_string()]);
    v
}

/// A real-time `hil --json` run (before: nothing at all, even on a
/// terminal; without `--json` one line per 10 s, piped or not).
#[test]
fn real_time_hil_shows_progress_on_a_terminal_only() {
    let a = hil_args(&[]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let (tty, o) = on_a_terminal(&a);
    assert!(o.status.success(), "{tty}");
    assert!(tty.contains("hil case1 (real time, 1 s): 100/100 samples (100 %)"), "no progress line on the terminal:\n{tty}");
    assert!(tty.contains('\r'), "the line is redrawn in place:\n{tty:?}");

    let q = hil_args(&["--quiet"]);
    let q: Vec<&str> = q.iter().map(String::as_str).collect();
    let (tty, o) = on_a_terminal(&q);
    assert!(o.status.success(), "{tty}");
    assert!(!tty.contains("samples ("), "--quiet, yet:\n{tty}");

    let o = piped(&a);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("samples ("), "stderr is a pipe, yet:\n{err}");
}

/// `table1 --runs` (before: its case lines whether or not stderr was a terminal).
#[test]
fn table1_runs_shows_progress_on_a_terminal_only() {
    let (tty, o) = on_a_terminal(&["table1", "--runs", "2", "--jobs", "2"]);
    assert!(o.status.success(), "{tty}");
    assert!(tty.contains("table1 --runs 2: 3/3 cases (100 %)"), "no progress on the terminal:\n{tty}");
    assert!(tty.contains("table1: case2, 2 seeds"), "{tty}");

    let (tty, o) = on_a_terminal(&["table1", "--runs", "2", "--jobs", "2", "--quiet"]);
    assert!(o.status.success(), "{tty}");
    assert!(!tty.contains("table1: case") && !tty.contains("cases ("), "--quiet, yet:\n{tty}");

    let o = piped(&["table1", "--runs", "2", "--jobs", "2"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.trim().is_empty(), "stderr is a pipe, yet:\n{err}");
}

/// `report` (before: its stage lines whether or not stderr was a terminal).
#[test]
fn report_shows_progress_on_a_terminal_only() {
    let dir = TempDir::new("progress-report");
    let out = dir.join("r");
    let out = out.to_str().unwrap();
    let (tty, o) = on_a_terminal(&["report", "--runs", "2", "--jobs", "2", "--out", out]);
    assert!(o.status.success(), "{tty}");
    assert!(tty.contains(" runs (3 cases × ") && tty.contains("report: drawing the figures"), "no progress on the terminal:\n{tty}");

    let (tty, o) = on_a_terminal(&["report", "--runs", "2", "--jobs", "2", "--out", out, "--quiet"]);
    assert!(o.status.success(), "{tty}");
    assert!(!tty.contains("report: "), "--quiet, yet:\n{tty}");

    let o = piped(&["report", "--runs", "2", "--jobs", "2", "--out", out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.trim().is_empty(), "stderr is a pipe, yet:\n{err}");
}
