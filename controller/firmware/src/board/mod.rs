//! Board support: everything that differs between boards, behind
//! `embedded-io` traits, one file per board.
//!
//! A board gives the serial firmware ([`crate::serial`]) one thing: a byte
//! stream to the simulator PC that implements [`embedded_io::Read`] and
//! [`embedded_io::Write`] (blocking), plus the frequency of the clock that
//! SysTick counts (to turn ticks into nanoseconds). The controller, the wire
//! protocol and the timing code do not know which board they run on.
//!
//! | board | file | serial | SysTick clock |
//! |---|---|---|---|
//! | QEMU `mps2-an386` (Cortex-M4F), also `mps2-an500` (Cortex-M7) | [`mps2`] | CMSDK APB UART0 at `0x4000_4000` | 25 MHz |
//!
//! Adding a board (say an STM32F4 with a USART or USB CDC) is one new file
//! here implementing [`Board`], one `memory-<board>.x`, and one row in
//! `plant-sim`'s target table: see the firmware README, "Another board".

pub mod mps2;

/// What the serial firmware needs from a board.
pub trait Board {
    /// The byte stream to the plant (blocking reads and writes).
    type Serial: embedded_io::Read + embedded_io::Write;
    /// The board's name (printed at start).
    const NAME: &'static str;
    /// The frequency SysTick counts at (Hz) when clocked from the core.
    const CORE_HZ: u32;
    /// Brings up the clocks and pins the serial line needs and returns it
    /// (call once).
    fn serial() -> Self::Serial;
}
