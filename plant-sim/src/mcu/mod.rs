//! `plant-sim mcu`: the controller on a Cortex-M under QEMU, checked against
//! the host and measured.
//!
//! 1. **Records** ([`record`]) the first `steps` control samples of Case 1
//!    for each method: the state frames its f64 closed loop visits, the
//!    configuration as a [`shared::frame::ConfigFrame`] (bytes), and what the
//!    host's controller answers on those frames in f32 and in f64 (the f64
//!    answers are checked to be the closed loop's own commands, so the replay
//!    is faithful). The layout is [`shared::replay`], which the firmware reads.
//! 2. **Builds** ([`build`]) the firmware in `controller/firmware` (which
//!    embeds the recording) for every [`Target`] of [`TARGETS`]: `fw-f32` and
//!    `fw-f64`, under the workspace's `target/firmware/`.
//! 3. **Runs** them ([`qemu`]) under `qemu-system-arm` with
//!    `-icount shift=0,align=off,sleep=off`, inside `timeout`. Under icount
//!    one instruction is 1 ns of virtual time, so SysTick (25 MHz) counts
//!    exactly 40 instructions a tick (the firmware measures this on a loop of
//!    known length). These are instruction counts, not cycles: QEMU does not
//!    model DWT CYCCNT (it reads 0) nor pipeline or memory timing.
//! 4. **Compares** the firmware's commands with the host's (bit for bit, via
//!    a hash of every output and a max |Δu|), reads flash/RAM from `llvm-size`
//!    and the stack high-water mark from the firmware's stack painting, and
//!    **enforces** `controller/firmware/budgets.toml` ([`budgets`]); the
//!    table and JSON are [`report`]'s.
//!
//! Everything it prints is measured in that run; nothing is stored.

pub mod budgets;
pub mod build;
pub mod qemu;
pub mod record;
pub mod report;

pub use budgets::{load_budgets, BudgetM4f, Budgets};
pub use build::Sizes;
pub use qemu::{MethodRun, VariantRun};
pub use record::{record, MethodRecording, Recording};
pub use report::{to_json, to_table};

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// The firmware crate, located from this crate at compile time.
pub const FIRMWARE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../controller/firmware");

/// Default number of control samples replayed per method: 10 s of Case 1,
/// i.e. 5 s with `k1 = a` and 5 s into the PAM ramp (t1 = 5 s), where the
/// PAM step is at its most expensive (it evaluates both `a v` and `b v`).
/// The recording (3 × 1000 × 296 B ≈ 0.9 MB) goes to its own 2 MiB region,
/// and the slowest run (f64 soft-float) stays at a few seconds of QEMU.
pub const DEFAULT_STEPS: usize = 1000;

/// A microcontroller the firmware is built for and run on: everything that
/// differs between them. A new MCU is one row of [`TARGETS`] (plus, for a
/// board QEMU does not model as mps2, a board file in
/// `controller/firmware/src/board/` and a `memory.x`: see the firmware
/// README, "Another board").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Target {
    /// Directory name of its ELFs (`target/firmware/mcu/<key>/`).
    pub key: &'static str,
    /// What the reports call it.
    pub name: &'static str,
    /// The Rust target triple (`rustup target add` it).
    pub triple: &'static str,
    /// Extra rustflags after the linker script (`""`: the firmware's
    /// `.cargo/config.toml` as it is).
    pub rustflags: &'static str,
    /// `qemu-system-arm -machine`.
    pub qemu_machine: &'static str,
    /// `qemu-system-arm -cpu`.
    pub qemu_cpu: &'static str,
    /// The board module of the firmware (`odin_fw::board::<board>`).
    pub board: &'static str,
}

/// Every MCU `plant-sim mcu` builds and runs (and the serial firmware's, the first).
pub const TARGETS: [Target; 2] = [
    Target {
        key: "cortex-m4f",
        name: "Cortex-M4F",
        triple: "thumbv7em-none-eabihf",
        rustflags: "",
        qemu_machine: "mps2-an386",
        qemu_cpu: "cortex-m4",
        board: "mps2",
    },
    Target {
        key: "cortex-m7",
        name: "Cortex-M7",
        triple: "thumbv7em-none-eabihf",
        rustflags: "-C target-cpu=cortex-m7",
        qemu_machine: "mps2-an500",
        qemu_cpu: "cortex-m7",
        board: "mps2",
    },
];

/// The production target: the Cortex-M4F (also the serial firmware's).
pub const M4F: &Target = &TARGETS[0];

