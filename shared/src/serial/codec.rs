//! The packet: header, body, seal and CRC-32 before COBS, and the framing
//! on the wire ([`frame_payload`]); the sender [`Tx`] numbers and seals, the
//! receiver [`Rx`] checks in the order of the module docs and counts what
//! it drops by [`Fault`].

use super::msg::{read_body, write_body};
use super::{Ack, Kind, Msg, RxStats, CRC32, CRC_BYTES, HEADER_BYTES, MAX_PAYLOAD, MAX_WIRE, SEAL_LEN, SERIAL_VERSION};
use crate::auth::{Domain, Key, Prefixed, Seal};

/// Why a chunk of bytes was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Fault {
    /// No valid header.
    Garbage,
    /// Another protocol version.
    BadVersion,
    /// Longer than any frame.
    Oversize,
    /// Shorter than its header announces.
    Truncated,
    /// CRC mismatch.
    Crc,
    /// The tag does not verify (or there is no key to verify with).
    Mac,
    /// The tag verifies, under another run's session.
    Session,
    /// `seq` already taken.
    Duplicate,
    /// `seq` older than the last one taken.
    OutOfOrder,
}

impl core::fmt::Display for Fault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Fault::Garbage => "garbage (no valid header)",
            Fault::BadVersion => "another serial protocol version",
            Fault::Oversize => "longer than any frame",
            Fault::Truncated => "truncated frame",
            Fault::Crc => "CRC mismatch",
            Fault::Mac => "its MAC does not verify",
            Fault::Session => "another run's session",
            Fault::Duplicate => "duplicate frame",
            Fault::OutOfOrder => "out-of-order frame",
        })
    }
}

/// Writes the payload (header, body, seal, CRC; before COBS) of `msg` with
/// frame number `seq` into `out`, sealed under `seal` = `(key, session)`
/// (`None`: a zero seal, which verifies under no key); returns its length.
pub fn payload(msg: &Msg, seq: u32, seal: Option<(&Key, u64)>, out: &mut [u8; MAX_PAYLOAD]) -> usize {
    let pre = seal.map(|(k, session)| k.prefixed(Domain::Serial, session));
    payload_timed(msg, seq, pre.as_ref(), no_clock, out).0
}

/// [`payload`] with the key's head absorbed for the session ([`Key::prefixed`]),
/// and the ticks of `clock` that making the tag took.
fn payload_timed(msg: &Msg, seq: u32, seal: Option<&Prefixed>, clock: fn() -> u32, out: &mut [u8; MAX_PAYLOAD]) -> (usize, u32) {
    let kind = msg.kind();
    let len = kind.body_len();
    out[0] = SERIAL_VERSION;
    out[1] = kind as u8;
    out[2..4].copy_from_slice(&(len as u16).to_le_bytes());
    out[4..8].copy_from_slice(&seq.to_le_bytes());
    write_body(msg, &mut out[HEADER_BYTES..HEADER_BYTES + len]);
    let end = HEADER_BYTES + len;
    let t0 = clock();
    let s = match seal {
        Some(p) => Seal { session: p.session(), tag: p.tag(&out[..end]) },
        None => Seal::default(),
    };
    let ticks = elapsed(t0, clock());
    out[end..end + SEAL_LEN].copy_from_slice(&s.to_bytes());
    let end = end + SEAL_LEN;
    let crc = CRC32.checksum(&out[..end]);
    out[end..end + CRC_BYTES].copy_from_slice(&crc.to_le_bytes());
    (end + CRC_BYTES, ticks)
}

/// Frames a payload for the wire (`0x00 · COBS · 0x00`); returns the length.
pub fn frame_payload(p: &[u8], out: &mut [u8; MAX_WIRE]) -> usize {
    out[0] = 0;
    let n = cobs::encode(p, &mut out[1..MAX_WIRE - 1]);
    out[1 + n] = 0;
    n + 2
}

/// A clock that counts nothing (where the caller does not time the MAC).
fn no_clock() -> u32 {
    0
}

/// Ticks between two readings of a [`Tx::clock`] / [`Rx::clock`] (an
/// up-counter; differences modulo 2²⁴, SysTick's width).
#[inline]
fn elapsed(t0: u32, t1: u32) -> u32 {
    t1.wrapping_sub(t0) & 0x00FF_FFFF
}

