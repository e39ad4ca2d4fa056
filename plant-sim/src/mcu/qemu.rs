//! **QEMU**: the tools a run needs (said plainly when one is missing), one
//! firmware run under `qemu-system-arm` inside `timeout`, and the parsing of
//! the firmware's `key=value` lines.

use super::record::Recording;
use super::{build, Precision, Target, Variant, TARGETS};
use controller::Method;
use shared::frame::Fnv;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// The emulator.
pub const QEMU: &str = "qemu-system-arm";
/// Wall-clock bound for one QEMU run (a fault handler can loop forever).
pub const QEMU_TIMEOUT_S: u64 = 300;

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

impl MethodRun {
    /// Every output (u, ẑ2, status) has the host's bits.
    pub fn bit_exact(&self) -> bool {
        self.hash_equal && self.mismatches == 0 && self.status_mismatches == 0
    }
}

/// One variant's run.
#[derive(Clone, Debug)]
pub struct VariantRun {
    /// Sizes.
    pub sizes: build::Sizes,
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

/// The tools found by [`preflight`].
pub struct Tools {
    /// `llvm-size` of the toolchain.
    pub llvm_size: PathBuf,
    /// `qemu-system-arm --version`'s first line.
    pub qemu_version: String,
}

/// QEMU, `timeout`, the rust-std of every target of the table, llvm-size.
pub fn preflight(fw: &Path) -> Result<Tools, String> {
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
    let o = Command::new("rustc").args(["--print", "sysroot"]).current_dir(fw).output().map_err(|e| format!("cannot run rustc: {e}"))?;
    let sysroot = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
    for t in &TARGETS {
        if !sysroot.join("lib/rustlib").join(t.triple).join("lib").is_dir() {
            return Err(tool_missing(
                &format!("the Rust target {} ({}) is not installed ({} has no rust-std for it)", t.triple, t.name, sysroot.display()),
                &format!("rustup target add {}", t.triple),
            ));
        }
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

/// The QEMU command line of target `t` for the replay firmware `elf`
/// (semihosting output, no UART, instructions counted exactly).
pub fn command(t: &Target, elf: &Path) -> Command {
    let mut c = Command::new("timeout");
    c.args(["--kill-after=5", &QEMU_TIMEOUT_S.to_string(), QEMU, "-machine", t.qemu_machine, "-cpu", t.qemu_cpu])
        .args(["-nographic", "-monitor", "none", "-serial", "none", "-semihosting-config", "enable=on,target=native"])
        .args(["-icount", "shift=0,align=off,sleep=off", "-kernel"])
        .arg(elf)
        .stdin(Stdio::null());
    c
}

pub(crate) fn kv(line: &str) -> BTreeMap<&str, &str> {
    line.split_whitespace().filter_map(|w| w.split_once('=')).collect()
}

pub(crate) fn num<T: std::str::FromStr>(m: &BTreeMap<&str, &str>, k: &str, line: &str) -> Result<T, String> {
    let v = m.get(k).ok_or_else(|| format!("firmware output: no `{k}` in `{line}`"))?;
    v.parse().map_err(|_| format!("firmware output: bad `{k}={v}`"))
}

pub(crate) fn hex(m: &BTreeMap<&str, &str>, k: &str, line: &str) -> Result<u64, String> {
    let v = m.get(k).ok_or_else(|| format!("firmware output: no `{k}` in `{line}`"))?;
    u64::from_str_radix(v.trim_start_matches("0x"), 16).map_err(|_| format!("firmware output: bad `{k}={v}`"))
}

fn fnv(bytes: &[u8]) -> u64 {
    let mut h = Fnv::default();
    h.bytes(bytes);
    h.0
}

/// Runs variant `v` under QEMU and parses what its firmware reported.
pub fn run(v: &Variant, rec: &Recording, tools: &Tools) -> Result<VariantRun, String> {
    let t = v.target;
    let label = v.label();
    let elf = build::elf_dir(t).join(v.bin());
    let sizes = build::sizes(&tools.llvm_size, &elf)?;
    let machine = t.qemu_machine;
    let mut c = command(t, &elf);
    eprintln!(
        "mcu: {}: timeout {QEMU_TIMEOUT_S} {QEMU} -machine {machine} -cpu {} -icount shift=0,align=off,sleep=off … -kernel {}",
        label,
        t.qemu_cpu,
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
        return Err(format!("{label} on {machine}: {why}\n--- firmware output ---\n{stdout}{stderr}"));
    }
    if !stdout.lines().any(|l| l.trim() == "done") {
        return Err(format!("{label} on {machine}: the firmware did not finish\n{stdout}{stderr}"));
    }
    let (insns_per_tick, cyccnt_calib, controller_bytes, methods) = parse_output(&stdout, v, rec)?;
    if methods.len() != Method::ALL.len() {
        return Err(format!("{label}: the firmware reported {} methods, expected {}\n{stdout}", methods.len(), Method::ALL.len()));
    }
    for (id, r) in &methods {
        if r.steps != rec.steps {
            return Err(format!("{label} {id}: ran {} steps, recorded {}", r.steps, rec.steps));
        }
    }
    Ok(VariantRun { sizes, insns_per_tick, cyccnt_calib, controller_bytes, methods, wall_s, machine })
}

type Parsed = (f64, u64, u64, BTreeMap<String, MethodRun>);

fn parse_output(stdout: &str, v: &Variant, rec: &Recording) -> Result<Parsed, String> {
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
            let expected = match v.precision {
                Precision::F32 => &mr.expected32,
                Precision::F64 => &mr.expected64,
            };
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
    Ok((insns_per_tick, cyccnt_calib, controller_bytes, methods))
}
