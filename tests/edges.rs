//! Issue 20 item 11, "edges": each test is a defect measured on the code
//! before (real processes, real pipes, real signals, real files).
//!
//! - a closed stdout panicked (exit 101) in `sim`, `scenario`, `hil`,
//!   `montecarlo`; a full one (`/dev/full`) did too;
//! - SIGINT/SIGTERM while figures were drawn was ignored (exit 0,
//!   `interrupted: false`);
//! - a run interrupted before its handshake wrote no `metrics.json`;
//! - `plot` looped forever on a CSV with values near 1e308;
//! - a killed run's `.partial` CSV stayed for good.

use odin_ftc::{controller_bin, plant_sim_bin, wait_with_timeout, TempDir};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn metrics(dir: &Path) -> Value {
    let p = dir.join("metrics.json");
    let t = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: not whole JSON ({e}):\n{t}", p.display()))
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0, "kill");
}

/// The commands that print on stdout, each with the files it writes.
fn printing_commands(dir: &Path) -> Vec<Vec<String>> {
    let d = |s: &str| dir.join(s).display().to_string();
    let c = controller_bin().display().to_string();
    [
        vec!["sim", "--scenario", "case1", "--duration-s", "2", "--json", "--out", &d("sim-json")],
        vec!["sim", "--scenario", "case1", "--duration-s", "2", "--out", &d("sim-text")],
        vec!["scenario", "case1"],
        vec!["montecarlo", "--scenario", "case1", "--runs", "2", "--json"],
        vec!["montecarlo", "--scenario", "case1", "--runs", "2"],
        vec!["hil", "--scenario", "case1", "--duration-s", "1", "--json", "--controller-bin", &c, "--out", &d("hil-json")],
        vec!["hil", "--scenario", "case1", "--duration-s", "1", "--controller-bin", &c],
    ]
    .into_iter()
    .map(|v| v.into_iter().map(String::from).collect())
    .collect()
}

/// A closed pipe on stdout (`| head -0`, `| true`) ends the command quietly,
/// exit 0, with its files whole (as ripgrep does); before: exit 101, a panic.
#[test]
fn a_closed_stdout_ends_quietly_with_files_whole() {
    let dir = TempDir::new("edges-epipe");
    for args in printing_commands(dir.path()) {
        let (r, w) = std::io::pipe().expect("pipe");
        drop(r); // every write to `w` is EPIPE
        let child = Command::new(plant_sim_bin()).args(&args).stdin(Stdio::null()).stdout(w).stderr(Stdio::piped()).spawn().unwrap();
        let (o, _) = wait_with_timeout(child, Duration::from_secs(120));
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "plant-sim {}: {err}", args.join(" "));
        assert!(!err.contains("panicked") && !err.contains("stdout"), "plant-sim {}: not quiet: {err}", args.join(" "));
        if let Some(i) = args.iter().position(|a| a == "--out") {
            let out = Path::new(&args[i + 1]);
            assert_eq!(metrics(out)["completed"], true, "{}", args.join(" "));
            let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
            assert!(csv.ends_with('\n') && csv.lines().count() > 100, "{}: trajectory.csv not whole", args.join(" "));
        }
    }
}

/// Any other stdout error (a full disk: `/dev/full`) is exit 10
/// `OUTPUT_FAILED` naming stdout — never a panic.
#[test]
fn a_full_stdout_is_exit_10() {
    let dir = TempDir::new("edges-full");
    for args in printing_commands(dir.path()) {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
        let child = Command::new(plant_sim_bin()).args(&args).stdin(Stdio::null()).stdout(full).stderr(Stdio::piped()).spawn().unwrap();
        let (o, _) = wait_with_timeout(child, Duration::from_secs(120));
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(plant_sim::exit::OUTPUT_FAILED as i32), "plant-sim {}: {err}", args.join(" "));
        assert!(err.contains("stdout") && !err.contains("panicked"), "plant-sim {}: {err}", args.join(" "));
    }
    // --help and --version print through the same stdout.
    for a in ["--help", "--version"] {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let o = Command::new(plant_sim_bin()).arg(a).stdout(full).stderr(Stdio::piped()).output().unwrap();
        assert_eq!(o.status.code(), Some(plant_sim::exit::OUTPUT_FAILED as i32), "{a}: {}", text(&o.stderr));
    }
}

