//! `plant-sim mcu`: the controller on a Cortex-M under QEMU, checked against
//! the host and measured.
//!
//! 1. **Records** the first `steps` control samples of Case 1 for each method:
//!    the state frames its f64 closed loop visits, the configuration as a
//!    [`ConfigFrame`] (bytes), and what the host's controller answers on those
//!    frames in f32 and in f64 (the f64 answers are checked to be the closed
//!    loop's own commands, so the replay is faithful).
//! 2. **Builds** the firmware in `controller/firmware` (which embeds the
//!    recording): `fw-f32` and `fw-f64` for the Cortex-M4F (FPv4-SP: f64 is
//!    soft-float there), and the same two with `-C target-cpu=cortex-m7`
//!    (FPv5 with double precision).
//! 3. **Runs** them under `qemu-system-arm` (`mps2-an386` Cortex-M4F,
//!    `mps2-an500` Cortex-M7) with `-icount shift=0,align=off,sleep=off`,
//!    inside `timeout`. Under icount one instruction is 1 ns of virtual time,
//!    so SysTick (25 MHz) counts exactly 40 instructions a tick (the firmware
//!    measures this on a loop of known length). These are instruction counts,
//!    not cycles: QEMU does not model DWT CYCCNT (it reads 0) nor pipeline or
//!    memory timing.
//! 4. **Compares** the firmware's commands with the host's (bit for bit, via
//!    a hash of every output and a max |Δu|), reads flash/RAM from `llvm-size`
//!    and the stack high-water mark from the firmware's stack painting, and
//!    **enforces** `controller/firmware/budgets.toml`.
//!
//! Everything it prints is measured in that run; nothing is stored.

use crate::scenario::Scenario;
use crate::sim::{self, Hooks, InProcess, MissPolicy, Sample};
use controller::{Config, Controller, Method, StepInput};
use serde::Deserialize;
use serde_json::{json, Map, Value};
use shared::frame::{ConfigFrame, Fnv, StateFrame, CONFIG_BYTES, STATE_BYTES};
use shared::Real;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// The firmware crate, located from this crate at compile time.
pub const FIRMWARE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../controller/firmware");

/// Default number of control samples replayed per method: 10 s of Case 1,
/// i.e. 5 s with `k1 = a` and 5 s into the PAM ramp (t1 = 5 s), where the
/// PAM step is at its most expensive (it evaluates both `a v` and `b v`).
/// The recording (3 × 1000 × 296 B ≈ 0.9 MB) goes to its own 2 MiB region,
/// and the slowest run (f64 soft-float) stays at a few seconds of QEMU.
pub const DEFAULT_STEPS: usize = 1000;

/// Recording layout version; must equal `odin_fw::REPLAY_VERSION`.
const REPLAY_VERSION: u32 = 1;
const HEADER_BYTES: usize = 40;
const OUT32: usize = 4 + 14 * 4;
const OUT64: usize = 4 + 14 * 8;
const THUMB: &str = "thumbv7em-none-eabihf";
const QEMU: &str = "qemu-system-arm";
/// Size of the REPLAY region in `controller/firmware/memory.x`.
const REPLAY_REGION_BYTES: usize = 2 << 20;
/// Wall-clock bound for one QEMU run (a fault handler can loop forever).
const QEMU_TIMEOUT_S: u64 = 300;

/// What the host recorded for one method.
pub struct MethodRecording {
    /// The method.
    pub method: Method,
    /// Expected f32 out-records (`status`, `u[8]`, `z2hat[6]`, little-endian), one per step.
    pub expected32: Vec<u8>,
    /// The same in f64.
    pub expected64: Vec<u8>,
}

/// The recording the firmware embeds.
pub struct Recording {
    /// Steps per method.
    pub steps: usize,
    /// The bytes (layout: `odin_fw` crate docs).
    pub bytes: Vec<u8>,
    /// Per method, in the order of the bytes.
    pub methods: Vec<MethodRecording>,
}

struct Rec {
    n: usize,
    samples: Vec<Sample>,
}

impl Hooks for Rec {
    fn sample(&mut self, s: &Sample) -> std::io::Result<()> {
        if self.samples.len() < self.n {
            self.samples.push(*s);
        }
        Ok(())
    }
}

fn out_record<T: Real>(out: &controller::Output<T>, buf: &mut Vec<u8>) {
    buf.extend_from_slice(&out.status.to_le_bytes());
    for &x in out.u.iter().chain(out.z2hat.iter()) {
        if core::mem::size_of::<T>() == 4 {
            buf.extend_from_slice(&(x.to_f64() as f32).to_bits().to_le_bytes());
        } else {
            buf.extend_from_slice(&x.to_f64().to_bits().to_le_bytes());
        }
    }
}

