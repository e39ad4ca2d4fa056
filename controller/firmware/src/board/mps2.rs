//! QEMU's `mps2-an386` (Cortex-M4F) and `mps2-an500` (Cortex-M7): the ARM
//! CMSDK APB UART0 at `0x4000_4000`, which QEMU connects to its first
//! `-serial` chardev (a Unix socket, a pty, stdio).
//!
//! Registers (ARM CoreLink SDK-100 TRM, "APB UART"): `DATA` (+0x00),
//! `STATE` (+0x04: bit 0 TX full, bit 1 RX full, bits 2/3 overrun),
//! `CTRL` (+0x08: bit 0 TX enable, bit 1 RX enable), `INTSTATUS` (+0x0C),
//! `BAUDDIV` (+0x10, at least 16). The UART is polled: no interrupts.

use core::convert::Infallible;
use core::ptr::{read_volatile, write_volatile};

const UART0: usize = 0x4000_4000;
const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const INTSTATUS: usize = 0x0C;
const BAUDDIV: usize = 0x10;
const TX_FULL: u32 = 1 << 0;
const RX_FULL: u32 = 1 << 1;
const OVERRUN: u32 = (1 << 2) | (1 << 3);

/// The board.
pub struct Mps2;

/// CMSDK UART0, polled.
pub struct CmsdkUart {
    base: usize,
}

impl CmsdkUart {
    fn rd(&self, off: usize) -> u32 {
        // SAFETY: an MMIO register of UART0 (mapped on every mps2 board QEMU models).
        unsafe { read_volatile((self.base + off) as *const u32) }
    }
    fn wr(&self, off: usize, v: u32) {
        // SAFETY: as above.
        unsafe { write_volatile((self.base + off) as *mut u32, v) }
    }
    /// Overrun flags seen (and cleared) so far: bytes the UART lost because
    /// the firmware read too late. The wire protocol detects the damaged
    /// frame; this says why.
    pub fn take_overrun(&mut self) -> bool {
        let s = self.rd(STATE) & OVERRUN;
        if s != 0 {
            self.wr(STATE, s); // write-one-to-clear
            self.wr(INTSTATUS, 0xF);
        }
        s != 0
    }
}

/// A `yield` hint while polling: a NOP on silicon; under QEMU's single-threaded
/// TCG (as with `-icount`) it hands the host thread back to QEMU's main loop,
/// which moves the next chardev byte into the UART at once instead of at the
/// next scheduler kick (4 ms → well under 1 ms per exchange, measured).
#[inline(always)]
fn relax() {
    // SAFETY: a hint instruction without effects on registers or memory.
    unsafe { core::arch::asm!("yield", options(nomem, nostack, preserves_flags)) };
}

impl embedded_io::ErrorType for CmsdkUart {
    type Error = Infallible;
}

impl embedded_io::Read for CmsdkUart {
    /// Blocks until at least one byte is there, then returns what is buffered (the UART holds one byte).
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        if buf.is_empty() {
            return Ok(0);
        }
        while self.rd(STATE) & RX_FULL == 0 {
            relax();
        }
        buf[0] = self.rd(DATA) as u8;
        Ok(1)
    }
}

impl embedded_io::ReadReady for CmsdkUart {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(self.rd(STATE) & RX_FULL != 0)
    }
}

impl embedded_io::Write for CmsdkUart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        for &b in buf {
            while self.rd(STATE) & TX_FULL != 0 {
                relax();
            }
            self.wr(DATA, b as u32);
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), Infallible> {
        while self.rd(STATE) & TX_FULL != 0 {}
        Ok(())
    }
}

impl super::Board for Mps2 {
    type Serial = CmsdkUart;
    const NAME: &'static str = "mps2 (CMSDK UART0)";
    const CORE_HZ: u32 = 25_000_000;
    fn serial() -> CmsdkUart {
        let u = CmsdkUart { base: UART0 };
        u.wr(CTRL, 0);
        u.wr(BAUDDIV, 16); // the smallest divider the UART accepts; QEMU moves bytes at chardev speed anyway
        u.wr(STATE, OVERRUN);
        u.wr(CTRL, 0b11); // TX and RX enabled, no interrupts
        u
    }
}
