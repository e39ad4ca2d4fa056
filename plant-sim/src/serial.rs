//! `plant-sim hil --transport serial`: the controller on a serial line.
//!
//! - `--controller qemu`: builds the serial firmware (`fw-serial`, the f32
//!   controller behind the mps2 board's CMSDK UART) if needed, starts
//!   `qemu-system-arm -machine mps2-an386` with the UART on a Unix-socket
//!   chardev that this process listens on, and runs the scenario against it.
//!   QEMU runs with `-icount shift=0,align=off,sleep=off`: one instruction is
//!   1 ns of virtual time, so the firmware's SysTick counts instructions
//!   (40 per tick at the board's 25 MHz), reported for every step.
//! - `--serial /dev/ttyXXX --baud N`: a real board on a UART or USB CDC line,
//!   opened with the `serialport` crate (8N1, no flow control, raw).
//!
//! The wire protocol is `shared::serial`; the plant's end is
//! `shared::link::serial::SerialPlantPort`. Lock-step and real time, the
//! deadline, the hold/failsafe policy and the report are those of every
//! other transport ([`crate::sim::run`] with a [`SerialLink`]): a lock-step
//! run is bit-identical to `plant-sim sim --precision f32`.

use crate::hil::percentile;
use crate::link::Mode;
use crate::log::CsvLog;
use crate::scenario::Scenario;
use crate::sim::{self, CsvHooks, Hooks, Link, LinkError, MissPolicy};
use serde_json::{json, Map, Value};
use shared::frame::{CommandFrame, StateFrame};
use shared::link::serial::{Injection, SerialPlantPort};
use shared::link::{Liveness, PlantPort, RecvError, SendError, Wait};
use shared::rt::{now_ns, wait_until_ns};
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The QEMU machine and CPU the serial firmware runs on.
pub const QEMU_MACHINE: &str = "mps2-an386";
/// Its CPU.
pub const QEMU_CPU: &str = "cortex-m4";
/// The firmware's Rust target.
pub const FW_TARGET: &str = "thumbv7em-none-eabihf";

/// A serial line: QEMU's socket chardev or a tty.
pub enum Line {
    /// QEMU's UART, through a Unix socket.
    Socket(UnixStream),
    /// A tty (a board's UART / USB CDC, or a pty).
    Tty(serialport::TTYPort),
}

impl Read for Line {
    fn read(&mut self, b: &mut [u8]) -> std::io::Result<usize> {
        match self {
            Line::Socket(s) => s.read(b),
            Line::Tty(t) => t.read(b),
        }
    }
}
impl Write for Line {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        match self {
            Line::Socket(s) => s.write(b),
            Line::Tty(t) => t.write(b),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Line::Socket(s) => s.flush(),
            Line::Tty(t) => t.flush(),
        }
    }
}
impl AsRawFd for Line {
    fn as_raw_fd(&self) -> RawFd {
        match self {
            Line::Socket(s) => s.as_raw_fd(),
            Line::Tty(t) => t.as_raw_fd(),
        }
    }
}

/// Opens a tty at `baud` (8N1, no flow control; raw mode).
pub fn open_tty(path: &str, baud: u32) -> Result<Line, String> {
    let t = serialport::new(path, baud)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(Duration::from_millis(100))
        .open_native()
        .map_err(|e| format!("--serial {path}: {e}"))?;
    Ok(Line::Tty(t))
}

/// Where the workspace's `target/` is (`CARGO_TARGET_DIR` or `<repo>/target`).
pub fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../target")),
    }
}

