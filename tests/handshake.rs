//! Issue 20, items 1, 3, 5, 6 and 7, with real processes: the run key is
//! never at rest where another process could read it, a hello or an
//! acknowledgement recorded in another run gets nothing, back-pressure on a
//! Unix socket is waiting, a controller cannot claim the plant's status bits,
//! and odd key files are refused at once.
//!
//! `ODIN_FTC_ATTACK_BIN_DIR=DIR` runs the process tests against the binaries
//! in `DIR` (a build of the code before issue 20, to see them fail).

use odin_ftc::{json_of, wait_with_timeout, TempDir};
use shared::auth::Key;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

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

fn run_id(tag: &str) -> String {
    format!("hs-{tag}-{}-{}", std::process::id(), link::rt::now_ns() % 1_000_000_007)
}

fn keys_dir() -> PathBuf {
    link::root::Root::open_default().unwrap().subdir("keys").unwrap()
}

/// A 0600 key file of this user with a fresh key.
fn key_file(d: &TempDir, name: &str) -> (PathBuf, Key) {
    let k = link::root::key::generate().unwrap();
    let p = d.path().join(name);
    link::root::key::write(&p, &k).unwrap();
    (p, k)
}

fn stderr_lines(child: &mut Child) -> Receiver<String> {
    let (tx, rx) = channel();
    let err = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    rx
}

fn find_line(rx: &Receiver<String>, f: impl Fn(&str) -> bool) -> String {
    let end = Instant::now() + Duration::from_secs(60);
    while Instant::now() < end {
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(100)) {
            if f(&l) {
                return l;
            }
        }
    }
    panic!("line not seen within 60 s");
}

fn serve(transport: &str, run: &str, secs: &str, extra: &[&str]) -> (Child, Receiver<String>, TempDir) {
    let d = TempDir::new(&format!("hs-serve-{transport}"));
    let sc = d.write("short.toml", &format!("name = \"short\"\nduration_s = {secs}\n"));
    let mut c = Command::new(plant_sim_bin())
        .args(["serve", "--transport", transport, "--run-id", run, "--scenario", sc.to_str().unwrap(), "--json", "--connect-timeout-s", "20"])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = stderr_lines(&mut c);
    (c, rx, d)
}

/// The controller command `serve` printed, as words.
fn hint_words(rx: &Receiver<String>) -> Vec<String> {
    let hint = find_line(rx, |l| l.contains(" run --transport "));
    hint.split_whitespace().map(|w| w.trim_matches('\'').to_string()).collect()
}

fn value_of<'a>(words: &'a [String], flag: &str) -> Option<&'a str> {
    words.iter().position(|w| w == flag).map(|i| words[i + 1].as_str())
}

#[test]
fn a_spawned_controller_gets_the_key_through_a_pipe_never_a_file() {
    for t in ["udp", "iceoryx2"] {
        let run = run_id(&format!("pipe-{t}"));
        let file = keys_dir().join(format!("{run}.key"));
        let d = TempDir::new("hs-pipe");
        let sc = d.write("short.toml", "name = \"short\"\nduration_s = 1.5\n");
        let mut plant = odin_ftc::hil_with(&plant_sim_bin(), &controller_bin(), &["--transport", t, "--run-id", &run, "--mode", "realtime", "--json"])
            .arg("--scenario")
            .arg(&sc)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let rx = stderr_lines(&mut plant);
        let line = find_line(&rx, |l| l.starts_with("hil: run "));
        let pid: u32 = line.split("controller pid ").nth(1).and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next()).and_then(|s| s.parse().ok()).unwrap();
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).map(|b| String::from_utf8_lossy(&b).replace('\0', " ")).unwrap_or_default();
        // While the run goes: no key file anywhere in the root for this run.
        let mut seen_file = file.exists();
        let end = Instant::now() + Duration::from_millis(800);
        while Instant::now() < end {
            seen_file |= file.exists();
            std::thread::sleep(Duration::from_millis(20));
        }
        let (out, _) = wait_with_timeout(plant, Duration::from_secs(30));
        assert!(out.status.success(), "{t}: {:?}", out.status);
        assert!(!seen_file, "{t}: the run key was at rest in {} during the run", file.display());
        assert!(!cmdline.contains("--key-file"), "{t}: the spawned controller was pointed at a key file: {cmdline}");
        assert!(cmdline.contains("--key-fd"), "{t}: {cmdline}");
        assert_eq!(json_of(&out)["completed"], true);
    }
}

