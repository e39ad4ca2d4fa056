//! The plant's side of a two-process run over iceoryx2 (`plant-sim hil`,
//! `plant-sim serve`).
//!
//! - **Lock-step**: publish state `k`, wait for the command for `k`,
//!   integrate, repeat, as fast as possible. The loop is [`crate::sim::run`]
//!   with an [`IpcLink`] instead of the in-process controller, so the result
//!   is bit-identical to `plant-sim sim`.
//! - **Real-time**: state `k` is released at `t0 + k h_c` on an absolute
//!   grid (`clock_nanosleep(TIMER_ABSTIME)`, optionally finished by a short
//!   spin); its command must arrive within the deadline (default `h_c/2`).
//!   A late or missing command is a deadline miss, handled by
//!   [`crate::sim::MissPolicy`] (hold, then zero-thrust failsafe).
//!
//! A controller that stops answering is classified with iceoryx2's node
//! liveness: **dead** (its liveness lock is gone: killed, crashed) or
//! **hung** (alive but silent: stopped, deadlocked).
#![allow(unsafe_code)]

use crate::sim::{Link, LinkError};
use shared::frame::{CommandFrame, ConfigAck, StateFrame};
use shared::ipc::{self, Peer, PlantEndpoint, Role, Wait};
use shared::rt::{now_ns, wait_until_ns};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Set by SIGINT/SIGTERM; the loop stops at the next sample and flushes.
pub static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Routes SIGINT and SIGTERM to [`STOP`] so a run ends with its log flushed.
pub fn install_signal_handlers() {
    // SAFETY: the handler only stores to an atomic (async-signal-safe).
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// Lock-step or real-time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// As fast as possible, every command awaited.
    Lockstep,
    /// Paced on the control period, with a deadline per command.
    Realtime,
}

impl Mode {
    /// Parses `lockstep` | `realtime`.
    pub fn from_id(s: &str) -> Option<Self> {
        match s {
            "lockstep" => Some(Mode::Lockstep),
            "realtime" => Some(Mode::Realtime),
            _ => None,
        }
    }
    /// The id.
    pub fn id(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// Timing options of the plant side.
#[derive(Clone, Debug)]
pub struct LinkOptions {
    /// Lock-step or real-time.
    pub mode: Mode,
    /// Busy or event wake-up.
    pub wait: Wait,
    /// Control period (ns).
    pub period_ns: u64,
    /// Real-time deadline after publication (ns).
    pub deadline_ns: u64,
    /// A peer silent for this long is classified dead or hung (ns).
    pub peer_timeout_ns: u64,
    /// Real-time pacing: spin this long before each release (ns; 0 = pure sleep).
    pub spin_ns: u64,
}

/// Per-sample timing collected by the link (preallocated; no allocation in the loop).
#[derive(Clone, Debug, Default)]
pub struct IpcStats {
    /// State publication → matching command received (ns, plant clock).
    pub round_trip_ns: Vec<u64>,
    /// Controller step compute time reported in each command (ns).
    pub compute_ns: Vec<u64>,
    /// Real-time: actual minus planned release time (ns).
    pub release_lateness_ns: Vec<i64>,
    /// Commands that arrived after their deadline (discarded).
    pub late_commands: u64,
    /// First and last actual release time (ns).
    pub first_release_ns: u64,
    /// Last actual release.
    pub last_release_ns: u64,
    /// Samples exchanged.
    pub exchanges: u64,
}

/// The plant's link to a controller process.
pub struct IpcLink {
    ep: PlantEndpoint,
    opt: LinkOptions,
    child: Option<Child>,
    /// The controller's pid (from its acknowledgement).
    pub controller_pid: u32,
    t0_ns: u64,
    last_answer_ns: u64,
    /// Timing figures.
    pub stats: IpcStats,
}

/// Percentile (nearest rank) of a sorted slice.
pub fn percentile(sorted: &[u64], p: f64) -> Option<u64> {
    if sorted.is_empty() {
        return None;
    }
    let r = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    Some(sorted[r.clamp(1, sorted.len()) - 1])
}

/// Why a run could not start.
#[derive(Debug)]
pub enum StartError {
    /// The controller refused the configuration (its reason).
    Refused(String),
    /// Anything else.
    Other(String),
}

impl std::fmt::Display for StartError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StartError::Refused(r) => write!(f, "the controller refused the configuration: {r}"),
            StartError::Other(r) => f.write_str(r),
        }
    }
}