/// Builds `fw-serial` (cargo: a no-op when up to date) into `target/firmware/`
/// and returns the ELF. The first build downloads the firmware's crates
/// (cargo says which); `cargo fetch --manifest-path controller/firmware/Cargo.toml`
/// beforehand makes it work offline.
pub fn build_firmware(say: &mut dyn FnMut(&str)) -> Result<PathBuf, String> {
    let fw = Path::new(crate::mcu::FIRMWARE_DIR).canonicalize().map_err(|e| format!("firmware crate {}: {e}", crate::mcu::FIRMWARE_DIR))?;
    let tdir = target_dir().join("firmware");
    let elf = tdir.join(FW_TARGET).join("release/fw-serial");
    say(&format!("serial: building the firmware (cargo build --release --bin fw-serial in {}, into {})…", fw.display(), tdir.display()));
    let t = Instant::now();
    let st = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
        .args(["build", "--release", "--bin", "fw-serial", "--target-dir"])
        .arg(&tdir)
        .current_dir(&fw)
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_TARGET_DIR")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .status()
        .map_err(|e| format!("cannot run cargo to build the firmware: {e}"))?;
    if !st.success() {
        return Err(format!(
            "building the firmware failed ({st}); it needs `rustup target add {FW_TARGET}` (and, offline, `cargo fetch --manifest-path controller/firmware/Cargo.toml` done beforehand)"
        ));
    }
    say(&format!("serial: firmware {} ({:.1} s)", elf.display(), t.elapsed().as_secs_f64()));
    Ok(elf)
}

