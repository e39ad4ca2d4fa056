//! The controller process: receives its configuration as a frame, then
//! answers every state frame with a command frame over iceoryx2.
//!
//! ```text
//! controller run --run-id RUN [--wait event|busy] [--precision f64|f32]
//! controller run --transport udp|uds --connect ADDR [--wait event|busy] [--precision f64|f32]
//! ```
//!
//! The default transport is iceoryx2 (zero-copy shared memory). `udp` and
//! `uds` carry the same frames, byte-encoded, over a datagram socket to the
//! plant's address `ADDR` (`HOST:PORT`, a socket path, or `@name` for an
//! abstract Unix socket): the baselines of `plant-sim jitter`. Every
//! transport runs the same [`respond`] step and times it the same way.
//!
//! Exit codes: 0 the run ended (last state answered), 1 IPC failure,
//! 2 bad command line, 3 configuration refused, 4 the plant is gone.

use clap::{Parser, Subcommand};
use controller::{respond, Config, Controller};
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame, CONFIG_BYTES, STATE_BYTES, STATE_FLAG_LAST};
use shared::ipc::{self, ControllerEndpoint, Peer, Role, Wait};
use shared::rt::now_ns;
use shared::sock::{self, Dgram};
use shared::Real;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(name = "controller", version, about = "FTESO-FTC-PAM controller process (iceoryx2)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the controller side of one run.
    Run {
        /// The run id the plant uses (printed by `plant-sim serve`); iceoryx2 transport.
        #[arg(long, required_if_eq("transport", "iceoryx2"))]
        run_id: Option<String>,
        /// iceoryx2 (shared memory) | udp | uds (the same frames over a datagram socket).
        #[arg(long, default_value = "iceoryx2", value_parser = ["iceoryx2", "udp", "uds"])]
        transport: String,
        /// udp/uds: the plant's address (`HOST:PORT`, a socket path, or `@name` for an abstract socket).
        #[arg(long, required_if_eq_any([("transport", "udp"), ("transport", "uds")]))]
        connect: Option<String>,
        /// udp/uds: exit if the plant sends nothing for this long once running (ms).
        #[arg(long, default_value_t = 10_000)]
        idle_timeout_ms: u64,
        /// How to wait for state frames.
        #[arg(long, default_value = "event", value_parser = ["event", "busy"])]
        wait: String,
        /// Scalar precision of the control law.
        #[arg(long, default_value = "f64", value_parser = ["f64", "f32"])]
        precision: String,
        /// Give up if no configuration arrives within this time (ms).
        #[arg(long, default_value_t = 30_000)]
        config_timeout_ms: u64,
        /// How often to check that the plant is still there while idle (ms).
        #[arg(long, default_value_t = 50)]
        peer_check_ms: u64,
    },
}

enum Exit {
    Done,
    Ipc(String),
    Refused(String),
    PlantGone(String),
}

fn main() -> ExitCode {
    let Cli { cmd: Cmd::Run { run_id, transport, connect, idle_timeout_ms, wait, precision, config_timeout_ms, peer_check_ms } } = Cli::parse();
    ipc::quiet_logs();
    let wait = Wait::from_id(&wait).expect("clap checked");
    let config_timeout = Duration::from_millis(config_timeout_ms);
    let slice = Duration::from_millis(peer_check_ms.max(1));
    let r = match (sock::Kind::from_id(&transport), connect, run_id) {
        (Some(kind), Some(addr), _) => run_socket(kind, &addr, wait, &precision, config_timeout, slice, Duration::from_millis(idle_timeout_ms.max(1))),
        (None, _, Some(run_id)) => run(&run_id, wait, &precision, config_timeout, slice),
        _ => {
            eprintln!("controller: error: --transport iceoryx2 needs --run-id, udp/uds need --connect");
            return ExitCode::from(2);
        }
    };
    match r {
        Exit::Done => ExitCode::SUCCESS,
        Exit::Ipc(m) => {
            eprintln!("controller: error: {m}");
            ExitCode::from(1)
        }
        Exit::Refused(m) => {
            eprintln!("controller: refusing configuration: {m}");
            ExitCode::from(3)
        }
        Exit::PlantGone(m) => {
            eprintln!("controller: {m}; exiting");
            ExitCode::from(4)
        }
    }
}

fn plant_gone(ep: &ControllerEndpoint) -> Option<String> {
    match ep.peer(Role::Plant) {
        Peer::Alive(_) => None,
        Peer::Dead(pid) => Some(format!("the plant (pid {pid}) died")),
        Peer::Absent => Some("the plant has left".to_string()),
    }
}