fn replay_host<T: Real>(cfg: &Config<f64>, states: &[StateFrame]) -> Result<(Vec<u8>, Vec<controller::Output<T>>), String> {
    let mut ctrl = Controller::<T>::new(cfg.cast::<T>()).map_err(|e| format!("host controller refused the config: {e}"))?;
    let mut bytes = Vec::with_capacity(states.len() * (4 + 14 * core::mem::size_of::<T>()));
    let mut outs = Vec::with_capacity(states.len());
    for st in states {
        let out = ctrl.step(&StepInput { k: st.seq, eta: st.eta.map(T::of), nu: st.nu.map(T::of) });
        out_record(&out, &mut bytes);
        outs.push(out);
    }
    Ok((bytes, outs))
}

/// Runs Case 1 per method on the host and builds the recording.
pub fn record(steps: usize) -> Result<Recording, String> {
    let base = Scenario::load("case1").map_err(|e| e.to_string())?;
    let total = base.samples() as usize;
    if steps == 0 || steps > total {
        return Err(format!("--steps must be in 1..={total} (Case 1 has {total} control samples)"));
    }
    let mut bytes = Vec::new();
    bytes.extend_from_slice(b"ODINRPL1");
    for x in [REPLAY_VERSION, Method::ALL.len() as u32, steps as u32, CONFIG_BYTES as u32, STATE_BYTES as u32, OUT32 as u32, OUT64 as u32, 0] {
        bytes.extend_from_slice(&x.to_le_bytes());
    }
    assert_eq!(bytes.len(), HEADER_BYTES);
    let mut methods = Vec::new();
    for m in Method::ALL {
        let mut sc = base.clone().with_method(m);
        sc.duration_s = steps as f64 * sc.control_period_s;
        // The states the f64 closed loop visits.
        let mut link = InProcess::<f64>::new(&sc).map_err(|e| e.to_string())?;
        let mut rec = Rec { n: steps, samples: Vec::with_capacity(steps) };
        sim::run(&sc, &mut link, &mut rec, MissPolicy::default(), &sim::no_clock).map_err(|e| e.to_string())?;
        if rec.samples.len() != steps {
            return Err(format!("{}: recorded {} samples, wanted {steps}", m.id(), rec.samples.len()));
        }
        // The configuration travels as bytes; the host decodes it the same way the MCU does.
        let cfg = sc.controller_config();
        let cbytes = cfg.to_frame(0x0D1_0000 + m.code() as u64).to_bytes();
        let cfg_rt = Config::<f64>::from_frame(&ConfigFrame::from_bytes(&cbytes)).map_err(|e| format!("config frame refused on the host: {e}"))?;
        if cfg_rt != cfg {
            return Err(format!("{}: the configuration changed in a frame round trip", m.id()));
        }
        let states: Vec<StateFrame> = rec.samples.iter().map(|s| StateFrame::from_bytes(&StateFrame::new(s.k, s.eta, s.nu).to_bytes())).collect();
        let (expected64, outs64) = replay_host::<f64>(&cfg_rt, &states)?;
        for (s, o) in rec.samples.iter().zip(&outs64) {
            if s.missed || s.u != o.u || s.status != o.status || s.z2hat != o.z2hat {
                return Err(format!("{}: the f64 replay differs from the closed loop at k = {}", m.id(), s.k));
            }
        }
        let (expected32, _) = replay_host::<f32>(&cfg_rt, &states)?;
        bytes.extend_from_slice(&cbytes);
        for st in &states {
            bytes.extend_from_slice(&st.to_bytes());
        }
        bytes.extend_from_slice(&expected32);
        bytes.extend_from_slice(&expected64);
        methods.push(MethodRecording { method: m, expected32, expected64 });
    }
    if bytes.len() > REPLAY_REGION_BYTES {
        let per_step = (bytes.len() - HEADER_BYTES) / steps;
        return Err(format!(
            "--steps {steps}: the recording would take {} B, more than the firmware's {REPLAY_REGION_BYTES} B REPLAY region (memory.x); at most {} steps",
            bytes.len(),
            (REPLAY_REGION_BYTES - HEADER_BYTES - Method::ALL.len() * CONFIG_BYTES) / per_step
        ));
    }
    Ok(Recording { steps, bytes, methods })
}

/// `controller/firmware/budgets.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budgets {
    /// Budgets of the production build: the controller in f32 on the Cortex-M4F.
    pub m4f_f32: BudgetM4f,
    /// Largest |u_MCU − u_host| (N) accepted in any build; 0 means bit-exact
    /// (every output, `u`, `ẑ2` and status, has the host's bits).
    pub max_abs_diff_vs_host_n: f64,
}

