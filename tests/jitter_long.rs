//! `plant-sim jitter`, issue 27: long runs in bounded memory, the phase
//! list, the per-cycle CSV, bad input refused before any phase, the
//! cyclictest phase read back against cyclictest's own summary, a defined
//! load that never outlives `jitter`, and the exit codes of a transport
//! that does not open. Real processes throughout (the real `plant-sim`,
//! `controller`, `cyclictest`, `stress-ng`; a private `/dev/shm` by
//! `unshare`). No timing thresholds: the machine is shared and noisy.

use odin_ftc::{controller_bin, plant_sim_bin, TempDir};
use serde_json::Value;
use std::process::{Command, Stdio};

fn jitter_cmd(args: &[&str], out: &TempDir) -> Command {
    let mut c = Command::new(plant_sim_bin());
    c.arg("jitter").args(args).arg("--out").arg(out.path()).arg("--controller-bin").arg(controller_bin()).stdin(Stdio::null());
    c
}

fn run(args: &[&str], out: &TempDir) -> (std::process::Output, Option<Value>) {
    let o = jitter_cmd(args, out).output().expect("run plant-sim jitter");
    let s = String::from_utf8_lossy(&o.stdout).to_string();
    let lines: Vec<&str> = s.lines().filter(|l| !l.trim().is_empty()).collect();
    let v = (lines.len() == 1).then(|| serde_json::from_str(lines[0]).expect("valid JSON"));
    (o, v)
}

fn on_path(bin: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(bin).is_file()))
}

/// Peak resident memory (KiB) of one `jitter` run, from the kernel's
/// accounting of that child alone (`wait4`), and its JSON.
// Reaped by wait4 (for its rusage), not by Child::wait.
#[allow(clippy::zombie_processes)]
fn peak_rss_kib(args: &[&str]) -> (i64, Value) {
    let out = TempDir::new("jitter-rss");
    let child = jitter_cmd(args, &out).stdout(Stdio::piped()).stderr(Stdio::null()).spawn().expect("spawn jitter");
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
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut ru) };
    assert_eq!(r, pid, "wait4");
    let s = reader.join().unwrap();
    assert!(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0, "jitter {args:?}: status {status}");
    (ru.ru_maxrss, serde_json::from_str(s.trim()).expect("one JSON object"))
}

/// Issue 27 item 1: the old tool kept every cycle's sample (a phase past
/// 360 000 cycles was refused; before that cap, 3 600 s at 10 µs tried to
/// allocate 2.88 GB). A phase of 370 000 cycles now runs, in no more
/// resident memory than one of 10 000 plus 4 MiB. (Old code: `--cycles` is
/// unknown, and `--duration-s 37 --period-us 100` exits 2 at the cap.)
#[test]
fn a_phase_past_the_old_cap_runs_in_the_memory_of_a_short_one() {
    let short = ["--phases", "empty_loop", "--period-us", "100", "--cycles", "10000", "--json"];
    let long = ["--phases", "empty_loop", "--period-us", "100", "--cycles", "370000", "--json"];
    let (rss_short, _) = peak_rss_kib(&short);
    let (rss_long, v) = peak_rss_kib(&long);
    eprintln!("peak RSS: 10 000 cycles {rss_short} KiB, 370 000 cycles {rss_long} KiB");
    assert_eq!(v["cycles"]["empty_loop"], 370_000, "{}", v["cycles"]);
    assert_eq!(v["loop_lateness_us"]["empty_loop"]["count"], 370_000);
    assert!(rss_long <= rss_short + 4096, "memory grows with the cycle count: {rss_short} KiB for 10 000 cycles, {rss_long} KiB for 370 000");
}