fn run(run_id: &str, wait: Wait, precision: &str, config_timeout: Duration, slice: Duration) -> Exit {
    let cfg = ipc::config();
    match ipc::clean_stale(&cfg) {
        Ok(rep) if !rep.dead.is_empty() => eprintln!("controller: {rep}"),
        Ok(_) => {}
        Err(e) => return Exit::Ipc(e.to_string()),
    }
    let ep = match ControllerEndpoint::open(&cfg, run_id, Role::Controller, wait) {
        Ok(ep) => ep,
        Err(e) => return Exit::Ipc(e.to_string()),
    };
    // 1. The configuration frame (history 1: it may have been sent before we started).
    let t0 = Instant::now();
    let mut seen_plant = false;
    let frame = loop {
        match ep.try_recv_handshake() {
            Ok(Some(f)) => break f,
            Ok(None) => {}
            Err(e) => return Exit::Ipc(e.to_string()),
        }
        if t0.elapsed() > config_timeout {
            return Exit::Ipc(format!("no configuration on run `{run_id}` within {} ms", config_timeout.as_millis()));
        }
        match ep.peer(Role::Plant) {
            Peer::Alive(_) => seen_plant = true,
            Peer::Dead(pid) => return Exit::PlantGone(format!("the plant (pid {pid}) died before sending a configuration")),
            Peer::Absent if seen_plant => return Exit::PlantGone("the plant left before sending a configuration".into()),
            Peer::Absent => {}
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let pid = std::process::id() as u64;
    let config = match Config::<f64>::from_frame(&frame) {
        Ok(c) => c,
        Err(e) => {
            let reason = e.to_string();
            let _ = ep.send_handshake(ConfigAck::new(false, frame.nonce, pid, &reason));
            linger_for_plant(&ep);
            return Exit::Refused(reason);
        }
    };
    eprintln!(
        "controller: run {run_id}: {} at {} s, {} wake-up, {precision}, k1 as {}",
        config.method.id(),
        config.control_period_s,
        wait.id(),
        config.gains.k1_units.id()
    );
    match precision {
        "f32" => serve::<f32>(&ep, config, frame.nonce, pid, slice),
        _ => serve::<f64>(&ep, config, frame.nonce, pid, slice),
    }
}

/// After a refusal, keep the ack publisher alive until the plant has had a
/// chance to read it (or is gone).
fn linger_for_plant(ep: &ControllerEndpoint) {
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(2) && plant_gone(ep).is_none() {
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn serve<T: Real>(ep: &ControllerEndpoint, config: Config<f64>, nonce: u64, pid: u64, slice: Duration) -> Exit {
    let mut ctrl = match Controller::<T>::new(config.cast::<T>()) {
        Ok(c) => c,
        Err(e) => {
            let reason = e.to_string();
            let _ = ep.send_handshake(ConfigAck::new(false, nonce, pid, &reason));
            linger_for_plant(ep);
            return Exit::Refused(reason);
        }
    };
    if let Err(e) = ep.send_handshake(ConfigAck::new(true, nonce, pid, "")) {
        return Exit::Ipc(e.to_string());
    }
    let slice_ns = slice.as_nanos() as u64;
    loop {
        let st: StateFrame = match ep.recv_until(now_ns() + slice_ns, slice) {
            Ok(Some(st)) => st,
            Ok(None) => {
                if let Some(m) = plant_gone(ep) {
                    return Exit::PlantGone(m);
                }
                continue;
            }
            Err(e) => return Exit::Ipc(e.to_string()),
        };
        let t = now_ns();
        let mut cmd = respond(&mut ctrl, &st);
        cmd.compute_ns = now_ns() - t;
        if let Err(e) = ep.send(cmd) {
            return Exit::Ipc(e.to_string());
        }
        if st.flags & STATE_FLAG_LAST != 0 {
            return Exit::Done;
        }
    }
}

/// The same controller over a datagram socket (`--transport udp|uds`).
fn run_socket(kind: sock::Kind, addr: &str, wait: Wait, precision: &str, config_timeout: Duration, slice: Duration, idle: Duration) -> Exit {
    let s = match Dgram::connect_to(kind, addr) {
        Ok(s) => s,
        Err(e) => return Exit::Ipc(format!("{} socket to {addr}: {e}", kind.id())),
    };
    let gone =
        |e: &std::io::Error| matches!(e.kind(), std::io::ErrorKind::ConnectionRefused | std::io::ErrorKind::NotFound | std::io::ErrorKind::ConnectionReset);
    // 1. Hello until the configuration frame arrives.
    let t0 = Instant::now();
    let mut buf = [0u8; 2048];
    let mut last_hello: Option<Instant> = None;
    let frame = loop {
        if last_hello.is_none_or(|t| t.elapsed() >= Duration::from_millis(20)) {
            match s.send(&sock::HELLO) {
                Ok(()) => {}
                // Nobody listening yet (or any more): retry until the timeout.
                Err(e) if gone(&e) => {}
                Err(e) => return Exit::Ipc(format!("{} send: {e}", kind.id())),
            }
            last_hello = Some(Instant::now());
        }
        match s.recv_until(&mut buf, now_ns() + 5_000_000, Wait::Event) {
            Ok(Some(n)) if n == CONFIG_BYTES => break ConfigFrame::from_bytes(buf[..CONFIG_BYTES].try_into().expect("length checked")),
            Ok(_) => {}
            Err(e) if gone(&e) => {}
            Err(e) => return Exit::Ipc(format!("{} receive: {e}", kind.id())),
        }
        if t0.elapsed() > config_timeout {
            return Exit::Ipc(format!("no configuration from {addr} within {} ms", config_timeout.as_millis()));
        }
    };
    let pid = std::process::id() as u64;
    let refuse = |reason: String| {
        let _ = s.send(&ConfigAck::new(false, frame.nonce, pid, &reason).to_bytes());
        Exit::Refused(reason)
    };
    let config = match Config::<f64>::from_frame(&frame) {
        Ok(c) => c,
        Err(e) => return refuse(e.to_string()),
    };
    eprintln!("controller: {} {addr}: {} at {} s, {} wake-up, {precision}", kind.id(), config.method.id(), config.control_period_s, wait.id());
    match precision {
        "f32" => serve_socket::<f32>(&s, kind, config, frame.nonce, pid, wait, slice, idle),
        _ => serve_socket::<f64>(&s, kind, config, frame.nonce, pid, wait, slice, idle),
    }
}

#[allow(clippy::too_many_arguments)]
fn serve_socket<T: Real>(s: &Dgram, kind: sock::Kind, config: Config<f64>, nonce: u64, pid: u64, wait: Wait, slice: Duration, idle: Duration) -> Exit {
    let mut ctrl = match Controller::<T>::new(config.cast::<T>()) {
        Ok(c) => c,
        Err(e) => {
            let reason = e.to_string();
            let _ = s.send(&ConfigAck::new(false, nonce, pid, &reason).to_bytes());
            return Exit::Refused(reason);
        }
    };
    let ack = ConfigAck::new(true, nonce, pid, "").to_bytes();
    if let Err(e) = s.send(&ack) {
        return Exit::Ipc(format!("{} send: {e}", kind.id()));
    }
    let slice_ns = slice.as_nanos() as u64;
    let mut buf = [0u8; 2048];
    let mut last_frame = now_ns();
    let mut running = false;
    loop {
        let n = match s.recv_until(&mut buf, now_ns() + slice_ns, wait) {
            Ok(Some(n)) => n,
            Ok(None) => {
                if now_ns() - last_frame > idle.as_nanos() as u64 {
                    return Exit::PlantGone(format!("the plant has been silent for {} ms", idle.as_millis()));
                }
                continue;
            }
            Err(e) if matches!(e.kind(), std::io::ErrorKind::ConnectionRefused | std::io::ErrorKind::ConnectionReset) => {
                return Exit::PlantGone(format!("the plant's socket is gone ({e})"));
            }
            Err(e) => return Exit::Ipc(format!("{} receive: {e}", kind.id())),
        };
        last_frame = now_ns();
        match n {
            STATE_BYTES => {}
            // The plant missed the acknowledgement and resent its configuration.
            CONFIG_BYTES if !running => {
                let _ = s.send(&ack);
                continue;
            }
            _ => continue,
        }
        running = true;
        let st = StateFrame::from_bytes(buf[..STATE_BYTES].try_into().expect("length checked"));
        let t = now_ns();
        let mut cmd: CommandFrame = respond(&mut ctrl, &st);
        cmd.compute_ns = now_ns() - t;
        match s.send(&cmd.to_bytes()) {
            Ok(()) => {}
            Err(e) if matches!(e.kind(), std::io::ErrorKind::ConnectionRefused | std::io::ErrorKind::ConnectionReset) => {
                return Exit::PlantGone(format!("the plant's socket is gone ({e})"));
            }
            Err(e) => return Exit::Ipc(format!("{} send: {e}", kind.id())),
        }
        if st.flags & STATE_FLAG_LAST != 0 {
            return Exit::Done;
        }
    }
}
