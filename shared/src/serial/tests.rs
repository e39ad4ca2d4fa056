//! The serial protocol's tests: round trips, every fault kind, the key store.

use super::*;
use crate::auth::Key;
use crate::frame::{ConfigFrame, StateFrame, CONFIG_BYTES, FRAME_VERSION};

fn state(k: u64) -> StateFrame {
    StateFrame::new(k, [1.0, -2.5, 3.25, 0.1, -0.2, 0.3], [f64::MIN_POSITIVE, 0.0, -0.0, 1e300, -1e-300, 7.0])
}

fn key(x: u8) -> Key {
    Key(core::array::from_fn(|i| i as u8 ^ x))
}

fn wire(tx: &mut Tx, m: &Msg) -> std::vec::Vec<u8> {
    let mut out = [0u8; MAX_WIRE];
    let n = tx.encode(m, &mut out);
    out[..n].to_vec()
}

fn feed(rx: &mut Rx, bytes: &[u8]) -> std::vec::Vec<Result<(u32, Msg), Fault>> {
    bytes.iter().filter_map(|&b| rx.push(b)).collect()
}

extern crate std;

#[test]
fn sizes_are_what_the_docs_say() {
    assert_eq!(STATE_BODY, 108);
    assert_eq!(COMMAND_BODY, 136);
    assert_eq!(STATS_BODY, 48);
    assert_eq!(wire_bytes(STATE_BODY), 139);
    assert_eq!(wire_bytes(COMMAND_BODY), 167);
    assert_eq!(wire_bytes(CONFIG_BYTES), 938);
    assert_eq!(wire_bytes(ACK_BODY), 175);
    assert_eq!(wire_bytes(0), 31);
    assert_eq!(wire_bytes(STATS_BODY), 79);
    let mut tx = Tx::new(Some(key(0)), 9);
    assert_eq!(wire(&mut tx, &Msg::State(state(3))).len(), wire_bytes(STATE_BODY));
    for k in Kind::ALL {
        assert_eq!(Kind::from_u8(k as u8), Some(k));
    }
    assert_eq!(Kind::from_u8(0), None);
    assert_eq!(Kind::from_u8(7), None);
}

#[test]
fn every_kind_round_trips() {
    let cfg = ConfigFrame { version: FRAME_VERSION, method: 2, nonce: 0xDEAD_BEEF, control_period_s: 0.01, ..Default::default() }.seal();
    let mut ack = Ack::new(false, 9, "gain `K`: must be > 0 — got −1");
    ack.calib_insns = 200_000;
    ack.calib_ticks = 5000;
    let cmd = Command { seq: 77, status: 8, ticks: 175, cycles: 0, mac_ticks: 107, u: [1.5; 8], z2hat: [-0.25; 6] };
    let st = RxStats {
        frames: 1,
        garbage: 2,
        bad_version: 3,
        oversize: 4,
        truncated: 5,
        crc: 6,
        mac: 11,
        session: 12,
        duplicate: 7,
        out_of_order: 8,
        lost: 9,
        unexpected: 10,
    };
    let msgs = [Msg::Config(cfg), Msg::Ack(ack), Msg::State(state(5)), Msg::Command(cmd), Msg::StatsRequest, Msg::Stats(st)];
    let mut tx = Tx::new(Some(key(1)), 0xDEAD_BEEF);
    let mut rx = Rx::keyed(key(1), Some(0xDEAD_BEEF));
    for (i, m) in msgs.iter().enumerate() {
        let got = feed(&mut rx, &wire(&mut tx, m));
        assert_eq!(got, std::vec![Ok((i as u32, *m))]);
        assert_eq!(rx.last_session, 0xDEAD_BEEF);
    }
    assert_eq!(rx.stats, RxStats { frames: 6, ..Default::default() });
    assert_eq!(ack.reason_str(), "gain `K`: must be > 0 — got −1");
}

