//! # `mac-fw`: what a frame MAC costs on the Cortex-M4F
//!
//! Measures, under QEMU `mps2-an386` with `-icount shift=0` (one instruction
//! per ns of virtual time; SysTick at 25 MHz, so one tick is 40
//! instructions — the `calib` line checks it), the instructions of one MAC
//! over the frames the controller handles every step:
//!
//! | line | what |
//! |---|---|
//! | `mac=siphash24` | `shared::auth::Key::tag` (what the link uses): SipHash-2-4, 128-bit key, context + kind + session + frame bytes |
//! | `mac=siphash24_step` | the controller's per-step work: verify a state's tag + tag its command (`Key::verify` + `Key::tag_command`, from the frames) |
//! | `mac=hmac_sha256` | HMAC-SHA256 (`hmac` + `sha2`, software SHA-256), keyed per message |
//! | `mac=hmac_sha256_prekeyed` | the same from a precomputed keyed state (cloned), the cheapest HMAC can be |
//! | `mac=blake3_keyed` | keyed BLAKE3 (`blake3`, portable, no_std) |
//!
//! Integers only (`insns_min`, `insns_max` over 8 runs each); `done` at the end.
//! Build and run: `cargo run --release` in this directory (see the README).
#![no_std]
#![no_main]

use core::hint::black_box;
use core::sync::atomic::{compiler_fence, Ordering};
use cortex_m::peripheral::{syst::SystClkSource, Peripherals, SYST};
use cortex_m_semihosting::{debug, hprintln};
use hmac::{Hmac, Mac};
use shared::auth::{Domain, Key};
use shared::frame::{CommandFrame, ConfigFrame, StateFrame, COMMAND_BYTES, CONFIG_BYTES, STATE_BYTES};

use panic_semihosting as _;

const CALIB_INSNS: u32 = 200_000;
const RUNS: usize = 8;

#[inline(always)]
fn ticks() -> u32 {
    SYST::get_current()
}

#[inline(never)]
fn calibrate() -> u32 {
    let n = CALIB_INSNS / 2;
    compiler_fence(Ordering::SeqCst);
    let t0 = ticks();
    // SAFETY: a register-only countdown loop: `subs` + `bne`, 2 instructions per iteration.
    unsafe {
        core::arch::asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
    let t1 = ticks();
    compiler_fence(Ordering::SeqCst);
    t0.wrapping_sub(t1) & 0x00FF_FFFF
}

/// Min and max SysTick ticks of `f` over [`RUNS`] runs.
fn measure(mut f: impl FnMut() -> u64) -> (u32, u32, u64) {
    let (mut lo, mut hi, mut out) = (u32::MAX, 0u32, 0u64);
    for _ in 0..RUNS {
        compiler_fence(Ordering::SeqCst);
        let t0 = ticks();
        let r = f();
        let t1 = ticks();
        compiler_fence(Ordering::SeqCst);
        out = black_box(r);
        let dt = t0.wrapping_sub(t1) & 0x00FF_FFFF;
        lo = lo.min(dt);
        hi = hi.max(dt);
    }
    (lo, hi, out)
}

#[inline(never)]
fn sip(key: &Key, dom: Domain, session: u64, b: &[u8]) -> u64 {
    key.tag(dom, session, b)
}

/// What the controller adds per step: check the state's tag, tag the command.
#[inline(never)]
fn sip_step(key: &Key, session: u64, st: &StateFrame, st_tag: u64, cmd: &CommandFrame) -> u64 {
    let ok = key.verify(Domain::State, session, &st.to_bytes(), st_tag);
    key.tag_command(session, cmd) ^ ok as u64
}

fn fold(t: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&t[..8]);
    u64::from_le_bytes(a)
}

#[inline(never)]
fn hmac_fresh(key: &[u8; 16], session: u64, b: &[u8]) -> u64 {
    let mut m = <Hmac<sha2::Sha256> as Mac>::new_from_slice(key).expect("any key length");
    m.update(&session.to_le_bytes());
    m.update(b);
    fold(&m.finalize().into_bytes())
}

#[inline(never)]
fn hmac_prekeyed(keyed: &Hmac<sha2::Sha256>, session: u64, b: &[u8]) -> u64 {
    let mut m = keyed.clone();
    m.update(&session.to_le_bytes());
    m.update(b);
    fold(&m.finalize().into_bytes())
}

#[inline(never)]
fn blake3_keyed(key: &[u8; 32], session: u64, b: &[u8]) -> u64 {
    let mut h = blake3::Hasher::new_keyed(key);
    h.update(&session.to_le_bytes());
    h.update(b);
    fold(h.finalize().as_bytes())
}

fn line(mac: &str, frame: &str, bytes: usize, r: (u32, u32, u64), per_tick: u32) {
    hprintln!("mac={} frame={} bytes={} insns_min={} insns_max={} check={:#x}", mac, frame, bytes, r.0 * per_tick, r.1 * per_tick, r.2 & 0xffff);
}

#[cortex_m_rt::entry]
fn main() -> ! {
    let mut cp = Peripherals::take().unwrap();
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(0x00FF_FFFF);
    cp.SYST.clear_current();
    cp.SYST.enable_counter();
    let calib = calibrate();
    let per_tick = CALIB_INSNS / calib.max(1);
    hprintln!("calib insns={} ticks={} insns_per_tick={}", CALIB_INSNS, calib, per_tick);

    let key = Key(*black_box(b"0123456789abcdef"));
    let key32 = *black_box(b"0123456789abcdef0123456789abcdef");
    let session = black_box(0x5eed_0f0d_1a2b_3c4du64);
    let st = StateFrame::new(1234, [1.0, 1.0, -1.0, 0.17, 0.17, 0.70], [0.31, 0.12, 0.18, 0.21, 0.17, 0.19]);
    let mut cmd = CommandFrame { version: 1, seq: 1234, ..Default::default() };
    cmd.u = [12.5, -3.0, 7.25, 0.5, 1.0, -1.5, 2.0, 3.0];
    let cfg = ConfigFrame::default().seal();
    let sb: [u8; STATE_BYTES] = black_box(st.to_bytes());
    let cb: [u8; COMMAND_BYTES] = black_box(cmd.to_bytes());
    let fb: [u8; CONFIG_BYTES] = black_box(cfg.to_bytes());
    let frames: [(&str, &[u8], Domain); 3] = [("state", &sb, Domain::State), ("command", &cb, Domain::Command), ("config", &fb, Domain::Config)];

    let keyed = <Hmac<sha2::Sha256> as Mac>::new_from_slice(&key.0).expect("any key length");
    for (name, b, dom) in frames {
        line("siphash24", name, b.len(), measure(|| sip(&key, dom, session, black_box(b))), per_tick);
        line("hmac_sha256", name, b.len(), measure(|| hmac_fresh(&key.0, session, black_box(b))), per_tick);
        line("hmac_sha256_prekeyed", name, b.len(), measure(|| hmac_prekeyed(&keyed, session, black_box(b))), per_tick);
        line("blake3_keyed", name, b.len(), measure(|| blake3_keyed(&key32, session, black_box(b))), per_tick);
    }
    let st_tag = key.tag_state(session, &st);
    line(
        "siphash24_step",
        "state+command",
        STATE_BYTES + COMMAND_BYTES,
        measure(|| sip_step(&key, session, black_box(&st), black_box(st_tag), black_box(&cmd))),
        per_tick,
    );
    hprintln!("done");
    debug::exit(debug::EXIT_SUCCESS);
    #[allow(clippy::empty_loop)]
    loop {}
}
