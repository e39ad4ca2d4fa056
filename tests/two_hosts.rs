//! Two hosts on one machine: two network namespaces joined by a veth pair,
//! the plant in one and the controller in the other, over Zenoh (TCP over
//! the veth). Lock-step Case 1 across them must be bit-identical to the
//! in-process run (`plant-sim sim`).
//!
//! The namespaces (unique per test run) are removed afterwards, also when
//! the test fails. Where they cannot be created (not root, no `ip`, no
//! netns support) the test prints `SKIPPED: …` with the reason and returns;
//! it never claims a pass it did not have. Only the two veth ends the test
//! created are addressed; multicast scouting is off.
//!
//! The two sides are this test binary re-run inside each namespace
//! (`ip netns exec NS /proc/self/exe --exact CHILD --ignored`), with the
//! role and addresses in the environment.

use plant_sim::sim::{self, Collect, InProcess, MissPolicy};
use shared::frame::{ConfigAck, STATE_FLAG_LAST};
use shared::link::zenoh::{ZenohConfig, ZenohController, ZenohPlant};
use shared::link::{ControllerPort, Wait};
use shared::rt::now_ns;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[path = "support/port_link.rs"]
mod port_link;
use port_link::PortLink;

const MS: u64 = 1_000_000;
const PORT: u16 = 7447;

/// Two namespaces `A` (plant, `.1`) and `B` (controller, `.2`) joined by a
/// veth pair on a /30; removed on drop.
struct Netns {
    a: String,
    b: String,
    ip_a: String,
    ip_b: String,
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
        let s = Self { a: format!("odin-{tag}-{id}-a"), b: format!("odin-{tag}-{id}-b"), ip_a: format!("10.213.{third}.1"), ip_b: format!("10.213.{third}.2") };
        ip(&["netns", "add", &s.a])?;
        // From here on, Drop removes whatever was made.
        ip(&["netns", "add", &s.b])?;
        let (va, vb) = (format!("o{n}a"), format!("o{n}b"));
        ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        ip(&["link", "set", &va, "netns", &s.a])?;
        ip(&["link", "set", &vb, "netns", &s.b])?;
        ip(&["-n", &s.a, "addr", "add", &format!("{}/30", s.ip_a), "dev", &va])?;
        ip(&["-n", &s.b, "addr", "add", &format!("{}/30", s.ip_b), "dev", &vb])?;
        for (ns, dev) in [(&s.a, &va), (&s.b, &vb)] {
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(s)
    }

