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
//!   `shared::auth` — [`Key::tag`](crate::auth::Key::tag)`(`[`Domain::Serial`](crate::auth::Domain::Serial)`, session, header ‖ body)`
//!   — under the run's 128-bit key, which never travels on the line (the
//!   board is provisioned with it: [`keystore`]). The receiver checks the
//!   tag first (`mac`), then the session (`session`: a genuine frame of
//!   another run), and only then the sequence number, so a forged frame
//!   never moves the counters. The handshake is sealed in the plant's fresh
//!   nonce `p` (the configuration's `nonce`): a controller takes a `Config`
//!   whose tag verifies in session `p`, and answers with an `Ack` sealed in
//!   `p` that carries its own nonce `c` (version 3). Every later frame, both
//!   ways, is sealed in the *run session*
//!   [`Key::run_session`](crate::auth::Key::run_session)`(p, c)`. A board
//!   has no entropy source: `c` is
//!   [`Key::derived_nonce`](crate::auth::Key::derived_nonce)`(p, n)`, `n` its
//!   count of configurations taken since boot, so the recording of an
//!   earlier run replayed to the board — its `Config` and then its states —
//!   meets a new `c` and its states fail as `session`. A `Config` sent again
//!   with the same `p` (the plant resends until it is answered) gets the same
//!   `c`. `Config` and `Ack` are exempt from the session check: each is bound
//!   to its run by the nonce it carries, which its receiver checks.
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
//! | `Config` (1) | plant → controller | [`ConfigFrame::to_bytes`](crate::frame::ConfigFrame::to_bytes) (its own version and FNV-1a checksum inside) | [`CONFIG_BYTES`] |
//! | `Ack` (2) | controller → plant | accepted u32, nonce u64, controller nonce u64, step clock Hz u32, calibration instructions u32, calibration ticks u32, reason [u8; 112] | [`ACK_BODY`] |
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
//!
//! ## Files
//!
//! | file | what |
//! |---|---|
//! | `mod.rs` | the layout: versions, sizes, [`Kind`] |
//! | `msg.rs` | the representation: [`Msg`] and its bodies ([`Ack`], [`Command`], [`RxStats`]), written and read |
//! | `codec.rs` | the packet: header, seal and CRC, COBS framing; [`Tx`] numbers and seals, [`Rx`] checks and counts ([`Fault`]) |
//! | `device.rs` | the controller's side: the [`Controller`] trait and the [`Device`] that drives it from bytes |
//! | `keystore.rs` | where a board keeps its run key |

mod codec;
mod device;
pub mod keystore;
mod msg;
#[cfg(test)]
mod tests;

pub use codec::{frame_payload, payload, Fault, Rx, Tx};
pub use device::{BoardKey, Controller, Device, ReasonWriter};
pub use msg::{Ack, Command, Msg, RxStats};

use crate::auth::SEAL_BYTES;
use crate::frame::CONFIG_BYTES;
use crc::{Crc, CRC_32_ISO_HDLC};

/// Layout version of this protocol (the `version` byte of every frame).
/// 2: every frame sealed (session + SipHash-2-4 tag), `Command` carries the
/// MAC ticks, `Stats` the `mac` and `session` counters.
/// 3: the `Ack` carries the controller's nonce, and every frame after it is
/// sealed in the run session of both nonces (issue 20: the serial line as
/// fresh as the others).
pub const SERIAL_VERSION: u8 = 3;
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
pub const ACK_BODY: usize = 4 + 8 + 8 + 4 + 4 + 4 + REASON_BYTES;
/// Body of a [`Kind::Stats`] frame.
pub const STATS_BODY: usize = RxStats::FIELDS * 4;
/// The largest body (the configuration).
pub const MAX_BODY: usize = CONFIG_BYTES;
/// The seal after the body: session u64, tag u64 ([`Seal::to_bytes`](crate::auth::Seal::to_bytes)).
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