/// The wire bytes rebuilt by hand from the format in the module docs.
#[test]
fn layout_matches_the_docs() {
    let k = key(0);
    let mut tx = Tx { next_seq: 0x0102_0304, ..Tx::new(Some(k.clone()), 0x1112_1314_1516_1718) };
    let w = wire(&mut tx, &Msg::StatsRequest);
    // payload: 03 05 00 00 04 03 02 01 · session LE · tag LE · crc(4)
    let mut p = std::vec![3u8, 5, 0, 0, 4, 3, 2, 1];
    // the tag: SipHash-2-4 of "odin-ftc" ‖ 6 ‖ session ‖ header, in one piece
    let tag = {
        use core::hash::Hasher;
        let mut h = siphasher::sip::SipHasher24::new_with_key(&k.0);
        let mut all = std::vec::Vec::from(*b"odin-ftc");
        all.push(6);
        all.extend_from_slice(&0x1112_1314_1516_1718u64.to_le_bytes());
        all.extend_from_slice(&p);
        h.write(&all);
        h.finish()
    };
    p.extend_from_slice(&0x1112_1314_1516_1718u64.to_le_bytes());
    p.extend_from_slice(&tag.to_le_bytes());
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&p);
    assert_eq!(crc, {
        // bitwise CRC-32 (reflected 0xEDB88320, init and xorout all ones)
        let mut c = !0u32;
        for &b in &p {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { (c >> 1) ^ 0xEDB8_8320 } else { c >> 1 };
            }
        }
        !c
    });
    p.extend_from_slice(&crc.to_le_bytes());
    // hand COBS: each zero becomes the distance to the next one.
    let mut expect = std::vec![0u8];
    let mut block = std::vec::Vec::new();
    for &b in &p {
        if b == 0 {
            expect.push(block.len() as u8 + 1);
            expect.append(&mut block);
        } else {
            block.push(b);
        }
    }
    expect.push(block.len() as u8 + 1);
    expect.append(&mut block);
    expect.push(0);
    assert_eq!(w, expect);
}

#[test]
fn faults_are_detected_counted_and_dropped() {
    let k = key(2);
    let mut tx = Tx::new(Some(k.clone()), 7);
    let mut rx = Rx::keyed(k.clone(), Some(7));
    let good = wire(&mut tx, &Msg::State(state(0)));
    assert!(matches!(feed(&mut rx, &good)[..], [Ok((0, Msg::State(_)))]));
    // A flipped data byte: the CRC catches it.
    let mut p = [0u8; MAX_PAYLOAD];
    let n = payload(&Msg::State(state(1)), tx.next_seq, Some((&k, 7)), &mut p);
    tx.next_seq += 1;
    p[20] ^= 0x40;
    let mut w = [0u8; MAX_WIRE];
    let m = frame_payload(&p[..n], &mut w);
    assert_eq!(feed(&mut rx, &w[..m]), std::vec![Err(Fault::Crc)]);
    // Truncated: the first half, then the delimiter.
    let f2 = wire(&mut tx, &Msg::State(state(2)));
    let mut cut = f2[..f2.len() / 2].to_vec();
    cut.push(0);
    assert_eq!(feed(&mut rx, &cut), std::vec![Err(Fault::Truncated)]);
    // Garbage between frames.
    assert_eq!(feed(&mut rx, b"\0AT+GARBAGE\r\n\0"), std::vec![Err(Fault::Garbage)]);
    // Frame 3 taken (2 was lost to the truncation: one gap).
    let f3 = wire(&mut tx, &Msg::State(state(3)));
    assert!(matches!(feed(&mut rx, &f3)[..], [Ok((3, _))]));
    // Duplicate, then an old one.
    assert_eq!(feed(&mut rx, &f3), std::vec![Err(Fault::Duplicate)]);
    assert_eq!(feed(&mut rx, &good), std::vec![Err(Fault::OutOfOrder)]);
    // Dropped frames 4 and 5: a gap of 2 when 6 arrives.
    let _ = wire(&mut tx, &Msg::State(state(4)));
    let _ = wire(&mut tx, &Msg::State(state(5)));
    assert!(matches!(feed(&mut rx, &wire(&mut tx, &Msg::State(state(6))))[..], [Ok((6, _))]));
    // Another version.
    let n = payload(&Msg::State(state(7)), tx.next_seq, Some((&k, 7)), &mut p);
    p[0] = SERIAL_VERSION - 1;
    let m = frame_payload(&p[..n], &mut w);
    assert_eq!(feed(&mut rx, &w[..m]), std::vec![Err(Fault::BadVersion)]);
    // Oversize: a long run of non-zero bytes.
    let mut big = std::vec![0u8];
    big.extend(std::iter::repeat_n(0x55u8, MAX_WIRE + 10));
    big.push(0);
    assert_eq!(feed(&mut rx, &big), std::vec![Err(Fault::Oversize)]);
    assert_eq!(
        rx.stats,
        RxStats {
            frames: 3,
            crc: 1,
            truncated: 1,
            garbage: 1,
            duplicate: 1,
            out_of_order: 1,
            lost: 1 + 2 + 1,
            bad_version: 1,
            oversize: 1,
            ..Default::default()
        }
    );
    // Idle line is not a fault.
    assert!(feed(&mut rx, &[0, 0, 0]).is_empty());
}

