//! Property tests of the serial wire protocol (`shared::serial`): every
//! message round-trips with its bits, a damaged frame is never acted on,
//! line noise is never a frame. (Here and not in `shared`, whose dependency
//! graph must stay free of `std` for the firmware.)

use proptest::prelude::*;
use shared::auth::Key;
use shared::frame::{ConfigFrame, StateFrame, FRAME_VERSION};
use shared::serial::*;
use std::vec::Vec;

fn f64s<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    proptest::array::uniform(any::<u64>().prop_map(f64::from_bits))
}

fn msg() -> impl Strategy<Value = Msg> {
    prop_oneof![
        (any::<u64>(), any::<u32>(), f64s::<6>(), f64s::<6>()).prop_map(|(seq, flags, eta, nu)| Msg::State(StateFrame {
            version: FRAME_VERSION,
            flags,
            seq,
            sent_ns: 0,
            eta,
            nu
        })),
        (any::<u64>(), any::<u32>(), any::<u32>(), any::<u32>(), any::<u32>(), f64s::<8>(), f64s::<6>())
            .prop_map(|(seq, status, ticks, cycles, mac_ticks, u, z2hat)| Msg::Command(Command { seq, status, ticks, cycles, mac_ticks, u, z2hat })),
        (any::<bool>(), any::<u64>(), "[ -~]{0,120}").prop_map(|(ok, n, r)| Msg::Ack(Ack::new(ok, n, &r))),
        (any::<u64>(), any::<u32>(), f64s::<6>())
            .prop_map(|(nonce, method, reference)| Msg::Config(ConfigFrame { version: FRAME_VERSION, method, nonce, reference, ..Default::default() }.seal())),
        Just(Msg::StatsRequest),
    ]
}

/// CRC-32/ISO-HDLC, bitwise (reflected 0xEDB88320, init and xorout all ones).
fn crc32(b: &[u8]) -> u32 {
    let mut c = !0u32;
    for &x in b {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { (c >> 1) ^ 0xEDB8_8320 } else { c >> 1 };
        }
    }
    !c
}

fn same(a: &Msg, b: &Msg) -> bool {
    // Bit-level equality (NaN payloads included).
    let (mut x, mut y) = ([0u8; MAX_PAYLOAD], [0u8; MAX_PAYLOAD]);
    let (n, m) = (payload(a, 0, None, &mut x), payload(b, 0, None, &mut y));
    x[..n] == y[..m]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    /// Every message comes back with its bits, whatever the floats hold.
    #[test]
    fn round_trip(m in msg(), seq in any::<u32>(), k in any::<[u8; 16]>(), session in any::<u64>()) {
        let mut tx = Tx { next_seq: seq, ..Tx::new(Some(Key(k)), session) };
        let mut out = [0u8; MAX_WIRE];
        let n = tx.encode(&m, &mut out);
        prop_assert!(n <= wire_bytes(m.kind().body_len()) && n <= MAX_WIRE);
        prop_assert!(!out[1..n - 1].contains(&0));
        let mut rx = Rx::keyed(Key(k), Some(session));
        let got: Vec<_> = out[..n].iter().filter_map(|&b| rx.push(b)).collect();
        prop_assert_eq!(got.len(), 1);
        prop_assert_eq!(rx.last_session, session);
        let (s, back) = got[0].unwrap();
        prop_assert_eq!(s, seq);
        prop_assert!(same(&m, &back));
    }

    /// Any one byte changed anywhere: never a different message taken.
    #[test]
    fn one_changed_byte_is_never_acted_on(m in msg(), at in any::<prop::sample::Index>(), x in 1u8..=255) {
        let mut out = [0u8; MAX_WIRE];
        let n = Tx::new(Some(Key([7; 16])), 3).encode(&m, &mut out);
        let i = at.index(n);
        out[i] ^= x;
        let mut rx = Rx::keyed(Key([7; 16]), Some(3));
        for (_, back) in out[..n].iter().chain(&[0u8]).filter_map(|&b| rx.push(b)).flatten() {
            prop_assert!(same(&m, &back), "a damaged frame was taken as another message");
        }
    }

    /// Line noise never panics and never yields a frame (CRC-32 on top of the header checks).
    #[test]
    fn noise_is_never_a_frame(noise in proptest::collection::vec(any::<u8>(), 0..4000)) {
        let mut rx = Rx::keyed(Key([7; 16]), None);
        let oks = noise.iter().filter_map(|&b| rx.push(b)).filter(|r| r.is_ok()).count();
        prop_assert_eq!(oks, 0);
    }

    /// Any byte changed and the CRC made right again (what a forger without
    /// the key can do): the tag catches it; never taken.
    #[test]
    fn a_change_with_a_fixed_crc_is_a_mac_fault(m in msg(), at in any::<prop::sample::Index>(), x in 1u8..=255) {
        let k = Key([9; 16]);
        let mut p = [0u8; MAX_PAYLOAD];
        let n = payload(&m, 0, Some((&k, 5)), &mut p);
        let i = at.index(n - CRC_BYTES);
        p[i] ^= x;
        let c = crc32(&p[..n - CRC_BYTES]);
        p[n - CRC_BYTES..n].copy_from_slice(&c.to_le_bytes());
        let mut w = [0u8; MAX_WIRE];
        let len = frame_payload(&p[..n], &mut w);
        let mut rx = Rx::keyed(k, Some(5));
        let got: Vec<_> = w[..len].iter().filter_map(|&b| rx.push(b)).collect();
        prop_assert_eq!(got.len(), 1);
        prop_assert!(got[0].is_err(), "a changed frame was taken");
        // A changed header byte can make it another shape (garbage, version, truncated); the rest is the tag's.
        if i >= HEADER_BYTES {
            prop_assert_eq!(got[0], Err(Fault::Mac));
        }
    }
}