/// Budgets of `fw-f32` on the Cortex-M4F.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BudgetM4f {
    /// Flash of the firmware proper (recording excluded), bytes.
    pub flash_bytes: u64,
    /// Stack high-water mark, bytes.
    pub stack_bytes: u64,
    /// Max instructions of one controller step, per method id.
    pub instructions_per_step_max: BTreeMap<String, f64>,
}

/// Reads the budget file.
pub fn load_budgets(fw: &Path) -> Result<Budgets, String> {
    let p = fw.join("budgets.toml");
    let text = std::fs::read_to_string(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    let b: Budgets = toml::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?;
    for k in b.m4f_f32.instructions_per_step_max.keys() {
        if Method::from_id(k).is_none() {
            return Err(format!("{}: m4f_f32.instructions_per_step_max: unknown method `{k}`", p.display()));
        }
    }
    Ok(b)
}

/// A firmware build variant.
#[derive(Clone, Copy, Debug)]
struct Variant {
    key: &'static str,
    label: &'static str,
    bin: &'static str,
    m7: bool,
}

const VARIANTS: [Variant; 4] = [
    Variant { key: "f32_m4f", label: "f32, Cortex-M4F (FPv4-SP)", bin: "fw-f32", m7: false },
    Variant { key: "f64_m4f", label: "f64, Cortex-M4F (soft-float)", bin: "fw-f64", m7: false },
    Variant { key: "f64_m7", label: "f64, Cortex-M7 (DP FPU)", bin: "fw-f64", m7: true },
    Variant { key: "f32_m7", label: "f32, Cortex-M7 (DP FPU build)", bin: "fw-f32", m7: true },
];

/// What one firmware run reported for one method.
#[derive(Clone, Debug, Default)]
pub struct MethodRun {
    /// Steps run.
    pub steps: usize,
    /// Mean instructions per step.
    pub insns_mean: f64,
    /// Max instructions of a step.
    pub insns_max: f64,
    /// Min instructions of a step.
    pub insns_min: f64,
    /// Sum of DWT CYCCNT deltas over the steps.
    pub cyccnt_sum: u64,
    /// Stack high-water mark from the reset stack pointer (the larger of the two below).
    pub stack_bytes: u64,
    /// High-water while decoding and validating the configuration frame and building the controller.
    pub config_stack_bytes: u64,
    /// High-water while replaying (the control loop).
    pub loop_stack_bytes: u64,
    /// Stack used below the replay loop's frame (the step itself).
    pub step_stack_bytes: u64,
    /// max |Δu| vs the host (N).
    pub max_abs_diff_u: f64,
    /// max |Δẑ2| vs the host.
    pub max_abs_diff_z2: f64,
    /// Outputs whose bits differ from the host's.
    pub mismatches: u64,
    /// Status words that differ.
    pub status_mismatches: u64,
    /// FNV-1a of every output record equals the host's.
    pub hash_equal: bool,
}

/// One firmware ELF's sizes (llvm-size -A).
#[derive(Clone, Copy, Debug, Default)]
pub struct Sizes {
    /// `.vector_table + .text + .rodata + .data` (+ `.gnu.sgstubs`): flash of the firmware proper.
    pub flash: u64,
    /// `.data + .bss + .uninit`: static RAM (the stack is reported apart).
    pub ram: u64,
    /// `.replay`: the embedded recording (test data, own region, not flash).
    pub replay: u64,
}

/// One variant's run.
#[derive(Clone, Debug)]
pub struct VariantRun {
    /// Sizes.
    pub sizes: Sizes,
    /// Measured instructions per SysTick tick.
    pub insns_per_tick: f64,
    /// DWT CYCCNT delta over the calibration loop (0: not modelled).
    pub cyccnt_calib: u64,
    /// `size_of::<Controller<T>>()` on the target.
    pub controller_bytes: u64,
    /// Per method id.
    pub methods: BTreeMap<String, MethodRun>,
    /// QEMU wall time (s).
    pub wall_s: f64,
    /// QEMU machine.
    pub machine: &'static str,
}

fn tool_missing(what: &str, how: &str) -> String {
    format!("{what}\n  install: {how}")
}

struct Tools {
    llvm_size: PathBuf,
    qemu_version: String,
}

fn preflight() -> Result<Tools, String> {
    let qemu = Command::new(QEMU).arg("--version").output();
    let qemu_version = match qemu {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).lines().next().unwrap_or("").to_string(),
        _ => {
            return Err(tool_missing(
                &format!("{QEMU} not found (needed to run the firmware)"),
                "apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends qemu-system-arm",
            ))
        }
    };
    if Command::new("timeout").arg("--version").stdout(Stdio::null()).status().map(|s| !s.success()).unwrap_or(true) {
        return Err(tool_missing("`timeout` not found", "apt-get install -y coreutils"));
    }
    let o = Command::new("rustc").args(["--print", "sysroot"]).current_dir(FIRMWARE_DIR).output().map_err(|e| format!("cannot run rustc: {e}"))?;
    let sysroot = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
    if !sysroot.join("lib/rustlib").join(THUMB).join("lib").is_dir() {
        return Err(tool_missing(
            &format!("the Rust target {THUMB} is not installed ({} has no rust-std for it)", sysroot.display()),
            &format!("rustup target add {THUMB}"),
        ));
    }
    let vv = Command::new("rustc").arg("-vV").output().map_err(|e| format!("cannot run rustc: {e}"))?;
    let vv = String::from_utf8_lossy(&vv.stdout).to_string();
    let host = vv.lines().find_map(|l| l.strip_prefix("host: ")).unwrap_or("x86_64-unknown-linux-gnu").trim().to_string();
    let llvm_size = sysroot.join("lib/rustlib").join(host).join("bin/llvm-size");
    if !llvm_size.is_file() {
        return Err(tool_missing("llvm-size not found (rustup component llvm-tools)", "rustup component add llvm-tools"));
    }
    Ok(Tools { llvm_size, qemu_version })
}

