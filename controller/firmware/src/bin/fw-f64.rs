//! The replay firmware with the controller in f64 (see the library docs).
#![no_std]
#![no_main]

#[cfg(replay_missing)]
compile_error!("no recording: run `cargo run --release -p plant-sim -- mcu` from the repository root first (it writes controller/firmware/target/replay/case1.bin), or set FW_REPLAY");

#[cortex_m_rt::entry]
fn main() -> ! {
    odin_fw::run::<f64>()
}
