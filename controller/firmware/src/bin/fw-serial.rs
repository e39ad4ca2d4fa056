//! The controller in the loop (f32, the production precision) behind the
//! mps2 board's CMSDK UART: see `odin_fw::serial`.
#![no_std]
#![no_main]

#[cortex_m_rt::entry]
fn main() -> ! {
    odin_fw::serial::serve::<odin_fw::board::mps2::Mps2, f32>()
}