/// Waits until `p` exists (at most `limit`).
fn wait_for(p: &Path, limit: Duration) -> bool {
    let t = Instant::now();
    while t.elapsed() < limit {
        if p.exists() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    false
}

/// A signal while `sim --out` draws its figures stops them: exit 130/143
/// and `"interrupted": true` in metrics.json (before: exit 0, `false`).
#[test]
fn a_signal_while_figures_are_drawn_stops_them() {
    for (sig, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let dir = TempDir::new(&format!("edges-fig-{sig}"));
        let out = dir.join("run");
        let child = Command::new(plant_sim_bin())
            .args(["sim", "--scenario", "case1", "--json", "--out"])
            .arg(&out)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // metrics.json is written before the first figure is drawn.
        assert!(wait_for(&out.join("metrics.json"), Duration::from_secs(60)), "no metrics.json");
        signal(&child, sig);
        let (o, _) = wait_with_timeout(child, Duration::from_secs(60));
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "signal {sig}: {err}");
        let m = metrics(&out);
        assert_eq!(m["interrupted"], true, "{m}");
        assert_eq!(m["completed"], true, "the run itself completed: {m}");
        let figures = ["trajectory", "path", "errors", "thrusters", "disturbance", "current"].iter().filter(|f| out.join(format!("{f}.svg")).exists()).count();
        assert!(figures < 6, "every figure was drawn: the signal did not stop them ({err})");
        let leftovers: Vec<_> = std::fs::read_dir(&out).unwrap().flatten().filter(|e| e.file_name().to_string_lossy().ends_with(".partial")).collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
    // `plot` alone: the same (before: killed by the signal's default action).
    let dir = TempDir::new("edges-plot-sig");
    let run = dir.join("run");
    let o = Command::new(plant_sim_bin()).args(["sim", "--scenario", "case1", "--out"]).arg(&run).output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    for f in std::fs::read_dir(&run).unwrap().flatten() {
        if f.path().extension().is_some_and(|e| e == "png" || e == "svg") {
            std::fs::remove_file(f.path()).unwrap();
        }
    }
    let child = Command::new(plant_sim_bin()).arg("plot").arg(&run).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    assert!(wait_for(&run.join("trajectory.png"), Duration::from_secs(60)), "plot drew nothing");
    signal(&child, libc::SIGINT);
    let (o, _) = wait_with_timeout(child, Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
}

/// `serve` interrupted while it waits for a controller (before the
/// handshake) writes metrics.json: `interrupted: true`, `completed: false`,
/// the reason (before: no metrics.json at all).
#[test]
fn an_interruption_before_the_handshake_writes_metrics() {
    for transport in ["udp", "iceoryx2"] {
        let dir = TempDir::new(&format!("edges-prehs-{transport}"));
        let out = dir.join("run");
        let mut child = Command::new(plant_sim_bin())
            .args(["serve", "--scenario", "case1", "--transport", transport, "--connect-timeout-s", "60", "--json", "--out"])
            .arg(&out)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The hint to start the controller is printed once the plant waits for it.
        let mut err = BufReader::new(child.stderr.take().unwrap());
        let mut seen = String::new();
        let mut line = String::new();
        while err.read_line(&mut line).unwrap() > 0 {
            seen.push_str(&line);
            if line.contains("start the controller with") {
                break;
            }
            line.clear();
        }
        assert!(seen.contains("start the controller with"), "{seen}");
        std::thread::sleep(Duration::from_millis(200));
        signal(&child, libc::SIGTERM);
        let rest = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = std::io::Read::read_to_string(&mut err, &mut s);
            s
        });
        let (o, _) = wait_with_timeout(child, Duration::from_secs(30));
        let err = rest.join().unwrap();
        assert_eq!(o.status.code(), Some(143), "{transport}: {err}");
        let m = metrics(&out);
        assert_eq!((m["interrupted"].as_bool(), m["completed"].as_bool(), m["samples"].as_u64()), (Some(true), Some(false), Some(0)), "{transport}: {m}");
        assert!(m["reason"].as_str().is_some_and(|r| r.contains("SIGTERM")), "{transport}: {m}");
        assert_eq!(m["failure"]["kind"], "interrupted", "{m}");
        assert!(!out.join("trajectory.csv").exists());
    }
}

/// `plot` on a CSV with values near 1e308 gives up with a message naming
/// the file and the column (before: it looped forever).
#[test]
fn plot_gives_up_on_absurd_axes() {
    let dir = TempDir::new("edges-plot");
    let run = dir.join("run");
    let o = Command::new(plant_sim_bin()).args(["sim", "--scenario", "case1", "--duration-s", "2", "--out"]).arg(&run).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let csv = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    let col = header.split(',').position(|h| h == "eta0").unwrap();
    // Two logs: huge values a little apart (the span below their resolution), and spread.
    for (tag, f) in [("close", (|k: usize| 1e308 * (1.0 - 1e-3 * (k % 3) as f64)) as fn(usize) -> f64), ("spread", |k: usize| 1e308 - k as f64 * 1e300)] {
        let bad = dir.join(tag);
        std::fs::create_dir_all(&bad).unwrap();
        let mut t = String::from(header);
        t.push('\n');
        for (k, l) in csv.lines().skip(1).enumerate() {
            let mut cells: Vec<String> = l.split(',').map(String::from).collect();
            cells[col] = format!("{:e}", f(k));
            t.push_str(&cells.join(","));
            t.push('\n');
        }
        std::fs::write(bad.join("trajectory.csv"), t).unwrap();
        let child = Command::new(plant_sim_bin()).arg("plot").arg(&bad).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let (o, took) = wait_with_timeout(child, Duration::from_secs(60));
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(plant_sim::exit::FAILURE as i32), "{tag}: {err}");
        assert!(err.contains("trajectory.csv") && err.contains("`eta0`"), "{tag}: the message names neither file nor column: {err}");
        assert!(took < Duration::from_secs(30), "{tag}: {took:?}");
    }
}

/// A run killed outright (SIGKILL) leaves its `.partial` CSV; the next run
/// writing there removes it (before: it stayed for good). Only this tool's
/// names of dead writers go, never through a symlink.
#[test]
fn no_partial_file_survives_a_killed_run() {
    let dir = TempDir::new("edges-partial");
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    let partials = |d: &Path| -> Vec<String> {
        std::fs::read_dir(d).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.ends_with(".partial")).collect()
    };
    let mut child = Command::new(plant_sim_bin())
        .args(["sim", "--scenario", "case1", "--duration-s", "3600", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while partials(&out).is_empty() && t.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let left = partials(&out);
    assert_eq!(left.len(), 1, "the killed run left {left:?}");
    // A planted symlink with the same form of name, pointing at a file that must survive.
    let victim = dir.write("victim", "precious");
    std::os::unix::fs::symlink(&victim, out.join(".trajectory.csv.4194307.0.partial")).unwrap();
    let o = Command::new(plant_sim_bin()).args(["sim", "--scenario", "case1", "--duration-s", "1", "--out"]).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert_eq!(partials(&out), vec![".trajectory.csv.4194307.0.partial".to_string()], "the dead run's file is gone, the symlink left alone");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
}
