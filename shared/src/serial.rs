//! The serial wire protocol: the configuration, state and command frames
//! over a byte stream (a UART, USB CDC, a pty, QEMU's chardev).
//!
//! `no_std`, no allocation: every buffer is fixed-capacity (`heapless`, or
//! an array sized by the constants below). The same code runs on the host
//! (`plant-sim hil --transport serial`) and in the firmware.
//!
//! ## A frame on the wire
//!
//! ```text
//! 0x00 · COBS( version u8 · kind u8 · len u16 · seq u32 · body[len] · session u64 · tag u64 · crc32 ) · 0x00
//! ```
//!
//! - **COBS** (consistent overhead byte stuffing, the `cobs` crate) removes
//!   every zero from the payload, so `0x00` only ever delimits frames. A
//!   frame is sent *between* two delimiters: garbage on the line between two
//!   frames becomes a chunk of its own, detected and dropped, and the next
//!   frame is intact. Empty chunks (two delimiters in a row) are idle line.
//! - **version** is [`SERIAL_VERSION`]; a peer speaking another layout is
//!   refused, never misread.
//! - **kind** is a [`Kind`]; each kind has one fixed body length
//!   ([`Kind::body_len`]), so a length that disagrees is a damaged frame.
//! - **seq** counts the frames one side sent (per direction, from 0,
//!   wrapping). The receiver expects `seq + 1`: a repeat is a *duplicate*,
//!   an older number is *out of order* (both dropped), a jump counts the
//!   frames *lost* in between (the frame itself is taken). A [`Kind::Config`]
//!   frame starts a run and resynchronises the counter, and so does its
//!   [`Kind::Ack`] (the controller numbers its answers from 0 again).
//! - **session · tag** (version 2, issue 13 on the serial line): the run's
//!   session nonce (the configuration's `nonce`) and the SipHash-2-4 tag of
//!   `shared::auth` — [`Key::tag`]`(`[`Domain::Serial`]`, session, header ‖ body)`
//!   — under the run's 128-bit key, which never travels on the line (the
//!   board is provisioned with it: [`keystore`]). The receiver checks the
//!   tag first (`mac`), then the session (`session`: a genuine frame of
//!   another run), and only then the sequence number, so a forged frame
//!   never moves the counters. A controller takes a `Config` under any
//!   session whose tag verifies and answers in that session from then on.
//! - **crc32** is CRC-32/ISO-HDLC (the `crc` crate) over everything before
//!   it, little-endian: it tells line damage (`crc`) from forgery (`mac`).
//!
//! Every fault is detected, counted by kind in [`RxStats`] and never acted
//! on: [`Rx::push`] returns the frame only when every check passed.
//! One exception keeps a wrong key diagnosable: a controller that cannot
//! authenticate a `Config` (no key provisioned, or its tag does not verify)
//! answers it, while not configured, with a *refusing* `Ack` that says why
//! (it carries nothing of the configuration); the plant takes an
//! unauthenticated answer only as a refusal, never as an acceptance.
//!
//! | fault | how it is classified |
//! |---|---|
//! | a flipped byte | the length is right, the CRC is not: `crc` |
//! | a forged frame, or a tag under another key | the CRC is right, the tag is not: `mac` |
//! | a genuine frame of another run (same key) | the tag verifies under another session: `session` |
//! | a truncated frame | valid header, fewer bytes than it announces: `truncated` |
//! | garbage between frames | a chunk without a valid header: `garbage` |
//! | a dropped frame | the next frame's `seq` jumps: `lost` (+ the missing answer is a deadline miss) |
//! | a repeated frame | `seq` already seen: `duplicate` |
//! | an older frame | `seq` before the last one: `out_of_order` |
//! | another protocol version | right shape, other `version`: `bad_version` |
//! | a chunk longer than any frame | `oversize` |
//!
//! ## Bodies (little-endian; floats as IEEE-754 bits)
//!
//! | kind | direction | body | bytes |
//! |---|---|---|---:|
//! | `Config` (1) | plant → controller | [`ConfigFrame::to_bytes`] (its own version and FNV-1a checksum inside) | [`CONFIG_BYTES`] |
//! | `Ack` (2) | controller → plant | accepted u32, nonce u64, step clock Hz u32, calibration instructions u32, calibration ticks u32, reason [u8; 112] | [`ACK_BODY`] |
//! | `State` (3) | plant → controller | sample seq u64, flags u32, η [f64; 6], ν [f64; 6] | [`STATE_BODY`] |
//! | `Command` (4) | controller → plant | sample seq u64, status u32, step ticks u32, step cycles u32, MAC ticks u32, u [f64; 8], ẑ2 [f64; 6] | [`COMMAND_BODY`] |
//! | `StatsRequest` (5) | plant → controller | empty | 0 |
//! | `Stats` (6) | controller → plant | the controller's [`RxStats`], 12 × u32 | [`STATS_BODY`] |
//!
//! The floats travel in f64 whatever the controller's precision, so an f32
//! controller's outputs (widened) and an f64 one's arrive with their exact
//! bits. `step ticks` is the controller's own measure of its step on its
//! step clock (SysTick on the firmware), announced in the `Ack`: its
//! frequency (duration = ticks ÷ Hz) and a calibration (a loop of known
//! instruction count, so instructions = ticks × instructions ÷ ticks of the
//! calibration). `step cycles` is DWT CYCCNT (0 where it is not modelled,
//! as under QEMU). `MAC ticks` is the controller's SipHash work of the
//! exchange on the same clock: verifying this state's tag and making the
//! tag of the frame it sent before (a frame cannot carry the cost of its own
//! tag; SipHash over a fixed length runs the same instructions whatever the
//! data, so the previous command's tag costs what this one's does). The
//! plant counts `step ticks + MAC ticks` as the step's instructions.