/// Writes `bytes` to `path` unless it already holds them (so an unchanged
/// recording does not rebuild the firmware).
fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<bool, String> {
    if std::fs::read(path).ok().as_deref() == Some(bytes) {
        return Ok(false);
    }
    std::fs::create_dir_all(path.parent().unwrap()).map_err(|e| format!("cannot create {}: {e}", path.parent().unwrap().display()))?;
    std::fs::write(path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(true)
}

/// Where each build's ELFs are copied: both builds share `target/` (one set
/// of host tools and build scripts; cargo keeps the two RUSTFLAGS variants of
/// every dependency apart), but their binaries land on the same path.
fn elf_dir(fw: &Path, m7: bool) -> PathBuf {
    fw.join("target/mcu").join(if m7 { "cortex-m7" } else { "cortex-m4f" })
}

fn build(fw: &Path, replay: &Path, m7: bool) -> Result<(), String> {
    let mut c = Command::new("cargo");
    c.current_dir(fw)
        .args(["build", "--release", "--bins", "--target", THUMB, "--target-dir"])
        .arg(fw.join("target"))
        .env("FW_REPLAY", replay)
        // Host settings must not leak into the cross build.
        .env_remove("CARGO_TARGET_DIR")
        .env_remove("CARGO_BUILD_TARGET_DIR")
        .env_remove("CARGO_BUILD_TARGET")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("CARGO_BUILD_RUSTFLAGS")
        .env_remove("RUSTFLAGS")
        .stdin(Stdio::null())
        .stdout(Stdio::from(std::io::stderr()));
    if m7 {
        // RUSTFLAGS replaces the config's rustflags: repeat the linker script.
        c.env("RUSTFLAGS", "-C link-arg=-Tlink.x -C target-cpu=cortex-m7");
    }
    let what = if m7 { "firmware build (-C target-cpu=cortex-m7)" } else { "firmware build" };
    eprintln!("mcu: {what}: cargo build --release in {}", fw.display());
    let st = c.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if !st.success() {
        return Err(format!("{what} failed ({st})"));
    }
    let dir = elf_dir(fw, m7);
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    for bin in ["fw-f32", "fw-f64"] {
        let from = fw.join("target").join(THUMB).join("release").join(bin);
        std::fs::copy(&from, dir.join(bin)).map_err(|e| format!("cannot copy {}: {e}", from.display()))?;
    }
    Ok(())
}

fn elf(fw: &Path, v: &Variant) -> PathBuf {
    elf_dir(fw, v.m7).join(v.bin)
}

/// Flash/RAM/recording sizes of an ELF from `llvm-size -A -d`.
fn sizes(llvm_size: &Path, elf: &Path) -> Result<Sizes, String> {
    let o = Command::new(llvm_size).args(["-A", "-d"]).arg(elf).output().map_err(|e| format!("cannot run llvm-size: {e}"))?;
    if !o.status.success() {
        return Err(format!("llvm-size {}: {}", elf.display(), String::from_utf8_lossy(&o.stderr)));
    }
    let mut s = Sizes::default();
    for line in String::from_utf8_lossy(&o.stdout).lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 3 {
            continue;
        }
        let Ok(n) = f[1].parse::<u64>() else { continue };
        match f[0] {
            ".vector_table" | ".text" | ".rodata" | ".gnu.sgstubs" => s.flash += n,
            ".data" => {
                s.flash += n;
                s.ram += n;
            }
            ".bss" | ".uninit" => s.ram += n,
            ".replay" => s.replay += n,
            name if name.starts_with(".debug") || matches!(name, ".comment" | ".ARM.attributes" | ".symtab" | ".strtab" | ".shstrtab" | "Total") => {}
            name if n > 0 => return Err(format!("llvm-size {}: unexpected section {name} ({n} bytes): classify it in plant-sim/src/mcu.rs", elf.display())),
            _ => {}
        }
    }
    Ok(s)
}

