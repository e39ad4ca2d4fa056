//! The representation: each [`Kind`]'s message and its body, written and
//! read field by field (little-endian; floats as their IEEE-754 bits).

use super::{Kind, REASON_BYTES};
use crate::frame::{ConfigFrame, StateFrame, CONFIG_BYTES, FRAME_VERSION};

/// The controller's answer to a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ack {
    /// Accepted (the controller now answers states) or refused.
    pub accepted: bool,
    /// The configuration's nonce (the plant's, `p`).
    pub nonce: u64,
    /// The controller's nonce `c` (0 in a refusal): every frame after this
    /// one is sealed in the run session [`Key::run_session`](crate::auth::Key::run_session)`(p, c)`.
    /// A board has no entropy source, so it derives `c` from `p` and its
    /// count of configurations taken since boot ([`Key::derived_nonce`](crate::auth::Key::derived_nonce)).
    pub controller_nonce: u64,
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
        let mut a = Ack { accepted, nonce, controller_nonce: 0, tick_hz: 0, calib_insns: 0, calib_ticks: 0, reason: [0; REASON_BYTES] };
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
    pub(super) fn count(&mut self, f: super::Fault) {
        let c = match f {
            super::Fault::Garbage => &mut self.garbage,
            super::Fault::BadVersion => &mut self.bad_version,
            super::Fault::Oversize => &mut self.oversize,
            super::Fault::Truncated => &mut self.truncated,
            super::Fault::Crc => &mut self.crc,
            super::Fault::Mac => &mut self.mac,
            super::Fault::Session => &mut self.session,
            super::Fault::Duplicate => &mut self.duplicate,
            super::Fault::OutOfOrder => &mut self.out_of_order,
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

pub(super) fn write_body(msg: &Msg, b: &mut [u8]) {
    let mut w = W { b, at: 0 };
    match msg {
        Msg::Config(c) => w.put(&c.to_bytes()),
        Msg::Ack(a) => {
            w.put(&(a.accepted as u32).to_le_bytes());
            w.put(&a.nonce.to_le_bytes());
            w.put(&a.controller_nonce.to_le_bytes());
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

pub(super) fn read_body(kind: Kind, b: &[u8]) -> Msg {
    let mut r = R { b, at: 0 };
    match kind {
        Kind::Config => Msg::Config(ConfigFrame::from_bytes(&r.take::<CONFIG_BYTES>())),
        Kind::Ack => {
            let accepted = r.u32() != 0;
            let nonce = r.u64();
            let controller_nonce = r.u64();
            let tick_hz = r.u32();
            let calib_insns = r.u32();
            let calib_ticks = r.u32();
            Msg::Ack(Ack { accepted, nonce, controller_nonce, tick_hz, calib_insns, calib_ticks, reason: r.take() })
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
