//! Puts memory.x on the linker path and embeds the recording that
//! `plant-sim mcu` writes (the path comes in `FW_REPLAY`, default
//! `target/replay/case1.bin` beside this file).

use std::path::PathBuf;
use std::{env, fs};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    let here = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").unwrap());
    fs::copy(here.join("memory.x"), out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");

    println!("cargo:rerun-if-env-changed=FW_REPLAY");
    let replay = match env::var_os("FW_REPLAY") {
        Some(p) => PathBuf::from(p),
        None => here.join("target/replay/case1.bin"),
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
