//! # `odin-fw`: the controller on a Cortex-M, replaying Case 1
//!
//! The firmware receives everything as bytes, as a controller without a file
//! system would: per method, a [`ConfigFrame`] (validated on the MCU by
//! `Config::from_frame`, then cast to the firmware's scalar) and the state
//! frames that the host's f64 closed loop of Case 1 visited
//! ([`StateFrame::from_bytes`]). It runs the real [`Controller::step`] on each
//! frame, times it, and compares the command with the one the host's
//! controller computed at the same precision on the same frames.
//!
//! The recording is made by `plant-sim mcu` and embedded with `include_bytes!`
//! (see `build.rs`) in its own linker section, `.replay`, outside the
//! firmware's flash region (see `memory.x`).
//!
//! ## Recording layout (little-endian)
//!
//! | offset | what |
//! |---|---|
//! | 0 | magic `ODINRPL1` |
//! | 8 | `u32` layout version ([`REPLAY_VERSION`]) |
//! | 12 | `u32` number of methods |
//! | 16 | `u32` steps per method |
//! | 20 | `u32` `CONFIG_BYTES`, `STATE_BYTES`, out-record bytes for f32, for f64, 0 |
//! | 40 | per method: config frame, `steps` state frames, `steps` f32 records, `steps` f64 records |
//!
//! An out-record is `status: u32`, `u: [T; 8]`, `z2hat: [T; 6]`.
//!
//! ## Output (semihosting, one `key=value` line per method)
//!
//! Integers only (no float formatting, which would add ~20 KiB of flash);
//! floats travel as IEEE bit patterns in hex. Per-step cost is read from
//! SysTick (24-bit, core clock). Under QEMU with `-icount shift=0` one
//! instruction is 1 ns of virtual time and the mps2 core clock is 25 MHz, so
//! a tick is 40 instructions (the `calib` line measures it). DWT CYCCNT is
//! read too: QEMU does not model it (it reads 0, reported as `cyccnt=0`); on
//! silicon the same firmware reports true cycles.
#![no_std]

use controller::{Config, Controller, Output, StepInput};
use core::mem::MaybeUninit;
use core::sync::atomic::{compiler_fence, Ordering};
use cortex_m::peripheral::{syst::SystClkSource, Peripherals};
use cortex_m_semihosting::{debug, hprintln};
use shared::frame::{ConfigFrame, Fnv, StateFrame, CONFIG_BYTES, FRAME_VERSION, STATE_BYTES};
use shared::Real;

use panic_semihosting as _; // a panic prints its message and exits QEMU with failure

pub mod board;
pub mod serial;

#[allow(dead_code)] // unused by the serial firmware
mod data {
    include!(concat!(env!("OUT_DIR"), "/replay_data.rs"));
}

/// Layout version of the recording.
pub const REPLAY_VERSION: u32 = 1;
/// Bytes of an out-record at precision `T`.
pub const fn out_bytes(scalar_bytes: usize) -> usize {
    4 + 14 * scalar_bytes
}
const HEADER_BYTES: usize = 40;
/// Instructions of the calibration loop (2 per iteration).
pub const CALIB_INSNS: u32 = 200_000;
const PAINT: u32 = 0xCCCC_CCCC;

/// The firmware's scalar: f32 (the production build) or f64.
pub trait Prec: Real {
    /// "f32" / "f64".
    const NAME: &'static str;
    /// Bytes of one value.
    const BYTES: usize;
    /// Reads one little-endian value.
    fn read(b: &[u8]) -> Self;
    /// Writes its little-endian bytes into the hash.
    fn hash(self, h: &mut Fnv);
    /// The static the controller lives in (call once).
    fn slot() -> &'static mut MaybeUninit<Controller<Self>>;
}

