//! Issue 27's speed and memory targets for `plant-sim jitter` (numbers,
//! not a timed test; run with `cargo bench --bench jitter_memory`):
//!
//! * memory: `jitter --phases empty_loop --period-us 100 --cycles 1000000`
//!   uses no more resident memory (peak RSS, the kernel's `wait4` accounting
//!   of that child alone) than `--cycles 10000` plus 4 MiB;
//! * overhead: the tool's own cost per cycle, empty loop p50 against
//!   cyclictest p50 in the same run (same settings, back to back), within 10 %.
//!
//! `JITTER_BENCH_CYCLES` replaces the 1 000 000 (the long run takes 100 s).
//! Exit 1 when the memory target is missed; the overhead is reported (it
//! depends on the machine's load, as the README's timing section says).

use odin_ftc::{controller_bin, plant_sim_bin, TempDir};
use std::process::{Command, Stdio};

// Reaped by wait4 (for its rusage), not by Child::wait.
#[allow(clippy::zombie_processes)]
fn run(args: &[&str]) -> (i64, serde_json::Value) {
    let out = TempDir::new("jitter-bench");
    let child = Command::new(plant_sim_bin())
        .arg("jitter")
        .args(args)
        .args(["--json", "--controller-bin"])
        .arg(controller_bin())
        .arg("--out")
        .arg(out.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn plant-sim jitter");
    let pid = child.id() as i32;
    let mut stdout = child.stdout.expect("piped");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut s).unwrap();
        s
    });
    let mut status = 0;
    // SAFETY: a zeroed rusage is valid; wait4 fills it for our own child.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::wait4(pid, &mut status, 0, &mut ru) }, pid);
    assert!(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0, "jitter {args:?} failed: {status}");
    (ru.ru_maxrss, serde_json::from_str(reader.join().unwrap().trim()).expect("one JSON object"))
}

fn main() {
    // `cargo bench` passes `--bench`; nothing to filter here.
    let long: u64 = std::env::var("JITTER_BENCH_CYCLES").ok().and_then(|v| v.parse().ok()).unwrap_or(1_000_000);
    let (short_kib, _) = run(&["--phases", "empty_loop", "--period-us", "100", "--cycles", "10000"]);
    let (long_kib, v) = run(&["--phases", "empty_loop", "--period-us", "100", "--cycles", &long.to_string()]);
    assert_eq!(v["cycles"]["empty_loop"], long);
    let grew = long_kib - short_kib;
    println!("jitter_memory/peak_rss: 10000 cycles {short_kib} KiB, {long} cycles {long_kib} KiB: +{grew} KiB (target ≤ +4096 KiB)");
    if std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("cyclictest").is_file())) {
        let (_, v) = run(&["--phases", "empty_loop,cyclictest", "--period-us", "100", "--cycles", "100000"]);
        let p50 = |k: &str| v["loop_lateness_us"][k]["p50"].as_f64().unwrap();
        let (e, c) = (p50("empty_loop"), p50("cyclictest"));
        println!("jitter_memory/overhead: empty loop p50 {e} µs, cyclictest p50 {c} µs: {:+.1} % (target within 10 %)", (e / c - 1.0) * 100.0);
    } else {
        println!("jitter_memory/overhead: skipped (no cyclictest on PATH; Debian package rt-tests)");
    }
    if grew > 4096 {
        eprintln!("jitter_memory: the memory target is missed");
        std::process::exit(1);
    }
}
