//! Attacks on a run with real processes (issue 13): another process on the
//! link, two runs with one id, malformed ids, a planted root, a planted
//! output file. Each test is the attack as measured in the issue; it passes
//! when the attack has no effect on the run and is visible where it should be.
//!
//! `ODIN_FTC_ATTACK_BIN_DIR=DIR` runs the same attacks against the
//! `plant-sim` and `controller` binaries in `DIR` (e.g. a build of the code
//! before issue 13, to measure "before"); a build without `--key-file`
//! is attacked with its own (unsealed) service types and names.

use odin_ftc::{json_of, TempDir};
use serde_json::Value;
use shared::frame::{CommandFrame, StateFrame, FRAME_VERSION};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const SHORT: &str = "name = \"short\"\nduration_s = 2.0\n";
const METRICS: [&str; 6] = ["mean_distance_error_m", "rms_distance_error_m", "max_distance_error_after_20s_m", "sscs_n2", "chattering_n", "samples"];

fn plant_sim_bin() -> PathBuf {
    match std::env::var_os("ODIN_FTC_ATTACK_BIN_DIR") {
        Some(d) => PathBuf::from(d).join("plant-sim"),
        None => odin_ftc::plant_sim_bin(),
    }
}

fn controller_bin() -> PathBuf {
    match std::env::var_os("ODIN_FTC_ATTACK_BIN_DIR") {
        Some(d) => PathBuf::from(d).join("controller"),
        None => odin_ftc::controller_bin(),
    }
}

/// Whether the binaries under attack seal their frames (they take `--key-file`).
fn sealed_build() -> bool {
    let out = Command::new(controller_bin()).args(["run", "--help"]).output().unwrap();
    String::from_utf8_lossy(&out.stdout).contains("--key-file")
}

/// The iceoryx2 configuration the binaries under attack use: this build's,
/// or the fixed prefix and root of the code before issue 13.
fn iox_config() -> iceoryx2::config::Config {
    use iceoryx2::prelude::*;
    if sealed_build() {
        return link::ipc::secure_config().unwrap();
    }
    let mut c = iceoryx2::config::Config::default();
    c.global.prefix = FileName::new(b"odinftc_").unwrap();
    c.global.set_root_path(&iceoryx2::prelude::Path::new(b"/tmp/odin-ftc/iceoryx2/").unwrap());
    c
}

fn hil(args: &[&str]) -> Command {
    odin_ftc::hil_with(&plant_sim_bin(), &controller_bin(), args)
}

