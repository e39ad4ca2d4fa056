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
//! **The run key never travels on the line.** Every frame is sealed with
//! the session nonce and a SipHash-2-4 tag under the run key
//! (`shared::serial`, version 2). For QEMU the plant makes a fresh key per
//! run (`RunKey`, a 0600 file in the private root) and provisions the
//! firmware with it the way a flasher would: the 32-byte key-store record
//! (`shared::serial::keystore`) in a second 0600 file, loaded by QEMU's
//! generic loader at [`KEYSTORE_ADDR`] (`-device loader,file=…,addr=…,force-raw=on`,
//! the `KEYSTORE` region of the board's memory map, `memory-<board>.x`) and removed as soon
//! as QEMU has connected. A real board (`--serial`) needs `--key-file F`,
//! the key it was provisioned with (firmware README, "Provisioning the key").
//!
//! The wire protocol is `shared::serial`; the plant's end is
//! `link::serial::SerialPlantPort`. Lock-step and real time, the
//! deadline, the hold/failsafe policy, the limits and the report are those
//! of every other transport: the run goes through [`crate::hil::run_over`]
//! over the seam's `Remote`; only [`PortReport`] differs. A lock-step run is
//! bit-identical to `plant-sim sim --precision f32`.

use crate::hil::{Given, HilArgs, HilFailure, PortReport};
use crate::remote::Spawned;
use link::root::key::RunKey;
use link::rt::now_ns;
use link::serial::{Injection, SerialPlantPort};
use serde_json::{json, Map, Value};
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The QEMU machine and CPU the serial firmware runs on (the M4F row of
/// `crate::mcu::TARGETS`, the one table of MCUs).
pub const QEMU_MACHINE: &str = crate::mcu::M4F.qemu_machine;
/// Its CPU.
pub const QEMU_CPU: &str = crate::mcu::M4F.qemu_cpu;
/// The firmware's Rust target.
pub const FW_TARGET: &str = crate::mcu::M4F.triple;
/// Where the firmware reads its key store: its board's (the `KEYSTORE`
/// region of `controller/firmware/memory-<board>.x`; on mps2 the last 4 KiB
/// of the 4 MiB code SSRAM).
pub const KEYSTORE_ADDR: u32 = crate::mcu::M4F.board.keystore_addr;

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
        .env(crate::mcu::build::BOARD_ENV, crate::mcu::M4F.board.name)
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
/// With `keystore`, QEMU's generic loader writes that file (a key-store
/// record) at [`KEYSTORE_ADDR`] before the firmware starts.
pub fn start_qemu(elf: &Path, connect_timeout: Duration, keystore: Option<&Path>) -> Result<(Child, UnixStream), String> {
    use std::os::unix::fs::DirBuilderExt;
    let dir = std::env::temp_dir().join(format!("odin-serial-{}-{}", std::process::id(), now_ns()));
    std::fs::DirBuilder::new().mode(0o700).create(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let r = start_qemu_in(&dir, elf, connect_timeout, keystore);
    let _ = std::fs::remove_dir_all(&dir);
    r
}

fn start_qemu_in(dir: &Path, elf: &Path, connect_timeout: Duration, keystore: Option<&Path>) -> Result<(Child, UnixStream), String> {
    let sock = dir.join("uart0.sock");
    let loader = keystore.map(|k| format!("loader,file={},addr={KEYSTORE_ADDR:#x},force-raw=on", k.display()));
    let l = UnixListener::bind(&sock).map_err(|e| format!("cannot listen on {}: {e}", sock.display()))?;
    l.set_nonblocking(true).map_err(|e| format!("{}: {e}", sock.display()))?;
    let mut child = Command::new("qemu-system-arm")
        .args(["-machine", QEMU_MACHINE, "-cpu", QEMU_CPU, "-nographic", "-monitor", "none"])
        .args(["-chardev", &format!("socket,id=uart0,path={}", sock.display()), "-serial", "chardev:uart0"])
        .args(loader.iter().flat_map(|l| ["-device", l.as_str()]))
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

/// Where the controller is.
#[derive(Clone, Debug)]
pub enum Controller {
    /// QEMU running `fw-serial` (built if needed; or this ELF).
    Qemu(Option<PathBuf>),
    /// A board on this tty at this baud rate.
    Device(String, u32),
}

fn stats_json(s: &shared::serial::RxStats) -> Value {
    Value::Object(s.named().iter().map(|(k, v)| (k.to_string(), json!(v))).collect())
}

impl PortReport for SerialPlantPort<Line> {
    fn describe(&self) -> String {
        let b = self.board;
        format!("step clock {} Hz, {} instructions per tick", b.tick_hz, b.insns_per_tick().map(|x| format!("{x}")).unwrap_or("—".into()))
    }
    fn before_finish(&mut self) {
        // Generous: a real-time run can leave the board a backlog of states to answer first.
        let _ = self.request_peer_stats(now_ns() + 5_000_000_000);
    }
    fn exit_grace(&self) -> Duration {
        // The firmware never exits by itself: QEMU is stopped at once.
        Duration::ZERO
    }
    fn report(&self, obj: &mut Map<String, Value>) {
        let b = self.board;
        let ins = self.instructions;
        obj.insert("controller".into(), json!(if self.local_pid != 0 { "qemu" } else { "device" }));
        obj.insert(
            "instructions_per_step".into(),
            json!({
                "count": ins.count,
                "mean": ins.mean(),
                "min": (ins.count > 0).then_some(ins.min), "max": (ins.count > 0).then_some(ins.max),
                "how": "SysTick ticks of each step and of its MAC work (verifying the state's tag, tagging the previous answer) × the firmware's calibration (instructions per tick, measured on a loop of known length); under QEMU -icount shift=0: instructions, not cycles",
            }),
        );
        let mac = self.mac_instructions;
        obj.insert(
            "mac_instructions_per_step".into(),
            json!({
                "count": mac.count, "mean": mac.mean(),
                "min": (mac.count > 0).then_some(mac.min), "max": (mac.count > 0).then_some(mac.max),
                "how": "of instructions_per_step: SipHash-2-4 verifying the state's tag and making the tag of the frame sent before this command",
            }),
        );
        obj.insert(
            "serial".into(),
            json!({
                "protocol_version": shared::serial::SERIAL_VERSION,
                "state_frame_bytes": shared::serial::wire_bytes(shared::serial::STATE_BODY),
                "command_frame_bytes": shared::serial::wire_bytes(shared::serial::COMMAND_BODY),
                "bytes_sent": self.bytes.0, "bytes_received": self.bytes.1,
                "tick_hz": b.tick_hz, "instructions_per_tick": b.insns_per_tick(),
                "mac": "SipHash-2-4 (shared::auth, domain serial) over header and body, with the session nonce; the run key is provisioned, never sent",
                "plant_rx": stats_json(&self.rx_stats()),
                "controller_rx": self.peer_rx.as_ref().map(stats_json),
            }),
        );
    }
    fn summary(&self) -> Vec<String> {
        let mut out = vec![format!(
            "serial             state {} B + command {} B on the wire, {} B sent, {} B received",
            shared::serial::wire_bytes(shared::serial::STATE_BODY),
            shared::serial::wire_bytes(shared::serial::COMMAND_BODY),
            self.bytes.0,
            self.bytes.1
        )];
        let ins = self.instructions;
        if let Some(mean) = ins.mean() {
            out.push(format!(
                "firmware step      {mean:.0} instructions mean, {} min, {} max, with the MAC (SysTick × calibration, every step)",
                ins.min, ins.max
            ));
        }
        let mac = self.mac_instructions;
        if let Some(mean) = mac.mean() {
            out.push(format!("  of which MAC     {mean:.0} instructions mean, {} min, {} max (verify the state, tag the answer)", mac.min, mac.max));
        }
        let prx = self.rx_stats();
        out.push(format!(
            "line faults        plant received {} frames, dropped {}; controller: {}",
            prx.frames,
            prx.faults(),
            match &self.peer_rx {
                Some(s) => format!(
                    "received {} frames, dropped or missed {} ({})",
                    s.frames,
                    s.faults(),
                    s.named()[1..].iter().filter(|(_, v)| *v > 0).map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
                ),
                None => "counters not available".into(),
            }
        ));
        out
    }
}

/// Runs `hil --transport serial` through the seam's [`crate::hil::run_over`]:
/// the same handshake checks, deadlines, miss policy, limits, outputs and
/// report as every other transport. The firmware runs f32.
pub fn run(mut a: HilArgs, controller: Controller, inject: Injection) -> Result<(), HilFailure> {
    crate::hil::place_plant(&a)?;
    link::rt::install_interrupt_flag();
    a.precision = "f32".into();
    a.spawn = None;
    let opt = crate::hil::options(&a)?;
    let connect = Duration::from_secs_f64(a.connect_timeout_s);
    let mut say = |m: &str| eprintln!("{m}");
    let run_id = a.run_id.clone().unwrap_or_else(link::ipc::new_run_id);
    let (line, child, what, key) = match &controller {
        Controller::Qemu(elf) => {
            let elf = match elf {
                Some(p) => p.clone(),
                None => build_firmware(&mut say).map_err(HilFailure::Other)?,
            };
            let key = match &a.key_file {
                Some(p) => RunKey::from_file(p).map_err(|e| HilFailure::Refused(format!("--key-file: {e}")))?,
                None => RunKey::generate(&format!("serial-{run_id}")).map_err(HilFailure::Other)?,
            };
            let image = provision_file(&key, &run_id, &inject)?;
            let path = image.as_ref().map(|i| i.child_path());
            let (child, s) = start_qemu(&elf, connect, path.as_deref()).map_err(HilFailure::Other)?;
            (Line::Socket(s), Some(Spawned::adopt(child)), format!("QEMU {QEMU_MACHINE} ({QEMU_CPU}), firmware {}", elf.display()), (key, image))
        }
        Controller::Device(p, baud) => {
            let Some(f) = &a.key_file else {
                return Err(HilFailure::Refused(format!(
                    "--serial {p}: a board needs --key-file F, the run key it was provisioned with (the key never travels on the line; controller/firmware/README.md, \"Provisioning the key\")"
                )));
            };
            let key = RunKey::from_file(f).map_err(|e| HilFailure::Refused(format!("--key-file: {e}")))?;
            (open_tty(p, *baud).map_err(HilFailure::Other)?, None, format!("board on {p} at {baud} baud"), (key, None))
        }
    };
    say(&format!("serial: run key id {:016x} (a board that refuses names its own key's id)", key.0.key().id()));
    let mut port = SerialPlantPort::new(line, a.wait, key.0.key().clone());
    port.local_pid = child.as_ref().map(|c| c.pid()).unwrap_or(0);
    port.inject = inject;
    let r = crate::hil::run_over(&a, port, opt, &run_id, Some(Given { child, what }));
    drop(key);
    r
}

/// The key-store record QEMU's loader writes into the firmware's
/// `KEYSTORE`, in a memory-only file QEMU inherits (issue 20: the key is
/// never at rest in a file), or none (`--inject-no-keystore`);
/// `--inject-wrong-keystore` provisions another key than the run's.
fn provision_file(key: &RunKey, _run_id: &str, inject: &Injection) -> Result<Option<link::root::key::MemImage>, HilFailure> {
    if inject.no_keystore {
        return Ok(None);
    }
    let k = if inject.wrong_keystore { link::root::key::generate().map_err(|e| HilFailure::Other(format!("run key: {e}")))? } else { key.key().clone() };
    let image = link::root::key::MemImage::new(&shared::serial::keystore::image(&k)).map_err(|e| HilFailure::Other(format!("key store image: memfd: {e}")))?;
    Ok(Some(image))
}

#[cfg(test)]
mod tests {
    /// The address the plant loads the key store at is the `KEYSTORE` region
    /// of the memory map of the serial firmware's board.
    #[test]
    fn keystore_address_is_the_firmware_memory_x() {
        let board = crate::mcu::M4F.board;
        let m = std::fs::read_to_string(std::path::Path::new(crate::mcu::FIRMWARE_DIR).join(board.memory_x())).unwrap();
        let line = m.lines().find(|l| l.trim_start().starts_with("KEYSTORE") && l.contains("ORIGIN =")).expect("a KEYSTORE region in memory.x");
        let org = line.split("ORIGIN =").nth(1).unwrap().split(',').next().unwrap().trim();
        assert_eq!(u32::from_str_radix(org.trim_start_matches("0x"), 16).unwrap(), super::KEYSTORE_ADDR, "{line}");
    }
}