/// Issue 9's last item: a frame sealed under another key, unsealed, with
/// a flipped tag byte (CRC made right again) or of another session is
/// counted (`mac` / `session`) and dropped, and does not move `seq`.
#[test]
fn forged_frames_are_mac_or_session_faults_and_never_taken() {
    let k = key(3);
    let mut rx = Rx::keyed(k.clone(), Some(40));
    let mut p = [0u8; MAX_PAYLOAD];
    let mut w = [0u8; MAX_WIRE];
    let mut frame = |seal: Option<(&Key, u64)>, seq: u32, flip: Option<usize>| {
        let n = payload(&Msg::State(state(seq as u64)), seq, seal, &mut p);
        if let Some(i) = flip {
            p[i] ^= 0x01;
            let c = CRC32.checksum(&p[..n - 4]);
            p[n - 4..n].copy_from_slice(&c.to_le_bytes());
        }
        let m = frame_payload(&p[..n], &mut w);
        w[..m].to_vec()
    };
    let other = key(4);
    let tag_at = HEADER_BYTES + STATE_BODY + 8;
    let cases = [
        frame(Some((&other, 40)), 0, None),
        frame(None, 0, None),
        frame(Some((&k, 40)), 0, Some(tag_at + 3)),
        frame(Some((&k, 40)), 0, Some(tag_at - 8)), // the session, rewritten without the key
        frame(Some((&k, 40)), 0, Some(20)),         // the body, CRC made right
    ];
    for c in &cases {
        assert_eq!(feed(&mut rx, c), std::vec![Err(Fault::Mac)]);
    }
    assert_eq!(feed(&mut rx, &frame(Some((&k, 41)), 0, None)), std::vec![Err(Fault::Session)]);
    // None of them moved the sequence: frame 0 is still new.
    assert!(matches!(feed(&mut rx, &frame(Some((&k, 40)), 0, None))[..], [Ok((0, Msg::State(_)))]));
    assert_eq!((rx.stats.mac, rx.stats.session, rx.stats.frames, rx.stats.lost), (5, 1, 1, 0));
    // Without a key nothing verifies.
    let mut bare = Rx::new();
    assert_eq!(feed(&mut bare, &frame(Some((&k, 40)), 0, None)), std::vec![Err(Fault::Mac)]);
    // A configuration is taken under any session whose tag verifies (a new run).
    let cfg = Msg::Config(ConfigFrame { nonce: 99, ..Default::default() });
    let mut tx = Tx::new(Some(k.clone()), 99);
    assert!(matches!(feed(&mut rx, &wire(&mut tx, &cfg))[..], [Ok((0, Msg::Config(_)))]));
    assert_eq!(rx.last_session, 99);
}