fn kv(line: &str) -> BTreeMap<&str, &str> {
    line.split_whitespace().filter_map(|w| w.split_once('=')).collect()
}

fn num<T: std::str::FromStr>(m: &BTreeMap<&str, &str>, k: &str, line: &str) -> Result<T, String> {
    let v = m.get(k).ok_or_else(|| format!("firmware output: no `{k}` in `{line}`"))?;
    v.parse().map_err(|_| format!("firmware output: bad `{k}={v}`"))
}

fn hex(m: &BTreeMap<&str, &str>, k: &str, line: &str) -> Result<u64, String> {
    let v = m.get(k).ok_or_else(|| format!("firmware output: no `{k}` in `{line}`"))?;
    u64::from_str_radix(v.trim_start_matches("0x"), 16).map_err(|_| format!("firmware output: bad `{k}={v}`"))
}

fn fnv(bytes: &[u8]) -> u64 {
    let mut h = Fnv::default();
    h.bytes(bytes);
    h.0
}

fn run_qemu(fw: &Path, v: &Variant, rec: &Recording, tools: &Tools) -> Result<VariantRun, String> {
    let elf = elf(fw, v);
    let sizes = sizes(&tools.llvm_size, &elf)?;
    let (machine, cpu) = if v.m7 { ("mps2-an500", "cortex-m7") } else { ("mps2-an386", "cortex-m4") };
    let mut c = Command::new("timeout");
    c.args(["--kill-after=5", &QEMU_TIMEOUT_S.to_string(), QEMU, "-machine", machine, "-cpu", cpu])
        .args(["-nographic", "-monitor", "none", "-serial", "none", "-semihosting-config", "enable=on,target=native"])
        .args(["-icount", "shift=0,align=off,sleep=off", "-kernel"])
        .arg(&elf)
        .stdin(Stdio::null());
    eprintln!(
        "mcu: {}: timeout {QEMU_TIMEOUT_S} {QEMU} -machine {machine} -cpu {cpu} -icount shift=0,align=off,sleep=off … -kernel {}",
        v.label,
        elf.display()
    );
    let t0 = Instant::now();
    let o = c.output().map_err(|e| format!("cannot run timeout/{QEMU}: {e}"))?;
    let wall_s = t0.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    if !o.status.success() {
        let why = match o.status.code() {
            Some(124) | Some(137) => format!("timed out after {QEMU_TIMEOUT_S} s (a fault loop?)"),
            Some(1) => "the firmware failed (panic or fault)".to_string(),
            _ => format!("{}", o.status),
        };
        return Err(format!("{} on {machine}: {why}\n--- firmware output ---\n{stdout}{stderr}", v.label));
    }
    if !stdout.lines().any(|l| l.trim() == "done") {
        return Err(format!("{} on {machine}: the firmware did not finish\n{stdout}{stderr}", v.label));
    }
    let mut insns_per_tick = 0.0;
    let mut cyccnt_calib = 0;
    let mut controller_bytes = 0;
    let mut methods = BTreeMap::new();
    for line in stdout.lines() {
        let m = kv(line);
        if line.starts_with("odin-fw ") {
            controller_bytes = num(&m, "controller_bytes", line)?;
        } else if line.starts_with("calib ") {
            let insns: f64 = num(&m, "insns", line)?;
            let ticks: f64 = num(&m, "ticks", line)?;
            if ticks <= 0.0 {
                return Err(format!("SysTick did not advance over the calibration loop: `{line}`"));
            }
            insns_per_tick = insns / ticks;
            cyccnt_calib = num(&m, "cyccnt", line)?;
        } else if line.starts_with("method=") {
            let id: String = num(&m, "method", line)?;
            let method = Method::from_id(&id).ok_or_else(|| format!("firmware output: unknown method {id}"))?;
            let mr = rec.methods.iter().find(|r| r.method == method).ok_or("firmware ran a method the host did not record")?;
            let expected = if v.bin == "fw-f32" { &mr.expected32 } else { &mr.expected64 };
            let steps: usize = num(&m, "steps", line)?;
            let tick = insns_per_tick;
            methods.insert(
                id,
                MethodRun {
                    steps,
                    insns_mean: num::<f64>(&m, "ticks_sum", line)? * tick / steps as f64,
                    insns_max: num::<f64>(&m, "ticks_max", line)? * tick,
                    insns_min: num::<f64>(&m, "ticks_min", line)? * tick,
                    cyccnt_sum: num(&m, "cyccnt_sum", line)?,
                    stack_bytes: num(&m, "stack_total", line)?,
                    config_stack_bytes: num(&m, "stack_config", line)?,
                    loop_stack_bytes: num(&m, "stack_loop", line)?,
                    step_stack_bytes: num(&m, "stack_step", line)?,
                    max_abs_diff_u: f64::from_bits(hex(&m, "u_maxdiff_bits", line)?),
                    max_abs_diff_z2: f64::from_bits(hex(&m, "z2_maxdiff_bits", line)?),
                    mismatches: num::<u64>(&m, "u_mismatch", line)? + num::<u64>(&m, "z2_mismatch", line)?,
                    status_mismatches: num(&m, "status_mismatch", line)?,
                    hash_equal: hex(&m, "out_fnv", line)? == fnv(expected),
                },
            );
        }
    }
    if methods.len() != Method::ALL.len() {
        return Err(format!("{}: the firmware reported {} methods, expected {}\n{stdout}", v.label, methods.len(), Method::ALL.len()));
    }
    for (id, r) in &methods {
        if r.steps != rec.steps {
            return Err(format!("{} {id}: ran {} steps, recorded {}", v.label, r.steps, rec.steps));
        }
    }
    Ok(VariantRun { sizes, insns_per_tick, cyccnt_calib, controller_bytes, methods, wall_s, machine })
}

