//! The controller process: receives its configuration as a frame, then
//! answers every state frame with a command frame over iceoryx2.
//!
//! ```text
//! controller run --run-id RUN [--wait event|busy] [--precision f64|f32]
//! ```
//!
//! Exit codes: 0 the run ended (last state answered), 1 IPC failure,
//! 2 bad command line, 3 configuration refused, 4 the plant is gone.

use clap::{Parser, Subcommand};
use controller::{respond, Config, Controller};
use shared::frame::{ConfigAck, StateFrame, STATE_FLAG_LAST};
use shared::ipc::{self, ControllerEndpoint, Peer, Role, Wait};
use shared::rt::now_ns;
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
        /// The run id the plant uses (printed by `plant-sim serve`).
        #[arg(long)]
        run_id: String,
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
    let Cli { cmd: Cmd::Run { run_id, wait, precision, config_timeout_ms, peer_check_ms } } = Cli::parse();
    ipc::quiet_logs();
    let wait = Wait::from_id(&wait).expect("clap checked");
    let r = run(&run_id, wait, &precision, Duration::from_millis(config_timeout_ms), Duration::from_millis(peer_check_ms.max(1)));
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