#[test]
fn an_unauthenticated_refusal_is_kept_an_acceptance_is_not() {
    let mut rx = Rx::keyed(key(5), Some(8));
    let mut tx = Tx::new(Some(key(6)), 0);
    assert_eq!(feed(&mut rx, &wire(&mut tx, &Msg::Ack(Ack::new(true, 8, "")))), std::vec![Err(Fault::Mac)]);
    assert_eq!(rx.refusal, None);
    assert_eq!(feed(&mut rx, &wire(&mut tx, &Msg::Ack(Ack::new(false, 0, "no key")))), std::vec![Err(Fault::Mac)]);
    assert_eq!(rx.refusal.map(|a| (a.accepted, a.reason_str() == "no key")), Some((false, true)));
}

#[test]
fn keystore_record_round_trips_and_refuses_no_key() {
    use keystore::*;
    let k = key(7);
    let img = image(&k);
    assert_eq!(&img[..8], b"ODINKEY1");
    assert_eq!(&img[8..24], &k.0);
    assert_eq!(img[24..28], crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&img[..24]).to_le_bytes());
    assert_eq!(img[28..], [0; 4]);
    // The firmware README's recipe (python3 zlib.crc32) gives the same 32 bytes for this key.
    let readme = "4f44494e4b45593107060504030201000f0e0d0c0b0a0908e523332800000000";
    let hex: std::string::String = img.iter().map(|b| std::format!("{b:02x}")).collect();
    assert_eq!(hex, readme);
    assert_eq!(parse(&img), Ok(k));
    assert_eq!(parse(&[0xFF; BYTES]), Err(KeystoreError::Erased));
    assert_eq!(parse(&[0; BYTES]), Err(KeystoreError::Blank));
    let mut b = img;
    b[0] = b'X';
    assert_eq!(parse(&b), Err(KeystoreError::NoMagic));
    let mut b = img;
    b[10] ^= 1;
    assert_eq!(parse(&b), Err(KeystoreError::Crc));
    assert_eq!(parse(&image(&Key([0xFF; 16]))), Err(KeystoreError::WeakKey));
    assert_eq!(parse(&image(&Key([0; 16]))), Err(KeystoreError::WeakKey));
}

struct Echo;
impl Controller for Echo {
    fn configure(&mut self, cfg: &ConfigFrame, reason: &mut [u8; REASON_BYTES]) -> bool {
        if cfg.method == 99 {
            use core::fmt::Write;
            let _ = write!(ReasonWriter { buf: reason, len: 0 }, "method {} unknown", cfg.method);
            return false;
        }
        true
    }
    fn step(&mut self, st: &StateFrame) -> Command {
        Command { seq: st.seq, u: [st.eta[0]; 8], ..Default::default() }
    }
}

