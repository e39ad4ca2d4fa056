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
//!    embeds the recording) for every [`Target`] of [`TARGETS`], with its
//!    board's memory map: `fw-f32` and `fw-f64`, under the workspace's
//!    `target/firmware/`. The runs are [`variants`]: `TARGETS × {f32, f64}`.
//! 3. **Runs** them ([`qemu`]) under `qemu-system-arm` with
//!    `-icount shift=0,align=off,sleep=off`, inside `timeout`. Under icount
//!    one instruction is 1 ns of virtual time, so SysTick (25 MHz on mps2)
//!    counts exactly 40 instructions a tick, the row's
//!    [`Target::insns_per_tick`] (the firmware measures this on a loop of
//!    known length, and a run that measures otherwise fails). These are instruction counts, not cycles: QEMU does not
//!    model DWT CYCCNT (it reads 0) nor pipeline or memory timing.
//! 4. **Compares** the firmware's commands with the host's (bit for bit, via
//!    a hash of every output and a max |Δu|), reads flash/RAM from `llvm-size`
//!    and the stack high-water mark from the firmware's stack painting, and
//!    **enforces** `controller/firmware/budgets.toml` ([`budgets`]: one
//!    table per run, `[<target>.<f32|f64>]`; a failed or missing one exits
//!    11); the table and JSON are [`report`]'s.
//!
//! Everything it prints is measured in that run; nothing is stored.

pub mod budgets;
pub mod build;
pub mod qemu;
pub mod record;
pub mod report;

pub use budgets::{load_budgets, Budget, Budgets};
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

/// A board the firmware runs on: its memory layout and clocks. One file per
/// board in the firmware (`controller/firmware/src/board/<name>.rs`, the
/// `embedded-io` serial and `CORE_HZ`) and one linker memory map
/// (`controller/firmware/memory-<name>.x`, which the firmware's `build.rs`
/// installs as `memory.x` when `ODIN_FW_BOARD=<name>`); this row holds what
/// the host needs to know of them (the tests check it against both files).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Board {
    /// The board module of the firmware (`odin_fw::board::<name>`) and the
    /// value of `ODIN_FW_BOARD` that selects its memory map.
    pub name: &'static str,
    /// Bytes of the `REPLAY` region of its memory map (the largest recording it embeds).
    pub replay_region_bytes: usize,
    /// Address of the key store, `_keystore = ORIGIN(KEYSTORE)` in its memory map.
    pub keystore_addr: u32,
    /// The clock SysTick counts (Hz): `Board::CORE_HZ` of its board file.
    pub systick_hz: u32,
}

impl Board {
    /// Its linker memory map, relative to the firmware crate.
    pub fn memory_x(&self) -> String {
        format!("memory-{}.x", self.name)
    }
}

/// QEMU's `mps2-an386` / `mps2-an500`: 4 MiB of code SSRAM at 0 (2 MiB
/// firmware, 2 MiB − 4 KiB recording, 4 KiB key store), RAM at
/// `0x2000_0000`, SysTick on the 25 MHz core clock.
pub const MPS2: Board = Board { name: "mps2", replay_region_bytes: (2 << 20) - (4 << 10), keystore_addr: 0x003F_F000, systick_hz: 25_000_000 };