/// Bad input (the list) is exit 2 naming the option, before any
/// phase starts (no phase line on stderr, no output file).
#[test]
fn bad_input_is_exit_2_naming_the_option_before_any_phase() {
    let out = TempDir::new("jitter-bad27");
    let cases: [(&[&str], &str); 10] = [
        (&["--cycles", "0"], "--cycles"),
        (&["--cycles", "100", "--duration-s", "1"], "--cycles"),
        (&["--cycles", "18446744073709551615"], "--cycles"),
        (&["--cycles", "4611686018427387904", "--period-us", "100"], "--cycles"),
        (&["--phases", "empty_loop,bogus"], "--phases"),
        (&["--phases", "udp", "--wait", "event"], "--wait"),
        (&["--phases", "udp", "--no-baselines"], "--no-baselines"),
        (&["--load", "bogus"], "--load"),
        (&["--load-cmd", "sleep 100"], "--load-cmd"),
        (&["--samples", "/nonexistent-dir/x.csv", "--cycles", "10"], "--samples"),
    ];
    for (args, opt) in cases {
        let (o, _) = run(args, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(opt), "{args:?}: the message does not name {opt}: {err}");
        assert!(!err.contains("cycles at"), "{args:?}: a phase started: {err}");
        assert!(!out.join("jitter.json").exists(), "{args:?}: wrote a report");
    }
}

