//! Two real processes over iceoryx2 (issue 3): `plant-sim hil` spawning the
//! `controller` binary. Every test uses its own run id (the default is
//! unique per run), so they run in parallel without seeing each other.

use odin_ftc::{controller_bin, hil, json_of, plant_sim_bin, TempDir};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn csv_rows(p: &std::path::Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(p).expect("csv");
    let mut it = text.lines();
    let header: Vec<&str> = it.next().expect("header").split(',').collect();
    it.map(|l| {
        let cols: Vec<String> = l.split(',').map(String::from).collect();
        assert_eq!(cols.len(), header.len(), "truncated or malformed row: {l}");
        for (h, c) in header.iter().zip(&cols) {
            match *h {
                // Issue 8's columns: what the plant applied, and (real time) the timing.
                "link" => assert!(["fresh", "late", "held", "failsafe"].contains(&c.as_str()), "link `{c}` in row {l}"),
                "release_lateness_us" | "round_trip_us" if c.is_empty() => {}
                _ => {
                    c.parse::<f64>().unwrap_or_else(|_| panic!("not a number `{c}` in row {l}"));
                }
            }
        }
        cols
    })
    .collect()
}

/// Spawns a `hil` run with piped stderr and returns it with the controller
/// pid it reports ("controller pid N").
// The child is returned to the caller, who waits for it.
#[allow(clippy::zombie_processes)]
fn spawn_and_find_controller(mut cmd: Command) -> (Child, u32, std::sync::mpsc::Receiver<String>) {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn plant-sim");
    let err = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    let t = Instant::now();
    let mut seen = Vec::new();
    while t.elapsed() < Duration::from_secs(30) {
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(100)) {
            if let Some(rest) = l.split("controller pid ").nth(1) {
                let pid: u32 = rest.split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap();
                return (child, pid, rx);
            }
            seen.push(l);
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("no controller pid reported; stderr so far: {seen:?}");
}

fn signal(pid: u32, sig: &str) {
    let st = Command::new("kill").args([sig, &pid.to_string()]).status().unwrap();
    assert!(st.success(), "kill {sig} {pid}");
}

const SHORT: &str = "name = \"ipc-short\"\nduration_s = 4.0\nseed = 11\n[[fault]]\nthruster = 3\nkind = \"abrupt\"\nstart_s = 1.0\nseverity = 0.4\n";

#[test]
fn lockstep_over_ipc_equals_in_process_bit_for_bit() {
    let d = TempDir::new("ipc-eq");
    let sc = d.write("short.toml", SHORT);
    for wait in ["event", "busy"] {
        let hil_dir = d.join(format!("hil-{wait}"));
        let out = hil(&["--scenario", sc.to_str().unwrap(), "--wait", wait, "--json", "--out", hil_dir.to_str().unwrap()]).output().unwrap();
        assert!(out.status.success(), "hil failed: {}", String::from_utf8_lossy(&out.stderr));
        let h = json_of(&out);
        let sim_dir = d.join("sim");
        let out2 =
            Command::new(plant_sim_bin()).args(["sim", "--scenario", sc.to_str().unwrap(), "--json", "--out", sim_dir.to_str().unwrap()]).output().unwrap();
        assert!(out2.status.success());
        let s = json_of(&out2);
        let a = std::fs::read(hil_dir.join("trajectory.csv")).unwrap();
        let b = std::fs::read(sim_dir.join("trajectory.csv")).unwrap();
        assert_eq!(a.len(), b.len(), "{wait}: CSV sizes differ");
        assert!(a == b, "{wait}: two-process CSV differs from the in-process one");
        for k in [
            "mean_distance_error_m",
            "rms_distance_error_m",
            "std_distance_error_m",
            "max_distance_error_after_20s_m",
            "sscs_n2",
            "chattering_n",
            "saturated_fraction",
            "samples",
        ] {
            assert_eq!(h[k], s[k], "{wait}: metric {k} differs");
        }
        assert_eq!(h["samples"], 400);
        assert_eq!(h["deadline_misses"], 0);
        assert!(h["round_trip_p50_us"].as_f64().unwrap() > 0.0);
        for k in ["round_trip_p99_us", "round_trip_p999_us", "round_trip_max_us", "failsafe_samples", "achieved_rate_hz"] {
            assert!(!h[k].is_null(), "{k} missing");
        }
    }
}

#[test]
fn realtime_run_accounts_for_every_miss() {
    // A normal real-time run: whatever the machine does, the books must balance.
    let d = TempDir::new("ipc-rt");
    let sc = d.write("rt.toml", "name = \"rt\"\nduration_s = 2.0\n");
    let out = hil(&["--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    let misses = j["deadline_misses"].as_u64().unwrap();
    assert_eq!(j["samples"], 200);
    assert_eq!(j["miss_times_s"].as_array().unwrap().len() as u64, misses);
    assert!(j["failsafe_samples"].as_u64().unwrap() <= misses);
    assert_eq!(j["release_lateness_us"]["count"], 200);
    assert!(j["achieved_rate_hz"].as_f64().unwrap() > 0.0);

    // An impossible deadline (1 µs): every command is late, the first 3 are
    // held, every later sample is failsafe, all in one interval.
    let out = hil(&["--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--deadline-us", "1", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["deadline_misses"], 200);
    assert_eq!(j["failsafe_samples"], 197);
    let iv = j["failsafe_intervals_s"].as_array().unwrap();
    assert_eq!(iv.len(), 1);
    assert!((iv[0][0].as_f64().unwrap() - 0.03).abs() < 1e-9);
    assert!((iv[0][1].as_f64().unwrap() - 2.0).abs() < 1e-9);
    assert_eq!(j["miss_times_s"].as_array().unwrap().len(), 200);
}

#[test]
fn kill_9_of_the_controller_is_reported_as_death_with_the_log_intact() {
    let d = TempDir::new("ipc-kill");
    let sc = d.write("long.toml", "name = \"long\"\nduration_s = 30.0\n");
    let dir = d.join("out");
    let mut cmd = hil(&["--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--json", "--out", dir.to_str().unwrap()]);
    cmd.stdin(Stdio::null());
    let (child, pid, _err) = spawn_and_find_controller(cmd);
    std::thread::sleep(Duration::from_millis(700));
    signal(pid, "-9");
    let (out, took) = odin_ftc::wait_with_timeout(child, Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(4), "exit code for a dead controller; stdout {}", String::from_utf8_lossy(&out.stdout));
    assert!(took < Duration::from_secs(5), "detection took {took:?}");
    let j = json_of(&out);
    assert_eq!(j["failure"]["kind"], "controller_died");
    let logged = j["failure"]["samples_logged"].as_u64().unwrap();
    assert!(logged > 10 && logged < 3000, "samples logged {logged}");
    let rows = csv_rows(&dir.join("trajectory.csv"));
    assert_eq!(rows.len() as u64, logged, "every sample before the failure is in the CSV");
    let m: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["failure"]["kind"], "controller_died");
}

#[test]
fn lockstep_kill_9_is_detected_within_the_bound() {
    // Lock-step waits at most --peer-timeout-ms for each command; a dead
    // peer is noticed at the first 50 ms wait slice.
    let d = TempDir::new("ipc-kill-ls");
    let sc = d.write("long.toml", "name = \"long\"\nduration_s = 3000.0\n");
    let dir = d.join("out");
    let mut cmd = hil(&["--scenario", sc.to_str().unwrap(), "--json", "--out", dir.to_str().unwrap()]);
    cmd.stdin(Stdio::null());
    let (child, pid, _err) = spawn_and_find_controller(cmd);
    std::thread::sleep(Duration::from_millis(300));
    let t = Instant::now();
    signal(pid, "-9");
    let (out, _) = odin_ftc::wait_with_timeout(child, Duration::from_secs(10));
    let took = t.elapsed();
    assert_eq!(out.status.code(), Some(4), "{}", String::from_utf8_lossy(&out.stdout));
    assert!(took < Duration::from_secs(3), "lock-step detection took {took:?}");
    let j = json_of(&out);
    assert_eq!(j["failure"]["kind"], "controller_died");
    let rows = csv_rows(&dir.join("trajectory.csv"));
    assert_eq!(rows.len() as u64, j["failure"]["samples_logged"].as_u64().unwrap());
}

#[test]
fn sigstop_of_the_controller_is_reported_as_a_hang_not_a_death() {
    let d = TempDir::new("ipc-stop");
    let sc = d.write("long.toml", "name = \"long\"\nduration_s = 30.0\n");
    let mut cmd = hil(&["--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--json", "--peer-timeout-ms", "500"]);
    cmd.stdin(Stdio::null());
    let (child, pid, _err) = spawn_and_find_controller(cmd);
    std::thread::sleep(Duration::from_millis(500));
    signal(pid, "-STOP");
    let (out, _) = odin_ftc::wait_with_timeout(child, Duration::from_secs(10));
    // The plant kills the stopped controller on its way out; make sure anyway.
    let _ = Command::new("kill").args(["-9", &pid.to_string()]).stderr(Stdio::null()).status();
    assert_eq!(out.status.code(), Some(5), "exit code for a hung controller");
    let j = json_of(&out);
    assert_eq!(j["failure"]["kind"], "controller_hung");
    assert!(j["failure"]["message"].as_str().unwrap().contains("stopped"), "{}", j["failure"]["message"]);
    // While it was stopped the plant held, then fell back to zero thrust.
    assert!(j["deadline_misses"].as_u64().unwrap() > 3);
    assert!(j["failsafe_samples"].as_u64().unwrap() > 0);
}

#[test]
fn a_run_after_both_processes_were_killed_starts_without_manual_cleanup() {
    let d = TempDir::new("ipc-both");
    let sc = d.write("long.toml", "name = \"long\"\nduration_s = 30.0\n");
    let run = format!("both-{}", std::process::id());
    let mut cmd = hil(&["--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--run-id", &run]);
    cmd.stdin(Stdio::null());
    let (mut child, pid, _err) = spawn_and_find_controller(cmd);
    std::thread::sleep(Duration::from_millis(300));
    signal(pid, "-9");
    let _ = child.kill(); // SIGKILL the plant too
    let _ = child.wait();
    let cfg = link::ipc::config();
    // Same run id again: the services of the crashed run must not get in the way.
    let d2 = TempDir::new("ipc-both2");
    let short = d2.write("s.toml", SHORT);
    let out = hil(&["--scenario", short.to_str().unwrap(), "--run-id", &run, "--json"]).output().unwrap();
    assert!(out.status.success(), "run after a crash failed: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("ipc: "), "no cleanup line printed");
    for role in [link::ipc::Role::Plant, link::ipc::Role::Controller] {
        let p = link::ipc::peer(&cfg, &link::ipc::node_name(&run, role));
        assert_eq!(p, link::ipc::Peer::Absent, "{role:?} node of the crashed run still listed");
    }
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let d = TempDir::new("ipc-two");
    let sc = d.write("short.toml", SHORT);
    let dirs = [d.join("a"), d.join("b")];
    let kids: Vec<Child> = dirs
        .iter()
        .map(|o| {
            hil(&["--scenario", sc.to_str().unwrap(), "--json", "--out", o.to_str().unwrap()]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
        })
        .collect();
    for k in kids {
        let (out, _) = odin_ftc::wait_with_timeout(k, Duration::from_secs(60));
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let sim_dir = d.join("sim");
    let st = Command::new(plant_sim_bin()).args(["sim", "--scenario", sc.to_str().unwrap(), "--out", sim_dir.to_str().unwrap()]).output().unwrap();
    assert!(st.status.success());
    let want = std::fs::read(sim_dir.join("trajectory.csv")).unwrap();
    for o in &dirs {
        assert!(std::fs::read(o.join("trajectory.csv")).unwrap() == want, "{} differs from the in-process run", o.display());
    }
}

#[test]
fn a_controller_refuses_an_invalid_configuration_and_says_why() {
    use link::{iceoryx2::Iox2Plant, Wait};
    use plant_sim::remote::{Mode, Options, Remote, Spawned, StartError};
    let sc = odin_ftc::builtin("case1");
    let opt = Options { mode: Mode::Lockstep, period_ns: 10_000_000, deadline_ns: 5_000_000, peer_timeout_ns: 1_000_000_000, spin_ns: 0 };
    let bin = controller_bin();
    // Frames that agree on the wake-up mode (event) and precision (f64) but are otherwise invalid.
    let event = |mut f: shared::frame::ConfigFrame| {
        f.wait = Wait::Event.code();
        f.seal()
    };
    let mut cases: Vec<(shared::frame::ConfigFrame, &str)> = Vec::new();
    let mut bad = sc.controller_config();
    bad.gains.alpha1 = 1.5;
    cases.push((event(bad.to_frame(7)), "gains.alpha1"));
    let mut corrupted = event(sc.controller_config().to_frame(8));
    corrupted.gains[0] = 4.0; // not resealed
    cases.push((corrupted, "checksum"));
    let mut weak = sc.controller_config();
    weak.model.thruster_dir[4] = [1.0, 0.0, 0.0];
    weak.model.thruster_dir[5] = [1.0, 0.0, 0.0];
    weak.model.thruster_dir[6] = [1.0, 0.0, 0.0];
    weak.model.thruster_dir[7] = [1.0, 0.0, 0.0];
    cases.push((event(weak.to_frame(9)), "rank B < 6"));
    for (i, (frame, why)) in cases.into_iter().enumerate() {
        let run = format!("refuse-{}-{i}", std::process::id());
        let port = Iox2Plant::open(&run, Wait::Event).unwrap();
        let args = plant_sim::hil::controller_args(&port, "f64");
        let child = Spawned::start_for(&bin, &args, &port).unwrap();
        let r = Remote::start(port, opt.clone(), frame, Some(child), Duration::from_secs(20), 10);
        match r {
            Err(StartError::Refused(reason)) => assert!(reason.contains(why), "reason `{reason}` does not mention `{why}`"),
            Err(e) => panic!("expected a refusal mentioning {why}, got: {e}"),
            Ok(_) => panic!("the controller accepted an invalid configuration ({why})"),
        }
    }
}

#[test]
fn the_controller_exits_when_the_plant_dies() {
    let d = TempDir::new("ipc-plant-dies");
    let sc = d.write("long.toml", "name = \"long\"\nduration_s = 30.0\n");
    let run = format!("plantdies-{}", std::process::id());
    let k = odin_ftc::key_file(d.path(), "k.key");
    let mut plant = Command::new(plant_sim_bin())
        .args(["serve", "--scenario", sc.to_str().unwrap(), "--mode", "realtime", "--run-id", &run, "--key-file", k.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let ctrl = Command::new(controller_bin())
        .args(["run", "--run-id", &run, "--key-file", k.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let _ = plant.kill();
    let _ = plant.wait();
    let (out, took) = odin_ftc::wait_with_timeout(ctrl, Duration::from_secs(10));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "controller exit code; stderr: {err}");
    assert!(err.contains("plant"), "{err}");
    assert!(took < Duration::from_secs(5), "controller noticed after {took:?}");
}

/// The CPUs this test process may run on.
fn our_cpus() -> Vec<usize> {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = s.lines().find(|l| l.starts_with("Cpus_allowed_list:")).unwrap();
    let mut v = Vec::new();
    for part in line.split(':').nth(1).unwrap().trim().split(',') {
        match part.split_once('-') {
            Some((a, b)) => v.extend(a.parse::<usize>().unwrap()..=b.parse::<usize>().unwrap()),
            None => v.push(part.parse().unwrap()),
        }
    }
    v
}

fn cpus(j: &Value, k: &str) -> Vec<usize> {
    j[k].as_array().unwrap_or_else(|| panic!("{k} missing: {j}")).iter().map(|x| x.as_u64().unwrap() as usize).collect()
}

/// `--cpu` pins the plant and the controller it starts (lock-step on one
/// CPU needs no cross-CPU wake-up); `--peer-cpu` moves the controller. The
/// JSON says where each ran, read back from the kernel.
#[test]
fn hil_cpu_pins_the_plant_and_the_controller_it_starts() {
    let all = our_cpus();
    let c0 = all[0];
    let o = hil(&["--scenario", "case1", "--duration-s", "2", "--json", "--cpu", &c0.to_string()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json_of(&o);
    assert_eq!(cpus(&j, "plant_cpus"), vec![c0]);
    assert_eq!(cpus(&j, "controller_cpus"), vec![c0], "the controller inherits the plant's CPU");
    // Issue 21: lock-step with no placement option puts both on one CPU (the
    // plant's), says so on stderr, and the summary's `cpus` line and the JSON
    // say where each ran. (Before: both unpinned, `all`, and no line.)
    let o = hil(&["--scenario", "case1", "--duration-s", "2", "--json"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let j = json_of(&o);
    let plant = cpus(&j, "plant_cpus");
    assert_eq!(plant.len(), 1, "lock-step default: the plant on one CPU: {j}");
    assert!(all.contains(&plant[0]), "{plant:?} not among {all:?}");
    assert_eq!(cpus(&j, "controller_cpus"), plant, "lock-step default: the controller on the plant's CPU");
    assert!(err.contains(&format!("the plant and the controller on CPU {}", plant[0])), "{err}");
    let o = hil(&["--scenario", "case1", "--duration-s", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text.lines().find(|l| l.trim_start().starts_with("cpus ")).unwrap_or_else(|| panic!("no cpus line: {text}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(words.len(), 5, "{line}");
    assert_eq!((words[1], words[3]), ("plant", "controller"), "{line}");
    assert_eq!(words[2].trim_end_matches(','), words[4], "one CPU for both: {line}");
    // Real time keeps the scheduler's placement: both wherever this test may run.
    let o = hil(&["--scenario", "case1", "--duration-s", "0.5", "--mode", "realtime", "--json"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let j = json_of(&o);
    assert_eq!(cpus(&j, "plant_cpus"), all);
    assert_eq!(cpus(&j, "controller_cpus"), all);
    assert!(!err.contains("the plant and the controller on CPU"), "{err}");
    // So does busy polling: two spinners on one CPU would take turns by time slice.
    let o = hil(&["--scenario", "case1", "--duration-s", "0.5", "--wait", "busy", "--json"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let j = json_of(&o);
    assert_eq!(cpus(&j, "plant_cpus"), all);
    assert_eq!(cpus(&j, "controller_cpus"), all);
    if let Some(&c1) = all.get(1) {
        let o = hil(&["--scenario", "case1", "--duration-s", "2", "--json", "--cpu", &c0.to_string(), "--peer-cpu", &c1.to_string()]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j = json_of(&o);
        assert_eq!(cpus(&j, "plant_cpus"), vec![c0]);
        assert_eq!(cpus(&j, "controller_cpus"), vec![c1]);
    } else {
        println!("SKIPPED --peer-cpu: this test may run on one CPU only");
    }
}

/// A CPU number past what a CPU set holds is a usage error, not a panic
/// (`jitter --cpu 5000` aborted with an index out of bounds in libc's
/// `CPU_SET`, exit 134); one this machine does not have names the online CPUs.
#[test]
fn cpu_numbers_are_checked_as_usage() {
    for args in
        [&["hil", "--scenario", "case1", "--cpu", "5000"][..], &["jitter", "--cpu", "5000"], &["jitter", "--peer-cpu", "5000"], &["hil", "--peer-cpu", "99999"]]
    {
        let o = Command::new(plant_sim_bin()).args(args).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains("cpu"), "{args:?}: {e}");
    }
    // `serve` starts no controller: nothing for --peer-cpu to place.
    let o = Command::new(plant_sim_bin()).args(["serve", "--scenario", "case1", "--peer-cpu", "0", "--transport", "udp"]).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--peer-cpu 0: this run starts no controller"), "{e}");
    // The last CPU a set holds, which no machine this runs on has online.
    let o = hil(&["--scenario", "case1", "--duration-s", "1", "--cpu", "1023"]).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--cpu 1023") && e.contains("online CPUs"), "{e}");
}

/// A private root of this test's own, short enough for iceoryx2's event
/// sockets (108-byte paths), removed on drop.
struct OwnRoot(std::path::PathBuf);

impl Drop for OwnRoot {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `plant-sim serve` under `root`, SIGKILLed once its iceoryx2 node exists:
/// the node it leaves is stale.
fn kill_a_serve(root: &std::path::Path) {
    let mut c = Command::new(plant_sim_bin())
        .args(["serve", "--scenario", "case1", "--connect-timeout-s", "60"])
        .env("ODIN_FTC_ROOT", root)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(c.stderr.take().unwrap()).lines();
    // The controller command is printed once the plant's services (and node) exist.
    assert!(lines.any(|l| l.unwrap().contains("start the controller with")), "serve printed no controller command");
    c.kill().unwrap();
    c.wait().unwrap();
}

/// Issue 21: every run printed "ipc: cleaned 0 of 1 stale node(s) left by
/// crashed runs: <unnamed> (pid 0)" when a dead node could be neither read
/// nor removed (here: a SIGKILLed plant's node whose details directory is
/// gone). The line is printed only when something was cleaned, by the plant
/// and by the controller; a node that can be cleaned still is, and said.
#[test]
fn the_stale_node_line_only_when_something_was_cleaned() {
    let root = OwnRoot(std::path::PathBuf::from(format!("/tmp/o21s-{}", std::process::id())));
    let _ = std::fs::remove_dir_all(&root.0);
    kill_a_serve(&root.0);
    let nodes = root.0.join("iceoryx2/nodes");
    let mut removed = 0;
    for e in std::fs::read_dir(&nodes).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            std::fs::remove_dir_all(e.path()).unwrap();
            removed += 1;
        }
    }
    assert_eq!(removed, 1, "the killed plant's node details directory under {}", nodes.display());
    for _ in 0..2 {
        let o = hil(&["--scenario", "case1", "--duration-s", "0.2"]).env("ODIN_FTC_ROOT", &root.0).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(!err.contains("stale node"), "nothing was cleaned, yet:\n{err}");
    }
    // A stale node that can be cleaned is, and the run says so.
    kill_a_serve(&root.0);
    let o = hil(&["--scenario", "case1", "--duration-s", "0.2"]).env("ODIN_FTC_ROOT", &root.0).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("ipc: cleaned 1 of"), "the killed serve's node was not cleaned (or not said):\n{err}");
}
