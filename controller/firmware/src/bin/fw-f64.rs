//! The replay firmware with the controller in f64 (see the library docs).
#![no_std]
#![no_main]

#[cortex_m_rt::entry]
fn main() -> ! {
    odin_fw::run::<f64>()
}