/// `--phases` runs exactly the phases named; `--samples` has one line per
/// measured cycle of each, written as the run goes; every histogram has the
/// quantiles of the issue; the setup is read back.
#[test]
fn phases_samples_quantiles_and_setup() {
    let out = TempDir::new("jitter-phases");
    let csv = out.join("samples.csv");
    let (o, v) = run(&["--phases", "empty_loop,udp", "--cycles", "300", "--warmup-cycles", "20", "--samples", csv.to_str().unwrap(), "--json"], &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let v = v.expect("one JSON line");
    assert_eq!(v["settings"]["phases"], serde_json::json!(["empty_loop", "udp"]));
    for k in ["iceoryx2_busy", "iceoryx2_event", "uds", "zenoh", "cyclictest"] {
        assert!(v["loop_lateness_us"][k].is_null(), "{k} ran: {}", v["loop_lateness_us"]);
    }
    for (q, s) in [("empty_loop", &v["loop_lateness_us"]["empty_loop"]), ("udp", &v["round_trip_us"]["udp"])] {
        let f = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{q}: no {k}: {s}"));
        let qs = [f("min"), f("p50"), f("p90"), f("p99"), f("p999"), f("p9999"), f("max")];
        assert!(qs.windows(2).all(|w| w[0] <= w[1]), "{q}: quantiles out of order: {s}");
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(plant_sim::jitter::SAMPLES_HEADER));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    for k in ["empty_loop", "udp"] {
        let mine: Vec<&Vec<&str>> = rows.iter().filter(|r| r[0] == k).collect();
        assert_eq!(mine.len(), 300, "{k}: one CSV line per measured cycle");
        assert!(mine.iter().enumerate().all(|(i, r)| r[1] == i.to_string()), "{k}: cycles numbered 0…");
        let max_ns: u64 = mine.iter().map(|r| r[3].parse::<u64>().unwrap()).max().unwrap();
        let max_us = v["loop_lateness_us"][k]["max"].as_f64().unwrap();
        assert!((max_ns as f64 / 1e3 - max_us).abs() < 0.001, "{k}: the CSV's max lateness {max_ns} ns is not the report's {max_us} µs");
    }
    let m = &v["machine"];
    for k in ["smt", "rt_boot_flags", "plant", "controller"] {
        assert!(m.get(k).is_some(), "machine.{k} missing: {m}");
    }
    for who in ["plant", "controller"] {
        for k in ["policy", "priority", "cpus", "mlock", "timer_slack_ns"] {
            assert!(m[who].get(k).is_some(), "machine.{who}.{k} missing: {}", m[who]);
        }
    }
    assert_eq!(m["plant"]["policy"], "SCHED_OTHER", "no --fifo: {}", m["plant"]);
    assert_eq!(m["controller"]["policy"], "SCHED_OTHER", "{}", m["controller"]);
    assert_eq!(v["load"]["kind"], "none");
    let table = std::fs::read_to_string(out.join("table.txt")).unwrap();
    assert!(table.contains("not a bound") && table.contains("p99.99") && table.contains("setup (read back)"), "{table}");
}

/// The cyclictest phase: its parsed histogram agrees with cyclictest's own
/// summary (min, max, avg within 1 µs, overflows counted), its cycles are
/// the empty loop's, and the table gives the ratio.
#[test]
fn cyclictest_phase_agrees_with_cyclictests_summary() {
    if !on_path("cyclictest") {
        eprintln!("skipped: no cyclictest on PATH (Debian package rt-tests; CI installs it)");
        return;
    }
    let out = TempDir::new("jitter-ct");
    let (o, v) = run(&["--phases", "empty_loop,cyclictest", "--cycles", "2000", "--period-us", "500", "--json"], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = v.expect("one JSON line");
    let ct = &v["cyclictest"];
    assert_eq!(ct["agrees_with_summary"], true, "{ct}");
    let s = &ct["summary"];
    let lat = &v["loop_lateness_us"]["cyclictest"];
    assert_eq!(lat["count"], 2000, "{lat}");
    assert_eq!(s["total"].as_u64().unwrap() + s["overflows"].as_u64().unwrap(), 2000, "overflows counted, never dropped: {s}");
    assert_eq!(lat["min"].as_f64().unwrap(), s["min_us"].as_f64().unwrap(), "{lat} {s}");
    assert_eq!(lat["max"].as_f64().unwrap(), s["max_us"].as_f64().unwrap(), "{lat} {s}");
    assert!(ct["command"].as_str().unwrap().contains("-i 500 -l 2000"), "{ct}");
    let table = std::fs::read_to_string(out.join("table.txt")).unwrap();
    assert!(table.contains("empty loop / cyclictest") && table.contains("agrees"), "{table}");
}

/// The parser reads cyclictest's real output format, and a summary line
/// missing is an error naming it.
#[test]
fn cyclictest_histogram_parser() {
    let text = "# Histogram\n000000 000000\n000003 000002\n000004 000005\n000009 000001\n# Total: 000000008\n# Min Latencies: 00003\n# Avg Latencies: 00004\n# Max Latencies: 00009\n# Histogram Overflows: 00000\n# Histogram Overflow at cycle number:\n# Thread 0:\n";
    let r = plant_sim::jitter::parse_histogram(text).unwrap();
    assert_eq!(r.bins, vec![(3, 2), (4, 5), (9, 1)]);
    assert_eq!((r.total, r.min_us, r.avg_us, r.max_us, r.overflows), (8, 3, 4, 9, 0));
    r.agrees().unwrap();
    let e = plant_sim::jitter::parse_histogram(&text.replace("# Max Latencies: 00009\n", "")).unwrap_err();
    assert!(e.contains("Max Latencies"), "{e}");
    let bad = plant_sim::jitter::parse_histogram(&text.replace("# Max Latencies: 00009", "# Max Latencies: 00010")).unwrap();
    assert!(bad.agrees().is_err());
}

/// The processes of `pid`'s tree (itself excluded), by /proc's ppid links.
fn descendants(pid: u32) -> Vec<(u32, String)> {
    let mut all = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(s) = std::fs::read_to_string(format!("/proc/{p}/stat")) else { continue };
        let (Some(a), Some(b)) = (s.find('('), s.rfind(')')) else { continue };
        let ppid: u32 = s[b + 2..].split_whitespace().nth(1).and_then(|v| v.parse().ok()).unwrap_or(0);
        all.push((p, ppid, s[a + 1..b].to_string()));
    }
    let mut out: Vec<(u32, String)> = Vec::new();
    let mut frontier = vec![pid];
    while let Some(q) = frontier.pop() {
        for (p, pp, n) in &all {
            if *pp == q && !out.iter().any(|o| o.0 == *p) {
                out.push((*p, n.clone()));
                frontier.push(*p);
            }
        }
    }
    out
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|s| s.rsplit_once(')').and_then(|(_, r)| r.split_whitespace().next()).is_some_and(|st| st != "Z"))
}