/// The whole `plant-sim mcu` run.
pub struct McuReport {
    /// Steps per method.
    pub steps: usize,
    /// Per variant key (`f32_m4f`, `f64_m4f`, `f64_m7`, `f32_m7`).
    pub variants: BTreeMap<&'static str, VariantRun>,
    /// Budget and host-comparison violations (empty: all good).
    pub violations: Vec<String>,
    /// QEMU version line.
    pub qemu_version: String,
    /// Seconds spent building the firmware.
    pub build_s: f64,
}

/// Records, builds, runs, compares, checks budgets.
pub fn measure(steps: usize) -> Result<McuReport, String> {
    let tools = preflight()?;
    let fw = PathBuf::from(FIRMWARE_DIR);
    let fw = fw.canonicalize().map_err(|e| format!("firmware crate {}: {e}", fw.display()))?;
    let budgets = load_budgets(&fw)?;

    let t = Instant::now();
    let rec = record(steps)?;
    let replay = fw.join("target/replay/case1.bin");
    let changed = write_if_changed(&replay, &rec.bytes)?;
    eprintln!(
        "mcu: recorded Case 1, {} methods × {steps} samples, {} bytes → {}{} ({:.1} s)",
        rec.methods.len(),
        rec.bytes.len(),
        replay.display(),
        if changed { "" } else { " (unchanged)" },
        t.elapsed().as_secs_f64()
    );

    let t = Instant::now();
    build(&fw, &replay, false)?;
    build(&fw, &replay, true)?;
    let build_s = t.elapsed().as_secs_f64();

    let mut variants = BTreeMap::new();
    for v in VARIANTS {
        variants.insert(v.key, run_qemu(&fw, &v, &rec, &tools)?);
    }

    let mut violations = Vec::new();
    let tol = budgets.max_abs_diff_vs_host_n;
    for v in VARIANTS {
        let r = &variants[v.key];
        if (r.insns_per_tick - 40.0).abs() > 1e-9 {
            violations.push(format!("{}: SysTick counted {} instructions per tick, expected 40 under -icount shift=0 on mps2", v.label, r.insns_per_tick));
        }
        for (id, m) in &r.methods {
            let exact = m.hash_equal && m.mismatches == 0 && m.status_mismatches == 0;
            let ok = if tol == 0.0 { exact } else { m.max_abs_diff_u <= tol && m.status_mismatches == 0 };
            if !ok {
                violations.push(format!(
                    "{} {id}: commands differ from the host's f{} controller: max |Δu| = {:e} N (tolerance {tol:e}), {} outputs and {} status words differ",
                    v.label,
                    if v.bin == "fw-f32" { 32 } else { 64 },
                    m.max_abs_diff_u,
                    m.mismatches,
                    m.status_mismatches
                ));
            }
        }
    }
    let prod = &variants["f32_m4f"];
    let b = &budgets.m4f_f32;
    if prod.sizes.flash > b.flash_bytes {
        violations.push(format!("flash {} B > budget {} B (fw-f32, Cortex-M4F)", prod.sizes.flash, b.flash_bytes));
    }
    for (id, m) in &prod.methods {
        if m.stack_bytes > b.stack_bytes {
            violations.push(format!("{id}: stack {} B > budget {} B (fw-f32, Cortex-M4F)", m.stack_bytes, b.stack_bytes));
        }
        if let Some(&lim) = b.instructions_per_step_max.get(id) {
            if m.insns_max > lim {
                violations.push(format!("{id}: {} instructions in the longest f32 step > budget {lim} (Cortex-M4F)", m.insns_max));
            }
        }
    }
    Ok(McuReport { steps, variants, violations, qemu_version: tools.qemu_version, build_s })
}