use crate::auth::{Domain, Key, Prefixed, Seal, SEAL_BYTES};
use crate::frame::{ConfigFrame, StateFrame, CONFIG_BYTES, FRAME_VERSION};
use crc::{Crc, CRC_32_ISO_HDLC};

/// Layout version of this protocol (the `version` byte of every frame).
/// 2: every frame sealed (session + SipHash-2-4 tag), `Command` carries the
/// MAC ticks, `Stats` the `mac` and `session` counters.
pub const SERIAL_VERSION: u8 = 2;
/// `version · kind · len · seq`.
pub const HEADER_BYTES: usize = 8;
/// The CRC-32 trailer.
pub const CRC_BYTES: usize = 4;
/// Body of a [`Kind::State`] frame.
pub const STATE_BODY: usize = 8 + 4 + 12 * 8;
/// Body of a [`Kind::Command`] frame.
pub const COMMAND_BODY: usize = 8 + 4 + 4 + 4 + 4 + 14 * 8;
/// Length of the refusal reason in an [`Ack`].
pub const REASON_BYTES: usize = 112;
/// Body of a [`Kind::Ack`] frame.
pub const ACK_BODY: usize = 4 + 8 + 4 + 4 + 4 + REASON_BYTES;
/// Body of a [`Kind::Stats`] frame.
pub const STATS_BODY: usize = RxStats::FIELDS * 4;
/// The largest body (the configuration).
pub const MAX_BODY: usize = CONFIG_BYTES;
/// The seal after the body: session u64, tag u64 ([`Seal::to_bytes`]).
pub const SEAL_LEN: usize = SEAL_BYTES;
/// The largest payload before COBS.
pub const MAX_PAYLOAD: usize = HEADER_BYTES + MAX_BODY + SEAL_LEN + CRC_BYTES;
/// The largest frame on the wire: two delimiters and the COBS overhead (one byte per 254).
pub const MAX_WIRE: usize = 2 + cobs_max(MAX_PAYLOAD);

/// Bytes on the wire of a frame with a `body`-byte body.
pub const fn wire_bytes(body: usize) -> usize {
    2 + cobs_max(HEADER_BYTES + body + SEAL_LEN + CRC_BYTES)
}