/// Starts QEMU on `elf` with UART0 on a Unix socket this process listens on
/// (in a private directory, mode 0700, removed as soon as QEMU connected).
pub fn start_qemu(elf: &Path, connect_timeout: Duration) -> Result<(Child, UnixStream), String> {
    use std::os::unix::fs::DirBuilderExt;
    let dir = std::env::temp_dir().join(format!("odin-serial-{}-{}", std::process::id(), now_ns()));
    std::fs::DirBuilder::new().mode(0o700).create(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let r = start_qemu_in(&dir, elf, connect_timeout);
    let _ = std::fs::remove_dir_all(&dir);
    r
}

fn start_qemu_in(dir: &Path, elf: &Path, connect_timeout: Duration) -> Result<(Child, UnixStream), String> {
    let sock = dir.join("uart0.sock");
    let l = UnixListener::bind(&sock).map_err(|e| format!("cannot listen on {}: {e}", sock.display()))?;
    l.set_nonblocking(true).map_err(|e| format!("{}: {e}", sock.display()))?;
    let mut child = Command::new("qemu-system-arm")
        .args(["-machine", QEMU_MACHINE, "-cpu", QEMU_CPU, "-nographic", "-monitor", "none"])
        .args(["-chardev", &format!("socket,id=uart0,path={}", sock.display()), "-serial", "chardev:uart0"])
        .args(["-semihosting-config", "enable=on,target=native", "-icount", "shift=0,align=off,sleep=off", "-kernel"])
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| {
            format!(
                "cannot start qemu-system-arm: {e}\n  install: apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends qemu-system-arm"
            )
        })?;
    let t = Instant::now();
    loop {
        match l.accept() {
            Ok((s, _)) => {
                s.set_nonblocking(false).map_err(|e| format!("{}: {e}", sock.display()))?;
                return Ok((child, s));
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("{}: accept: {e}", sock.display()));
            }
        }
        if let Ok(Some(st)) = child.try_wait() {
            return Err(format!("qemu-system-arm exited ({st}) before connecting its UART"));
        }
        if t.elapsed() > connect_timeout {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("qemu-system-arm did not connect its UART to {} within {:.1} s", sock.display(), connect_timeout.as_secs_f64()));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Timing options.
#[derive(Clone, Copy, Debug)]
pub struct SerialOptions {
    /// Lock-step or real time.
    pub mode: Mode,
    /// Control period (ns).
    pub period_ns: u64,
    /// Real-time deadline after the state is sent (ns).
    pub deadline_ns: u64,
    /// Silence after which the controller is reported dead or hung (ns).
    pub peer_timeout_ns: u64,
    /// Real-time pacing: spin this long before each release (ns).
    pub spin_ns: u64,
}

/// Per-sample figures (preallocated).
#[derive(Clone, Debug, Default)]
pub struct SerialStats {
    /// State sent → its command decoded (ns).
    pub round_trip_ns: Vec<u64>,
    /// The firmware's step, in its step clock's nanoseconds (virtual time under QEMU).
    pub compute_ns: Vec<u64>,
    /// Instructions of each step (ticks × the board's calibration).
    pub instructions: Vec<u64>,
    /// Real time: release lateness (ns).
    pub release_lateness_ns: Vec<i64>,
    /// Commands seen after their deadline.
    pub late_commands: u64,
    /// First and last release (ns).
    pub first_release_ns: u64,
    /// Last release.
    pub last_release_ns: u64,
    /// Exchanges.
    pub exchanges: u64,
}

/// The plant's link to a controller over a serial line.
pub struct SerialLink<S: Read + Write + AsRawFd> {
    /// The port.
    pub port: SerialPlantPort<S>,
    opt: SerialOptions,
    child: Option<Child>,
    t0_ns: u64,
    last_answer_ns: u64,
    /// Figures.
    pub stats: SerialStats,
}

fn send_err(e: SendError) -> LinkError {
    match e {
        SendError::PeerGone(m) => LinkError::PeerDead(m),
        e => LinkError::Other(e.to_string()),
    }
}

fn recv_err(e: RecvError) -> LinkError {
    match e {
        RecvError::PeerGone(m) => LinkError::PeerDead(m),
        e => LinkError::Other(e.to_string()),
    }
}

/// Why a serial run could not start.
#[derive(Debug)]
pub enum StartError {
    /// The controller refused the configuration (the reason it gave).
    Refused(String),
    /// The controller died before answering.
    Dead(String),
    /// Anything else.
    Other(String),
}

impl<S: Read + Write + AsRawFd> SerialLink<S> {
    /// Sends the configuration (again every 200 ms, idempotent) until the
    /// controller acknowledges it; a refusal comes back with its reason.
    pub fn start(
        mut port: SerialPlantPort<S>,
        opt: SerialOptions,
        mut child: Option<Child>,
        cfg: shared::frame::ConfigFrame,
        connect_timeout: Duration,
        samples: usize,
    ) -> Result<Self, (StartError, Option<Child>)> {
        let t = Instant::now();
        let mut last_send: Option<Instant> = None;
        let ack = loop {
            if last_send.is_none_or(|s| s.elapsed() > Duration::from_millis(200)) {
                if let Err(e) = port.send_config(&cfg) {
                    return Err((StartError::Dead(format!("cannot send the configuration: {e}")), child));
                }
                last_send = Some(Instant::now());
            }
            match port.poll_ack() {
                Ok(Some(a)) if a.nonce == cfg.nonce => break a,
                Ok(_) => {}
                Err(e) => return Err((StartError::Dead(format!("before acknowledging the configuration: {e}")), child)),
            }
            if let Some(c) = child.as_mut() {
                if let Ok(Some(st)) = c.try_wait() {
                    return Err((
                        StartError::Dead(format!("the controller exited ({st}) before acknowledging the configuration")),
                        Some(child.take().unwrap()),
                    ));
                }
            }
            if t.elapsed() > connect_timeout {
                return Err((StartError::Other(format!("no acknowledgement of the configuration within {:.1} s", connect_timeout.as_secs_f64())), child));
            }
            let _ = port.recv_command_until(now_ns() + 2_000_000);
        };
        if ack.accepted == 0 {
            return Err((StartError::Refused(ack.reason_str().to_string()), child));
        }
        let stats = SerialStats {
            round_trip_ns: Vec::with_capacity(samples),
            compute_ns: Vec::with_capacity(samples),
            instructions: Vec::with_capacity(samples),
            release_lateness_ns: Vec::with_capacity(if opt.mode == Mode::Realtime { samples } else { 0 }),
            ..Default::default()
        };
        let now = now_ns();
        Ok(SerialLink { port, opt, child, t0_ns: now + 20_000_000, last_answer_ns: now, stats })
    }

    fn classify(&mut self, now: u64) -> LinkError {
        let silent_ms = now.saturating_sub(self.last_answer_ns) as f64 / 1e6;
        if let Some(st) = self.child.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
            return LinkError::PeerDead(format!("the controller process exited ({st}); silent for {silent_ms:.1} ms"));
        }
        match self.port.peer(0) {
            Liveness::Dead => LinkError::PeerDead(format!("its process is gone; silent for {silent_ms:.1} ms")),
            Liveness::Stopped => LinkError::PeerHung(format!("its process is stopped (state T); silent for {silent_ms:.1} ms")),
            Liveness::Alive => LinkError::PeerHung(format!("alive but silent for {silent_ms:.1} ms")),
            Liveness::Unknown => LinkError::PeerHung(format!("the board is silent for {silent_ms:.1} ms")),
        }
    }

    fn record(&mut self, cmd: &CommandFrame, rt_ns: u64) {
        self.stats.round_trip_ns.push(rt_ns);
        self.stats.compute_ns.push(cmd.compute_ns);
        if let Some(r) = self.port.board.insns_per_tick() {
            self.stats.instructions.push((self.port.last_ticks.0 as f64 * r).round() as u64);
        }
    }

    /// Ends the run: asks the controller for its receive counters, stops QEMU.
    pub fn finish(&mut self) -> Option<std::process::ExitStatus> {
        if self.child.as_mut().is_none_or(|c| matches!(c.try_wait(), Ok(None))) {
            // Generous: a real-time run can leave the controller a backlog of states to answer first.
            let _ = self.port.request_peer_stats(now_ns() + 5_000_000_000);
        }
        self.child.take().and_then(|mut c| {
            let _ = c.kill();
            c.wait().ok()
        })
    }
}