#[test]
fn a_controller_never_looks_for_the_key_in_the_root() {
    // Measured: `controller run --run-id ID` without --key-file waited for
    // and read `<root>/keys/ID.key`, so any process of the user could.
    let run = run_id("nolook");
    let bin = controller_bin();
    let t = Instant::now();
    let out =
        Command::new(bin).args(["run", "--transport", "iceoryx2", "--run-id", &run, "--config-timeout-ms", "8000"]).stdin(Stdio::null()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(t.elapsed() < Duration::from_secs(4), "it waited ({:?}) instead of refusing", t.elapsed());
    assert!(err.contains("--key-file"), "{err}");
}

/// Issue 20: a controller started with no plant waited a fixed 10 s for the
/// run's iceoryx2 services, whatever `--config-timeout-ms` said ("… within
/// 10 s" on 774d801). It now waits `--config-timeout-ms` and says so.
#[test]
fn a_controller_waits_for_the_services_as_long_as_config_timeout_ms_says() {
    let d = TempDir::new("svc-wait");
    let (key, _) = key_file(&d, "k.key");
    let run = run_id("svcwait");
    let out = Command::new(controller_bin())
        .args(["run", "--transport", "iceoryx2", "--run-id", &run, "--config-timeout-ms", "700", "--key-file"])
        .arg(&key)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("no plant created this run within 0.7 s"), "{err}");
}

#[test]
fn serve_removes_its_handover_file_once_the_handshake_is_done() {
    for t in ["uds", "iceoryx2"] {
        let run = run_id(&format!("handover-{t}"));
        let (plant, rx, _d) = serve(t, &run, "2.0", &["--mode", "realtime"]);
        let words = hint_words(&rx);
        let file = PathBuf::from(value_of(&words, "--key-file").unwrap_or_else(|| panic!("{t}: no --key-file in the hint {words:?}")));
        assert!(file.is_file(), "{t}: the handover file {} exists until the controller has read it", file.display());
        let ctrl = Command::new(&words[0]).args(&words[1..]).stdin(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        find_line(&rx, |l| l.starts_with("hil: run "));
        // The handshake is done and the run goes on: the file is gone already.
        std::thread::sleep(Duration::from_millis(100));
        assert!(!file.exists(), "{t}: {} still there during the run", file.display());
        let (out, _) = wait_with_timeout(plant, Duration::from_secs(30));
        let _ = wait_with_timeout(ctrl, Duration::from_secs(10));
        assert!(out.status.success(), "{t}: {:?}", out.status);
        assert!(!file.exists());
    }
}

#[test]
fn a_users_own_key_file_is_left_alone_and_named_in_the_hint() {
    let d = TempDir::new("hs-own");
    let (k, _) = key_file(&d, "mine.key");
    let run = run_id("own");
    let (plant, rx, _d) = serve("udp", &run, "0.5", &["--key-file", k.to_str().unwrap()]);
    let words = hint_words(&rx);
    assert_eq!(value_of(&words, "--key-file"), Some(k.to_str().unwrap()));
    let ctrl = Command::new(&words[0]).args(&words[1..]).stdin(Stdio::null()).stderr(Stdio::null()).output().unwrap();
    let (out, _) = wait_with_timeout(plant, Duration::from_secs(30));
    assert!(out.status.success() && ctrl.status.success());
    assert!(k.is_file(), "the user's key file was removed");
    assert!(!keys_dir().join(format!("{run}.key")).exists());
}

#[test]
fn a_killed_serves_key_file_is_removed_by_the_next_run() {
    let run = run_id("killed");
    let (mut plant, rx, _d) = serve("uds", &run, "2.0", &[]);
    let words = hint_words(&rx);
    let file = PathBuf::from(value_of(&words, "--key-file").unwrap());
    assert!(file.is_file());
    plant.kill().unwrap();
    plant.wait().unwrap();
    assert!(file.exists(), "kill -9 cannot clean up");
    // Any next run of this user sweeps it (its run id is no longer claimed).
    let d = TempDir::new("hs-next");
    let sc = d.write("short.toml", "name = \"short\"\nduration_s = 0.2\n");
    let out = odin_ftc::hil_with(&plant_sim_bin(), &controller_bin(), &["--transport", "uds"]).arg("--scenario").arg(&sc).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!file.exists(), "the stale key file {} survived the next run", file.display());
}

/// Sends `msg` to `addr` every 5 ms from its own socket until `stop`.
fn spray(addr: String, msg: Vec<u8>, stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        s.set_nonblocking(true).unwrap();
        let mut n = 0;
        let mut buf = [0u8; 2048];
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            if s.send_to(&msg, &addr).is_ok() {
                n += 1;
            }
            while s.recv(&mut buf).is_ok() {}
            std::thread::sleep(Duration::from_millis(5));
        }
        n
    })
}