/// COBS worst case for `n` bytes (what `cobs::max_encoding_length` computes, as a `const fn`).
const fn cobs_max(n: usize) -> usize {
    n + n.div_ceil(254) + if n == 0 { 1 } else { 0 }
}

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// What a frame carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Plant → controller: the configuration.
    Config = 1,
    /// Controller → plant: accepted or refused, with the reason.
    Ack = 2,
    /// Plant → controller: a state to answer.
    State = 3,
    /// Controller → plant: the command answering a state.
    Command = 4,
    /// Plant → controller: send your receive counters.
    StatsRequest = 5,
    /// Controller → plant: its receive counters.
    Stats = 6,
}

impl Kind {
    /// Every kind.
    pub const ALL: [Kind; 6] = [Kind::Config, Kind::Ack, Kind::State, Kind::Command, Kind::StatsRequest, Kind::Stats];
    /// The kind byte's meaning.
    pub fn from_u8(b: u8) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| *k as u8 == b)
    }
    /// The one body length of this kind.
    pub const fn body_len(self) -> usize {
        match self {
            Kind::Config => CONFIG_BYTES,
            Kind::Ack => ACK_BODY,
            Kind::State => STATE_BODY,
            Kind::Command => COMMAND_BODY,
            Kind::StatsRequest => 0,
            Kind::Stats => STATS_BODY,
        }
    }
}

/// The controller's answer to a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ack {
    /// Accepted (the controller now answers states) or refused.
    pub accepted: bool,
    /// The configuration's nonce.
    pub nonce: u64,
    /// Frequency of the step clock that [`Command::ticks`] counts (Hz; 0: none).
    pub tick_hz: u32,
    /// Instructions of the controller's calibration loop (0: none).
    pub calib_insns: u32,
    /// Ticks its step clock counted over that loop.
    pub calib_ticks: u32,
    /// Why it refused (UTF-8, NUL-padded).
    pub reason: [u8; REASON_BYTES],
}

