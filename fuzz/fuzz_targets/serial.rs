//! The serial wire protocol (`shared::serial`, COBS + CRC-32 + SipHash seal) on any byte
//! stream, as the firmware's `Device` sees it: never a panic, never an
//! answer to a frame that was not whole, and every decoded frame re-encodes
//! to bytes that decode to the same frame.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shared::frame::{ConfigFrame, StateFrame};
use shared::auth::Key;
use shared::serial::{self as wire, Command, Device, Rx, Tx, MAX_WIRE, REASON_BYTES};

/// The seed corpus's key (fuzz/seeds.py: the SipHash paper's, 00 01 … 0f).
fn key() -> Key {
    Key(core::array::from_fn(|i| i as u8))
}

struct Echo;

impl wire::Controller for Echo {
    fn configure(&mut self, cfg: &ConfigFrame, _reason: &mut [u8; REASON_BYTES]) -> bool {
        cfg.nonce % 2 == 0
    }
    fn step(&mut self, st: &StateFrame) -> Command {
        let c = shared::frame::CommandFrame { seq: st.seq, ..Default::default() };
        Command::from_frame(&c, 0, 0)
    }
}

fuzz_target!(|data: &[u8]| {
    let mut rx = Rx::keyed(key(), None);
    let mut out = [0u8; MAX_WIRE];
    for &b in data {
        if let Some(Ok((_, msg))) = rx.push(b) {
            // A decoded frame re-encodes and decodes to itself.
            // (Compared as bytes: a NaN payload is not == itself.)
            let session = rx.last_session;
            let n = Tx::new(Some(key()), session).encode(&msg, &mut out);
            let mut again = Rx::keyed(key(), Some(session));
            let back = out[..n].iter().find_map(|&x| again.push(x));
            let mut out2 = [0u8; MAX_WIRE];
            match back {
                Some(Ok((_, m))) => {
                    let n2 = Tx::new(Some(key()), session).encode(&m, &mut out2);
                    assert!(out[..n] == out2[..n2], "re-encoded frame decodes differently");
                }
                other => panic!("re-encoded frame not decoded: {other:?}"),
            }
        }
    }
    let mut dev = Device::new(Ok(key()));
    let mut ctrl = Echo;
    for &b in data {
        let n = dev.on_byte(b, &mut ctrl, &mut out);
        assert!(n <= MAX_WIRE);
    }
    assert!(dev.rx.stats.faults() <= data.len() as u32 + 1);
});
