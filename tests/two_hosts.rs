//! Two hosts on one machine, through the real command line: two network
//! namespaces joined by a veth pair, `plant-sim hil --transport zenoh` in
//! one and the controller process in the other (the spawned
//! `--controller-bin` is a two-line wrapper, `exec ip netns exec B
//! controller "$@"`), over Zenoh's TCP across the veth. Lock-step Case 1
//! across them must be bit-identical to `plant-sim sim` (the CSVs compared
//! byte for byte). The README's two-machine commands (`serve` on one host,
//! `controller run` on the other) are run the same way.
//!
//! The namespaces (unique per test process) are removed afterwards, also
//! when the test fails (a guard's `Drop`). Where they cannot be created (not
//! root, no `ip`, no netns support) a test prints `SKIPPED: …` with the
//! reason and returns: it never claims a pass it did not have. Only the two
//! veth ends the test created are addressed; Zenoh's multicast scouting is
//! off.

use odin_ftc::{controller_bin, plant_sim_bin, TempDir};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Two namespaces `a` (the plant, `.1`) and `b` (the controller, `.2`)
/// joined by a veth pair on a /30; removed on drop.
struct Netns {
    a: String,
    b: String,
    ip_a: String,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip").args(args).output().map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()))
    }
}

impl Netns {
    fn create(tag: &str) -> Result<Self, String> {
        let id = std::process::id();
        let n = (id % 60_000) as u16;
        let third = (id % 250) as u8;
        let fourth = if tag == "h" { 1 } else { 5 };
        let s = Self { a: format!("odin-{tag}-{id}-a"), b: format!("odin-{tag}-{id}-b"), ip_a: format!("10.213.{third}.{fourth}") };
        let ip_b = format!("10.213.{third}.{}", fourth + 1);
        ip(&["netns", "add", &s.a])?;
        // From here on, Drop removes whatever was made.
        let guard = s;
        ip(&["netns", "add", &guard.b])?;
        let (va, vb) = (format!("o{n}{tag}a"), format!("o{n}{tag}b"));
        ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        ip(&["link", "set", &va, "netns", &guard.a])?;
        ip(&["link", "set", &vb, "netns", &guard.b])?;
        ip(&["-n", &guard.a, "addr", "add", &format!("{}/30", guard.ip_a), "dev", &va])?;
        ip(&["-n", &guard.b, "addr", "add", &format!("{ip_b}/30"), "dev", &vb])?;
        for (ns, dev) in [(&guard.a, &va), (&guard.b, &vb)] {
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(guard)
    }

    /// A `--controller-bin` that runs the controller in namespace `b`.
    fn controller_wrapper(&self, dir: &Path) -> PathBuf {
        use std::os::unix::fs::PermissionsExt;
        let p = dir.join("controller-in-b");
        std::fs::write(&p, format!("#!/bin/sh\nexec ip netns exec {} {} \"$@\"\n", self.b, controller_bin().display())).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        p
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        // The veth pair goes with its namespaces.
        for n in [&self.a, &self.b] {
            let _ = ip(&["netns", "del", n]);
        }
    }
}

fn namespaces(tag: &str) -> Option<Netns> {
    match Netns::create(tag) {
        Ok(n) => Some(n),
        Err(e) => {
            println!("SKIPPED: cannot create two network namespaces joined by a veth pair ({e}); this test needs root and `ip`");
            None
        }
    }
}

/// Runs a command to its end (at most `limit`), killing it if it overruns.
fn run(mut c: Command, limit: Duration, what: &str) -> Output {
    let child = c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap_or_else(|e| panic!("{what}: {e}"));
    odin_ftc::wait_with_timeout(child, limit).0
}

fn in_ns(ns: &str, bin: &Path) -> Command {
    let mut c = Command::new("ip");
    c.args(["netns", "exec", ns]).arg(bin);
    c
}

fn sim_csv(dir: &Path, extra: &[&str]) -> Vec<u8> {
    let out = dir.join("sim");
    let o = Command::new(plant_sim_bin()).args(["sim", "--scenario", "case1", "--out"]).arg(&out).args(extra).output().unwrap();
    assert!(o.status.success(), "sim: {}", String::from_utf8_lossy(&o.stderr));
    std::fs::read(out.join("trajectory.csv")).unwrap()
}

/// A key file as the README makes one (`head -c16 /dev/urandom | xxd -p`, mode 0600).
fn key_file(dir: &Path, name: &str, byte: u8) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    let hex: String = (0..16u8).map(|i| format!("{:02x}", byte.wrapping_mul(31).wrapping_add(i.wrapping_mul(7)))).collect();
    std::fs::write(&p, format!("{hex}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    p
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)))
}