impl Prec for f32 {
    fn slot() -> &'static mut MaybeUninit<Controller<f32>> {
        static mut SLOT: MaybeUninit<Controller<f32>> = MaybeUninit::uninit();
        // SAFETY: called once, from `run`; single core, no interrupts use it.
        unsafe { &mut *core::ptr::addr_of_mut!(SLOT) }
    }
    const NAME: &'static str = "f32";
    const BYTES: usize = 4;
    fn read(b: &[u8]) -> Self {
        f32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }
    fn hash(self, h: &mut Fnv) {
        h.bytes(&self.to_bits().to_le_bytes())
    }
}

impl Prec for f64 {
    fn slot() -> &'static mut MaybeUninit<Controller<f64>> {
        static mut SLOT: MaybeUninit<Controller<f64>> = MaybeUninit::uninit();
        // SAFETY: called once, from `run`; single core, no interrupts use it.
        unsafe { &mut *core::ptr::addr_of_mut!(SLOT) }
    }
    const NAME: &'static str = "f64";
    const BYTES: usize = 8;
    fn read(b: &[u8]) -> Self {
        let mut a = [0u8; 8];
        a.copy_from_slice(&b[..8]);
        f64::from_le_bytes(a)
    }
    fn hash(self, h: &mut Fnv) {
        h.bytes(&self.to_bits().to_le_bytes())
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// The parsed header of the embedded recording.
struct Replay {
    bytes: &'static [u8],
    methods: usize,
    steps: usize,
    out32: usize,
    out64: usize,
}

impl Replay {
    fn open() -> Self {
        // Volatile-free but opaque: the optimiser must not constant-fold the recording.
        let bytes: &'static [u8] = core::hint::black_box(&data::REPLAY[..]);
        assert!(bytes.len() >= HEADER_BYTES && &bytes[..8] == b"ODINRPL1", "recording: bad magic");
        assert!(u32_at(bytes, 8) == REPLAY_VERSION, "recording: layout version {} (firmware speaks {REPLAY_VERSION})", u32_at(bytes, 8));
        let r = Self {
            bytes,
            methods: u32_at(bytes, 12) as usize,
            steps: u32_at(bytes, 16) as usize,
            out32: u32_at(bytes, 28) as usize,
            out64: u32_at(bytes, 32) as usize,
        };
        assert!(u32_at(bytes, 20) as usize == CONFIG_BYTES, "recording: config frame size differs from this build's");
        assert!(u32_at(bytes, 24) as usize == STATE_BYTES, "recording: state frame size differs from this build's");
        assert!(r.out32 == out_bytes(4) && r.out64 == out_bytes(8), "recording: out-record size");
        assert!(bytes.len() == HEADER_BYTES + r.methods * r.method_bytes(), "recording: length does not match its header");
        r
    }
    fn method_bytes(&self) -> usize {
        CONFIG_BYTES + self.steps * (STATE_BYTES + self.out32 + self.out64)
    }
    fn method(&self, m: usize) -> &'static [u8] {
        let at = HEADER_BYTES + m * self.method_bytes();
        &self.bytes[at..at + self.method_bytes()]
    }
}

/// What a controller without a file system does at start: decode the
/// configuration frame from bytes, validate it (`Config::from_frame`: version,
/// checksum, every gain and the model), cast it to the firmware's scalar and
/// build the controller, into a static (`.bss`) as a firmware keeps its
/// controller state. Out of line, so the temporaries leave the stack.
#[inline(never)]
fn load_controller<'a, T: Prec>(bytes: &[u8], slot: &'a mut MaybeUninit<Controller<T>>) -> &'a mut Controller<T> {
    let cfg = decode_config(bytes);
    build_controller(&cfg, slot)
}

/// Bytes → validated `Config<f64>` (separate frame: its temporaries, a
/// Model<f64> among them, are gone before the controller is built).
#[inline(never)]
fn decode_config(bytes: &[u8]) -> Config<f64> {
    let cf: &[u8; CONFIG_BYTES] = bytes.try_into().expect("config frame length");
    match Config::<f64>::from_frame(&ConfigFrame::from_bytes(cf)) {
        Ok(c) => c,
        Err(e) => panic!("config frame refused: {e}"),
    }
}