fn variant_json(r: &VariantRun, id: &str) -> Value {
    let m = &r.methods[id];
    json!({
        "instructions_per_step_mean": m.insns_mean,
        "instructions_per_step_max": m.insns_max,
        "instructions_per_step_min": m.insns_min,
        "stack_bytes": m.stack_bytes,
        "stack_config_bytes": m.config_stack_bytes,
        "stack_loop_bytes": m.loop_stack_bytes,
        "step_stack_bytes": m.step_stack_bytes,
        "flash_bytes": r.sizes.flash,
        "ram_bytes": r.sizes.ram,
        "steps": m.steps,
        "max_abs_diff_vs_host_n": m.max_abs_diff_u,
        "max_abs_diff_vs_host_z2hat": m.max_abs_diff_z2,
        "bit_exact_vs_host": m.hash_equal && m.mismatches == 0 && m.status_mismatches == 0,
        "qemu_machine": r.machine,
        "dwt_cyccnt_sum": m.cyccnt_sum,
    })
}

/// The `--json` object: one key per method; the top-level fields are the
/// production build (controller in f32 on the Cortex-M4F), the other builds
/// are nested (`f64_m4f`, `f64_m7`, `f32_m7`).
pub fn to_json(r: &McuReport) -> Value {
    let mut top = Map::new();
    let prod = &r.variants["f32_m4f"];
    for m in Method::ALL {
        let id = m.id();
        let Value::Object(mut o) = variant_json(prod, id) else { unreachable!() };
        for v in VARIANTS.iter().skip(1) {
            o.insert(v.key.into(), variant_json(&r.variants[v.key], id));
        }
        o.insert("replay_bytes".into(), json!(prod.sizes.replay));
        o.insert("controller_struct_bytes".into(), json!(prod.controller_bytes));
        o.insert("instructions_per_systick_tick".into(), json!(prod.insns_per_tick));
        o.insert("dwt_cyccnt_modelled".into(), json!(prod.cyccnt_calib != 0));
        o.insert("budget_ok".into(), json!(r.violations.is_empty()));
        top.insert(id.into(), Value::Object(o));
    }
    Value::Object(top)
}

fn thousands(x: f64) -> String {
    let n = x.round() as i64;
    let s = n.abs().to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    if n < 0 {
        format!("-{out}")
    } else {
        out
    }
}

/// The human-readable table.
pub fn to_table(r: &McuReport) -> String {
    let prod = &r.variants["f32_m4f"];
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Controller step on a microcontroller: Case 1, first {} control samples ({:.1} s) of each method's f64 closed loop, replayed in firmware.",
        r.steps,
        r.steps as f64 * 0.01
    );
    let _ = writeln!(s, "{} with -icount shift=0: SysTick counted {} instructions per tick (measured).", r.qemu_version, prod.insns_per_tick);
    if prod.cyccnt_calib == 0 {
        let _ = writeln!(s, "DWT CYCCNT read 0: QEMU does not model it, so costs are instruction counts (IPC = 1), not cycles.");
    } else {
        let _ = writeln!(s, "DWT CYCCNT counted {} cycles over the 200,000-instruction calibration loop.", prod.cyccnt_calib);
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "| method | build | instructions/step mean | max | stack (B) | of which step (B) | flash (B) | static RAM (B) | max abs diff u vs host (N) | bit-exact |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|---|");
    for m in Method::ALL {
        for v in VARIANTS {
            let vr = &r.variants[v.key];
            let x = &vr.methods[m.id()];
            let exact = x.hash_equal && x.mismatches == 0 && x.status_mismatches == 0;
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                m.id(),
                v.label,
                thousands(x.insns_mean),
                thousands(x.insns_max),
                thousands(x.stack_bytes as f64),
                thousands(x.step_stack_bytes as f64),
                thousands(vr.sizes.flash as f64),
                thousands(vr.sizes.ram as f64),
                x.max_abs_diff_u,
                if exact { "yes" } else { "no" }
            );
        }
    }
    let _ = writeln!(s);
    let f64m4 = &r.variants["f64_m4f"];
    let f64m7 = &r.variants["f64_m7"];
    let id = Method::FtesoFtcPam.id();
    let _ = writeln!(
        s,
        "f64/f32 cost ({id}, mean): Cortex-M4F {:.1}×, Cortex-M7 DP FPU {:.2}×.",
        f64m4.methods[id].insns_mean / prod.methods[id].insns_mean,
        f64m7.methods[id].insns_mean / r.variants["f32_m7"].methods[id].insns_mean
    );
    let _ = writeln!(
        s,
        "Flash is the firmware proper (.vector_table+.text+.rodata+.data); the embedded recording ({} B, section .replay) sits in its own region.\nStatic RAM (.data+.bss) is mostly the controller state (Controller<f32>: {} B), kept in a static as a firmware would.",
        prod.sizes.replay, prod.controller_bytes
    );
    let pm = &prod.methods[id];
    let _ = writeln!(
        s,
        "Stack: high-water mark from the reset stack pointer (stack painting), the larger of decoding+validating the config frame and building the controller ({} B, {id}, f32 M4F) and the control loop ({} B); the step itself uses the column \"of which step\" below the loop's frame.",
        pm.config_stack_bytes, pm.loop_stack_bytes
    );
    let _ = writeln!(s, "QEMU wall time: {}.", VARIANTS.iter().map(|v| format!("{} {:.2} s", v.key, r.variants[v.key].wall_s)).collect::<Vec<_>>().join(", "));
    if r.violations.is_empty() {
        let _ = writeln!(s, "Budgets (controller/firmware/budgets.toml) and host comparison: all met.");
    } else {
        let _ = writeln!(s, "VIOLATIONS:");
        for v in &r.violations {
            let _ = writeln!(s, "  - {v}");
        }
    }
    s
}