#[test]
fn hil_over_zenoh_on_one_host_is_bit_identical_to_sim() {
    let tmp = TempDir::new("zenoh-local");
    let out = tmp.path().join("hil");
    let mut c = Command::new(plant_sim_bin());
    c.args(["hil", "--scenario", "case1", "--duration-s", "20", "--transport", "zenoh", "--json", "--out"]).arg(&out);
    let o = run(c, Duration::from_secs(60), "hil --transport zenoh");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&o);
    assert_eq!(j["transport"], "zenoh");
    assert_eq!(j["deadline_misses"], 0);
    assert_eq!(std::fs::read(out.join("trajectory.csv")).unwrap(), sim_csv(tmp.path(), &["--duration-s", "20"]));
}

#[test]
fn lockstep_case1_over_zenoh_between_two_namespaces_is_bit_identical_to_sim() {
    let Some(ns) = namespaces("h") else { return };
    let tmp = TempDir::new("two-hosts");
    let out = tmp.path().join("hil");
    let mut c = in_ns(&ns.a, &plant_sim_bin());
    c.args(["hil", "--scenario", "case1", "--transport", "zenoh", "--json"])
        .args(["--listen", &format!("tcp/{}:7447", ns.ip_a)])
        .arg("--controller-bin")
        .arg(ns.controller_wrapper(tmp.path()))
        .arg("--out")
        .arg(&out);
    let t = Instant::now();
    let o = run(c, Duration::from_secs(120), "hil in namespace a");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&o);
    println!(
        "two namespaces, Case 1 lock-step (12000 samples) over zenoh in {:.1} s: round trip p50 {} µs, p99.9 {} µs",
        t.elapsed().as_secs_f64(),
        j["round_trip_p50_us"],
        j["round_trip_p999_us"]
    );
    assert_eq!(j["completed"], true);
    assert_eq!(j["deadline_misses"], 0);
    // The controller ran in the other namespace: its only way to the plant was the veth.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("connect tcp/{}:7447", ns.ip_a)), "{err}");
    assert!(std::fs::read(out.join("trajectory.csv")).unwrap() == sim_csv(tmp.path(), &[]), "the two-namespace CSV differs from sim's");
}