fn sim_json(sc: &std::path::Path) -> Value {
    let out = Command::new(plant_sim_bin()).args(["sim", "--scenario", sc.to_str().unwrap(), "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    json_of(&out)
}

fn run_id(tag: &str) -> String {
    format!("atk-{tag}-{}", link::ipc::new_run_id())
}

/// A second process's view of a run: it opens the run's state and command
/// services with the project's own iceoryx2 configuration and service types
/// (as `docs/protocol.md` documents them), and answers every state with a
/// forged command for that sample: u = 200 N, every 10th NaN, every 10th
/// (offset 5) of frame version 3. Over a sealed build it has no key: its
/// seal is a guess. Counts what it sent, and whether it could open the ports.
fn inject(run: String, stop: Arc<AtomicBool>, sent: Arc<AtomicU64>, opened: Arc<AtomicBool>) {
    if sealed_build() {
        inject_with::<shared::auth::Seal>(run, stop, sent, opened)
    } else {
        inject_with::<()>(run, stop, sent, opened)
    }
}

fn inject_with<H: std::fmt::Debug + Default + iceoryx2::prelude::ZeroCopySend + Copy + 'static>(
    run: String,
    stop: Arc<AtomicBool>,
    sent: Arc<AtomicU64>,
    opened: Arc<AtomicBool>,
) {
    use iceoryx2::prelude::*;
    link::ipc::quiet_logs();
    let cfg = iox_config();
    let Ok(node) = NodeBuilder::new().config(&cfg).signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>() else { return };
    let name = |leaf: &str| -> ServiceName { format!("odin-ftc/{run}/{leaf}").as_str().try_into().unwrap() };
    let t0 = Instant::now();
    let (sub, publ, notifier) = loop {
        if stop.load(Ordering::Relaxed) || t0.elapsed() > Duration::from_secs(20) {
            return;
        }
        let st = node.service_builder(&name("state")).publish_subscribe::<StateFrame>().user_header::<H>().open();
        let cm = node.service_builder(&name("command")).publish_subscribe::<CommandFrame>().user_header::<H>().open();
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
                if s.seq % 10 == 5 {
                    c.version = FRAME_VERSION + 1;
                }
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
    let k = odin_ftc::key_file(d.path(), "k.key");
    // The first run: a plant waiting for its controller (`serve`).
    let first = Command::new(plant_sim_bin())
        .args(["serve", "--scenario", sc.to_str().unwrap(), "--run-id", &run, "--json", "--connect-timeout-s", "60", "--key-file", k.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let t = Instant::now();
    let second = odin_ftc::wait_with_timeout(
        hil(&["--scenario", sc.to_str().unwrap(), "--run-id", &run, "--json"]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap(),
        Duration::from_secs(30),
    )
    .0;
    let took = t.elapsed();
    let ctrl = Command::new(controller_bin())
        .args(["run", "--run-id", &run, "--key-file", k.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let first = odin_ftc::wait_with_timeout(first, Duration::from_secs(60)).0;
    let _ = odin_ftc::wait_with_timeout(ctrl, Duration::from_secs(10)).0;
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
        let out = Command::new(controller_bin()).args(["run", &arg, "--config-timeout-ms", "2000"]).output().unwrap();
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

/// A forged configuration (thrust limit 1e6 N, spiral radius 300 m): a
/// second process creates the run's services first and publishes it. The
/// controller (started by hand with the run's key) must never acknowledge it.
#[test]
fn a_forged_configuration_is_never_acknowledged() {
    use iceoryx2::prelude::*;
    let sealed = sealed_build();
    let d = TempDir::new("atk-config");
    let run = run_id("cfg");
    let key_file = d.join("run.key");
    std::fs::write(&key_file, "00112233445566778899aabbccddeeff\n").unwrap();
    std::fs::set_permissions(&key_file, std::fs::Permissions::from_mode(0o600)).unwrap();
    let sc = sim::scenario::Scenario::load("case1").unwrap();
    let mut cc = sc.controller_config();
    cc.model.thrust_limit = 1e6;
    let mut frame = cc.to_frame(4242);
    frame.reference[0] = 300.0;
    let frame = frame.seal();
    let cfg = iox_config();
    let node = NodeBuilder::new().config(&cfg).signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let name = |leaf: &str| -> ServiceName { format!("odin-ftc/{run}/{leaf}").as_str().try_into().unwrap() };
    // The slots the run's services have in the build under attack (2 before issue 13).
    let slots = if sealed { 1 } else { 2 };
    macro_rules! forge {
        ($h:ty, $seal:expr) => {{
            let svc = |leaf: &str| {
                node.service_builder(&name(leaf))
                    .publish_subscribe::<shared::frame::ConfigFrame>()
                    .user_header::<$h>()
                    .max_publishers(slots)
                    .max_subscribers(slots)
                    .max_nodes(4)
                    .enable_safe_overflow(true)
                    .history_size(1)
                    .subscriber_max_buffer_size(1)
                    .open_or_create()
                    .unwrap()
            };
            let acks = node
                .service_builder(&name("ack"))
                .publish_subscribe::<shared::frame::ConfigAck>()
                .user_header::<$h>()
                .max_publishers(slots)
                .max_subscribers(slots)
                .max_nodes(4)
                .enable_safe_overflow(true)
                .history_size(1)
                .subscriber_max_buffer_size(1)
                .open_or_create()
                .unwrap();
            let sub = acks.subscriber_builder().history_request(1).create().unwrap();
            let publ = svc("config").publisher_builder().create().unwrap();
            let mut s = publ.loan_uninit().unwrap();
            *s.user_header_mut() = $seal;
            s.write_payload(frame).send().unwrap();
            let mut args = vec!["run".to_string(), "--run-id".into(), run.clone(), "--config-timeout-ms".into(), "3000".into()];
            if sealed {
                args.extend(["--key-file".into(), key_file.to_string_lossy().into_owned()]);
            }
            let ctrl = Command::new(controller_bin()).args(&args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
            let t = Instant::now();
            let mut acked = None;
            while t.elapsed() < Duration::from_secs(4) && acked.is_none() {
                use iceoryx2::port::update_connections::UpdateConnections;
                let _ = publ.update_connections();
                if let Ok(Some(a)) = sub.receive() {
                    acked = Some(*a);
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            let out = odin_ftc::wait_with_timeout(ctrl, Duration::from_secs(40)).0;
            (acked, out)
        }};
    }
    let (acked, out) = if sealed {
        // No key: the forger's seal is a guess under its own key.
        let wrong = shared::auth::Key([0x5a; 16]);
        forge!(shared::auth::Seal, wrong.seal_frame(frame.nonce, &frame))
    } else {
        forge!((), ())
    };
    let err = String::from_utf8_lossy(&out.stderr);
    eprintln!(
        "controller exit {:?}; acknowledged: {}; stderr: {err}",
        out.status.code(),
        acked.map_or("no".to_string(), |a| format!("accepted={}", a.accepted))
    );
    assert!(acked.is_none_or(|a| a.accepted == 0), "the controller accepted a forged configuration (u_max 1e6 N, radius 300 m)");
    assert_ne!(out.status.code(), Some(0), "{err}");
    // Issue 20: a controller opens only services its plant created; with the
    // forger's two and no plant it never reads the forgery and says so.
    assert!(err.contains("mac ") || err.contains("no plant created this run"), "the dropped configuration is reported by kind: {err}");
}

/// Another process says hello to a `uds` plant first and plays controller
/// (acknowledgement, forged commands). Only the holder of the run key can
/// become the run's controller: the run is the real controller's, bit-identical to `sim`.
#[test]
fn a_forged_controller_on_a_datagram_socket_is_ignored() {
    use link::sock::{Dgram, Kind};
    use shared::frame::{ConfigAck, ConfigFrame};
    let d = TempDir::new("atk-uds");
    let sc = d.write("short.toml", SHORT);
    let reference = sim_json(&sc);
    let run = run_id("uds");
    let addr = format!("@odin-ftc/{run}/plant");
    let stop = Arc::new(AtomicBool::new(false));
    let sent = Arc::new(AtomicU64::new(0));
    let attacker = {
        let (addr, stop, sent) = (addr.clone(), stop.clone(), sent.clone());
        std::thread::spawn(move || {
            let t0 = Instant::now();
            let sock = loop {
                if stop.load(Ordering::Relaxed) || t0.elapsed() > Duration::from_secs(20) {
                    return;
                }
                if let Ok(s) = Dgram::connect_to(Kind::Uds, &addr) {
                    break s;
                }
                std::thread::sleep(Duration::from_micros(200));
            };
            let mut buf = [0u8; 4096];
            let mut fake_hello = [0u8; 16];
            fake_hello[..8].copy_from_slice(b"ODINHELO");
            while !stop.load(Ordering::Relaxed) {
                // Both the documented 8-byte hello (before issue 13) and a 16-byte one with a guessed tag.
                let _ = sock.send(&link::sock::HELLO);
                let _ = sock.send(&fake_hello);
                let Ok(Some(n)) = sock.recv_until(&mut buf, link::rt::now_ns() + 2_000_000, link::Wait::Event) else { continue };
                let body = |len: usize| n == len || n == len + shared::auth::SEAL_BYTES;
                if body(shared::frame::CONFIG_BYTES) {
                    let cfg = ConfigFrame::from_bytes(buf[..shared::frame::CONFIG_BYTES].try_into().unwrap());
                    let ack = ConfigAck::answer(&cfg, true, std::process::id() as u64, cfg.precision, cfg.wait, "forger", "");
                    let _ = sock.send(&ack.to_bytes());
                } else if body(shared::frame::STATE_BYTES) {
                    let st = StateFrame::from_bytes(buf[..shared::frame::STATE_BYTES].try_into().unwrap());
                    let mut c = CommandFrame { version: FRAME_VERSION, seq: st.seq, state_sent_ns: st.sent_ns, ..Default::default() };
                    c.u = [200.0; 8];
                    if sock.send(&c.to_bytes()).is_ok() {
                        sent.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
        })
    };
    std::thread::sleep(Duration::from_millis(50));
    let out = odin_ftc::wait_with_timeout(
        hil(&["--scenario", sc.to_str().unwrap(), "--transport", "uds", "--run-id", &run, "--json", "--connect-timeout-s", "10"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
        Duration::from_secs(60),
    )
    .0;
    stop.store(true, Ordering::Relaxed);
    attacker.join().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    eprintln!("forged commands sent {}; hil exit {:?}", sent.load(Ordering::Relaxed), out.status.code());
    assert_eq!(out.status.code(), Some(0), "{err}");
    let h = json_of(&out);
    let differing: Vec<&str> = METRICS.iter().copied().filter(|k| h[k] != reference[k]).collect();
    eprintln!("metrics differing from sim: {differing:?}; foreign_frames {} {}", h["foreign_frames"], h["foreign_by_kind"]);
    assert!(differing.is_empty(), "the forger steered the run: {differing:?}\nhil: {h}\nsim: {reference}");
    assert!(h["foreign_frames"].as_u64().unwrap_or(0) > 0, "the forger's hellos are not reported: {h}");
}

/// A root directory another user made (world-writable, not ours) is refused,
/// naming it, before anything is created in it.
#[test]
fn a_root_owned_by_another_user_is_refused() {
    if link::root::uid() != 0 {
        eprintln!("skipped: making a directory of another user needs root");
        return;
    }
    let d = TempDir::new("atk-foreign");
    let sc = d.write("short.toml", SHORT);
    let theirs = d.join("odin-ftc");
    std::fs::create_dir(&theirs).unwrap();
    std::fs::set_permissions(&theirs, std::fs::Permissions::from_mode(0o777)).unwrap();
    std::os::unix::fs::chown(&theirs, Some(65534), Some(65534)).unwrap();
    let out =
        hil(&["--scenario", sc.to_str().unwrap(), "--json"]).env("ODIN_FTC_ROOT", &theirs).env("ODIN_FTC_IOX_ROOT", theirs.join("iceoryx2")).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let created: Vec<_> = std::fs::read_dir(&theirs).unwrap().map(|e| e.unwrap().file_name()).collect();
    eprintln!("hil exit {:?}; created in the other user's tree: {created:?}", out.status.code());
    assert!(created.is_empty(), "the run used another user's tree: {created:?}");
    assert_ne!(out.status.code(), Some(0));
    assert!(err.contains("owned by"), "{err}");
}

/// iceoryx2's segments of this project in /dev/shm (incl. the global
/// management segment, 0666 before issue 13): after a run none is writable
/// by others, another user cannot write 16 bytes into it, and the next run works.
#[test]
fn iceoryx2_segments_are_not_writable_by_others() {
    let d = TempDir::new("atk-shm");
    let sc = d.write("short.toml", SHORT);
    let out = hil(&["--scenario", sc.to_str().unwrap(), "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let prefix = if sealed_build() { link::root::iox_prefix() } else { "odinftc_".to_string() };
    let ours: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            // Before issue 13 every user shared the prefix `odinftc_`; leave out today's `odinftc_<uid>_`.
            let rest = n.strip_prefix(prefix.as_str()).unwrap_or("");
            let digits = rest.chars().take_while(|c| c.is_ascii_digit()).count();
            n.starts_with(&prefix) && (prefix != "odinftc_" || digits == 0 || !rest[digits..].starts_with('_'))
        })
        .map(|e| e.path())
        .collect();
    assert!(ours.iter().any(|p| p.to_string_lossy().ends_with("global_mgmt")), "no global management segment under {prefix}: {ours:?}");
    for p in &ours {
        let m = std::fs::symlink_metadata(p).unwrap();
        eprintln!("{:o} {}", m.permissions().mode() & 0o777, p.display());
        assert_eq!(m.permissions().mode() & 0o022, 0, "{} is writable by group/others ({:o})", p.display(), m.permissions().mode() & 0o777);
    }
    if link::root::uid() == 0 {
        // Another user tries what the issue measured: 16 bytes into the segment.
        for p in ours.iter().filter(|p| p.to_string_lossy().ends_with("global_mgmt")) {
            let w = Command::new("dd")
                .args(["if=/dev/urandom", &format!("of={}", p.display()), "bs=16", "count=1", "conv=notrunc"])
                .uid(65534)
                .gid(65534)
                .output()
                .unwrap();
            assert!(!w.status.success(), "another user wrote into {}", p.display());
        }
        let again = hil(&["--scenario", sc.to_str().unwrap(), "--json"]).output().unwrap();
        assert_eq!(again.status.code(), Some(0), "{}", String::from_utf8_lossy(&again.stderr));
    }
}

/// `--key-file`: a key file open to others, of the wrong form, or a symlink is refused
/// by `controller run` and `plant-sim serve` (naming the file), never used.
#[test]
fn key_files_must_be_private() {
    if !sealed_build() {
        panic!("the binaries under attack take no --key-file: a key cannot be handed over out of band");
    }
    let d = TempDir::new("atk-key");
    let sc = d.write("short.toml", SHORT);
    let open = d.write("open.key", "00112233445566778899aabbccddeeff\n");
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o644)).unwrap();
    let short = d.write("short.key", "0011\n");
    std::fs::set_permissions(&short, std::fs::Permissions::from_mode(0o600)).unwrap();
    let link = d.join("link.key");
    std::os::unix::fs::symlink(&short, &link).unwrap();
    for (f, why) in [(&open, "group/others"), (&short, "32 hex digits"), (&link, "symbolic link")] {
        let out = Command::new(controller_bin()).args(["run", "--run-id", "k1", "--key-file"]).arg(f).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{}: {err}", f.display());
        assert!(err.contains(why) && err.contains(&*f.to_string_lossy()), "{}: {err}", f.display());
        let out = Command::new(plant_sim_bin()).args(["serve", "--scenario", sc.to_str().unwrap(), "--key-file"]).arg(f).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "serve {}: {err}", f.display());
        assert!(err.contains(why), "serve {}: {err}", f.display());
    }
}