#[test]
fn device_answers_only_after_a_configuration() {
    let k = key(8);
    let mut d = Device::new(Ok(k.clone()));
    let mut tx = Tx::new(Some(k.clone()), 5);
    let mut out = [0u8; MAX_WIRE];
    let mut rx = Rx::keyed(k.clone(), None);
    let mut run = |d: &mut Device, m: &Msg, tx: &mut Tx| -> std::vec::Vec<Msg> {
        let mut got = std::vec::Vec::new();
        for b in wire(tx, m) {
            let n = d.on_byte(b, &mut Echo, &mut out);
            for r in feed(&mut rx, &out[..n]) {
                got.push(r.unwrap().1);
            }
        }
        got
    };
    assert!(run(&mut d, &Msg::State(state(0)), &mut tx).is_empty());
    assert_eq!(d.rx.stats.unexpected, 1);
    let bad = ConfigFrame { method: 99, nonce: 5, ..Default::default() };
    let r = run(&mut d, &Msg::Config(bad), &mut tx);
    let [Msg::Ack(a)] = r[..] else { panic!("{r:?}") };
    assert!(!a.accepted && a.nonce == 5 && a.reason_str() == "method 99 unknown");
    assert!(run(&mut d, &Msg::State(state(1)), &mut tx).is_empty());
    tx.session = 6;
    let r = run(&mut d, &Msg::Config(ConfigFrame { nonce: 6, ..Default::default() }), &mut tx);
    let [Msg::Ack(a @ Ack { accepted: true, nonce: 6, .. })] = r[..] else { panic!("{r:?}") };
    tx.session = k.run_session(6, a.controller_nonce);
    let r = run(&mut d, &Msg::State(state(2)), &mut tx);
    assert!(matches!(r[..], [Msg::Command(Command { seq: 2, .. })]), "{r:?}");
    let r = run(&mut d, &Msg::StatsRequest, &mut tx);
    let [Msg::Stats(s)] = r[..] else { panic!() };
    assert_eq!((s.frames, s.unexpected), (6, 2));
    // A configuration sealed in another session than its nonce says: refused.
    tx.session = 7;
    let r = run(&mut d, &Msg::Config(ConfigFrame { nonce: 70, ..Default::default() }), &mut tx);
    let [Msg::Ack(a)] = r[..] else { panic!("{r:?}") };
    assert!(!a.accepted && a.reason_str().contains("nonce is 0x46"), "{}", a.reason_str());
}

/// A state or configuration the board cannot authenticate is never acted
/// on; an unauthenticated configuration gets a refusal naming why.
#[test]
fn device_never_acts_on_a_frame_it_cannot_authenticate() {
    let k = key(9);
    let mut out = [0u8; MAX_WIRE];
    let answers = |d: &mut Device, bytes: &[u8], out: &mut [u8; MAX_WIRE]| -> std::vec::Vec<Msg> {
        let mut rx = Rx::new();
        rx.key = Some(key(9));
        let mut got = std::vec::Vec::new();
        for &b in bytes {
            let n = d.on_byte(b, &mut Echo, out);
            for &x in &out[..n] {
                let Some(r) = rx.push(x) else { continue };
                match r {
                    Ok((_, m)) => got.push(m),
                    Err(_) => got.push(Msg::Ack(rx.refusal.take().expect("only refusals fail here"))),
                }
            }
        }
        got
    };
    // Wrong key: the configuration is refused with the board's key id, never taken.
    let mut d = Device::new(Ok(k.clone()));
    let mut forger = Tx::new(Some(key(10)), 3);
    let r = answers(&mut d, &wire(&mut forger, &Msg::Config(ConfigFrame { nonce: 3, ..Default::default() })), &mut out);
    let [Msg::Ack(a)] = r[..] else { panic!("{r:?}") };
    assert!(!a.accepted, "never accepted");
    assert_eq!(a.reason_str(), std::format!("the configuration's MAC does not verify under this board's key (key id {:016x})", k.id()));
    assert!(!d.configured());
    // Configured by the genuine plant, a forged state is dropped without an answer, and so is a forged configuration.
    let mut plant = Tx::new(Some(k.clone()), 4);
    let r = answers(&mut d, &wire(&mut plant, &Msg::Config(ConfigFrame { nonce: 4, ..Default::default() })), &mut out);
    let [Msg::Ack(a)] = r[..] else { panic!("{r:?}") };
    assert!(d.configured());
    plant.session = k.run_session(4, a.controller_nonce);
    forger.next_seq = 1;
    forger.session = plant.session;
    assert!(answers(&mut d, &wire(&mut forger, &Msg::State(state(1))), &mut out).is_empty());
    assert!(answers(&mut d, &wire(&mut forger, &Msg::Config(ConfigFrame { nonce: 4, ..Default::default() })), &mut out).is_empty());
    assert!(d.configured());
    assert_eq!(answers(&mut d, &wire(&mut plant, &Msg::State(state(1))), &mut out).len(), 1);
    assert_eq!((d.rx.stats.mac, d.rx.stats.frames), (3, 2));
    // No key provisioned: every configuration refused with the key store's reason.
    let mut d = Device::new(Err(keystore::KeystoreError::Erased));
    let r = answers(&mut d, &wire(&mut plant, &Msg::Config(ConfigFrame { nonce: 4, ..Default::default() })), &mut out);
    let [Msg::Ack(a)] = r[..] else { panic!("{r:?}") };
    assert_eq!(a.reason_str(), "no run key provisioned: the key store is erased (all 0xFF)");
    assert_eq!(d.rx.stats.mac, 1);
    assert!(answers(&mut d, &wire(&mut plant, &Msg::State(state(2))), &mut out).is_empty());
}

