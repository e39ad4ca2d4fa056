//! Puts the board's memory map on the linker path as `memory.x`
//! (`memory-<board>.x`, the board named by `ODIN_FW_BOARD`, by default
//! `mps2`: `plant-sim` passes its target row's board) and embeds the recording that
//! `plant-sim mcu` writes: `replay/case1.bin` in this build's target
//! directory (plant-sim builds into the workspace's `target/firmware/`), or
//! the path in `FW_REPLAY`.

use std::path::PathBuf;
use std::{env, fs};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    let here = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").unwrap());
    println!("cargo:rerun-if-env-changed=ODIN_FW_BOARD");
    let board = env::var("ODIN_FW_BOARD").unwrap_or_else(|_| "mps2".to_string());
    let map = format!("memory-{board}.x");
    if let Err(e) = fs::copy(here.join(&map), out.join("memory.x")) {
        panic!("ODIN_FW_BOARD={board}: no memory map {} ({e}); a board is src/board/{board}.rs and {map}", here.join(&map).display());
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed={map}");
    println!("cargo:rerun-if-changed=build.rs");

    println!("cargo:rerun-if-env-changed=FW_REPLAY");
    let replay = match env::var_os("FW_REPLAY") {
        Some(p) => PathBuf::from(p),
        // OUT_DIR is <target-dir>/<triple>/<profile>/build/<pkg>-<hash>/out.
        None => out.ancestors().nth(5).unwrap_or(&here).join("replay/case1.bin"),
    };
    println!("cargo:rerun-if-changed={}", replay.display());
    println!("cargo::rustc-check-cfg=cfg(replay_missing)");
    let len = match fs::metadata(&replay) {
        Ok(m) => m.len(),
        Err(e) => {
            // The serial firmware needs no recording; the replay bins refuse to
            // build without one (compile_error! under this cfg), with this text.
            println!("cargo:rustc-cfg=replay_missing");
            let msg = format!(
                "the replay firmware embeds a recording of Case 1 that plant-sim makes, and {} is missing ({e}). \
                 Make it (and build, run and check the firmware) with, from the repository root: \
                 `cargo run --release -p plant-sim -- mcu`, or point FW_REPLAY at a recording.",
                replay.display()
            );
            let code = format!(
                "// {msg}\n/// Bytes of the embedded recording.\npub const REPLAY_LEN: usize = 0;\n/// No recording.\npub static REPLAY: [u8; 0] = [];\n"
            );
            fs::write(out.join("replay_data.rs"), code).expect("write replay_data.rs");
            return;
        }
    };
    let path = replay.canonicalize().expect("canonical path of the recording");
    let code = format!(
        "/// Bytes of the embedded recording.\n\
         pub const REPLAY_LEN: usize = {len};\n\
         /// The recording (see `replay`), in its own linker section outside the firmware's flash.\n\
         #[link_section = \".replay\"]\n\
         #[used]\n\
         pub static REPLAY: [u8; REPLAY_LEN] = *include_bytes!({path:?});\n"
    );
    fs::write(out.join("replay_data.rs"), code).expect("write replay_data.rs");
}