impl Ack {
    /// An acknowledgement; `reason` is cut at a char boundary to fit.
    pub fn new(accepted: bool, nonce: u64, reason: &str) -> Self {
        let mut a = Ack { accepted, nonce, tick_hz: 0, calib_insns: 0, calib_ticks: 0, reason: [0; REASON_BYTES] };
        let mut n = reason.len().min(REASON_BYTES);
        while !reason.is_char_boundary(n) {
            n -= 1;
        }
        a.reason[..n].copy_from_slice(&reason.as_bytes()[..n]);
        a
    }
    /// The reason as text.
    pub fn reason_str(&self) -> &str {
        let n = self.reason.iter().position(|&b| b == 0).unwrap_or(REASON_BYTES);
        match core::str::from_utf8(&self.reason[..n]) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&self.reason[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

/// The command answering a state, with the controller's own cost figures.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    /// The `seq` of the state it answers.
    pub seq: u64,
    /// [`crate::frame::status`] bits.
    pub status: u32,
    /// The step's duration on the controller's step clock (SysTick ticks on the firmware).
    pub ticks: u32,
    /// The step's DWT CYCCNT delta (0 where not modelled).
    pub cycles: u32,
    /// The exchange's MAC work on the step clock: verifying the state's tag
    /// and tagging the frame sent before this one (see the module docs).
    pub mac_ticks: u32,
    /// Thruster forces (N).
    pub u: [f64; 8],
    /// The observer estimate `ẑ2`.
    pub z2hat: [f64; 6],
}

impl Command {
    /// From the controller's command frame.
    pub fn from_frame(c: &crate::frame::CommandFrame, ticks: u32, cycles: u32) -> Self {
        Command { seq: c.seq, status: c.status, ticks, cycles, mac_ticks: 0, u: c.u, z2hat: c.z2hat }
    }
    /// As the plant's command frame (`state_sent_ns` and `compute_ns` left for the caller).
    pub fn to_frame(&self) -> crate::frame::CommandFrame {
        crate::frame::CommandFrame { version: FRAME_VERSION, status: self.status, seq: self.seq, u: self.u, z2hat: self.z2hat, ..Default::default() }
    }
}

/// Receive counters, by fault kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RxStats {
    /// Frames that passed every check.
    pub frames: u32,
    /// Chunks without a valid header (line noise, a frame cut before its header).
    pub garbage: u32,
    /// Well-shaped frames of another protocol version.
    pub bad_version: u32,
    /// Chunks longer than any frame.
    pub oversize: u32,
    /// Frames shorter than their header announces.
    pub truncated: u32,
    /// Frames of the right length with a wrong CRC (flipped bits).
    pub crc: u32,
    /// Whole frames whose tag does not verify under the key (forged, another
    /// key, a damaged tag; or no key to verify with).
    pub mac: u32,
    /// Frames whose tag verifies under another session (another run's).
    pub session: u32,
    /// Frames whose `seq` was already taken.
    pub duplicate: u32,
    /// Frames older than the last one taken.
    pub out_of_order: u32,
    /// Frames missing between two taken ones (from `seq` gaps).
    pub lost: u32,
    /// Valid frames that were not expected here (e.g. a state before any configuration).
    pub unexpected: u32,
}

impl RxStats {
    /// Number of counters.
    pub const FIELDS: usize = 12;
    fn array(&self) -> [u32; Self::FIELDS] {
        [
            self.frames,
            self.garbage,
            self.bad_version,
            self.oversize,
            self.truncated,
            self.crc,
            self.mac,
            self.session,
            self.duplicate,
            self.out_of_order,
            self.lost,
            self.unexpected,
        ]
    }
    fn from_array(a: [u32; Self::FIELDS]) -> Self {
        let [frames, garbage, bad_version, oversize, truncated, crc, mac, session, duplicate, out_of_order, lost, unexpected] = a;
        RxStats { frames, garbage, bad_version, oversize, truncated, crc, mac, session, duplicate, out_of_order, lost, unexpected }
    }
    /// Every dropped or missing frame (all counters but `frames`).
    pub fn faults(&self) -> u32 {
        self.array()[1..].iter().sum()
    }
    /// `(name, value)` of each counter, for reports.
    pub fn named(&self) -> [(&'static str, u32); Self::FIELDS] {
        let a = self.array();
        let n = ["frames", "garbage", "bad_version", "oversize", "truncated", "crc", "mac", "session", "duplicate", "out_of_order", "lost", "unexpected"];
        core::array::from_fn(|i| (n[i], a[i]))
    }
    fn count(&mut self, f: Fault) {
        let c = match f {
            Fault::Garbage => &mut self.garbage,
            Fault::BadVersion => &mut self.bad_version,
            Fault::Oversize => &mut self.oversize,
            Fault::Truncated => &mut self.truncated,
            Fault::Crc => &mut self.crc,
            Fault::Mac => &mut self.mac,
            Fault::Session => &mut self.session,
            Fault::Duplicate => &mut self.duplicate,
            Fault::OutOfOrder => &mut self.out_of_order,
        };
        *c = c.saturating_add(1);
    }
}

/// A message, decoded.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)] // fixed-size frames on the stack, never moved in bulk
pub enum Msg {
    /// The configuration.
    Config(ConfigFrame),
    /// Its acknowledgement.
    Ack(Ack),
    /// A state.
    State(StateFrame),
    /// A command.
    Command(Command),
    /// A request for the receive counters.
    StatsRequest,
    /// The receive counters.
    Stats(RxStats),
}

impl Msg {
    /// Its kind.
    pub fn kind(&self) -> Kind {
        match self {
            Msg::Config(_) => Kind::Config,
            Msg::Ack(_) => Kind::Ack,
            Msg::State(_) => Kind::State,
            Msg::Command(_) => Kind::Command,
            Msg::StatsRequest => Kind::StatsRequest,
            Msg::Stats(_) => Kind::Stats,
        }
    }
}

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

struct W<'a> {
    b: &'a mut [u8],
    at: usize,
}

impl W<'_> {
    fn put(&mut self, x: &[u8]) {
        self.b[self.at..self.at + x.len()].copy_from_slice(x);
        self.at += x.len();
    }
    fn f64s(&mut self, xs: &[f64]) {
        for x in xs {
            self.put(&x.to_bits().to_le_bytes());
        }
    }
}

struct R<'a> {
    b: &'a [u8],
    at: usize,
}

impl R<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[self.at..self.at + N]);
        self.at += N;
        a
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64s<const N: usize>(&mut self) -> [f64; N] {
        core::array::from_fn(|_| f64::from_bits(self.u64()))
    }
}