impl<S: Read + Write + AsRawFd> Link for SerialLink<S> {
    fn exchange(&mut self, st: &StateFrame) -> Result<Option<CommandFrame>, LinkError> {
        if let Some(sig) = shared::rt::interrupted() {
            return Err(LinkError::Interrupted(sig));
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
        self.port.send_state(&st).map_err(send_err)?;
        self.stats.exchanges += 1;
        let deadline = match self.opt.mode {
            Mode::Lockstep => st.sent_ns + self.opt.peer_timeout_ns,
            Mode::Realtime => st.sent_ns + self.opt.deadline_ns,
        };
        loop {
            let slice = deadline.min(now_ns() + 50_000_000);
            match self.port.recv_command_until(slice).map_err(recv_err)? {
                Some(cmd) if cmd.seq == st.seq => {
                    let now = now_ns();
                    self.last_answer_ns = now;
                    self.record(&cmd, now - st.sent_ns);
                    if self.opt.mode == Mode::Realtime && now > deadline {
                        self.stats.late_commands += 1;
                        return Ok(None);
                    }
                    return Ok(Some(CommandFrame { state_sent_ns: st.sent_ns, ..cmd }));
                }
                Some(cmd) if cmd.seq < st.seq => {
                    let now = now_ns();
                    self.stats.late_commands += 1;
                    self.last_answer_ns = now;
                    continue;
                }
                Some(cmd) => return Err(LinkError::Other(format!("protocol: command for sample {} while waiting for {}", cmd.seq, st.seq))),
                None => {
                    let now = now_ns();
                    if let Some(s) = self.child.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
                        return Err(LinkError::PeerDead(format!("the controller process exited ({s})")));
                    }
                    if now >= deadline {
                        if self.opt.mode == Mode::Lockstep || now - self.last_answer_ns >= self.opt.peer_timeout_ns {
                            return Err(self.classify(now));
                        }
                        return Ok(None);
                    }
                }
            }
        }
    }
}

/// Where the controller is.
#[derive(Clone, Debug)]
pub enum Controller {
    /// QEMU running `fw-serial` (built if needed; or this ELF).
    Qemu(Option<PathBuf>),
    /// A board on this tty at this baud rate.
    Device(String, u32),
}

/// Options of `hil --transport serial`.
#[derive(Clone, Debug)]
pub struct SerialArgs {
    /// The scenario.
    pub scenario: Scenario,
    /// Where the controller is.
    pub controller: Controller,
    /// Lock-step or real time.
    pub mode: Mode,
    /// Busy or event waits.
    pub wait: Wait,
    /// Real-time deadline (µs; default half the period).
    pub deadline_us: Option<u64>,
    /// Misses the last command is held for.
    pub hold_misses: u32,
    /// Silence bound (ms).
    pub peer_timeout_ms: u64,
    /// Spin before release (µs).
    pub spin_us: u64,
    /// Output directory.
    pub out: Option<PathBuf>,
    /// One JSON object on stdout.
    pub json: bool,
    /// Acknowledgement timeout (s).
    pub connect_timeout_s: f64,
    /// Faults to inject on the states sent (tests).
    pub inject: Injection,
    /// Tests: send the configuration with a wrong checksum.
    pub bad_config: bool,
}