/// Killing `jitter` mid-run (SIGTERM, and SIGKILL) stops the load
/// generator and cyclictest: no process of its tree survives it.
#[test]
fn killing_jitter_mid_run_leaves_no_orphan() {
    if !on_path("cyclictest") || !on_path("stress-ng") {
        eprintln!("skipped: needs cyclictest and stress-ng (Debian packages rt-tests, stress-ng; CI installs them)");
        return;
    }
    for sig in [libc::SIGTERM, libc::SIGKILL] {
        let out = TempDir::new("jitter-kill");
        let mut c =
            jitter_cmd(&["--phases", "cyclictest", "--cycles", "1000000", "--load", "cpu"], &out).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        // The load ramps for 1 s, then cyclictest starts.
        let t = std::time::Instant::now();
        let tree = loop {
            let d = descendants(c.id());
            if d.iter().any(|(_, n)| n == "cyclictest") && d.iter().filter(|(_, n)| n.starts_with("stress-ng")).count() >= 2 {
                break d;
            }
            assert!(t.elapsed().as_secs() < 20, "no cyclictest and stress-ng workers under jitter after 20 s: {d:?}");
            std::thread::sleep(std::time::Duration::from_millis(100));
        };
        // SAFETY: signalling our own child.
        unsafe { libc::kill(c.id() as i32, sig) };
        let st = c.wait().unwrap();
        let t = std::time::Instant::now();
        while tree.iter().any(|(p, _)| alive(*p)) && t.elapsed().as_secs() < 10 {
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        let left: Vec<_> = tree.iter().filter(|(p, _)| alive(*p)).collect();
        assert!(left.is_empty(), "signal {sig}: jitter ended ({st}) but left {left:?} running");
        if sig == libc::SIGTERM {
            assert_eq!(st.code(), Some(143), "SIGTERM is exit 143");
        }
    }
}

/// Issue 20's leftover: a transport phase whose port cannot open because
/// `/dev/shm` is full is exit 14 (SHM_EXHAUSTED), as `hil` gives it — it
/// was exit 1. Run in a private mount namespace with a 16 KiB `/dev/shm`.
#[test]
fn a_full_dev_shm_is_exit_14_in_jitter_as_in_hil() {
    if link::root::uid() != 0 {
        eprintln!("skipped: a private mount namespace needs root");
        return;
    }
    let d = TempDir::new("jitter-shm");
    let script = format!(
        "mount -t tmpfs -o size=16k,mode=1777 tmpfs /dev/shm || exit 99\n\"$0\" jitter --duration-s 0.2 --wait event --no-baselines --warmup-cycles 10 --controller-bin {} --out {}",
        controller_bin().display(),
        d.path().display()
    );
    let o =
        Command::new("unshare").args(["--mount", "--propagation", "private", "sh", "-c", &script]).arg(plant_sim_bin()).stdin(Stdio::null()).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(plant_sim::exit::SHM_EXHAUSTED as i32), "{err}");
    assert!(err.contains("iceoryx2_event") && err.contains("/dev/shm"), "the message names neither the phase nor /dev/shm: {err}");
}

/// A phase with a controller across closed-loop segments: the controller
/// stays for every cycle (only the phase's last state ends it — a first
/// version of the segments passed each segment's end on, and the controller
/// exited after 65 536 cycles), and the counts add up.
#[test]
fn a_phase_with_a_controller_runs_across_segments() {
    let n = plant_sim::jitter::SEGMENT_CYCLES + 500;
    let out = TempDir::new("jitter-segments");
    let (o, v) = run(&["--phases", "udp", "--period-us", "100", "--cycles", &n.to_string(), "--json"], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = v.expect("one JSON line");
    assert_eq!(v["cycles"]["udp"], n);
    let rtt = v["round_trip_us"]["udp"]["count"].as_u64().unwrap();
    assert_eq!(rtt + v["lost_commands"]["udp"].as_u64().unwrap(), n, "every cycle's command timed or lost");
    assert_eq!(v["no_command_by_deadline"]["udp"], v["deadline_misses"]["udp"]);
}
