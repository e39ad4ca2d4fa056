//! One test per defect measured in issue 8 that the conformance suite
//! (`tests/link_conformance.rs`) does not already cover: command-line
//! values, signals, failsafe rows and run limits. Each failed on the code
//! before the seam (exit 101 panics, wrapped deadlines, "controller died …
//! SIGINT", a CSV cut mid-row, failsafe rows counted as commanded ones).

use odin_ftc::{controller_bin, plant_sim_bin, TempDir};
use serde_json::Value;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn kill(target: &str, sig: &str) {
    let st = Command::new("kill").args([sig, "--", target]).status().unwrap();
    assert!(st.success(), "kill {sig} {target}");
}

/// The child processes of `pid` (of any of its threads).
fn children(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for t in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap().flatten() {
        if let Ok(s) = std::fs::read_to_string(t.path().join("children")) {
            out.extend(s.split_whitespace().filter_map(|x| x.parse::<u32>().ok()));
        }
    }
    out
}

fn json_file(p: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

/// Every row has as many fields as the header.
fn whole_rows(p: &std::path::Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(p).unwrap();
    assert!(text.ends_with('\n'), "{} does not end on a whole row", p.display());
    let mut it = text.lines();
    let n = it.next().unwrap().split(',').count();
    it.map(|l| {
        let f: Vec<String> = l.split(',').map(String::from).collect();
        assert_eq!(f.len(), n, "cut row: {l}");
        f
    })
    .collect()
}

#[test]
fn bad_numbers_on_the_command_line_are_usage_errors_not_panics() {
    let cases: &[&[&str]] = &[
        &["--connect-timeout-s", "nan"],
        &["--connect-timeout-s", "inf"],
        &["--connect-timeout-s=-1"],
        &["--connect-timeout-s", "1e20"],
        &["--deadline-us", "18446744073709552"],
        &["--deadline-us", "0"],
        &["--peer-timeout-ms", "0"],
        &["--peer-timeout-ms", "18446744073709551615"],
        &["--max-failsafe-s", "nan"],
        &["--mode", "fast"],
        &["--transport", "tcp"],
        &["--wait", "spin"],
        &["--precision", "f16"],
    ];
    for extra in cases {
        let out = Command::new(plant_sim_bin()).args(["hil", "--scenario", "case1"]).args(*extra).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(plant_sim::exit::USAGE as i32), "{extra:?}: {err}");
        let opt = extra[0].split('=').next().unwrap();
        assert!(err.contains(opt), "{extra:?}: the message does not name the option: {err}");
        assert!(!err.contains("scenario rejected"), "{extra:?}: {err}");
    }
    // `--method` is a scenario override (issue 12) validated like the file; a value out of range is exit 2 (issue 20), naming the option.
    let out = Command::new(plant_sim_bin()).args(["hil", "--scenario", "case1", "--method", "pid"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(plant_sim::exit::USAGE as i32), "{err}");
    assert!(err.contains("--method pid"), "{err}");
}

#[test]
fn ctrl_c_to_the_process_group_is_an_interruption_with_whole_outputs() {
    let d = TempDir::new("defect-ctrl-c");
    let sc = d.write("long.toml", "name = \"long\"\nduration_s = 60.0\n");
    let dir = d.join("out");
    // Its own process group, as a shell job in a terminal.
    let mut c = Command::new(plant_sim_bin());
    c.args(["hil", "--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--json", "--out", dir.to_str().unwrap()])
        .arg("--controller-bin")
        .arg(controller_bin())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    std::os::unix::process::CommandExt::process_group(&mut c, 0);
    let child = c.spawn().unwrap();
    let pgid = child.id();
    std::thread::sleep(Duration::from_millis(1500));
    let t = Instant::now();
    kill(&format!("-{pgid}"), "-INT");
    let (out, _) = odin_ftc::wait_with_timeout(child, Duration::from_secs(10));
    let took = t.elapsed();
    assert_eq!(out.status.code(), Some(130), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(took < Duration::from_secs(1), "took {took:?}");
    let m = json_file(&dir.join("metrics.json"));
    assert_eq!(m["interrupted"], true);
    assert_eq!(m["completed"], false);
    assert_eq!(m["failure"]["kind"], "interrupted", "{}", m["failure"]);
    let rows = whole_rows(&dir.join("trajectory.csv"));
    assert_eq!(rows.len() as u64, m["samples"].as_u64().unwrap());
    let pid = m["controller_pid"].as_u64().unwrap() as u32;
    assert!(!std::path::Path::new(&format!("/proc/{pid}")).exists(), "the controller (pid {pid}) outlived the run");
}

#[test]
fn sigterm_while_serve_waits_for_a_controller_ends_it_within_a_second() {
    let child = Command::new(plant_sim_bin())
        .args(["serve", "--scenario", "case1", "--json"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let t = Instant::now();
    kill(&child.id().to_string(), "-TERM");
    let (out, _) = odin_ftc::wait_with_timeout(child, Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(143), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(t.elapsed() < Duration::from_secs(1));
}

#[test]
fn sigint_while_the_controller_waits_for_a_plant_ends_it_within_a_second() {
    let d = TempDir::new("sigint-wait");
    let k = odin_ftc::key_file(d.path(), "k.key");
    let child = Command::new(controller_bin())
        .args(["run", "--run-id", &format!("nobody-{}", std::process::id()), "--key-file", k.to_str().unwrap()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let t = Instant::now();
    kill(&child.id().to_string(), "-INT");
    let (out, _) = odin_ftc::wait_with_timeout(child, Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(130), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(t.elapsed() < Duration::from_secs(1));
}

#[test]
fn sim_out_on_sigterm_leaves_a_whole_csv_and_interrupted_metrics() {
    let d = TempDir::new("defect-sim-term");
    let sc = d.write("long.toml", "name = \"long\"\nduration_s = 3000.0\n");
    let dir = d.join("out");
    let child = Command::new(plant_sim_bin())
        .args(["sim", "--scenario", sc.to_str().unwrap(), "--json", "--out", dir.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    kill(&child.id().to_string(), "-TERM");
    let (out, took) = odin_ftc::wait_with_timeout(child, Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(143), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(took < Duration::from_secs(3));
    let m = json_file(&dir.join("metrics.json"));
    assert_eq!(m["interrupted"], true);
    assert_eq!(m["completed"], false);
    let rows = whole_rows(&dir.join("trajectory.csv"));
    assert!(!rows.is_empty());
    assert_eq!(rows.len() as u64, m["samples"].as_u64().unwrap());
}

#[test]
fn failsafe_rows_are_marked_counted_and_gate_the_exit_code() {
    // A 1 µs deadline: no command is ever in time. The CSV says what the
    // plant applied on each row, the JSON's counts are the CSV's, the
    // zero-thrust rows count as zero thrust, and the limits fail the run.
    let d = TempDir::new("defect-failsafe");
    let sc = d.write("rt.toml", "name = \"rt\"\nduration_s = 1.0\n");
    let dir = d.join("out");
    let out = Command::new(plant_sim_bin())
        .args(["hil", "--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--deadline-us", "1", "--max-misses", "10", "--json", "--out"])
        .arg(&dir)
        .arg("--controller-bin")
        .arg(controller_bin())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(plant_sim::exit::LIMITS_EXCEEDED as i32), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_file(&dir.join("metrics.json"));
    assert_eq!(j["completed"], true);
    assert_eq!(j["within_limits"], false);
    let rows = whole_rows(&dir.join("trajectory.csv"));
    let header: Vec<String> = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap().lines().next().unwrap().split(',').map(String::from).collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (link, status, lateness) = (col("link"), col("status"), col("release_lateness_us"));
    let count = |v: &str| rows.iter().filter(|r| r[link] == v).count() as u64;
    assert_eq!(count("fresh"), 0);
    assert_eq!(count("held") + count("late"), 3, "held for --hold-misses 3");
    assert_eq!(count("failsafe"), 97);
    assert_eq!(j["failsafe_samples"], count("failsafe"));
    assert_eq!(j["deadline_misses"], 100);
    assert_eq!(j["link_samples"]["failsafe"], count("failsafe"));
    assert_eq!(j["link_samples"]["late"], count("late"));
    assert_eq!(j["zero_thrust_samples"], count("failsafe"), "failsafe rows are zero-thrust rows");
    for r in rows.iter().filter(|r| r[link] == "failsafe") {
        let s: u32 = r[status].parse().unwrap();
        assert!(s & shared::frame::status::LINK_FAILSAFE != 0, "a failsafe row's status says so: {s}");
        assert!(r[lateness].parse::<f64>().is_ok(), "real-time rows carry their release lateness");
    }
}

/// Helper process for [`a_dead_node_named_like_the_controller_does_not_end_a_healthy_run`]:
/// with `ODIN_FTC_STALE_NODE=<name>` set it creates an iceoryx2 node of that name
/// (the project's configuration), says so on stdout and waits to be killed.
/// Without the variable it does nothing (so a plain `--ignored` run passes).
#[test]
#[ignore = "helper process, started by another test"]
fn helper_node_with_a_given_name() {
    use iceoryx2::prelude::*;
    let Ok(name) = std::env::var("ODIN_FTC_STALE_NODE") else { return };
    let cfg = link::ipc::secure_config().unwrap();
    let node = NodeBuilder::new().name(&NodeName::new(&name).unwrap()).config(&cfg).create::<ipc::Service>().unwrap_or_else(|e| panic!("node {name}: {e:?}"));
    println!("node-ready");
    use std::io::Write;
    std::io::stdout().flush().unwrap();
    std::thread::sleep(Duration::from_secs(60));
    drop(node);
}

/// Issue 8: "a dead node with the controller's name made the plant report its
/// healthy controller dead and abort (exit 4)". The plant watches the pid the
/// acknowledgement gave it, not a name: a node named like the run's
/// controller that dies in the middle of the run (kill -9, so its node stays
/// behind, dead) leaves the run untouched.
#[test]
fn a_dead_node_named_like_the_controller_does_not_end_a_healthy_run() {
    let d = TempDir::new("defect-stale-node");
    let sc = d.write("rt.toml", "name = \"rt\"\nduration_s = 2.5\n");
    let run = format!("stale{}", std::process::id());
    let plant = Command::new(plant_sim_bin())
        .args(["hil", "--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--json", "--run-id", &run])
        .arg("--controller-bin")
        .arg(controller_bin())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    // Several impostors: a lookup by name finds one of the dead nodes first
    // in most listing orders (the old code failed in 1 of 4 tries with one).
    for _ in 0..6 {
        let mut impostor = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "helper_node_with_a_given_name", "--ignored", "--nocapture", "--test-threads", "1"])
            .env("ODIN_FTC_STALE_NODE", link::ipc::node_name(&run, link::ipc::Role::Controller))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        {
            use std::io::BufRead;
            let mut lines = std::io::BufReader::new(impostor.stdout.take().unwrap()).lines();
            assert!(lines.any(|l| l.map(|l| l.contains("node-ready")).unwrap_or(false)), "the helper never made its node");
        }
        kill(&impostor.id().to_string(), "-KILL");
        let _ = impostor.wait();
    }
    // Now make the plant look: a controller silent past a few deadlines (stopped
    // for 60 ms) is a miss, and a miss asks the port whether the controller lives.
    let controller = children(plant.id())
        .into_iter()
        .find(|c| std::fs::read_to_string(format!("/proc/{c}/comm")).is_ok_and(|n| n.trim() == "controller"))
        .expect("the plant's controller process");
    kill(&controller.to_string(), "-STOP");
    std::thread::sleep(Duration::from_millis(60));
    kill(&controller.to_string(), "-CONT");
    let (out, _) = odin_ftc::wait_with_timeout(plant, Duration::from_secs(20));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["completed"], true, "{j}");
    assert!(j["deadline_misses"].as_u64().unwrap() >= 1, "the stop caused no miss, so the plant never looked: {j}");
    // The impostor's dead node is cleaned by the next run's start-up, like any crash's.
    let _ = link::ipc::clean_stale(&link::ipc::config());
}

/// Issue 8: "a deadline miss is counted from the *publication* of the state,
/// after a late wake-up" (`hil --mode realtime` printed "deadlines 0 missed"
/// beside a release lateness of p99 12 ms / max 24 ms, deadline 5 ms). The
/// deadline of sample k is its planned release plus `--deadline-us`: a plant
/// stopped for 300 ms (SIGSTOP, then SIGCONT) wakes past the deadline of the
/// samples it slept through, and each of them is a miss, in the JSON and in
/// the CSV's `link` column alike.
#[test]
fn a_late_wake_up_counts_as_a_deadline_miss() {
    let d = TempDir::new("defect-late-wake");
    let sc = d.write("rt.toml", "name = \"rt\"\nduration_s = 3.0\n");
    let dir = d.join("out");
    let plant = Command::new(plant_sim_bin())
        .args(["hil", "--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--deadline-us", "5000", "--json", "--out"])
        .arg(&dir)
        .arg("--controller-bin")
        .arg(controller_bin())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    kill(&plant.id().to_string(), "-STOP");
    std::thread::sleep(Duration::from_millis(300));
    kill(&plant.id().to_string(), "-CONT");
    let (out, _) = odin_ftc::wait_with_timeout(plant, Duration::from_secs(20));
    let err = String::from_utf8_lossy(&out.stderr);
    let j = json_file(&dir.join("metrics.json"));
    assert_eq!(j["completed"], true, "{err}");
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let rows = whole_rows(&dir.join("trajectory.csv"));
    let (link, lateness) = (col("link"), col("release_lateness_us"));
    let late_wakeups: Vec<&Vec<String>> = rows.iter().filter(|r| r[lateness].parse::<f64>().unwrap() > 5000.0).collect();
    assert!(!late_wakeups.is_empty(), "the 300 ms stop left no late wake-up");
    for r in &late_wakeups {
        assert_ne!(r[link], "fresh", "a sample released {} µs late (deadline 5000 µs) was counted in time", r[lateness]);
    }
    let missed = rows.iter().filter(|r| r[link] != "fresh").count() as u64;
    assert!(missed >= late_wakeups.len() as u64);
    assert_eq!(j["deadline_misses"], missed, "the summary's count is the CSV's");
    assert_eq!(out.status.code(), Some(0), "{err}");
}