/// A failed serial run: exit code and message.
#[derive(Debug)]
pub struct Failure {
    /// `plant_sim::exit` code.
    pub code: u8,
    /// The message.
    pub message: String,
}

fn fail(code: u8, message: impl Into<String>) -> Failure {
    Failure { code, message: message.into() }
}

fn us_stats(v: &[u64]) -> Value {
    let mut s = v.to_vec();
    s.sort_unstable();
    let f = |p: f64| percentile(&s, p).map(|x| x as f64 / 1e3);
    json!({"count": s.len(), "min": s.first().map(|x| *x as f64 / 1e3), "p50": f(50.0), "p99": f(99.0), "p999": f(99.9), "max": s.last().map(|x| *x as f64 / 1e3)})
}

fn stats_json(s: &shared::serial::RxStats) -> Value {
    Value::Object(s.named().iter().map(|(k, v)| (k.to_string(), json!(v))).collect())
}

/// Runs `hil --transport serial`; prints the report; returns the failure, if any.
pub fn run(a: SerialArgs) -> Result<(), Failure> {
    use crate::exit;
    shared::rt::install_interrupt_flag();
    let sc = &a.scenario;
    let period_ns = (sc.control_period_s * 1e9).round() as u64;
    let deadline_ns = match a.deadline_us {
        Some(0) => return Err(fail(exit::USAGE, "--deadline-us: must be > 0")),
        Some(us) => us * 1000,
        None => period_ns / 2,
    };
    if a.mode == Mode::Realtime && deadline_ns > period_ns {
        return Err(fail(exit::USAGE, format!("--deadline-us: must not exceed the control period ({} µs)", period_ns / 1000)));
    }
    let opt = SerialOptions { mode: a.mode, period_ns, deadline_ns, peer_timeout_ns: a.peer_timeout_ms.max(1) * 1_000_000, spin_ns: a.spin_us * 1000 };
    let n = sc.samples() as usize;
    let connect = Duration::from_secs_f64(a.connect_timeout_s);
    let mut say = |m: &str| eprintln!("{m}");
    let (line, child, what) = match &a.controller {
        Controller::Qemu(elf) => {
            let elf = match elf {
                Some(p) => p.clone(),
                None => build_firmware(&mut say).map_err(|e| fail(exit::FAILURE, e))?,
            };
            let (child, s) = start_qemu(&elf, connect).map_err(|e| fail(exit::FAILURE, e))?;
            (Line::Socket(s), Some(child), format!("QEMU {QEMU_MACHINE} ({QEMU_CPU}), firmware {}", elf.display()))
        }
        Controller::Device(p, baud) => (open_tty(p, *baud).map_err(|e| fail(exit::FAILURE, e))?, None, format!("board on {p} at {baud} baud")),
    };
    let mut port = SerialPlantPort::new(line, a.wait);
    port.local_pid = child.as_ref().map(|c| c.id()).unwrap_or(0);
    port.inject = a.inject.clone();
    let nonce = now_ns() ^ ((std::process::id() as u64) << 32);
    let mut frame = sc.controller_config().to_frame(nonce);
    if a.bad_config {
        frame.checksum ^= 1;
    }
    let mut link = match SerialLink::start(port, opt, child, frame, connect, n) {
        Ok(l) => l,
        Err((e, c)) => {
            if let Some(mut c) = c {
                let _ = c.kill();
                let _ = c.wait();
            }
            return Err(match e {
                StartError::Refused(r) => fail(exit::REFUSED, format!("the controller refused the configuration: {r}")),
                StartError::Dead(r) => fail(exit::PEER_DEAD, format!("controller died: {r}")),
                StartError::Other(r) => fail(exit::FAILURE, r),
            });
        }
    };
    let b = link.port.board;
    eprintln!(
        "hil: serial, {what}; {} {} wake-up; {} ({} samples); step clock {} Hz, {} instructions per tick",
        a.mode.id(),
        a.wait.id(),
        sc.name,
        n,
        b.tick_hz,
        b.insns_per_tick().map(|x| format!("{x}")).unwrap_or("—".into())
    );
    let mut csv = match &a.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| fail(exit::OUTPUT_FAILED, format!("cannot create {}: {e}", dir.display())))?;
            let p = dir.join("trajectory.csv");
            Some(CsvHooks(CsvLog::create(&p).map_err(|e| fail(exit::OUTPUT_FAILED, format!("cannot create {}: {e}", p.display())))?))
        }
        None => None,
    };
    let policy = MissPolicy { hold_misses: a.hold_misses };
    let r = {
        let mut none = sim::NoHooks;
        let h: &mut dyn Hooks = match csv.as_mut() {
            Some(c) => c,
            None => &mut none,
        };
        sim::run(sc, &mut link, h, policy, &now_ns)
    };
    if let Some(c) = csv.as_mut() {
        c.0.flush().map_err(|e| fail(exit::OUTPUT_FAILED, format!("cannot write trajectory.csv: {e}")))?;
    }
    let r = r.map_err(|e| fail(exit::OUTPUT_FAILED, format!("cannot write trajectory.csv: {e}")))?;
    let status = link.finish();
    let st = &link.stats;
    let mut obj: Map<String, Value> = crate::report::sim_json(sc, &r);
    let mut rt = st.round_trip_ns.clone();
    rt.sort_unstable();
    let us = |p: f64| percentile(&rt, p).map(|x| x as f64 / 1e3);
    let interrupted = shared::rt::interrupted().is_some();
    obj.insert("transport".into(), json!("serial"));
    obj.insert(
        "controller".into(),
        json!(match a.controller {
            Controller::Qemu(_) => "qemu",
            Controller::Device(..) => "device",
        }),
    );
    obj.insert("mode".into(), json!(a.mode.id()));
    obj.insert("wait".into(), json!(a.wait.id()));
    obj.insert("precision".into(), json!("f32"));
    obj.insert("interrupted".into(), json!(interrupted));
    obj.insert("round_trip_p50_us".into(), json!(us(50.0)));
    obj.insert("round_trip_p99_us".into(), json!(us(99.0)));
    obj.insert("round_trip_p999_us".into(), json!(us(99.9)));
    obj.insert("round_trip_max_us".into(), json!(rt.last().map(|x| *x as f64 / 1e3)));
    obj.insert("deadline_misses".into(), json!(r.misses.deadline_misses));
    obj.insert("failsafe_samples".into(), json!(r.misses.failsafe_samples));
    obj.insert("late_commands".into(), json!(st.late_commands));
    obj.insert("compute_us".into(), us_stats(&st.compute_ns));
    let ins = &st.instructions;
    obj.insert(
        "instructions_per_step".into(),
        json!({
            "count": ins.len(),
            "mean": if ins.is_empty() { None } else { Some(ins.iter().sum::<u64>() as f64 / ins.len() as f64) },
            "min": ins.iter().min(), "max": ins.iter().max(),
            "how": "SysTick ticks of each step × the firmware's calibration (instructions per tick, measured on a loop of known length); under QEMU -icount shift=0: instructions, not cycles",
        }),
    );
    if a.mode == Mode::Realtime {
        let late: Vec<u64> = st.release_lateness_ns.iter().map(|x| (*x).max(0) as u64).collect();
        obj.insert("release_lateness_us".into(), us_stats(&late));
        obj.insert("deadline_us".into(), json!(deadline_ns as f64 / 1e3));
    }
    obj.insert("miss_times_s".into(), json!(r.misses.miss_times_s));
    obj.insert("failsafe_intervals_s".into(), json!(r.misses.failsafe_intervals_s));
    obj.insert(
        "serial".into(),
        json!({
            "protocol_version": shared::serial::SERIAL_VERSION,
            "state_frame_bytes": shared::serial::wire_bytes(shared::serial::STATE_BODY),
            "command_frame_bytes": shared::serial::wire_bytes(shared::serial::COMMAND_BODY),
            "bytes_sent": link.port.bytes.0, "bytes_received": link.port.bytes.1,
            "tick_hz": b.tick_hz, "instructions_per_tick": b.insns_per_tick(),
            "plant_rx": stats_json(&link.port.rx_stats()),
            "controller_rx": link.port.peer_rx.as_ref().map(stats_json),
        }),
    );
    obj.insert("controller_exit".into(), json!(status.map(|s| s.to_string())));
    let failure = r.aborted.as_ref().map(|(k, e)| {
        let (code, kind, msg) = match e {
            LinkError::PeerDead(m) => (exit::PEER_DEAD, "controller_died", m.clone()),
            LinkError::PeerHung(m) => (exit::PEER_HUNG, "controller_hung", m.clone()),
            LinkError::Interrupted(sig) => (shared::rt::signal_exit_code(*sig), "interrupted", e.to_string()),
            LinkError::Other(m) => (exit::FAILURE, "error", m.clone()),
        };
        (code, kind, *k, *k as f64 * sc.control_period_s, msg)
    });
    if let Some((_, kind, k, t, msg)) = &failure {
        obj.insert("failure".into(), json!({"kind": kind, "sample": k, "t_s": t, "message": msg, "samples_logged": r.metrics.samples}));
    }
    if let Some(dir) = &a.out {
        let p = dir.join("metrics.json");
        crate::out::write_atomic(&p, (serde_json::to_string_pretty(&obj).unwrap() + "\n").as_bytes())
            .map_err(|e| fail(exit::OUTPUT_FAILED, format!("cannot write {}: {e}", p.display())))?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&obj).unwrap());
    } else {
        print!("{}", crate::report::sim_summary(sc, &r));
        println!("  serial             {what}, {} {} wake-up", a.mode.id(), a.wait.id());
        println!(
            "  round trip         p50 {} µs   p99 {} µs   max {} µs  ({} samples, state {} B + command {} B on the wire)",
            fmt_us(us(50.0)),
            fmt_us(us(99.0)),
            fmt_us(rt.last().map(|x| *x as f64 / 1e3)),
            rt.len(),
            shared::serial::wire_bytes(shared::serial::STATE_BODY),
            shared::serial::wire_bytes(shared::serial::COMMAND_BODY)
        );
        if !ins.is_empty() {
            println!(
                "  firmware step      {:.0} instructions mean, {} min, {} max (SysTick × calibration, every step)",
                ins.iter().sum::<u64>() as f64 / ins.len() as f64,
                ins.iter().min().unwrap(),
                ins.iter().max().unwrap()
            );
        }
        println!(
            "  deadlines          {} missed, {} failsafe samples, {} late commands",
            r.misses.deadline_misses, r.misses.failsafe_samples, st.late_commands
        );
        let prx = link.port.rx_stats();
        println!(
            "  line faults        plant received {} frames, dropped {}; controller: {}",
            prx.frames,
            prx.faults(),
            match &link.port.peer_rx {
                Some(s) => format!(
                    "received {} frames, dropped or missed {} ({})",
                    s.frames,
                    s.faults(),
                    s.named()[1..].iter().filter(|(_, v)| *v > 0).map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
                ),
                None => "counters not available".into(),
            }
        );
        if let Some(dir) = &a.out {
            println!("  wrote              {}/trajectory.csv, metrics.json", dir.display());
        }
    }
    match failure {
        None => Ok(()),
        Some((code, _, k, t, msg)) => Err(fail(code, format!("{msg} — at sample {k} (t = {t:.2} s); {} samples logged and flushed", r.metrics.samples))),
    }
}

fn fmt_us(x: Option<f64>) -> String {
    match x {
        Some(v) if v < 100.0 => format!("{v:.2}"),
        Some(v) => format!("{v:.0}"),
        None => "—".into(),
    }
}