#[test]
fn a_replayed_hello_gets_the_configuration_but_never_the_run() {
    // Measured: a process that once saw a hello (the same 16 bytes for every
    // run under one key) replays it first: the plant took it as its peer, the
    // real controller was locked out, `serve` exited 1.
    let d = TempDir::new("hs-hello");
    let (k, key) = key_file(&d, "reused.key");
    let run = run_id("hello");
    let (plant, rx, _d) = serve("udp", &run, "1.0", &["--key-file", k.to_str().unwrap(), "--bind", "127.0.0.1:0"]);
    let words = hint_words(&rx);
    let addr = value_of(&words, "--connect").unwrap().to_string();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let rogue = spray(addr, key.hello().to_vec(), stop.clone());
    std::thread::sleep(Duration::from_millis(300));
    let ctrl = Command::new(&words[0]).args(&words[1..]).stdin(Stdio::null()).output().unwrap();
    let (out, _) = wait_with_timeout(plant, Duration::from_secs(30));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let sent = rogue.join().unwrap();
    assert!(sent > 10, "the rogue said hello {sent} times");
    assert!(out.status.success(), "plant {:?}; controller: {}", out.status, String::from_utf8_lossy(&ctrl.stderr));
    assert!(ctrl.status.success(), "{}", String::from_utf8_lossy(&ctrl.stderr));
    let j = json_of(&out);
    assert_eq!(j["completed"], true);
    assert_eq!(j["samples"], 100);
}

#[test]
fn a_recorded_acknowledgement_of_another_run_is_refused() {
    // Run A's acknowledgement, recorded (rebuilt here from its nonce: the
    // same bytes), sent to run B under the same key from the right port:
    // tagged in A's session, it is refused and run B completes with its own
    // controller.
    use link::{ControllerPort, PlantPort};
    use shared::frame::{ConfigAck, ConfigFrame};
    let key = link::root::key::generate().unwrap();
    let rk = || link::root::key::RunKey::from_file(&write_key(&key)).unwrap();
    let cfg = |nonce| sim::testing::builtin("case1").controller_config().to_frame(nonce).seal();
    let (a, ack_a) = handshake(rk(), &key, &cfg(0x1111));
    drop(a);
    // Run B: a rogue first says a (valid) hello and answers with A's acknowledgement.
    let mut b = link::dgram::DgramPlant::bind_keyed(link::sock::Kind::Udp, "127.0.0.1:0", link::Wait::Event, rk()).unwrap();
    let rogue = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    rogue.send_to(&key.hello(), b.addr()).unwrap();
    let cfg_b: ConfigFrame = cfg(0x2222);
    let mut buf = [0u8; 2048];
    let recorded = {
        let n = key.seal_wire(0x1111, &ack_a, &mut buf);
        buf[..n].to_vec()
    };
    for _ in 0..20 {
        b.send_config(&cfg_b).unwrap();
        rogue.send_to(&recorded, b.addr()).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        assert_eq!(b.poll_ack().unwrap().map(|a: ConfigAck| a.nonce), None, "a recorded acknowledgement was taken");
    }
    assert!(!b.connected());
    assert!(b.stats().rejected.of(shared::guard::Reject::Session) >= 20, "{:?}", b.stats());
    // The real controller of run B still gets the run.
    let mut c = link::dgram::DgramController::connect(link::sock::Kind::Udp, b.addr(), link::Wait::Event, key.clone()).unwrap();
    let t = std::thread::spawn(move || {
        let f = c.recv_config_until(link::rt::now_ns() + 5_000_000_000).unwrap().expect("B's configuration");
        c.send_ack(&ConfigAck::answer(&f, true, 1, f.precision, f.wait, "", "")).unwrap();
        f.nonce
    });
    let end = Instant::now() + Duration::from_secs(5);
    let got = loop {
        b.send_config(&cfg_b).unwrap();
        if let Some(a) = b.poll_ack().unwrap() {
            break a;
        }
        assert!(Instant::now() < end, "run B's controller never got through");
        std::thread::sleep(Duration::from_millis(2));
    };
    assert_eq!(t.join().unwrap(), 0x2222);
    assert_eq!(got.nonce, 0x2222);
    assert_ne!(got.controller_nonce, ack_a.controller_nonce, "a fresh controller nonce per run");
    assert!(b.connected());
}

fn write_key(k: &Key) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hs-key-{}-{}", std::process::id(), link::rt::now_ns()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("k.key");
    link::root::key::write(&p, k).unwrap();
    p
}