/// A microcontroller the firmware is built for and run on: everything that
/// differs between them. A new MCU is one row of [`TARGETS`] (plus, for a
/// new board, a [`Board`] with its board file in
/// `controller/firmware/src/board/` and its `memory-<board>.x`: see the
/// firmware README, "Another board"), and a budget per precision in
/// `controller/firmware/budgets.toml` (`[<key>.f32]`, `[<key>.f64]`: a run
/// without one is a violation). [`variants`] runs it in f32 and f64.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Target {
    /// Its key: the suffix of its runs' JSON keys (`f32_<key>`), its table in
    /// `budgets.toml` (`[<key>.f32]`) and the directory of its ELFs
    /// (`target/firmware/mcu/<key>/`).
    pub key: &'static str,
    /// What the reports call it.
    pub name: &'static str,
    /// What its FPU does for the f32 build and the f64 build (the table's label: `f32, <name> (<note>)`).
    pub notes: [&'static str; 2],
    /// The Rust target triple (`rustup target add` it).
    pub triple: &'static str,
    /// Extra rustflags after the linker script (`""`: the firmware's
    /// `.cargo/config.toml` as it is).
    pub rustflags: &'static str,
    /// `qemu-system-arm -machine`.
    pub qemu_machine: &'static str,
    /// `qemu-system-arm -cpu`.
    pub qemu_cpu: &'static str,
    /// Instructions per SysTick tick the run must measure: QEMU's
    /// `-icount shift=0` runs 10⁹ instructions per second of virtual time,
    /// over the board's SysTick clock.
    pub insns_per_tick: u32,
    /// The board: its memory map, key store and clocks.
    pub board: &'static Board,
}

/// Every MCU `plant-sim mcu` builds and runs (and the serial firmware's, the first).
pub const TARGETS: [Target; 2] = [
    Target {
        key: "m4f",
        name: "Cortex-M4F",
        notes: ["FPv4-SP", "soft-float"],
        triple: "thumbv7em-none-eabihf",
        rustflags: "",
        qemu_machine: "mps2-an386",
        qemu_cpu: "cortex-m4",
        insns_per_tick: 40,
        board: &MPS2,
    },
    Target {
        key: "m7",
        name: "Cortex-M7",
        notes: ["DP FPU build", "DP FPU"],
        triple: "thumbv7em-none-eabihf",
        rustflags: "-C target-cpu=cortex-m7",
        qemu_machine: "mps2-an500",
        qemu_cpu: "cortex-m7",
        insns_per_tick: 40,
        board: &MPS2,
    },
];

/// The production target: the Cortex-M4F (also the serial firmware's).
pub const M4F: &Target = &TARGETS[0];

/// The controller's scalar in a firmware build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Precision {
    /// `fw-f32`: the production precision.
    F32,
    /// `fw-f64`.
    F64,
}

impl Precision {
    /// Both, in report order.
    pub const ALL: [Precision; 2] = [Precision::F32, Precision::F64];

    /// `"f32"` / `"f64"`: its name in keys and `budgets.toml`.
    pub fn id(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }

    /// The replay firmware binary of this precision.
    pub fn bin(self) -> &'static str {
        match self {
            Precision::F32 => "fw-f32",
            Precision::F64 => "fw-f64",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// One firmware binary on one target: a cell of [`TARGETS`] × [`Precision::ALL`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variant {
    /// The target.
    pub target: &'static Target,
    /// The controller's scalar.
    pub precision: Precision,
}

impl Variant {
    /// Key in the JSON and in [`McuReport::variants`] (`f32_m4f`, …).
    pub fn key(&self) -> String {
        format!("{}_{}", self.precision.id(), self.target.key)
    }
    /// Label in the table (`f32, Cortex-M4F (FPv4-SP)`).
    pub fn label(&self) -> String {
        format!("{}, {} ({})", self.precision.id(), self.target.name, self.target.notes[self.precision.index()])
    }
    /// The firmware binary.
    pub fn bin(&self) -> &'static str {
        self.precision.bin()
    }
}

/// The runs of a table of targets: every target in every precision, in
/// table order (the first is the production build: f32 on the first row).
pub fn variants_of(targets: &'static [Target]) -> Vec<Variant> {
    targets.iter().flat_map(|target| Precision::ALL.map(|precision| Variant { target, precision })).collect()
}

/// Every run of `plant-sim mcu`: [`TARGETS`] × [`Precision::ALL`].
pub fn variants() -> Vec<Variant> {
    variants_of(&TARGETS)
}

/// The production variant's key: the controller in f32 on the Cortex-M4F.
pub const PRODUCTION: &str = "f32_m4f";

