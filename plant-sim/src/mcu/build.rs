//! **Build**: the firmware for each [`Target`], its crates fetched first
//! (said so; offline after `cargo fetch`), every output under the
//! workspace's `target/` (never the source tree), and the ELF sizes.

use super::{Precision, Target};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// `<target>/firmware`: the firmware's cargo target directory (shared with
/// the serial firmware's build, `crate::serial::build_firmware`), holding
/// the recording (`replay/case1.bin`, where the firmware's `build.rs`
/// looks) and a copy of each target's ELFs (`mcu/<target key>/`).
pub fn firmware_target_dir() -> PathBuf {
    crate::serial::target_dir().join("firmware")
}

/// Where `plant-sim mcu` writes the recording.
pub fn replay_path() -> PathBuf {
    firmware_target_dir().join("replay/case1.bin")
}

/// Where a target's ELFs are copied: the builds of all targets share one
/// cargo target directory (one set of host tools and build scripts; cargo
/// keeps the RUSTFLAGS variants of every dependency apart), but their
/// binaries land on the same path.
pub fn elf_dir(t: &Target) -> PathBuf {
    firmware_target_dir().join("mcu").join(t.key)
}

/// Writes `bytes` to `path` unless it already holds them (so an unchanged
/// recording does not rebuild the firmware); atomically.
pub fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<bool, String> {
    if std::fs::read(path).ok().as_deref() == Some(bytes) {
        return Ok(false);
    }
    let dir = path.parent().ok_or_else(|| format!("{}: no parent directory", path.display()))?;
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    sim::out::write_atomic(path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(true)
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    // Host settings must not leak into the cross build.
    for v in [
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET_DIR",
        "CARGO_BUILD_TARGET",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_RUSTFLAGS",
        "RUSTFLAGS",
        "FW_REPLAY",
        BOARD_ENV,
    ] {
        c.env_remove(v);
    }
    c.stdin(Stdio::null()).stdout(Stdio::from(std::io::stderr()));
    c
}

/// Makes sure the firmware's crates (its committed `Cargo.lock`) are on this
/// machine: offline when they are; otherwise says that it downloads them
/// (cargo lists each crate) and how to do that beforehand.
pub fn fetch(fw: &Path) -> Result<(), String> {
    let manifest = fw.join("Cargo.toml");
    let offline = cargo().args(["fetch", "--locked", "--offline", "--manifest-path"]).arg(&manifest).stderr(Stdio::null()).status();
    if matches!(offline, Ok(s) if s.success()) {
        return Ok(());
    }
    eprintln!(
        "mcu: first firmware build: downloading the crates of {} (cargo lists them below; \
         `cargo fetch --manifest-path controller/firmware/Cargo.toml` beforehand makes this work offline)",
        manifest.display()
    );
    let st = cargo().args(["fetch", "--locked", "--manifest-path"]).arg(&manifest).status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if !st.success() {
        return Err(format!(
            "cargo fetch for the firmware failed ({st}): offline, run `cargo fetch --manifest-path controller/firmware/Cargo.toml` where the network is reachable first"
        ));
    }
    Ok(())
}

/// The variable that tells the firmware's `build.rs` which board's memory
/// map (`memory-<board>.x`) to link with.
pub const BOARD_ENV: &str = "ODIN_FW_BOARD";

/// The `cargo build` of target `t`'s replay firmwares (one per
/// [`Precision`]), into [`firmware_target_dir`]: its triple, its rustflags,
/// its board's memory map.
pub fn command(fw: &Path, t: &Target) -> Command {
    let mut c = cargo();
    c.current_dir(fw).args(["build", "--release", "--locked"]);
    for p in Precision::ALL {
        c.args(["--bin", p.bin()]);
    }
    c.args(["--target", t.triple, "--target-dir"]).arg(firmware_target_dir()).env(BOARD_ENV, t.board.name);
    if !t.rustflags.is_empty() {
        // RUSTFLAGS replaces the config's rustflags: repeat the linker script.
        c.env("RUSTFLAGS", format!("-C link-arg=-Tlink.x {}", t.rustflags));
    }
    c
}

/// Builds the replay firmwares (`fw-f32`, `fw-f64`) for `t` and copies them to [`elf_dir`].
pub fn build(fw: &Path, t: &Target) -> Result<(), String> {
    let tdir = firmware_target_dir();
    let mut c = command(fw, t);
    let what = if t.rustflags.is_empty() {
        format!("firmware build ({}, board {})", t.name, t.board.name)
    } else {
        format!("firmware build ({}, board {}: {})", t.name, t.board.name, t.rustflags)
    };
    eprintln!("mcu: {what}: cargo build --release in {}, into {}", fw.display(), tdir.display());
    let st = c.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if !st.success() {
        return Err(format!("{what} failed ({st})"));
    }
    let dir = elf_dir(t);
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    for bin in Precision::ALL.map(Precision::bin) {
        let from = tdir.join(t.triple).join("release").join(bin);
        std::fs::copy(&from, dir.join(bin)).map_err(|e| format!("cannot copy {}: {e}", from.display()))?;
    }
    Ok(())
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

/// Flash/RAM/recording sizes of an ELF from `llvm-size -A -d`.
pub fn sizes(llvm_size: &Path, elf: &Path) -> Result<Sizes, String> {
    let o = Command::new(llvm_size).args(["-A", "-d"]).arg(elf).output().map_err(|e| format!("cannot run llvm-size: {e}"))?;
    if !o.status.success() {
        return Err(format!("llvm-size {}: {}", elf.display(), String::from_utf8_lossy(&o.stderr)));
    }
    parse_sizes(&String::from_utf8_lossy(&o.stdout)).map_err(|e| format!("llvm-size {}: {e}", elf.display()))
}

fn parse_sizes(text: &str) -> Result<Sizes, String> {
    let mut s = Sizes::default();
    for line in text.lines() {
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
            name if n > 0 => return Err(format!("unexpected section {name} ({n} bytes): classify it in plant-sim/src/mcu/build.rs")),
            _ => {}
        }
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_output_is_under_target() {
        let t = crate::serial::target_dir();
        let elves = super::super::TARGETS.iter().map(elf_dir);
        for p in [firmware_target_dir(), replay_path()].into_iter().chain(elves) {
            assert!(p.starts_with(&t), "{} is not under {}", p.display(), t.display());
        }
        assert!(!replay_path().starts_with(super::super::FIRMWARE_DIR));
    }

    #[test]
    fn sections_are_classified() {
        let s = parse_sizes(
            "section size addr\n.vector_table 1024 0\n.text 2000 0\n.rodata 30 0\n.data 8 0\n.bss 100 0\n.replay 5000 0\n.debug_info 9 0\nTotal 8171\n",
        )
        .unwrap();
        assert_eq!((s.flash, s.ram, s.replay), (3062, 108, 5000));
        assert!(parse_sizes(".surprise 4 0\n").unwrap_err().contains(".surprise"));
    }
}