/// The sending side: numbers and seals the frames.
#[derive(Clone, Debug)]
pub struct Tx {
    /// The `seq` of the next frame.
    pub next_seq: u32,
    /// The key frames are sealed with (`None`: a zero seal, which no receiver accepts).
    pub key: Option<Key>,
    /// The session frames are sealed in (the configuration's nonce).
    pub session: u64,
    /// An up-counting tick clock for [`Tx::mac_ticks`] (wraps at 2²⁴).
    pub clock: fn() -> u32,
    /// Ticks the last frame's tag took on `clock`.
    pub mac_ticks: u32,
    /// `key`'s SipHash head for `session` ([`Key::prefixed`]), made at the
    /// first frame of a session (set it to `None` when replacing `key`).
    pub prefix: Option<Prefixed>,
}

impl Default for Tx {
    fn default() -> Self {
        Self::new(None, 0)
    }
}

impl Tx {
    /// A sender sealing with `key` in `session`, numbering from 0.
    pub const fn new(key: Option<Key>, session: u64) -> Self {
        Tx { next_seq: 0, key, session, clock: no_clock, mac_ticks: 0, prefix: None }
    }

    /// Encodes `msg` as the next frame into `out`; returns its length on the wire.
    pub fn encode(&mut self, msg: &Msg, out: &mut [u8; MAX_WIRE]) -> usize {
        let mut p = [0u8; MAX_PAYLOAD];
        if let Some(k) = &self.key {
            if self.prefix.map(|p| p.session()) != Some(self.session) {
                self.prefix = Some(k.prefixed(Domain::Serial, self.session));
            }
        }
        let pre = if self.key.is_some() { self.prefix.as_ref() } else { None };
        let (n, ticks) = payload_timed(msg, self.next_seq, pre, self.clock, &mut p);
        self.mac_ticks = ticks;
        self.next_seq = self.next_seq.wrapping_add(1);
        frame_payload(&p[..n], out)
    }
}

/// The receiving side: a byte-at-a-time decoder with its counters.
pub struct Rx {
    state: cobs::DecoderState,
    buf: heapless::Vec<u8, MAX_PAYLOAD>,
    /// A COBS-level error ended the chunk's decoding early (a truncation, or noise).
    broken: bool,
    /// Bytes since the last delimiter (0: idle line).
    chunk: usize,
    expect: Option<u32>,
    /// The counters.
    pub stats: RxStats,
    /// The key tags are verified with (`None`: nothing verifies, every whole frame is `mac`).
    pub key: Option<Key>,
    /// The session every frame but a `Config` or `Ack` must carry (`None`:
    /// any session whose tag verifies; the handshake's frames are bound by
    /// their nonce instead, which their receiver checks).
    pub session: Option<u64>,
    /// The kind of the last whole frame (CRC right), taken or not.
    pub last_kind: Option<Kind>,
    /// The session of the last frame taken.
    pub last_session: u64,
    /// A *refusing* `Ack` whose tag did not verify, kept for the plant to
    /// report (never taken as an acceptance); see the module docs.
    pub refusal: Option<Ack>,
    /// An up-counting tick clock for [`Rx::mac_ticks`] (wraps at 2²⁴).
    pub clock: fn() -> u32,
    /// Ticks the last tag check took on `clock`.
    pub mac_ticks: u32,
    /// `key`'s SipHash head for the last session verified ([`Key::prefixed`];
    /// set it to `None` when replacing `key`).
    pub prefix: Option<Prefixed>,
}

impl Default for Rx {
    fn default() -> Self {
        Self::new()
    }
}

impl Rx {
    /// A decoder expecting any first frame, without a key (nothing verifies: see [`Rx::keyed`]).
    pub const fn new() -> Self {
        Rx {
            state: cobs::DecoderState::Idle,
            buf: heapless::Vec::new(),
            broken: false,
            chunk: 0,
            expect: None,
            stats: stats0(),
            key: None,
            session: None,
            last_kind: None,
            last_session: 0,
            refusal: None,
            clock: no_clock,
            mac_ticks: 0,
            prefix: None,
        }
    }

    /// A decoder verifying tags under `key`, in `session` (`None`: any).
    pub fn keyed(key: Key, session: Option<u64>) -> Self {
        let mut r = Self::new();
        r.key = Some(key);
        r.session = session;
        r
    }