/// Where the `controller` binary is by default: next to this executable.
pub fn default_controller_bin() -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe.parent().map(|p| p.to_path_buf()).unwrap_or_default();
    // Test binaries live in target/<profile>/deps; the binaries one level up.
    let cand = dir.join("controller");
    if cand.exists() {
        return cand;
    }
    dir.parent().map(|p| p.join("controller")).unwrap_or(cand)
}

impl IpcLink {
    /// Opens the plant's services for `run`, optionally spawns the controller
    /// process, sends the configuration frame and waits for its acknowledgement.
    pub fn start(
        run: &str,
        opt: LinkOptions,
        config: shared::frame::ConfigFrame,
        spawn: Option<(&std::path::Path, &str)>,
        connect_timeout: Duration,
        samples: usize,
        log: &mut dyn FnMut(&str),
    ) -> Result<Self, StartError> {
        let cfg = ipc::config();
        let rep = ipc::clean_stale(&cfg).map_err(|e| StartError::Other(e.to_string()))?;
        log(&rep.to_string());
        let ep = PlantEndpoint::open(&cfg, run, Role::Plant, opt.wait).map_err(|e| StartError::Other(format!("ipc: {e}")))?;
        let mut child = None;
        if let Some((bin, precision)) = spawn {
            let c = Command::new(bin)
                .args(["run", "--run-id", run, "--wait", opt.wait.id(), "--precision", precision])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::inherit())
                .spawn()
                .map_err(|e| {
                    StartError::Other(format!(
                        "cannot start the controller {}: {e} (build it with `cargo build --release`, or pass --controller-bin)",
                        bin.display()
                    ))
                })?;
            child = Some(c);
        }
        ep.send_handshake(config).map_err(|e| StartError::Other(format!("ipc: {e}")))?;
        let t = std::time::Instant::now();
        let ack: ConfigAck = loop {
            if let Some(a) = ep.try_recv_handshake().map_err(|e| StartError::Other(format!("ipc: {e}")))? {
                if a.nonce == config.nonce {
                    break a;
                }
            }
            if let Some(c) = child.as_mut() {
                if let Ok(Some(st)) = c.try_wait() {
                    // It may have refused and exited: give a last look for its answer.
                    std::thread::sleep(Duration::from_millis(20));
                    if let Ok(Some(a)) = ep.try_recv_handshake() {
                        if a.nonce == config.nonce {
                            break a;
                        }
                    }
                    return Err(StartError::Other(format!("the controller exited ({st}) before acknowledging the configuration")));
                }
            }
            if t.elapsed() > connect_timeout {
                if let Some(mut c) = child {
                    let _ = c.kill();
                    let _ = c.wait();
                }
                return Err(StartError::Other(format!(
                    "no controller acknowledged the configuration on run `{run}` within {:.1} s",
                    connect_timeout.as_secs_f64()
                )));
            }
            ep.refresh_handshake().map_err(|e| StartError::Other(format!("ipc: {e}")))?;
            std::thread::sleep(Duration::from_micros(500));
        };
        if ack.accepted == 0 {
            if let Some(mut c) = child {
                let _ = c.wait();
            }
            return Err(StartError::Refused(ack.reason_str().to_string()));
        }
        let stats = IpcStats {
            round_trip_ns: Vec::with_capacity(samples),
            compute_ns: Vec::with_capacity(samples),
            release_lateness_ns: Vec::with_capacity(if opt.mode == Mode::Realtime { samples } else { 0 }),
            ..Default::default()
        };
        let now = now_ns();
        Ok(Self { ep, t0_ns: now + 20_000_000, last_answer_ns: now, opt, child, controller_pid: ack.pid as u32, stats })
    }

    /// The plant's iceoryx2 endpoint, for loops that pace and time the
    /// exchange themselves (`plant-sim jitter`).
    pub fn endpoint(&self) -> &PlantEndpoint {
        &self.ep
    }

    fn classify(&mut self, now: u64) -> LinkError {
        let silent_ms = (now.saturating_sub(self.last_answer_ns)) as f64 / 1e6;
        let exit = self.child.as_mut().and_then(|c| c.try_wait().ok().flatten());
        match self.ep.peer(Role::Controller) {
            Peer::Dead(pid) => LinkError::PeerDead(format!(
                "iceoryx2 reports its node dead (pid {pid}){}; silent for {silent_ms:.1} ms",
                exit.map(|s| format!(", {s}")).unwrap_or_default()
            )),
            Peer::Alive(pid) => {
                let st = shared::rt::process_state(pid).map(|c| match c {
                    'T' | 't' => " (process state T: stopped)".to_string(),
                    c => format!(" (process state {c})"),
                });
                LinkError::PeerHung(format!("alive (pid {pid}) but silent for {silent_ms:.1} ms{}", st.unwrap_or_default()))
            }
            Peer::Absent => {
                LinkError::PeerDead(format!("its node is gone{}; silent for {silent_ms:.1} ms", exit.map(|s| format!(" ({s})")).unwrap_or_default()))
            }
        }
    }

    fn dead_now(&mut self) -> bool {
        if let Some(c) = self.child.as_mut() {
            if let Ok(Some(_)) = c.try_wait() {
                return true;
            }
        }
        matches!(self.ep.peer(Role::Controller), Peer::Dead(_))
    }

    /// Ends the run: waits briefly for a clean controller exit, kills a
    /// silent one, removes what a dead one left behind.
    pub fn finish(&mut self, failed: bool) -> Option<std::process::ExitStatus> {
        let mut status = None;
        if let Some(mut c) = self.child.take() {
            let t = std::time::Instant::now();
            loop {
                match c.try_wait() {
                    Ok(Some(s)) => {
                        status = Some(s);
                        break;
                    }
                    Ok(None) if !failed && t.elapsed() < Duration::from_secs(2) => std::thread::sleep(Duration::from_millis(2)),
                    _ => {
                        let _ = c.kill();
                        status = c.wait().ok();
                        break;
                    }
                }
            }
        }
        let _ = ipc::clean_stale(&self.ep.cfg);
        status
    }
}