/// One firmware binary on one target.
#[derive(Clone, Copy, Debug)]
pub struct Variant {
    /// Key in the JSON (`f32_m4f`, …).
    pub key: &'static str,
    /// Label in the table.
    pub label: &'static str,
    /// The firmware binary.
    pub bin: &'static str,
    /// The target.
    pub target: &'static Target,
}

/// Every variant run, in report order (the first is the production build).
pub const VARIANTS: [Variant; 4] = [
    Variant { key: "f32_m4f", label: "f32, Cortex-M4F (FPv4-SP)", bin: "fw-f32", target: &TARGETS[0] },
    Variant { key: "f64_m4f", label: "f64, Cortex-M4F (soft-float)", bin: "fw-f64", target: &TARGETS[0] },
    Variant { key: "f64_m7", label: "f64, Cortex-M7 (DP FPU)", bin: "fw-f64", target: &TARGETS[1] },
    Variant { key: "f32_m7", label: "f32, Cortex-M7 (DP FPU build)", bin: "fw-f32", target: &TARGETS[1] },
];

/// The production variant's key: the controller in f32 on the Cortex-M4F.
pub const PRODUCTION: &str = "f32_m4f";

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
    let fw = PathBuf::from(FIRMWARE_DIR);
    let fw = fw.canonicalize().map_err(|e| format!("firmware crate {}: {e}", fw.display()))?;
    let tools = qemu::preflight(&fw)?;
    let budgets = load_budgets(&fw)?;

    let t = Instant::now();
    let rec = record(steps)?;
    let replay = build::replay_path();
    let changed = build::write_if_changed(&replay, &rec.bytes)?;
    eprintln!(
        "mcu: recorded Case 1, {} methods × {steps} samples, {} bytes → {}{} ({:.1} s)",
        rec.methods.len(),
        rec.bytes.len(),
        replay.display(),
        if changed { "" } else { " (unchanged)" },
        t.elapsed().as_secs_f64()
    );

    let t = Instant::now();
    build::fetch(&fw)?;
    for target in &TARGETS {
        build::build(&fw, target)?;
    }
    let build_s = t.elapsed().as_secs_f64();

    let mut variants = BTreeMap::new();
    for v in &VARIANTS {
        variants.insert(v.key, qemu::run(v, &rec, &tools)?);
    }
    let violations = budgets::violations(&budgets, &variants);
    Ok(McuReport { steps, variants, violations, qemu_version: tools.qemu_version, build_s })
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
    use super::qemu::{hex, kv, num};
    use super::report::thousands;
    use super::*;
    use controller::{Config, Method};
    use shared::frame::{ConfigFrame, CONFIG_BYTES, STATE_BYTES};
    use shared::replay::{Header, HEADER_BYTES, OUT32, OUT64};
    use std::path::Path;

    #[test]
    fn recording_layout_and_host_replay() {
        let r = record(20).unwrap();
        assert_eq!(&r.bytes[..8], b"ODINRPL1");
        // Rebuilt from the sizes, not from shared::replay's helpers.
        let per_method = CONFIG_BYTES + 20 * (STATE_BYTES + (4 + 14 * 4) + (4 + 14 * 8));
        assert_eq!(r.bytes.len(), 40 + 3 * per_method);
        assert_eq!(Header::parse(&r.bytes).unwrap(), Header { methods: 3, steps: 20 });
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
        // 6,972 B measured (session 3): the budget keeps a margin over it, no more.
        assert!(b.m4f_f32.stack_bytes <= 8 * 1024 && b.m4f_f32.flash_bytes <= 128 * 1024);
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

    #[test]
    fn one_table_of_targets() {
        // Every variant runs on a row of the table, the keys are unique, the
        // production variant is the first and runs on the M4F.
        for v in &VARIANTS {
            assert!(TARGETS.contains(v.target), "{}", v.key);
        }
        let mut keys: Vec<&str> = VARIANTS.iter().map(|v| v.key).chain(TARGETS.iter().map(|t| t.key)).collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), VARIANTS.len() + TARGETS.len());
        assert_eq!((VARIANTS[0].key, VARIANTS[0].target), (PRODUCTION, M4F));
        // The QEMU command line comes from the row.
        let c = qemu::command(&TARGETS[1], Path::new("/x/fw-f32"));
        let args: Vec<String> = c.get_args().map(|a| a.to_string_lossy().into_owned()).collect();
        let at = args.iter().position(|a| a == "-machine").unwrap();
        assert_eq!((args[at + 1].as_str(), args[at + 2].as_str(), args[at + 3].as_str()), ("mps2-an500", "-cpu", "cortex-m7"));
    }
}