    fn spawn(&self, ns: &str, child: &str, env: &[(&str, String)]) -> Child {
        let exe = std::env::current_exe().unwrap();
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(exe).args(["--exact", child, "--ignored", "--nocapture", "--test-threads=1"]);
        for (k, v) in env {
            c.env(k, v);
        }
        c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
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

/// Kills (if still running) and reaps a child on drop.
struct Reap(Option<Child>);
impl Drop for Reap {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn finish(mut r: Reap, limit: Duration, what: &str) -> String {
    let start = Instant::now();
    let c = r.0.as_mut().unwrap();
    loop {
        if let Some(st) = c.try_wait().unwrap() {
            let c = r.0.take().unwrap();
            let out = c.wait_with_output().unwrap();
            let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
            assert!(st.success(), "{what} failed ({st}):\n{text}");
            return text;
        }
        assert!(start.elapsed() < limit, "{what} still running after {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn digest(samples: &[sim::Sample]) -> Vec<String> {
    samples
        .iter()
        .map(|s| {
            let mut line = format!("{}", s.k);
            for x in s.eta.iter().chain(s.nu.iter()).chain(s.u.iter()).chain(s.z2hat.iter()) {
                line.push_str(&format!(" {:016x}", x.to_bits()));
            }
            line.push_str(&format!(" {} {}", s.status, s.missed));
            line
        })
        .collect()
}

fn env(k: &str) -> Option<String> {
    std::env::var(k).ok()
}

#[test]
fn lockstep_case1_over_zenoh_between_two_namespaces_is_bit_identical_to_sim() {
    let ns = match Netns::create("z") {
        Ok(n) => n,
        Err(e) => {
            println!("SKIPPED: cannot create network namespaces here ({e}); the two-host test did not run");
            return;
        }
    };
    let dir = odin_ftc::TempDir::new("two-hosts");
    let out = dir.join("plant.txt");
    let run_id = format!("t{}", std::process::id());
    let listen = format!("tcp/{}:{PORT}", ns.ip_a);
    let plant = Reap(Some(ns.spawn(
        &ns.a,
        "zenoh_plant_child",
        &[("ODIN_CHILD_LISTEN", listen.clone()), ("ODIN_CHILD_RUN", run_id.clone()), ("ODIN_CHILD_OUT", out.display().to_string())],
    )));
    let ctl = Reap(Some(ns.spawn(&ns.b, "zenoh_controller_child", &[("ODIN_CHILD_CONNECT", listen), ("ODIN_CHILD_RUN", run_id)])));

    let sc = odin_ftc::builtin("case1");
    let mut ip = InProcess::<f64>::new(&sc).unwrap();
    let mut hooks = Collect::default();
    sim::run(&sc, &mut ip, &mut hooks, MissPolicy::default(), &sim::no_clock).unwrap();
    let want = digest(&hooks.0);

    let plant_log = finish(plant, Duration::from_secs(240), "plant (namespace A)");
    finish(ctl, Duration::from_secs(30), "controller (namespace B)");
    let got: Vec<String> = std::fs::read_to_string(&out).unwrap().lines().map(str::to_string).collect();
    assert_eq!(got.len(), want.len(), "{plant_log}");
    let first = got.iter().zip(want.iter()).position(|(a, b)| a != b);
    assert_eq!(first, None, "first differing sample");
    println!("{plant_log}");
}

/// The plant side, run by the test above inside namespace A.
#[test]
#[ignore = "child process of the two-host test (run inside a network namespace)"]
fn zenoh_plant_child() {
    let listen = env("ODIN_CHILD_LISTEN").expect("ODIN_CHILD_LISTEN");
    let cfg = ZenohConfig { run_id: env("ODIN_CHILD_RUN").unwrap(), listen: vec![listen], connect: vec![], wait: Wait::Event };
    let port = ZenohPlant::open(cfg).unwrap();
    let sc = odin_ftc::builtin("case1");
    let mut link = PortLink { port, timeout_ns: 10_000 * MS };
    link.handshake(&sc.controller_config().to_frame(now_ns()), 60_000 * MS).unwrap();
    let mut hooks = Collect::default();
    let t0 = Instant::now();
    let r = sim::run(&sc, &mut link, &mut hooks, MissPolicy::default(), &now_ns).unwrap();
    assert!(r.aborted.is_none(), "{:?}", r.aborted);
    assert_eq!(r.misses.deadline_misses, 0);
    let text = digest(&hooks.0).join("\n") + "\n";
    std::fs::write(env("ODIN_CHILD_OUT").unwrap(), text).unwrap();
    println!("plant: {} samples over zenoh in {:.2} s", hooks.0.len(), t0.elapsed().as_secs_f64());
}

/// The controller side, run by the test above inside namespace B.
#[test]
#[ignore = "child process of the two-host test (run inside a network namespace)"]
fn zenoh_controller_child() {
    let connect = env("ODIN_CHILD_CONNECT").expect("ODIN_CHILD_CONNECT");
    let cfg = ZenohConfig { run_id: env("ODIN_CHILD_RUN").unwrap(), listen: vec![], connect: vec![connect], wait: Wait::Event };
    let mut port = ZenohController::open(cfg).unwrap();
    let frame = port.recv_config_until(now_ns() + 60_000 * MS).unwrap().expect("a configuration within 60 s");
    let c = controller::Config::<f64>::from_frame(&frame).unwrap();
    let mut ctrl = controller::Controller::new(c).unwrap();
    port.send_ack(&ConfigAck::new(true, frame.nonce, std::process::id() as u64, "")).unwrap();
    loop {
        let Some(st) = port.recv_state_until(now_ns() + 30_000 * MS).unwrap() else { panic!("no state within 30 s") };
        port.send_command(&controller::respond(&mut ctrl, &st)).unwrap();
        if st.flags & STATE_FLAG_LAST != 0 {
            break;
        }
    }
    // Let the last command leave before the session closes.
    std::thread::sleep(Duration::from_millis(200));
}

/// Round trips measured by the plant child.
const RTT_SAMPLES: usize = 5000;

fn percentile(sorted: &[u64], p: f64) -> f64 {
    let i = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[i] as f64 / 1000.0
}

/// Measures the lock-step round trip (state out, real controller step,
/// command back) across the veth pair, UDP then Zenoh, in the same run.
/// Not a pass/fail test: run by hand with
/// `cargo test --release --test two_hosts -- --ignored --nocapture measure_`.
#[test]
#[ignore = "measurement: prints the round-trip table over the veth pair (UDP vs Zenoh)"]
fn measure_round_trip_over_veth_udp_vs_zenoh() {
    let ns = match Netns::create("m") {
        Ok(n) => n,
        Err(e) => {
            println!("SKIPPED: cannot create network namespaces here ({e})");
            return;
        }
    };
    let run_id = format!("m{}", std::process::id());
    let udp = format!("{}:{}", ns.ip_a, PORT + 1);
    let zen = format!("tcp/{}:{PORT}", ns.ip_a);
    let plant = Reap(Some(ns.spawn(
        &ns.a,
        "rtt_plant_child",
        &[("ODIN_CHILD_UDP", udp.clone()), ("ODIN_CHILD_LISTEN", zen.clone()), ("ODIN_CHILD_RUN", run_id.clone())],
    )));
    let ctl = Reap(Some(ns.spawn(&ns.b, "rtt_controller_child", &[("ODIN_CHILD_UDP", udp), ("ODIN_CHILD_CONNECT", zen), ("ODIN_CHILD_RUN", run_id)])));
    let out = finish(plant, Duration::from_secs(120), "plant (namespace A)");
    finish(ctl, Duration::from_secs(30), "controller (namespace B)");
    println!("{out}");
}

fn state_k(k: u64) -> shared::frame::StateFrame {
    let mut st = shared::frame::StateFrame::new(k, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]);
    st.eta[0] = 1e-3 * k as f64;
    st
}

#[test]
#[ignore = "child process of the round-trip measurement"]
fn rtt_plant_child() {
    use shared::frame::{CommandFrame, COMMAND_BYTES};
    use shared::link::PlantPort;
    use shared::sock::{Dgram, Kind};
    let mut rows = Vec::new();
    // UDP: learn the controller from its hello, then ping-pong.
    let (sock, _) = Dgram::bind(Kind::Udp, &env("ODIN_CHILD_UDP").unwrap()).unwrap();
    let mut buf = [0u8; 2048];
    let end = now_ns() + 30_000 * MS;
    let peer = loop {
        if let Some((_, p)) = sock.recv_from_peer(&mut buf).unwrap() {
            break p;
        }
        assert!(now_ns() < end, "no UDP hello");
        std::thread::sleep(Duration::from_millis(1));
    };
    sock.connect_peer(&peer).unwrap();
    let mut rtt = Vec::with_capacity(RTT_SAMPLES);
    for k in 0..RTT_SAMPLES as u64 + 200 {
        let t = now_ns();
        sock.send(&state_k(k).to_bytes()).unwrap();
        loop {
            let n = sock.recv_until(&mut buf, t + 1_000 * MS, shared::ipc::Wait::Event).unwrap().expect("UDP answer");
            if n == COMMAND_BYTES && CommandFrame::from_bytes(buf[..n].try_into().unwrap()).seq == k {
                break;
            }
        }
        if k >= 200 {
            rtt.push(now_ns() - t);
        }
    }
    sock.send(b"ODINSTOP").unwrap();
    rows.push(("UDP", rtt));
    // Zenoh.
    let cfg = ZenohConfig { run_id: env("ODIN_CHILD_RUN").unwrap(), listen: vec![env("ODIN_CHILD_LISTEN").unwrap()], connect: vec![], wait: Wait::Event };
    let port = ZenohPlant::open(cfg).unwrap();
    let sc = odin_ftc::builtin("case1");
    let mut link = PortLink { port, timeout_ns: 1_000 * MS };
    link.handshake(&sc.controller_config().to_frame(now_ns()), 30_000 * MS).unwrap();
    let mut rtt = Vec::with_capacity(RTT_SAMPLES);
    for k in 0..RTT_SAMPLES as u64 + 200 {
        let mut st = state_k(k);
        if k == RTT_SAMPLES as u64 + 199 {
            st.flags |= STATE_FLAG_LAST;
        }
        let t = now_ns();
        link.port.send_state(&st).unwrap();
        loop {
            let c = link.port.recv_command_until(t + 1_000 * MS).unwrap().expect("Zenoh answer");
            if c.seq == k {
                break;
            }
        }
        if k >= 200 {
            rtt.push(now_ns() - t);
        }
    }
    rows.push(("Zenoh (TCP, peer to peer)", rtt));
    println!("| transport over the veth pair | samples | p50 (µs) | p99 (µs) | p99.9 (µs) | max (µs) |");
    println!("|---|---|---|---|---|---|");
    for (name, mut v) in rows {
        v.sort_unstable();
        println!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} |",
            v.len(),
            percentile(&v, 50.0),
            percentile(&v, 99.0),
            percentile(&v, 99.9),
            *v.last().unwrap() as f64 / 1000.0
        );
    }
}

#[test]
#[ignore = "child process of the round-trip measurement"]
fn rtt_controller_child() {
    use shared::frame::{StateFrame, STATE_BYTES};
    use shared::sock::{Dgram, Kind};
    let c = odin_ftc::builtin("case1").controller_config();
    let mut ctrl = controller::Controller::new(c).unwrap();
    let sock = Dgram::connect_to(Kind::Udp, &env("ODIN_CHILD_UDP").unwrap()).unwrap();
    let mut buf = [0u8; 2048];
    let mut started = false;
    loop {
        if !started {
            // The plant may not be bound yet: a refused hello is retried.
            let _ = sock.send(&shared::sock::HELLO);
        }
        match sock.recv_until(&mut buf, now_ns() + if started { 30_000 } else { 5 } * MS, shared::ipc::Wait::Event) {
            Ok(Some(n)) if n == STATE_BYTES => {
                started = true;
                let st = StateFrame::from_bytes(buf[..n].try_into().unwrap());
                sock.send(&controller::respond(&mut ctrl, &st).to_bytes()).unwrap();
            }
            Ok(Some(8)) if started => break,
            Ok(_) => {}
            Err(_) if !started => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => panic!("{e}"),
        }
    }
    let cfg = ZenohConfig { run_id: env("ODIN_CHILD_RUN").unwrap(), listen: vec![], connect: vec![env("ODIN_CHILD_CONNECT").unwrap()], wait: Wait::Event };
    let mut port = ZenohController::open(cfg).unwrap();
    let frame = port.recv_config_until(now_ns() + 30_000 * MS).unwrap().expect("a configuration");
    let mut ctrl = controller::Controller::new(controller::Config::<f64>::from_frame(&frame).unwrap()).unwrap();
    port.send_ack(&ConfigAck::new(true, frame.nonce, std::process::id() as u64, "")).unwrap();
    loop {
        let st = port.recv_state_until(now_ns() + 30_000 * MS).unwrap().expect("a state");
        port.send_command(&controller::respond(&mut ctrl, &st)).unwrap();
        if st.flags & STATE_FLAG_LAST != 0 {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(200));
}
