//! The controller in the loop: the firmware behind a serial line.
//!
//! The board's byte stream ([`crate::board::Board::Serial`]) carries the
//! wire protocol of `shared::serial` (COBS + CRC-32, versioned, numbered
//! frames). The firmware
//!
//! 0. reads its run key from the board's key store (`KEYSTORE` in
//!    `memory.x`, provisioned by the flasher; [`read_keystore`]): every frame
//!    it receives must carry a tag under that key, every frame it sends is
//!    sealed with it. Without a key it refuses every configuration with the
//!    key store's reason;
//! 1. waits for a `Config` frame, validates it on the MCU exactly as the
//!    replay firmware does ([`crate::configure`]: `Config::from_frame`'s
//!    checks — version, checksum, every gain, the model; then
//!    `Controller::<T>::new`) and answers an
//!    `Ack` — accepted, or refused with the reason the validation gave;
//! 2. answers each `State` with one controller step (`controller::respond`,
//!    the single frame boundary every transport uses) in a `Command` that
//!    carries the step's SysTick ticks and DWT CYCCNT delta;
//! 3. answers `StatsRequest` with its receive counters (every corrupt,
//!    truncated, duplicated, out-of-order or lost frame, by kind).
//!
//! A damaged or forged frame is never acted on: the host sees no answer and
//! its deadline / failsafe logic takes over. Each command's `mac_ticks` is
//! the SysTick time of the exchange's SipHash work (verifying the state,
//! tagging the previous answer), so the host's instructions per step include
//! the MAC. Nothing on the step path prints,
//! allocates or blocks on anything but the UART.
//!
//! Ticks are converted on the host with the `Ack`'s figures: the core clock
//! ([`Board::CORE_HZ`]) and a calibration loop of exactly
//! [`crate::CALIB_INSNS`] instructions. Under QEMU with `-icount shift=0`
//! one instruction is 1 ns of virtual time, so ticks × 40 on mps2 are
//! instructions, not cycles; on silicon the same ticks are core-clock time
//! and CYCCNT counts true cycles.

use crate::board::Board;
use crate::{calibrate, ticks_now, Prec, CALIB_INSNS};
use controller::Controller;
use core::fmt::Write as _;
use core::mem::MaybeUninit;
use core::sync::atomic::{compiler_fence, Ordering};
use cortex_m::peripheral::{syst::SystClkSource, Peripherals, DWT};
use cortex_m_semihosting::hprintln;
use shared::frame::{ConfigFrame, StateFrame};
use shared::serial::{self as wire, keystore, BoardKey, Command, Device, ReasonWriter, MAX_WIRE, REASON_BYTES};

extern "C" {
    /// The key store (`_keystore` in `memory.x`): only its address is used.
    static _keystore: u8;
}

/// The record in the board's key store, checked ([`keystore::parse`]).
/// Read with volatile loads: the flasher (or QEMU's loader) wrote it, not
/// this program, so the compiler must not assume anything about it.
#[inline(never)]
pub fn read_keystore() -> BoardKey {
    let at = core::ptr::addr_of!(_keystore);
    let mut b = [0u8; keystore::BYTES];
    for (i, x) in b.iter_mut().enumerate() {
        // SAFETY: KEYSTORE is a readable region of the board's memory map (memory.x), 32 bytes from its start.
        *x = unsafe { core::ptr::read_volatile(at.add(i)) };
    }
    keystore::parse(&b)
}

/// SysTick as an up-counter (it counts down from its 24-bit reload).
fn systick_up() -> u32 {
    0x00FF_FFFF - ticks_now()
}

struct Fw<T: Prec, B: Board> {
    slot: &'static mut MaybeUninit<Controller<T>>,
    ready: bool,
    calib_ticks: u32,
    _b: core::marker::PhantomData<B>,
}

/// Validated configuration → controller in the static ([`crate::configure`],
/// the replay firmware's own), or the reason it was refused.
#[inline(never)]
fn configure_into<T: Prec>(cfg: &ConfigFrame, slot: &mut MaybeUninit<Controller<T>>, reason: &mut [u8; REASON_BYTES]) -> bool {
    match crate::configure::<T>(cfg, slot) {
        Ok(_) => true,
        Err(e) => {
            let _ = write!(ReasonWriter { buf: reason, len: 0 }, "{e}");
            false
        }
    }
}

impl<T: Prec, B: Board> wire::Controller for Fw<T, B> {
    fn configure(&mut self, cfg: &ConfigFrame, reason: &mut [u8; REASON_BYTES]) -> bool {
        self.ready = false;
        self.ready = configure_into::<T>(cfg, self.slot, reason);
        self.ready
    }

    fn step(&mut self, st: &StateFrame) -> Command {
        // SAFETY-free: `ready` is only true after `slot.write`.
        let ctrl = unsafe { self.slot.assume_init_mut() };
        compiler_fence(Ordering::SeqCst);
        let c0 = DWT::cycle_count();
        let t0 = ticks_now();
        let cmd = controller::respond(ctrl, st);
        let t1 = ticks_now();
        let c1 = DWT::cycle_count();
        compiler_fence(Ordering::SeqCst);
        Command::from_frame(&cmd, t0.wrapping_sub(t1) & 0x00FF_FFFF, c1.wrapping_sub(c0))
    }

    fn calibration(&self) -> (u32, u32, u32) {
        (B::CORE_HZ, CALIB_INSNS, self.calib_ticks)
    }
}

/// Runs the controller behind board `B`'s serial line at precision `T`, forever.
pub fn serve<B: Board, T: Prec>() -> ! {
    let mut cp = Peripherals::take().unwrap();
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(0x00FF_FFFF);
    cp.SYST.clear_current();
    cp.SYST.enable_counter();
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();
    let calib_ticks = calibrate();
    let mut io = B::serial();
    let key = read_keystore();
    hprintln!(
        "odin-fw serial board={} precision={} serial_version={} core_hz={} calib_insns={} calib_ticks={} key_id={:016x} key_error={:?}",
        B::NAME,
        T::NAME,
        wire::SERIAL_VERSION,
        B::CORE_HZ,
        CALIB_INSNS,
        calib_ticks,
        key.as_ref().map(|k| k.id()).unwrap_or(0),
        key.as_ref().err()
    );
    let mut fw = Fw::<T, B> { slot: T::slot(), ready: false, calib_ticks, _b: core::marker::PhantomData };
    let mut dev = Device::new(key).with_clock(systick_up);
    let mut out = [0u8; MAX_WIRE];
    let mut b = [0u8; 1];
    loop {
        let Ok(n) = embedded_io::Read::read(&mut io, &mut b) else { continue };
        if n == 0 {
            continue;
        }
        let m = dev.on_byte(b[0], &mut fw, &mut out);
        if m > 0 {
            let _ = embedded_io::Write::write_all(&mut io, &out[..m]);
        }
    }
}
