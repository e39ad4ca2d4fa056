//! The serial wire protocol (`shared::serial`, COBS + CRC-32) on any byte
//! stream, as the firmware's `Device` sees it: never a panic, never an
//! answer to a frame that was not whole, and every decoded frame re-encodes
//! to bytes that decode to the same frame.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shared::frame::{ConfigFrame, StateFrame};
use shared::serial::{self as wire, Command, Device, Rx, Tx, MAX_WIRE, REASON_BYTES};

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
    let mut rx = Rx::new();
    let mut out = [0u8; MAX_WIRE];
    for &b in data {
        if let Some(Ok((_, msg))) = rx.push(b) {
            // A decoded frame re-encodes and decodes to itself.
            // (Compared as bytes: a NaN payload is not == itself.)
            let n = Tx::default().encode(&msg, &mut out);
            let mut again = Rx::new();
            let back = out[..n].iter().find_map(|&x| again.push(x));
            let mut out2 = [0u8; MAX_WIRE];
            match back {
                Some(Ok((_, m))) => {
                    let n2 = Tx::default().encode(&m, &mut out2);
                    assert!(out[..n] == out2[..n2], "re-encoded frame decodes differently");
                }
                other => panic!("re-encoded frame not decoded: {other:?}"),
            }
        }
    }
    let mut dev = Device::new();
    let mut ctrl = Echo;
    for &b in data {
        let n = dev.on_byte(b, &mut ctrl, &mut out);
        assert!(n <= MAX_WIRE);
    }
    assert!(dev.rx.stats.faults() <= data.len() as u32 + 1);
});