/// The whole `plant-sim mcu` run.
pub struct McuReport {
    /// Steps per method.
    pub steps: usize,
    /// Per variant key ([`Variant::key`]: `f32_m4f`, `f64_m4f`, `f32_m7`, `f64_m7`).
    pub variants: BTreeMap<String, VariantRun>,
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

    let mut runs = BTreeMap::new();
    for v in variants() {
        runs.insert(v.key(), qemu::run(&v, &rec, &tools)?);
    }
    let violations = budgets::violations(&budgets, &runs);
    Ok(McuReport { steps, variants: runs, violations, qemu_version: tools.qemu_version, build_s })
}

/// Why `plant-sim mcu` failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum McuError {
    /// A tool is missing, the recording, a build or a firmware run failed: exit 1.
    Failed(String),
    /// A check of `budgets.toml` failed (a budget exceeded, a run or a
    /// method without a budget, outputs not the host's): exit 11.
    Budget(Vec<String>),
}

impl McuError {
    /// The process exit code ([`crate::exit`]).
    pub fn exit_code(&self) -> u8 {
        match self {
            McuError::Failed(_) => crate::exit::FAILURE,
            McuError::Budget(_) => crate::exit::BUDGET_EXCEEDED,
        }
    }
}

impl std::fmt::Display for McuError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            McuError::Failed(m) => f.write_str(m),
            McuError::Budget(v) => write!(f, "mcu: {} check(s) failed:\n  - {}", v.len(), v.join("\n  - ")),
        }
    }
}

/// The verdict on a run's violations.
pub fn verdict(violations: &[String]) -> Result<(), McuError> {
    if violations.is_empty() {
        Ok(())
    } else {
        Err(McuError::Budget(violations.to_vec()))
    }
}

/// `plant-sim mcu [--json] [--steps N]`: prints the table (or the JSON
/// object); fails when a tool is missing, the firmware fails (exit 1), its
/// commands differ from the host's, or a budget is exceeded or missing (exit 11).
pub fn cmd(json_out: bool, steps: usize) -> Result<(), McuError> {
    let r = measure(steps).map_err(McuError::Failed)?;
    if json_out {
        crate::outln!("{}", serde_json::to_string(&to_json(&r)).unwrap());
    } else {
        crate::out!("{}", to_table(&r));
    }
    verdict(&r.violations)
}