#[inline(never)]
fn build_controller<'a, T: Prec>(cfg: &Config<f64>, slot: &'a mut MaybeUninit<Controller<T>>) -> &'a mut Controller<T> {
    match Controller::<T>::new(cfg.cast::<T>()) {
        Ok(c) => slot.write(c),
        Err(e) => panic!("controller refused the config: {e}"),
    }
}

/// One controller step, out of line so that the timed window is exactly the call.
#[inline(never)]
fn timed_step<T: Prec>(ctrl: &mut Controller<T>, inp: &StepInput<T>) -> Output<T> {
    ctrl.step(inp)
}

// Linker symbols of cortex-m-rt (only their addresses are used).
extern "C" {
    static __sheap: u32;
    static _stack_start: u32;
}

fn stack_bottom() -> usize {
    core::ptr::addr_of!(__sheap) as usize
}
fn stack_top() -> usize {
    core::ptr::addr_of!(_stack_start) as usize
}

/// Fills the free stack (from the heap start up to just below the current
/// stack pointer) with a pattern.
#[inline(never)]
fn paint_stack() {
    let sp = cortex_m::register::msp::read() as usize;
    let end = (sp - 64) & !3;
    let mut p = (stack_bottom() + 3) & !3;
    while p < end {
        // SAFETY: [__sheap, sp-64) is unused RAM below the live stack; no interrupt is enabled.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// The lowest stack address written since [`paint_stack`].
fn stack_low_water() -> usize {
    let mut p = (stack_bottom() + 3) & !3;
    let top = stack_top();
    // SAFETY: reads of RAM between the heap start and the stack top.
    while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    p
}

#[inline(always)]
pub(crate) fn ticks_now() -> u32 {
    cortex_m::peripheral::SYST::get_current()
}

/// SysTick ticks taken by exactly [`CALIB_INSNS`] instructions.
#[inline(never)]
pub(crate) fn calibrate() -> u32 {
    let n = CALIB_INSNS / 2;
    compiler_fence(Ordering::SeqCst);
    let t0 = ticks_now();
    // SAFETY: a register-only countdown loop: `subs` + `bne`, 2 instructions per iteration.
    unsafe {
        core::arch::asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
    let t1 = ticks_now();
    compiler_fence(Ordering::SeqCst);
    t0.wrapping_sub(t1) & 0x00FF_FFFF
}

/// Runs the whole replay at precision `T` and exits QEMU (0 = ran to the end).
pub fn run<T: Prec>() -> ! {
    let mut cp = Peripherals::take().unwrap();
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(0x00FF_FFFF);
    cp.SYST.clear_current();
    cp.SYST.enable_counter();
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();

    let calib = calibrate();
    let c0 = cortex_m::peripheral::DWT::cycle_count();
    let _ = calibrate();
    let cyc_calib = cortex_m::peripheral::DWT::cycle_count().wrapping_sub(c0);
    hprintln!(
        "odin-fw precision={} state_bytes={} config_bytes={} frame_version={} controller_bytes={}",
        T::NAME,
        STATE_BYTES,
        CONFIG_BYTES,
        FRAME_VERSION,
        core::mem::size_of::<Controller<T>>()
    );
    hprintln!("calib insns={} ticks={} cyccnt={}", CALIB_INSNS, calib, cyc_calib);

    let rp = Replay::open();
    let slot = T::slot();
    hprintln!("replay methods={} steps={} bytes={}", rp.methods, rp.steps, rp.bytes.len());
    let (out_len, out_off) = if T::BYTES == 4 { (rp.out32, 0) } else { (rp.out64, rp.steps * rp.out32) };

    for m in 0..rp.methods {
        let blk = rp.method(m);
        // Stack high-water per method, painted twice: over the configuration and
        // the controller's construction, then over the replay loop.
        paint_stack();
        let ctrl = load_controller::<T>(&blk[..CONFIG_BYTES], slot);
        let method = ctrl.config().method;
        let low_cfg = stack_low_water();
        paint_stack();
        let states = &blk[CONFIG_BYTES..CONFIG_BYTES + rp.steps * STATE_BYTES];
        let outs = &blk[CONFIG_BYTES + rp.steps * STATE_BYTES + out_off..][..rp.steps * out_len];

        let (mut tsum, mut tmax, mut tmin) = (0u64, 0u32, u32::MAX);
        let mut cyc = 0u64;
        let (mut du, mut dz) = (0.0f64, 0.0f64);
        let (mut mis_u, mut mis_z, mut mis_st) = (0u32, 0u32, 0u32);
        let mut h = Fnv::default();
        let sp_loop = cortex_m::register::msp::read() as usize;
        for k in 0..rp.steps {
            let mut sb = [0u8; STATE_BYTES];
            sb.copy_from_slice(&states[k * STATE_BYTES..(k + 1) * STATE_BYTES]);
            let st = StateFrame::from_bytes(&sb);
            assert!(st.version == FRAME_VERSION, "state frame {k}: version {}", st.version);
            let inp = core::hint::black_box(StepInput { k: st.seq, eta: st.eta.map(T::of), nu: st.nu.map(T::of) });

            compiler_fence(Ordering::SeqCst);
            let c0 = cortex_m::peripheral::DWT::cycle_count();
            let t0 = ticks_now();
            let out = timed_step(ctrl, &inp);
            let t1 = ticks_now();
            let c1 = cortex_m::peripheral::DWT::cycle_count();
            compiler_fence(Ordering::SeqCst);
            let out = core::hint::black_box(out);

            let dt = t0.wrapping_sub(t1) & 0x00FF_FFFF;
            tsum += dt as u64;
            tmax = tmax.max(dt);
            tmin = tmin.min(dt);
            cyc += c1.wrapping_sub(c0) as u64;

            // Compare with the host's command at the same precision.
            let e = &outs[k * out_len..(k + 1) * out_len];
            let st_host = u32_at(e, 0);
            if st_host != out.status {
                mis_st += 1;
            }
            h.u32(out.status);
            for (i, &x) in out.u.iter().enumerate() {
                let y = T::read(&e[4 + i * T::BYTES..]);
                if x.to_f64().to_bits() != y.to_f64().to_bits() {
                    mis_u += 1;
                }
                du = du.max((x.to_f64() - y.to_f64()).abs_());
                x.hash(&mut h);
            }
            for (i, &x) in out.z2hat.iter().enumerate() {
                let y = T::read(&e[4 + (8 + i) * T::BYTES..]);
                if x.to_f64().to_bits() != y.to_f64().to_bits() {
                    mis_z += 1;
                }
                dz = dz.max((x.to_f64() - y.to_f64()).abs_());
                x.hash(&mut h);
            }
        }
        let low_loop = stack_low_water();
        hprintln!(
            "method={} steps={} ticks_sum={} ticks_max={} ticks_min={} cyccnt_sum={} stack_total={} stack_config={} stack_loop={} stack_step={} u_maxdiff_bits={:#018x} z2_maxdiff_bits={:#018x} u_mismatch={} z2_mismatch={} status_mismatch={} out_fnv={:#018x}",
            method.id(),
            rp.steps,
            tsum,
            tmax,
            tmin,
            cyc,
            stack_top() - low_cfg.min(low_loop),
            stack_top() - low_cfg,
            stack_top() - low_loop,
            sp_loop.saturating_sub(low_loop),
            du.to_bits(),
            dz.to_bits(),
            mis_u,
            mis_z,
            mis_st,
            h.0
        );
    }
    hprintln!("done");
    debug::exit(debug::EXIT_SUCCESS);
    #[allow(clippy::empty_loop)]
    loop {}
}

/// HardFault: report and exit QEMU with failure (instead of spinning until `timeout`).
#[cortex_m_rt::exception]
unsafe fn HardFault(ef: &cortex_m_rt::ExceptionFrame) -> ! {
    hprintln!("HardFault at pc={:#010x}", ef.pc());
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}