impl Link for IpcLink {
    fn exchange(&mut self, st: &StateFrame) -> Result<Option<CommandFrame>, LinkError> {
        if STOP.load(Ordering::Relaxed) {
            return Err(LinkError::Other("interrupted by a signal".into()));
        }
        let mut st = *st;
        if self.opt.mode == Mode::Realtime {
            let release = self.t0_ns + st.seq * self.opt.period_ns;
            wait_until_ns(release, self.opt.spin_ns);
            let now = now_ns();
            self.stats.release_lateness_ns.push(now as i64 - release as i64);
            if st.seq == 0 {
                self.stats.first_release_ns = now;
            }
            self.stats.last_release_ns = now;
        }
        st.sent_ns = now_ns();
        self.ep.send(st).map_err(|e| LinkError::Other(format!("ipc: {e}")))?;
        self.stats.exchanges += 1;
        let slice = Duration::from_millis(50);
        let deadline = match self.opt.mode {
            Mode::Lockstep => st.sent_ns + self.opt.peer_timeout_ns,
            Mode::Realtime => st.sent_ns + self.opt.deadline_ns,
        };
        loop {
            match self.ep.recv_until(deadline, slice).map_err(|e| LinkError::Other(format!("ipc: {e}")))? {
                Some(cmd) if cmd.seq == st.seq => {
                    let now = now_ns();
                    self.last_answer_ns = now;
                    self.stats.round_trip_ns.push(now - st.sent_ns);
                    self.stats.compute_ns.push(cmd.compute_ns);
                    if self.opt.mode == Mode::Realtime && now > deadline {
                        // Seen only after its deadline: a miss, however it got here.
                        self.stats.late_commands += 1;
                        return Ok(None);
                    }
                    return Ok(Some(cmd));
                }
                Some(cmd) if cmd.seq < st.seq => {
                    // Late: discarded, but the controller is alive and talking.
                    // Its round trip enters the statistics as seen now (an upper
                    // bound: the plant only looks again at the next release), so
                    // the tail is not flattered by leaving the slow ones out.
                    let now = now_ns();
                    self.stats.late_commands += 1;
                    self.last_answer_ns = now;
                    self.stats.round_trip_ns.push(now.saturating_sub(cmd.state_sent_ns));
                    self.stats.compute_ns.push(cmd.compute_ns);
                    continue;
                }
                Some(cmd) => return Err(LinkError::Other(format!("protocol: command for sample {} while waiting for {}", cmd.seq, st.seq))),
                None => {
                    let now = now_ns();
                    if now >= deadline {
                        if self.opt.mode == Mode::Lockstep || now - self.last_answer_ns >= self.opt.peer_timeout_ns {
                            return Err(self.classify(now));
                        }
                        if self.dead_now() {
                            return Err(self.classify(now));
                        }
                        return Ok(None);
                    }
                    // A wait slice passed without an answer: a dead peer is reported at once.
                    if self.dead_now() {
                        return Err(self.classify(now));
                    }
                }
            }
        }
    }
}
