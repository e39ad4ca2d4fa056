//! Attacks on a run with real processes (issue 13): another process on the
//! link, two runs with one id, malformed ids, a planted root, a planted
//! output file. Each test is the attack as measured in the issue; it passes
//! when the attack has no effect on the run and is visible where it should be.

use odin_ftc::{controller_bin, plant_sim_bin, TempDir};
use serde_json::Value;
use shared::frame::{CommandFrame, StateFrame, FRAME_VERSION};
use std::os::unix::fs::PermissionsExt;
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const SHORT: &str = "name = \"short\"\nduration_s = 2.0\n";
const METRICS: [&str; 6] = ["mean_distance_error_m", "rms_distance_error_m", "max_distance_error_after_20s_m", "sscs_n2", "chattering_n", "samples"];

fn hil(args: &[&str]) -> Command {
    let mut c = Command::new(plant_sim_bin());
    c.arg("hil").args(args).arg("--controller-bin").arg(controller_bin());
    c
}

fn json_of(out: &Output) -> Value {
    let s = String::from_utf8_lossy(&out.stdout);
    let line = s
        .lines()
        .rfind(|l| l.trim_start().starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON on stdout:\n{s}\nstderr:\n{}", String::from_utf8_lossy(&out.stderr)));
    serde_json::from_str(line).expect("valid JSON")
}

fn sim_json(sc: &std::path::Path) -> Value {
    let out = Command::new(plant_sim_bin()).args(["sim", "--scenario", sc.to_str().unwrap(), "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    json_of(&out)
}

/// Waits for a child at most `limit`, then kills it (a hung run fails the test, never the suite).
fn wait_limit(mut child: std::process::Child, limit: Duration) -> Output {
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!("{limit:?} passed and the process still ran; stderr:\n{}", String::from_utf8_lossy(&o.stderr));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn run_id(tag: &str) -> String {
    format!("atk-{tag}-{}", shared::ipc::new_run_id())
}

/// A second process's view of a run: it opens the run's state and command
/// services with the project's own iceoryx2 configuration, and answers every
/// state with a forged command (u = 200 N, every 10th NaN) for that sample.
/// Returns how many it sent, and whether it could open the ports at all.
fn inject(run: String, stop: Arc<AtomicBool>, sent: Arc<AtomicU64>, opened: Arc<AtomicBool>) {
    use iceoryx2::prelude::*;
    shared::ipc::quiet_logs();
    let cfg = shared::ipc::config();
    let Ok(node) = NodeBuilder::new().config(&cfg).signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>() else { return };
    let name = |leaf: &str| -> ServiceName { format!("odin-ftc/{run}/{leaf}").as_str().try_into().unwrap() };
    let t0 = Instant::now();
    let (sub, publ, notifier) = loop {
        if stop.load(Ordering::Relaxed) || t0.elapsed() > Duration::from_secs(20) {
            return;
        }
        let st = node.service_builder(&name("state")).publish_subscribe::<StateFrame>().open();
        let cm = node.service_builder(&name("command")).publish_subscribe::<CommandFrame>().open();
        let ev = node.service_builder(&name("command.ev")).event().open();
        if let (Ok(st), Ok(cm), Ok(ev)) = (st, cm, ev) {
            match (st.subscriber_builder().create(), cm.publisher_builder().create(), ev.notifier_builder().create()) {
                (Ok(s), Ok(p), Ok(n)) => break (s, p, n),
                // The run's services admit no second port: the attack is shut out.
                _ => return,
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    opened.store(true, Ordering::Relaxed);
    while !stop.load(Ordering::Relaxed) {
        match sub.receive() {
            Ok(Some(s)) => {
                let mut c = CommandFrame { version: FRAME_VERSION, seq: s.seq, state_sent_ns: s.sent_ns, ..Default::default() };
                c.u = if s.seq % 10 == 3 { [f64::NAN; 8] } else { [200.0; 8] };
                if publ.send_copy(c).is_ok() {
                    sent.fetch_add(1, Ordering::Relaxed);
                    let _ = notifier.notify();
                }
            }
            Ok(None) => std::hint::spin_loop(),
            Err(_) => return,
        }
    }
}

#[test]
fn forged_commands_from_another_process_are_never_applied() {
    let d = TempDir::new("atk-forge");
    let sc = d.write("short.toml", SHORT);
    let reference = sim_json(&sc);
    let run = run_id("forge");
    let (stop, sent, opened) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)), Arc::new(AtomicBool::new(false)));
    let attacker = {
        let (run, stop, sent, opened) = (run.clone(), stop.clone(), sent.clone(), opened.clone());
        std::thread::spawn(move || inject(run, stop, sent, opened))
    };
    let out = hil(&["--scenario", sc.to_str().unwrap(), "--run-id", &run, "--json"]).stderr(Stdio::piped()).output().unwrap();
    stop.store(true, Ordering::Relaxed);
    attacker.join().unwrap();
    let n = sent.load(Ordering::Relaxed);
    eprintln!("attacker: ports opened {}, forged commands sent {n}; hil exit {:?}", opened.load(Ordering::Relaxed), out.status.code());
    if !out.status.success() {
        // One publisher and one subscriber per service: an attacker that took
        // a slot first makes the run fail visibly — never a success it did not have.
        eprintln!("run refused visibly: {}", String::from_utf8_lossy(&out.stderr));
        let s = String::from_utf8_lossy(&out.stdout);
        assert!(!s.contains("\"completed\":true") || s.contains("\"within_limits\":false"), "a failed run reported success: {s}");
        return;
    }
    let h = json_of(&out);
    let differing: Vec<&str> = METRICS.iter().copied().filter(|k| h[k] != reference[k]).collect();
    eprintln!(
        "metrics differing from sim: {differing:?}; hil {} vs sim {}; foreign_frames {}",
        h["mean_distance_error_m"], reference["mean_distance_error_m"], h["foreign_frames"]
    );
    assert!(differing.is_empty(), "forged commands changed the run: {differing:?}\nhil: {h}\nsim: {reference}");
    if n > 0 {
        assert!(h["foreign_frames"].as_u64().unwrap_or(0) > 0, "{n} forged frames sent and none reported: {h}");
    }
}

#[test]
fn a_second_run_with_the_same_id_is_refused_and_the_first_is_untouched() {
    let d = TempDir::new("atk-same-id");
    let sc = d.write("short.toml", SHORT);
    let reference = sim_json(&sc);
    let run = run_id("same");
    // The first run: a plant waiting for its controller (`serve`).
    let first = Command::new(plant_sim_bin())
        .args(["serve", "--scenario", sc.to_str().unwrap(), "--run-id", &run, "--json", "--connect-timeout-s", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let t = Instant::now();
    let second = wait_limit(
        hil(&["--scenario", sc.to_str().unwrap(), "--run-id", &run, "--json"]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap(),
        Duration::from_secs(30),
    );
    let took = t.elapsed();
    let ctrl = Command::new(controller_bin()).args(["run", "--run-id", &run]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let first = wait_limit(first, Duration::from_secs(60));
    let _ = wait_limit(ctrl, Duration::from_secs(10));
    let err = String::from_utf8_lossy(&second.stderr);
    eprintln!("second run: exit {:?} after {took:?}: {err}", second.status.code());
    eprintln!("first run: exit {:?}", first.status.code());
    assert_eq!(second.status.code(), Some(9), "second run with the run id in use: {err}");
    assert!(err.contains("in use"), "{err}");
    assert!(took < Duration::from_secs(5), "refusal took {took:?}");
    assert_eq!(first.status.code(), Some(0), "{}", String::from_utf8_lossy(&first.stderr));
    let h = json_of(&first);
    for k in METRICS {
        assert_eq!(h[k], reference[k], "first run's {k} differs from sim");
    }
}

#[test]
fn malformed_run_ids_are_usage_errors() {
    let d = TempDir::new("atk-ids");
    let sc = d.write("short.toml", SHORT);
    let long = "x".repeat(300);
    for id in ["", "a b", "ab\n", "rün", long.as_str(), "-x", "a/b"] {
        // `--run-id=ID`: an id that starts with `-` reaches the value parser (not clap's flag matching).
        let arg = format!("--run-id={id}");
        let out = hil(&["--scenario", sc.to_str().unwrap(), &arg, "--json"]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "hil --run-id {id:?}: {err}");
        assert!(err.contains("--run-id"), "hil --run-id {id:?}: {err}");
        let out = Command::new(controller_bin()).args(["run", &arg]).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "controller run --run-id {id:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

#[test]
fn a_planted_symlink_root_is_refused_and_not_followed() {
    let d = TempDir::new("atk-root");
    let sc = d.write("short.toml", SHORT);
    let theirs = d.join("attacker-tree");
    std::fs::create_dir(&theirs).unwrap();
    std::fs::set_permissions(&theirs, std::fs::Permissions::from_mode(0o777)).unwrap();
    let planted = d.join("odin-ftc");
    std::os::unix::fs::symlink(&theirs, &planted).unwrap();
    let out = hil(&["--scenario", sc.to_str().unwrap(), "--json"])
        .env("ODIN_FTC_ROOT", &planted)
        .env("ODIN_FTC_IOX_ROOT", planted.join("iceoryx2"))
        .env("XDG_RUNTIME_DIR", d.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let created: Vec<_> = std::fs::read_dir(&theirs).unwrap().map(|e| e.unwrap().file_name()).collect();
    eprintln!("hil exit {:?}; created in the attacker's tree: {created:?}", out.status.code());
    assert!(created.is_empty(), "the run wrote into the planted tree: {created:?}");
    assert_ne!(out.status.code(), Some(0));
    assert!(err.contains("symbolic link"), "{err}");
}

#[test]
fn a_planted_output_symlink_is_not_written_through() {
    let d = TempDir::new("atk-out");
    let sc = d.write("short.toml", SHORT);
    let victim = d.join("victim");
    std::fs::write(&victim, b"precious").unwrap();
    std::fs::set_permissions(&victim, std::fs::Permissions::from_mode(0o600)).unwrap();
    let out_dir = d.join("out");
    std::fs::create_dir(&out_dir).unwrap();
    std::os::unix::fs::symlink(&victim, out_dir.join("trajectory.csv")).unwrap();
    std::os::unix::fs::symlink(&victim, out_dir.join("metrics.json")).unwrap();
    let out = hil(&["--scenario", sc.to_str().unwrap(), "--out", out_dir.to_str().unwrap(), "--json"]).output().unwrap();
    eprintln!("hil exit {:?}; victim now {} bytes", out.status.code(), std::fs::metadata(&victim).unwrap().len());
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious", "the run wrote through a planted symlink");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = out_dir.join("trajectory.csv");
    assert!(!std::fs::symlink_metadata(&csv).unwrap().file_type().is_symlink());
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("metrics.json")).unwrap()).unwrap();
    let samples = m["samples"].as_u64().expect("samples in metrics.json");
    assert_eq!(m["samples"], sim_json(&sc)["samples"]);
    // The header and one row per logged sample.
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count() as u64, samples + 1);
}