fn write_body(msg: &Msg, b: &mut [u8]) {
    let mut w = W { b, at: 0 };
    match msg {
        Msg::Config(c) => w.put(&c.to_bytes()),
        Msg::Ack(a) => {
            w.put(&(a.accepted as u32).to_le_bytes());
            w.put(&a.nonce.to_le_bytes());
            w.put(&a.tick_hz.to_le_bytes());
            w.put(&a.calib_insns.to_le_bytes());
            w.put(&a.calib_ticks.to_le_bytes());
            w.put(&a.reason);
        }
        Msg::State(s) => {
            w.put(&s.seq.to_le_bytes());
            w.put(&s.flags.to_le_bytes());
            w.f64s(&s.eta);
            w.f64s(&s.nu);
        }
        Msg::Command(c) => {
            w.put(&c.seq.to_le_bytes());
            w.put(&c.status.to_le_bytes());
            w.put(&c.ticks.to_le_bytes());
            w.put(&c.cycles.to_le_bytes());
            w.put(&c.mac_ticks.to_le_bytes());
            w.f64s(&c.u);
            w.f64s(&c.z2hat);
        }
        Msg::StatsRequest => {}
        Msg::Stats(s) => {
            for x in s.array() {
                w.put(&x.to_le_bytes());
            }
        }
    }
    debug_assert_eq!(w.at, msg.kind().body_len());
}

