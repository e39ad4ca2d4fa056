//! Property tests of the serial wire protocol (`shared::serial`): every
//! message round-trips with its bits, a damaged frame is never acted on,
//! line noise is never a frame. (Here and not in `shared`, whose dependency
//! graph must stay free of `std` for the firmware.)

use proptest::prelude::*;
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
        (any::<u64>(), any::<u32>(), any::<u32>(), any::<u32>(), f64s::<8>(), f64s::<6>())
            .prop_map(|(seq, status, ticks, cycles, u, z2hat)| Msg::Command(Command { seq, status, ticks, cycles, u, z2hat })),
        (any::<bool>(), any::<u64>(), "[ -~]{0,120}").prop_map(|(ok, n, r)| Msg::Ack(Ack::new(ok, n, &r))),
        (any::<u64>(), any::<u32>(), f64s::<6>())
            .prop_map(|(nonce, method, reference)| Msg::Config(ConfigFrame { version: FRAME_VERSION, method, nonce, reference, ..Default::default() }.seal())),
        Just(Msg::StatsRequest),
    ]
}

fn same(a: &Msg, b: &Msg) -> bool {
    // Bit-level equality (NaN payloads included).
    let (mut x, mut y) = ([0u8; MAX_PAYLOAD], [0u8; MAX_PAYLOAD]);
    let (n, m) = (payload(a, 0, &mut x), payload(b, 0, &mut y));
    x[..n] == y[..m]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    /// Every message comes back with its bits, whatever the floats hold.
    #[test]
    fn round_trip(m in msg(), seq in any::<u32>()) {
        let mut tx = Tx { next_seq: seq };
        let mut out = [0u8; MAX_WIRE];
        let n = tx.encode(&m, &mut out);
        prop_assert!(n <= wire_bytes(m.kind().body_len()) && n <= MAX_WIRE);
        prop_assert!(!out[1..n - 1].contains(&0));
        let mut rx = Rx::new();
        let got: Vec<_> = out[..n].iter().filter_map(|&b| rx.push(b)).collect();
        prop_assert_eq!(got.len(), 1);
        let (s, back) = got[0].unwrap();
        prop_assert_eq!(s, seq);
        prop_assert!(same(&m, &back));
    }

    /// Any one byte changed anywhere: never a different message taken.
    #[test]
    fn one_changed_byte_is_never_acted_on(m in msg(), at in any::<prop::sample::Index>(), x in 1u8..=255) {
        let mut out = [0u8; MAX_WIRE];
        let n = Tx::default().encode(&m, &mut out);
        let i = at.index(n);
        out[i] ^= x;
        let mut rx = Rx::new();
        for (_, back) in out[..n].iter().chain(&[0u8]).filter_map(|&b| rx.push(b)).flatten() {
            prop_assert!(same(&m, &back), "a damaged frame was taken as another message");
        }
    }

    /// Line noise never panics and never yields a frame (CRC-32 on top of the header checks).
    #[test]
    fn noise_is_never_a_frame(noise in proptest::collection::vec(any::<u8>(), 0..4000)) {
        let mut rx = Rx::new();
        let oks = noise.iter().filter_map(|&b| rx.push(b)).filter(|r| r.is_ok()).count();
        prop_assert_eq!(oks, 0);
    }
}