#[test]
fn serve_on_one_host_and_controller_run_on_the_other_as_the_readme_says() {
    let Some(ns) = namespaces("s") else { return };
    let tmp = TempDir::new("two-hosts-serve");
    let out = tmp.path().join("serve");
    let ep = format!("tcp/{}:7447", ns.ip_a);
    // The README: one key file, copied to the other host (here: the same file system).
    let key = key_file(tmp.path(), "bench.key", 1);
    // Both binaries built before the clock of either process starts.
    let ctl_bin = controller_bin();
    let mut c = in_ns(&ns.a, &plant_sim_bin());
    c.args(["serve", "--scenario", "case1", "--duration-s", "10", "--transport", "zenoh", "--listen", "tcp/0.0.0.0:7447", "--run-id", "bench", "--json"])
        .arg("--key-file")
        .arg(&key)
        .arg("--out")
        .arg(&out);
    let plant = std::thread::spawn(move || run(c, Duration::from_secs(60), "serve in namespace a"));
    let mut c = in_ns(&ns.b, &ctl_bin);
    c.args(["run", "--transport", "zenoh", "--run-id", "bench", "--connect", &ep, "--key-file"]).arg(&key);
    let ctl = run(c, Duration::from_secs(60), "controller run in namespace b");
    let o = plant.join().unwrap();
    assert!(ctl.status.success(), "controller: {}", String::from_utf8_lossy(&ctl.stderr));
    assert!(o.status.success(), "serve: {}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(json(&o)["completed"], true);
    assert_eq!(std::fs::read(out.join("trajectory.csv")).unwrap(), sim_csv(tmp.path(), &["--duration-s", "10"]));
}

/// Issue 13 over Zenoh: a controller holding another key is never answered, and drops
/// the plant's frames as failing the MAC (before: Zenoh samples carried no seal at all).
#[test]
fn a_controller_with_another_key_is_not_answered_over_zenoh() {
    let tmp = TempDir::new("zenoh-wrong-key");
    let (ka, kb) = (key_file(tmp.path(), "a.key", 1), key_file(tmp.path(), "b.key", 2));
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let ctl_bin = controller_bin();
    let mut c = Command::new(plant_sim_bin());
    c.args(["serve", "--scenario", "case1", "--duration-s", "2", "--transport", "zenoh", "--listen", &ep, "--run-id", "wrongkey", "--json"])
        .args(["--connect-timeout-s", "3", "--key-file"])
        .arg(&ka)
        .arg("--out")
        .arg(tmp.path().join("serve"));
    let plant = std::thread::spawn(move || run(c, Duration::from_secs(30), "serve"));
    let mut c = Command::new(&ctl_bin);
    c.args(["run", "--transport", "zenoh", "--run-id", "wrongkey", "--connect", &ep, "--config-timeout-ms", "4000", "--key-file"]).arg(&kb);
    let ctl = run(c, Duration::from_secs(30), "controller run");
    let o = plant.join().unwrap();
    let (pe, ce) = (String::from_utf8_lossy(&o.stderr), String::from_utf8_lossy(&ctl.stderr));
    assert!(!o.status.success(), "serve succeeded with a controller of another key: {pe}");
    assert!(pe.contains("no controller acknowledged"), "{pe}");
    assert!(!ctl.status.success(), "{ce}");
    assert!(ce.contains("mac"), "the controller did not count the plant's frames as failing the MAC: {ce}");
}

fn percentiles(j: &serde_json::Value) -> String {
    format!("{} | {} | {}", j["round_trip_p50_us"], j["round_trip_p99_us"], j["round_trip_p999_us"])
}

/// Round trip over the veth pair, UDP and Zenoh in the same run (the
/// README's table): `cargo test --release --test two_hosts -- --ignored --nocapture measure_`.
#[test]
#[ignore = "measurement: prints the round-trip table over the veth pair (UDP vs Zenoh)"]
fn measure_round_trip_over_veth_udp_vs_zenoh() {
    let Some(ns) = namespaces("m") else { return };
    let tmp = TempDir::new("two-hosts-rtt");
    let wrapper = ns.controller_wrapper(tmp.path());
    println!("| transport (lock-step Case 1, 12000 samples, veth between two namespaces) | p50 (µs) | p99 (µs) | p99.9 (µs) |\n|---|---|---|---|");
    for (name, args) in [
        ("udp", vec!["--transport".to_string(), "udp".into(), "--bind".into(), format!("{}:0", ns.ip_a)]),
        ("zenoh", vec!["--transport".to_string(), "zenoh".into(), "--listen".into(), format!("tcp/{}:7448", ns.ip_a)]),
    ] {
        for wait in ["event", "busy"] {
            let mut c = in_ns(&ns.a, &plant_sim_bin());
            c.args(["hil", "--scenario", "case1", "--json", "--wait", wait]).args(&args).arg("--controller-bin").arg(&wrapper);
            let o = run(c, Duration::from_secs(300), name);
            assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
            println!("| {name}, {wait} wake-up | {} |", percentiles(&json(&o)));
        }
    }
}

/// Zenoh's endpoint options are usage errors elsewhere and when malformed (exit 2, not a rejected scenario's 6).
#[test]
fn zenoh_endpoint_options_are_checked_as_usage() {
    for args in [
        &["--transport", "udp", "--listen", "tcp/127.0.0.1:7447"][..],
        &["--transport", "iceoryx2", "--connect", "tcp/127.0.0.1:7447"][..],
        &["--transport", "zenoh", "--listen", "127.0.0.1:7447"][..],
        &["--transport", "zenoh", "--connect", "tcp/127.0.0.1:99999"][..],
    ] {
        let o = Command::new(plant_sim_bin()).args(["hil", "--scenario", "case1"]).args(args).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains("--listen / --connect"), "{args:?}: {e}");
    }
}