fn read_body(kind: Kind, b: &[u8]) -> Msg {
    let mut r = R { b, at: 0 };
    match kind {
        Kind::Config => Msg::Config(ConfigFrame::from_bytes(&r.take::<CONFIG_BYTES>())),
        Kind::Ack => {
            let accepted = r.u32() != 0;
            let nonce = r.u64();
            let tick_hz = r.u32();
            let calib_insns = r.u32();
            let calib_ticks = r.u32();
            Msg::Ack(Ack { accepted, nonce, tick_hz, calib_insns, calib_ticks, reason: r.take() })
        }
        Kind::State => {
            let seq = r.u64();
            let flags = r.u32();
            let eta = r.f64s::<6>();
            let nu = r.f64s::<6>();
            Msg::State(StateFrame { version: FRAME_VERSION, flags, seq, sent_ns: 0, eta, nu })
        }
        Kind::Command => {
            let seq = r.u64();
            let status = r.u32();
            let ticks = r.u32();
            let cycles = r.u32();
            let mac_ticks = r.u32();
            let u = r.f64s::<8>();
            let z2hat = r.f64s::<6>();
            Msg::Command(Command { seq, status, ticks, cycles, mac_ticks, u, z2hat })
        }
        Kind::StatsRequest => Msg::StatsRequest,
        Kind::Stats => Msg::Stats(RxStats::from_array(core::array::from_fn(|_| r.u32()))),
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
    /// The session every frame but a `Config` must carry (`None`: any session whose tag verifies).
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
            Some(s) if kind != Kind::Config && seal.session != s => return Err(Fault::Session),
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

/// What a controller behind a serial line does: the firmware and the test
/// boards implement it; [`Device`] drives it from the bytes.
pub trait Controller {
    /// Validates and takes a configuration; on refusal writes the reason
    /// into `reason` (UTF-8) and returns false.
    fn configure(&mut self, cfg: &ConfigFrame, reason: &mut [u8; REASON_BYTES]) -> bool;
    /// One step (only called once configured).
    fn step(&mut self, st: &StateFrame) -> Command;
    /// `(Hz, instructions, ticks)` of the step clock and its calibration (zeros: none).
    fn calibration(&self) -> (u32, u32, u32) {
        (0, 0, 0)
    }
}

/// The board's run key, or why it has none ([`keystore::parse`] of its key store).
pub type BoardKey = Result<Key, keystore::KeystoreError>;

/// The controller's side of the protocol: bytes in, frames out.
///
/// It verifies every frame under the board's key ([`BoardKey`]) and seals
/// every answer; a `Config` it cannot authenticate is answered, while not
/// configured, by a refusing `Ack` naming the reason (no key provisioned,
/// or the tag does not verify under this board's key, with the key's id) —
/// never configured from. Any other frame that fails is dropped silently.
pub struct Device {
    /// Receive side (its counters are what `Stats` reports).
    pub rx: Rx,
    tx: Tx,
    configured: bool,
    key: BoardKey,
}

impl Device {
    /// Waiting for a configuration, with the board's key (or the reason it has none).
    pub fn new(key: BoardKey) -> Self {
        let k = key.as_ref().ok().cloned();
        Device { rx: Rx { key: k.clone(), ..Rx::new() }, tx: Tx::new(k, 0), configured: false, key }
    }

    /// Times the MAC with this up-counting tick clock (wrapping at 2²⁴;
    /// the firmware's SysTick), reported in each command's `mac_ticks`.
    pub fn with_clock(mut self, clock: fn() -> u32) -> Self {
        self.rx.clock = clock;
        self.tx.clock = clock;
        self
    }

    /// Whether a configuration was accepted.
    pub fn configured(&self) -> bool {
        self.configured
    }

    fn unauthenticated(&self, reason: &mut [u8; REASON_BYTES]) {
        use core::fmt::Write;
        let mut w = ReasonWriter { buf: reason, len: 0 };
        let _ = match &self.key {
            Err(e) => write!(w, "no run key provisioned: {e}"),
            Ok(k) => write!(w, "the configuration's MAC does not verify under this board's key (key id {:016x})", k.id()),
        };
    }

    /// Feeds one received byte; when it completes a frame that needs an
    /// answer, encodes the answer into `out` and returns its length (0: nothing to send).
    pub fn on_byte<C: Controller>(&mut self, b: u8, ctrl: &mut C, out: &mut [u8; MAX_WIRE]) -> usize {
        let msg = match self.rx.push(b) {
            Some(Ok((_, m))) => m,
            Some(Err(Fault::Mac)) if self.rx.last_kind == Some(Kind::Config) && !self.configured => {
                let mut reason = [0u8; REASON_BYTES];
                self.unauthenticated(&mut reason);
                let (hz, ci, ct) = ctrl.calibration();
                self.tx.next_seq = 0;
                self.tx.session = 0;
                let ack = Ack { accepted: false, nonce: 0, tick_hz: hz, calib_insns: ci, calib_ticks: ct, reason };
                return self.tx.encode(&Msg::Ack(ack), out);
            }
            _ => return 0,
        };
        let reply = match msg {
            Msg::Config(cfg) => {
                let mut reason = [0u8; REASON_BYTES];
                let session = self.rx.last_session;
                let ok = if session != cfg.nonce {
                    use core::fmt::Write;
                    let _ = write!(ReasonWriter { buf: &mut reason, len: 0 }, "sealed in session {session:#x}, but its nonce is {:#x}", cfg.nonce);
                    false
                } else {
                    ctrl.configure(&cfg, &mut reason)
                };
                self.configured = ok;
                let (hz, ci, ct) = ctrl.calibration();
                self.tx.next_seq = 0;
                self.tx.session = session;
                self.rx.session = Some(session);
                Msg::Ack(Ack {
                    accepted: ok,
                    nonce: cfg.nonce,
                    tick_hz: hz,
                    calib_insns: ci,
                    calib_ticks: ct,
                    reason: if ok { [0; REASON_BYTES] } else { reason },
                })
            }
            Msg::State(st) if self.configured => {
                let mut c = ctrl.step(&st);
                c.mac_ticks = self.rx.mac_ticks.saturating_add(self.tx.mac_ticks);
                Msg::Command(c)
            }
            Msg::StatsRequest => Msg::Stats(self.rx.stats),
            _ => {
                self.rx.stats.unexpected = self.rx.stats.unexpected.saturating_add(1);
                return 0;
            }
        };
        self.tx.encode(&reply, out)
    }
}

/// The board's key store: where a board keeps its run key, provisioned by
/// the flasher (never sent over the line).
///
/// A 32-byte record at a fixed address of the board (its `memory.x` region
/// `KEYSTORE`; QEMU's generic loader writes it there at reset):
///
/// ```text
/// "ODINKEY1" (8 B) · key (16 B) · CRC-32/ISO-HDLC of the 24 bytes before (u32 LE) · 4 reserved bytes (0)
/// ```
///
/// Erased flash (all `0xFF`), zeroed RAM, a missing magic, a CRC that does
/// not match (a partial write) or a degenerate key (all `0x00` / all
/// `0xFF`) is no key: the firmware refuses every configuration with the reason.
pub mod keystore {
    use super::CRC32;
    use crate::auth::{Key, KEY_BYTES};

    /// Bytes of the record.
    pub const BYTES: usize = 32;
    /// Its first 8 bytes.
    pub const MAGIC: [u8; 8] = *b"ODINKEY1";

    /// Why a key store holds no usable key.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    #[non_exhaustive]
    pub enum KeystoreError {
        /// All `0xFF`: erased flash, never provisioned.
        Erased,
        /// All zeros: RAM or a blank page, never provisioned.
        Blank,
        /// It does not start with [`MAGIC`].
        NoMagic,
        /// The CRC-32 does not match (a damaged or partial write).
        Crc,
        /// The key is all `0x00` or all `0xFF`.
        WeakKey,
    }

    impl core::fmt::Display for KeystoreError {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            f.write_str(match self {
                KeystoreError::Erased => "the key store is erased (all 0xFF)",
                KeystoreError::Blank => "the key store is blank (all zeros)",
                KeystoreError::NoMagic => "the key store does not start with ODINKEY1",
                KeystoreError::Crc => "the key store's CRC-32 does not match (damaged or partial write)",
                KeystoreError::WeakKey => "the provisioned key is all 0x00 or all 0xFF",
            })
        }
    }

    /// The record of `key`.
    pub fn image(key: &Key) -> [u8; BYTES] {
        let mut b = [0u8; BYTES];
        b[..8].copy_from_slice(&MAGIC);
        b[8..24].copy_from_slice(&key.0);
        let c = CRC32.checksum(&b[..24]);
        b[24..28].copy_from_slice(&c.to_le_bytes());
        b
    }

    /// The key in a record, or why there is none.
    pub fn parse(b: &[u8; BYTES]) -> Result<Key, KeystoreError> {
        if b.iter().all(|&x| x == 0xFF) {
            return Err(KeystoreError::Erased);
        }
        if b.iter().all(|&x| x == 0) {
            return Err(KeystoreError::Blank);
        }
        if b[..8] != MAGIC {
            return Err(KeystoreError::NoMagic);
        }
        if CRC32.checksum(&b[..24]).to_le_bytes() != b[24..28] {
            return Err(KeystoreError::Crc);
        }
        let mut k = [0u8; KEY_BYTES];
        k.copy_from_slice(&b[8..24]);
        if k.iter().all(|&x| x == 0) || k.iter().all(|&x| x == 0xFF) {
            return Err(KeystoreError::WeakKey);
        }
        Ok(Key(k))
    }
}

/// Writes `s` into a reason buffer (cut to fit), for [`Controller::configure`].
pub struct ReasonWriter<'a> {
    /// The buffer.
    pub buf: &'a mut [u8; REASON_BYTES],
    /// Bytes written.
    pub len: usize,
}

impl core::fmt::Write for ReasonWriter<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            let mut b = [0u8; 4];
            let e = c.encode_utf8(&mut b).as_bytes();
            if self.len + e.len() > REASON_BYTES {
                return Ok(());
            }
            self.buf[self.len..self.len + e.len()].copy_from_slice(e);
            self.len += e.len();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(wire_bytes(ACK_BODY), 167);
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
        // payload: 02 05 00 00 04 03 02 01 · session LE · tag LE · crc(4)
        let mut p = std::vec![2u8, 5, 0, 0, 4, 3, 2, 1];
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
        p[0] = 3;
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
        assert!(matches!(r[..], [Msg::Ack(Ack { accepted: true, nonce: 6, .. })]));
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
        assert_eq!(answers(&mut d, &wire(&mut plant, &Msg::Config(ConfigFrame { nonce: 4, ..Default::default() })), &mut out).len(), 1);
        assert!(d.configured());
        forger.next_seq = 1;
        forger.session = 4;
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
}