    /// Feeds one byte from the line. Returns `Some` at the end of each
    /// non-empty chunk: the frame's number and message when every check
    /// passed, else the fault (already counted).
    pub fn push(&mut self, b: u8) -> Option<Result<(u32, Msg), Fault>> {
        if b != 0 {
            self.chunk += 1;
            if self.chunk > MAX_WIRE {
                return None; // oversize: judged at the delimiter
            }
            if !self.broken {
                match self.state.feed(b) {
                    Ok(cobs::DecodeResult::DataContinue(x)) => {
                        if self.buf.push(x).is_err() {
                            self.chunk = MAX_WIRE + 1;
                        }
                    }
                    Ok(_) => {}
                    Err(_) => self.broken = true,
                }
            }
            return None;
        }
        if self.chunk == 0 {
            return None; // idle line
        }
        let complete = !self.broken && matches!(self.state.feed(0), Ok(cobs::DecodeResult::DataComplete));
        let oversize = self.chunk > MAX_WIRE;
        let r = if oversize { Err(Fault::Oversize) } else { self.check(complete) };
        self.state = cobs::DecoderState::Idle;
        self.buf.clear();
        self.broken = false;
        self.chunk = 0;
        match r {
            Ok(x) => {
                self.stats.frames = self.stats.frames.saturating_add(1);
                Some(Ok(x))
            }
            Err(f) => {
                self.stats.count(f);
                Some(Err(f))
            }
        }
    }

    fn check(&mut self, complete: bool) -> Result<(u32, Msg), Fault> {
        let p = &self.buf[..];
        if p.len() < HEADER_BYTES {
            return Err(Fault::Garbage);
        }
        let kind = Kind::from_u8(p[1]).ok_or(Fault::Garbage)?;
        let len = u16::from_le_bytes([p[2], p[3]]) as usize;
        if len != kind.body_len() {
            return Err(Fault::Garbage);
        }
        if p[0] != SERIAL_VERSION {
            return Err(Fault::BadVersion);
        }
        let want = HEADER_BYTES + len + SEAL_LEN + CRC_BYTES;
        if p.len() < want || !complete {
            return Err(Fault::Truncated);
        }
        if p.len() > want {
            return Err(Fault::Garbage);
        }
        let crc = u32::from_le_bytes([p[want - 4], p[want - 3], p[want - 2], p[want - 1]]);
        if CRC32.checksum(&p[..want - 4]) != crc {
            return Err(Fault::Crc);
        }
        self.last_kind = Some(kind);
        let end = HEADER_BYTES + len;
        let mut sb = [0u8; SEAL_LEN];
        sb.copy_from_slice(&p[end..end + SEAL_LEN]);
        let seal = Seal::from_bytes(&sb);
        let t0 = (self.clock)();
        let ok = match &self.key {
            Some(k) => {
                let pre = match self.prefix {
                    Some(x) if x.session() == seal.session => x,
                    _ => {
                        let x = k.prefixed(Domain::Serial, seal.session);
                        self.prefix = Some(x);
                        x
                    }
                };
                pre.verify(&p[..end], seal.tag)
            }
            None => false,
        };
        self.mac_ticks = elapsed(t0, (self.clock)());
        if !ok {
            if kind == Kind::Ack {
                if let Msg::Ack(a) = read_body(kind, &p[HEADER_BYTES..end]) {
                    if !a.accepted {
                        self.refusal = Some(a);
                    }
                }
            }
            return Err(Fault::Mac);
        }
        match self.session {
            Some(s) if !matches!(kind, Kind::Config | Kind::Ack) && seal.session != s => return Err(Fault::Session),
            _ => {}
        }
        let seq = u32::from_le_bytes([p[4], p[5], p[6], p[7]]);
        match self.expect {
            Some(e) if !matches!(kind, Kind::Config | Kind::Ack) => {
                let d = seq.wrapping_sub(e) as i32;
                if d == -1 {
                    return Err(Fault::Duplicate);
                }
                if d < -1 {
                    return Err(Fault::OutOfOrder);
                }
                self.stats.lost = self.stats.lost.saturating_add(d as u32);
            }
            _ => {}
        }
        self.expect = Some(seq.wrapping_add(1));
        self.last_session = seal.session;
        Ok((seq, read_body(kind, &p[HEADER_BYTES..end])))
    }

    /// Forgets the expected `seq` (a new peer, a new run).
    pub fn resync(&mut self) {
        self.expect = None;
    }
}

const fn stats0() -> RxStats {
    RxStats {
        frames: 0,
        garbage: 0,
        bad_version: 0,
        oversize: 0,
        truncated: 0,
        crc: 0,
        mac: 0,
        session: 0,
        duplicate: 0,
        out_of_order: 0,
        lost: 0,
        unexpected: 0,
    }
}