/// Issue 20 on the serial line. Before version 3 the board answered in the
/// plant's session `p` for the whole run, so the recording of a run
/// (its `Config` sealed in `p`, then its states sealed in `p`) replayed to
/// the board while it stayed up was configured from and answered state by
/// state. Now the board's nonce `c` moves with every configuration it takes,
/// and the replayed states fail as `session`.
#[test]
fn a_replayed_run_meets_a_fresh_controller_nonce() {
    let k = key(11);
    let mut d = Device::new(Ok(k.clone()));
    let mut out = [0u8; MAX_WIRE];
    let mut talk = |d: &mut Device, bytes: &[u8]| -> std::vec::Vec<(Msg, u64)> {
        let mut rx = Rx::keyed(k.clone(), None);
        let mut got = std::vec::Vec::new();
        for &b in bytes {
            let n = d.on_byte(b, &mut Echo, &mut out);
            for r in feed(&mut rx, &out[..n]) {
                got.push((r.unwrap().1, rx.last_session));
            }
        }
        got
    };
    // The genuine run: Config in p, Ack in p naming c, states in (p, c).
    let p = 0x5EED;
    let mut plant = Tx::new(Some(k.clone()), p);
    let config = wire(&mut plant, &Msg::Config(ConfigFrame { nonce: p, ..Default::default() }));
    let r = talk(&mut d, &config);
    let [(Msg::Ack(a), sealed_in)] = r[..] else { panic!("{r:?}") };
    assert!(a.accepted && a.nonce == p && sealed_in == p);
    assert_eq!(a.controller_nonce, k.derived_nonce(p, 0));
    let run = k.run_session(p, a.controller_nonce);
    plant.session = run;
    let mut recording = config.clone();
    for i in 1..4 {
        let st = wire(&mut plant, &Msg::State(state(i)));
        let r = talk(&mut d, &st);
        assert!(matches!(r[..], [(Msg::Command(Command { seq, .. }), s)] if seq == i && s == run), "{r:?}");
        recording.extend_from_slice(&st);
    }
    // The plant resends its configuration (same p): the same c, the run goes on.
    let again = talk(&mut d, &wire(&mut Tx::new(Some(k.clone()), p), &Msg::Config(ConfigFrame { nonce: p, ..Default::default() })));
    assert!(matches!(again[..], [(Msg::Ack(Ack { accepted: true, controller_nonce, .. }), _)] if controller_nonce == a.controller_nonce));
    // Another run (p'), then the first run's recording replayed byte for byte.
    let q = 0xF00D;
    let r = talk(&mut d, &wire(&mut Tx::new(Some(k.clone()), q), &Msg::Config(ConfigFrame { nonce: q, ..Default::default() })));
    assert!(matches!(r[..], [(Msg::Ack(Ack { accepted: true, .. }), _)]));
    let before = d.rx.stats.session;
    let r = talk(&mut d, &recording);
    let [(Msg::Ack(b), _)] = r[..] else { panic!("the replayed states were answered: {r:?}") };
    assert!(b.accepted, "the replayed Config itself verifies (it is genuine)");
    assert_ne!(b.controller_nonce, a.controller_nonce, "but it meets a fresh controller nonce");
    assert_eq!(b.controller_nonce, k.derived_nonce(p, 2));
    assert_eq!(d.rx.stats.session - before, 3, "each replayed state is a session fault");
}