/// One datagram handshake in process; the plant and the acknowledgement it took.
fn handshake(rk: link::root::key::RunKey, key: &Key, cfg: &shared::frame::ConfigFrame) -> (link::dgram::DgramPlant, shared::frame::ConfigAck) {
    use link::{ControllerPort, PlantPort};
    let mut p = link::dgram::DgramPlant::bind_keyed(link::sock::Kind::Udp, "127.0.0.1:0", link::Wait::Event, rk).unwrap();
    let mut c = link::dgram::DgramController::connect(link::sock::Kind::Udp, p.addr(), link::Wait::Event, key.clone()).unwrap();
    let t = std::thread::spawn(move || {
        let f = c.recv_config_until(link::rt::now_ns() + 5_000_000_000).unwrap().unwrap();
        c.send_ack(&shared::frame::ConfigAck::answer(&f, true, 1, f.precision, f.wait, "", "")).unwrap();
    });
    let end = Instant::now() + Duration::from_secs(5);
    let a = loop {
        p.send_config(cfg).unwrap();
        if let Some(a) = p.poll_ack().unwrap() {
            break a;
        }
        assert!(Instant::now() < end);
        std::thread::sleep(Duration::from_millis(2));
    };
    t.join().unwrap();
    assert_ne!(a.controller_nonce, 0);
    (p, a)
}

#[test]
fn a_slow_unix_socket_client_is_waited_for() {
    // Measured: the configuration was re-sent every 0.5 ms into a
    // 10-datagram queue; a client pausing ≈ 50 ms before reading ended
    // `serve` with EAGAIN (exit 1).
    let d = TempDir::new("hs-slow");
    let (k, key) = key_file(&d, "k.key");
    let run = run_id("slow");
    let (mut plant, rx, _d) = serve("uds", &run, "1.0", &["--key-file", k.to_str().unwrap()]);
    let words = hint_words(&rx);
    let addr = value_of(&words, "--connect").unwrap().to_string();
    let own = d.path().join("client.sock");
    let s = std::os::unix::net::UnixDatagram::bind(&own).unwrap();
    let target = match addr.strip_prefix('@') {
        Some(n) => {
            use std::os::linux::net::SocketAddrExt;
            std::os::unix::net::SocketAddr::from_abstract_name(n.as_bytes()).unwrap()
        }
        None => std::os::unix::net::SocketAddr::from_pathname(&addr).unwrap(),
    };
    s.connect_addr(&target).unwrap();
    s.send(&key.hello()).unwrap();
    // Say hello, then do not read for 1.5 s.
    std::thread::sleep(Duration::from_millis(1500));
    let alive = plant.try_wait().unwrap().is_none();
    let _ = plant.kill();
    let out = plant.wait_with_output().unwrap();
    assert!(alive, "serve ended while a client paused: {:?} {}", out.status, String::from_utf8_lossy(&out.stdout));
}

fn fifo(d: &TempDir, name: &str) -> PathBuf {
    let p = d.path().join(name);
    let st = Command::new("mkfifo").arg("-m").arg("600").arg(&p).status().unwrap();
    assert!(st.success());
    p
}

#[test]
fn a_fifo_key_file_is_refused_at_once() {
    // Measured: `serve` and `controller run` hung in open() forever, ignoring signals.
    let d = TempDir::new("hs-fifo");
    let f = fifo(&d, "k.key");
    let sc = d.write("short.toml", "name = \"short\"\nduration_s = 0.2\n");
    for (what, mut cmd) in [
        ("serve", {
            let mut c = Command::new(plant_sim_bin());
            c.args(["serve", "--transport", "udp", "--scenario", sc.to_str().unwrap(), "--key-file", f.to_str().unwrap()]);
            c
        }),
        ("controller", {
            let mut c = Command::new(controller_bin());
            c.args(["run", "--transport", "udp", "--connect", "127.0.0.1:9", "--key-file", f.to_str().unwrap()]);
            c
        }),
    ] {
        let child = cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let (out, took) = wait_with_timeout(child, Duration::from_secs(10));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{what}: {:?} after {took:?}: {err}", out.status);
        assert!(err.contains("FIFO") && err.contains(f.to_str().unwrap()), "{what}: {err}");
    }
}