/// [`cmd`] as the process's exit code (the error said on stderr).
pub fn main(json_out: bool, steps: usize) -> std::process::ExitCode {
    match cmd(json_out, steps) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::from(e.exit_code())
        }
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
        assert_eq!(r.bytes.len(), 40 + Method::ALL.len() * per_method);
        assert_eq!(Header::parse(&r.bytes).unwrap(), Header { methods: Method::ALL.len(), steps: 20 });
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
        let prod = b.production().unwrap();
        assert_eq!(prod.instructions_per_step_max["fteso-ftc-pam"], 12000.0);
        // 6,972 B measured (session 3): the budget keeps a margin over it, no more.
        assert!(prod.stack_bytes <= 8 * 1024 && prod.flash_bytes <= 128 * 1024);
    }

    #[test]
    fn every_run_has_a_committed_budget() {
        // Every row of TARGETS in both precisions, every method: budgets.toml
        // holds what `plant-sim mcu` checks, so a new row needs its tables.
        let b = load_budgets(Path::new(FIRMWARE_DIR)).unwrap();
        for v in variants() {
            let Some(budget) = b.of(&v) else { panic!("budgets.toml has no [{}.{}] for {}", v.target.key, v.precision.id(), v.label()) };
            for m in Method::ALL {
                assert!(budget.instructions_per_step_max.contains_key(m.id()), "[{}.{}]: no {}", v.target.key, v.precision.id(), m.id());
            }
        }
        assert_eq!(b.targets.len(), TARGETS.len());
    }

    #[test]
    fn a_failed_check_exits_11() {
        assert_eq!(verdict(&[]), Ok(()));
        let e = verdict(&["f64, Cortex-M7 (DP FPU): no budget (budgets.toml has no [m7.f64])".into()]).unwrap_err();
        assert_eq!(e.exit_code(), crate::exit::BUDGET_EXCEEDED);
        assert_eq!(e.to_string(), "mcu: 1 check(s) failed:\n  - f64, Cortex-M7 (DP FPU): no budget (budgets.toml has no [m7.f64])");
        assert_eq!(McuError::Failed("qemu-system-arm not found".into()).exit_code(), crate::exit::FAILURE);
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
    fn the_runs_are_targets_times_precisions() {
        // The run list is derived from the table: every row, f32 then f64, in table order.
        let want: Vec<(&str, Precision)> = TARGETS.iter().flat_map(|t| [(t.key, Precision::F32), (t.key, Precision::F64)]).collect();
        let got: Vec<(&str, Precision)> = variants().iter().map(|v| (v.target.key, v.precision)).collect();
        assert_eq!(got, want);
        let keys: Vec<String> = variants().iter().map(Variant::key).collect();
        assert_eq!(keys, ["f32_m4f", "f64_m4f", "f32_m7", "f64_m7"]);
        // A new row is two more runs, with its own keys and labels.
        static ROWS: [Target; 3] = [TARGETS[0], TARGETS[1], Target { key: "m33", name: "Cortex-M33", notes: ["FPv5-SP", "soft-float"], ..TARGETS[0] }];
        let vs = variants_of(&ROWS);
        assert_eq!(vs.len(), 6);
        assert_eq!((vs[4].key(), vs[5].label()), ("f32_m33".to_string(), "f64, Cortex-M33 (soft-float)".to_string()));
        assert_eq!(vs.iter().map(Variant::bin).collect::<Vec<_>>(), ["fw-f32", "fw-f64"].repeat(3));
    }

    #[test]
    fn one_table_of_targets() {
        // The keys are unique, the production variant is the first and runs on the M4F.
        let vs = variants();
        let mut keys: Vec<String> = vs.iter().map(Variant::key).chain(TARGETS.iter().map(|t| t.key.to_string())).collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), vs.len() + TARGETS.len());
        assert_eq!((vs[0].key().as_str(), vs[0].target), (PRODUCTION, M4F));
        // The old labels, from the row.
        assert_eq!(
            vs.iter().map(Variant::label).collect::<Vec<_>>(),
            ["f32, Cortex-M4F (FPv4-SP)", "f64, Cortex-M4F (soft-float)", "f32, Cortex-M7 (DP FPU build)", "f64, Cortex-M7 (DP FPU)"]
        );
        // The QEMU command line comes from the row.
        let c = qemu::command(&TARGETS[1], Path::new("/x/fw-f32"));
        let args: Vec<String> = c.get_args().map(|a| a.to_string_lossy().into_owned()).collect();
        let at = args.iter().position(|a| a == "-machine").unwrap();
        assert_eq!((args[at + 1].as_str(), args[at + 2].as_str(), args[at + 3].as_str()), ("mps2-an500", "-cpu", "cortex-m7"));
    }

    #[test]
    fn the_build_comes_from_the_row() {
        // Triple, rustflags and board (its memory map) of each row reach cargo.
        let fw = Path::new(FIRMWARE_DIR);
        for t in &TARGETS {
            let c = build::command(fw, t);
            let args: Vec<String> = c.get_args().map(|a| a.to_string_lossy().into_owned()).collect();
            let at = args.iter().position(|a| a == "--target").unwrap();
            assert_eq!(args[at + 1], t.triple);
            for p in Precision::ALL {
                assert!(args.windows(2).any(|w| w[0] == "--bin" && w[1] == p.bin()), "{args:?}");
            }
            let env: std::collections::HashMap<String, Option<String>> =
                c.get_envs().map(|(k, v)| (k.to_string_lossy().into_owned(), v.map(|v| v.to_string_lossy().into_owned()))).collect();
            assert_eq!(env[build::BOARD_ENV].as_deref(), Some(t.board.name), "{}", t.key);
            let flags = env.get("RUSTFLAGS").cloned().flatten();
            assert_eq!(flags, (!t.rustflags.is_empty()).then(|| format!("-C link-arg=-Tlink.x {}", t.rustflags)));
        }
    }

    /// `NAME : ORIGIN = 0x…, LENGTH = 2M - 4K` of a linker memory map: (origin, length).
    fn region(map: &str, name: &str) -> (u64, u64) {
        let line = map.lines().find(|l| l.trim_start().starts_with(name) && l.contains("ORIGIN")).unwrap_or_else(|| panic!("no region {name}"));
        let (_, rest) = line.split_once("ORIGIN").unwrap();
        let (origin, length) = rest.split_once(',').unwrap();
        let origin = u64::from_str_radix(origin.trim().trim_start_matches('=').trim().trim_start_matches("0x"), 16).unwrap();
        let (_, expr) = length.split_once('=').unwrap();
        let mut sum: i64 = 0;
        let mut sign = 1;
        for tok in expr.split_whitespace() {
            match tok {
                "+" => sign = 1,
                "-" => sign = -1,
                t => {
                    let (n, scale) = match t.as_bytes()[t.len() - 1] {
                        b'K' => (&t[..t.len() - 1], 1 << 10),
                        b'M' => (&t[..t.len() - 1], 1 << 20),
                        _ => (t, 1),
                    };
                    sum += sign * n.parse::<i64>().unwrap() * scale;
                }
            }
        }
        (origin, sum as u64)
    }

    #[test]
    fn every_rows_board_is_a_board_file_and_a_memory_map() {
        let fw = Path::new(FIRMWARE_DIR);
        let mods = std::fs::read_to_string(fw.join("src/board/mod.rs")).unwrap();
        for t in &TARGETS {
            let b = t.board;
            // Its board file, declared, with the SysTick clock the row says.
            let file =
                std::fs::read_to_string(fw.join("src/board").join(format!("{}.rs", b.name))).unwrap_or_else(|e| panic!("{}: board {}: {e}", t.key, b.name));
            assert!(mods.contains(&format!("pub mod {};", b.name)), "src/board/mod.rs does not declare {}", b.name);
            let hz = file.lines().find_map(|l| l.trim().strip_prefix("const CORE_HZ: u32 = ")).unwrap_or_else(|| panic!("{}: no CORE_HZ", b.name));
            assert_eq!(hz.trim_end_matches(';').replace('_', "").parse::<u32>().unwrap(), b.systick_hz, "{}", b.name);
            // -icount shift=0: 10^9 instructions per second of virtual time.
            assert_eq!(t.insns_per_tick as f64, 1e9 / b.systick_hz as f64, "{}", t.key);
            // Its memory map: the key store and the recording's region where the row says.
            let map = std::fs::read_to_string(fw.join(b.memory_x())).unwrap_or_else(|e| panic!("{}: {}: {e}", t.key, b.memory_x()));
            assert!(map.contains("_keystore = ORIGIN(KEYSTORE);"), "{}", b.memory_x());
            assert_eq!(region(&map, "KEYSTORE").0, b.keystore_addr as u64, "{}", b.memory_x());
            assert_eq!(region(&map, "REPLAY").1, b.replay_region_bytes as u64, "{}", b.memory_x());
        }
        // The serial firmware runs on the M4F row and its board's key store.
        assert_eq!((crate::serial::QEMU_MACHINE, crate::serial::KEYSTORE_ADDR), (M4F.qemu_machine, M4F.board.keystore_addr));
        assert!(record::REPLAY_REGION_BYTES <= TARGETS.iter().map(|t| t.board.replay_region_bytes).min().unwrap());
    }
}