/// `plant-sim mcu [--json] [--steps N]`: prints the table (or the JSON
/// object); fails when a tool is missing, the firmware fails, its commands
/// differ from the host's, or a budget is exceeded.
pub fn cmd(json_out: bool, steps: usize) -> Result<(), String> {
    let r = measure(steps)?;
    if json_out {
        println!("{}", serde_json::to_string(&to_json(&r)).unwrap());
    } else {
        print!("{}", to_table(&r));
    }
    if r.violations.is_empty() {
        Ok(())
    } else {
        Err(format!("mcu: {} check(s) failed:\n  - {}", r.violations.len(), r.violations.join("\n  - ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recording_layout_and_host_replay() {
        let r = record(20).unwrap();
        assert_eq!(&r.bytes[..8], b"ODINRPL1");
        let per_method = CONFIG_BYTES + 20 * (STATE_BYTES + OUT32 + OUT64);
        assert_eq!(r.bytes.len(), HEADER_BYTES + 3 * per_method);
        for (i, m) in r.methods.iter().enumerate() {
            assert_eq!(m.method, Method::ALL[i]);
            assert_eq!(m.expected32.len(), 20 * OUT32);
            assert_eq!(m.expected64.len(), 20 * OUT64);
            // The embedded configuration is the method's, and it validates.
            let at = HEADER_BYTES + i * per_method;
            let cf: &[u8; CONFIG_BYTES] = r.bytes[at..at + CONFIG_BYTES].try_into().unwrap();
            assert_eq!(Config::<f64>::from_frame(&ConfigFrame::from_bytes(cf)).unwrap().method, m.method);
            // The expected outputs sit where the firmware reads them.
            let out32 = at + CONFIG_BYTES + 20 * STATE_BYTES;
            assert_eq!(&r.bytes[out32..out32 + 20 * OUT32], &m.expected32[..]);
            assert_eq!(&r.bytes[out32 + 20 * OUT32..at + per_method], &m.expected64[..]);
        }
        assert!(record(0).is_err());
        assert!(record(3000).err().unwrap().contains("REPLAY region"));
    }

    #[test]
    fn committed_budgets_parse() {
        let b = load_budgets(Path::new(FIRMWARE_DIR)).unwrap();
        assert_eq!(b.m4f_f32.instructions_per_step_max["fteso-ftc-pam"], 12000.0);
        assert!(b.m4f_f32.stack_bytes <= 16 * 1024 && b.m4f_f32.flash_bytes <= 128 * 1024);
    }

    #[test]
    fn firmware_lines_parse() {
        let m = kv("method=li2019 steps=3 ticks_sum=120 u_maxdiff_bits=0x0000000000000000");
        assert_eq!(num::<usize>(&m, "steps", "").unwrap(), 3);
        assert_eq!(hex(&m, "u_maxdiff_bits", "").unwrap(), 0);
        assert!(num::<u64>(&m, "absent", "").is_err());
        assert_eq!(thousands(1234567.4), "1,234,567");
        assert_eq!(thousands(999.0), "999");
    }
}