#[test]
fn degenerate_keys_are_refused_naming_the_file() {
    let d = TempDir::new("hs-weak");
    let sc = d.write("short.toml", "name = \"short\"\nduration_s = 0.2\n");
    for (name, hex) in [("zero.key", "0".repeat(32)), ("ff.key", "f".repeat(32)), ("ab.key", "ab".repeat(16))] {
        let p = d.path().join(name);
        link::root::write_private_file(&p, format!("{hex}\n").as_bytes()).unwrap();
        let out = Command::new(plant_sim_bin())
            .args(["serve", "--transport", "udp", "--scenario", sc.to_str().unwrap(), "--key-file", p.to_str().unwrap()])
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{name}: {err}");
        assert!(err.contains("degenerate") && err.contains(name), "{name}: {err}");
        let out =
            Command::new(controller_bin()).args(["run", "--transport", "udp", "--connect", "127.0.0.1:9", "--key-file", p.to_str().unwrap()]).output().unwrap();
        assert_eq!(out.status.code(), Some(3), "{name}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

/// Issue 21: a controller holding another key than the run's. Measured on
/// 774d801: every transport ended "no controller acknowledged the
/// configuration over … within 5.0 s", exit 1, no `metrics.json`. Now:
/// exit 12 (NO_ACKNOWLEDGEMENT), the message says the acknowledgements
/// failed the MAC and names the run key's id, and `metrics.json` carries
/// the counts (`handshake`, `foreign_by_kind`).
#[test]
fn a_controller_with_another_key_is_diagnosed_exit_12_with_the_counts() {
    // Over iceoryx2 and Zenoh a controller with another key cannot verify
    // the configuration and sends nothing: "nothing arrived" (the next test).
    for t in ["udp", "uds"] {
        let run = run_id(&format!("wrongkey-{t}"));
        let d = TempDir::new(&format!("hs-wrong-{t}"));
        let sc = d.write("short.toml", "name = \"short\"\nduration_s = 0.5\n");
        let out_dir = d.path().join("out");
        let mut plant = Command::new(plant_sim_bin())
            .args(["serve", "--transport", t, "--run-id", &run, "--scenario", sc.to_str().unwrap(), "--json", "--connect-timeout-s", "3", "--out"])
            .arg(&out_dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let rx = stderr_lines(&mut plant);
        let mut words = hint_words(&rx);
        let (other, k) = key_file(&d, "other.key");
        let at = words.iter().position(|w| w == "--key-file").unwrap_or_else(|| panic!("{t}: no --key-file in {words:?}"));
        words[at + 1] = other.to_str().unwrap().to_string();
        let ctrl = Command::new(&words[0]).args(&words[1..]).args(["--config-timeout-ms", "6000"]).stdin(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        let (out, _) = wait_with_timeout(plant, Duration::from_secs(30));
        let _ = wait_with_timeout(ctrl, Duration::from_secs(15));
        let mut err = String::new();
        while let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
            err += &l;
            err.push('\n');
        }
        assert_eq!(out.status.code(), Some(12), "{t}: {err}");
        assert!(err.contains("failed the MAC under this run's key (key id ") && err.contains("wrong or stale key?"), "{t}: {err}");
        assert!(!err.contains(&format!("{:016x}", k.id())), "{t}: the message names the run's key, not the controller's: {err}");
        let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("metrics.json")).unwrap()).unwrap();
        let h = &m["handshake"];
        assert_eq!(h["done"], false, "{t}: {m}");
        // A datagram controller's hello already fails the MAC (the plant never
        // answers it); over iceoryx2 the controller's acknowledgement does.
        let n = |k: &str| h[k].as_u64().unwrap_or_else(|| panic!("{t}: no handshake.{k}: {m}"));
        let bad = n("hellos_bad_mac") + n("acks_bad_mac");
        assert!(bad >= 1 && n("hellos") + n("acks") == bad, "{t}: every hello and acknowledgement failed the MAC: {h}");
        assert_eq!(m["foreign_by_kind"]["mac"].as_u64(), Some(bad), "{t}: {m}");
        assert_eq!(m["failure"]["kind"], "no_acknowledgement", "{t}: {m}");
    }
}

/// Issue 21: nobody came at all — exit 12, and the message says nothing arrived.
#[test]
fn a_handshake_nobody_answers_says_nothing_arrived() {
    let d = TempDir::new("hs-nobody");
    let sc = d.write("short.toml", "name = \"short\"\nduration_s = 0.5\n");
    let out = Command::new(plant_sim_bin())
        .args(["serve", "--transport", "udp", "--run-id", &run_id("nobody"), "--scenario", sc.to_str().unwrap(), "--connect-timeout-s", "1", "--out"])
        .arg(d.path().join("out"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(12), "{err}");
    assert!(err.contains("nothing arrived"), "{err}");
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.path().join("out/metrics.json")).unwrap()).unwrap();
    assert_eq!((m["handshake"]["acks"].as_u64(), m["handshake"]["hellos"].as_u64()), (Some(0), Some(0)), "{m}");
}
