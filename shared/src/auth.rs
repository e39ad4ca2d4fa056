//! Authenticated frames: a MAC keyed by a per-run secret (`no_std`, no alloc).
//!
//! Every frame of a run — the configuration, the acknowledgement, each state
//! and each command — carries a tag
//!
//! ```text
//! tag = SipHash-2-4_k( "odin-ftc" ‖ domain ‖ session ‖ bytes(frame) )      (64-bit)
//! ```
//!
//! where `k` is the run's 128-bit secret ([`Key`]), `domain` says which kind of
//! frame it is ([`Domain`], so a state can never pass as a command), `session`
//! is the run's nonce (so a frame of one run never passes in another run, even
//! under the same key), and `bytes(frame)` is the frame's little-endian,
//! field-by-field encoding (`StateFrame::to_bytes`, …), the same on the host
//! and on the Cortex-M. The sequence number inside the frame makes a replayed
//! frame of the same run detectable by the receiver's sequence check.
//!
//! ## Why SipHash-2-4
//! SipHash is a pseudo-random function designed as a MAC for short inputs
//! (Aumasson & Bernstein 2012): 128-bit key, 64-bit tag, no precomputation,
//! 64-bit additions, rotations and xors only. Our frames are 120–904 bytes.
//! Measured costs of the candidates are in `benches/auth.rs` (host) and
//! `tools/mac-fw` (Cortex-M4F under QEMU); the README quotes them.
//! HMAC-SHA256 costs four SHA-256 compressions minimum per message
//! (two of them for the padded key), keyed BLAKE3 needs 64-byte blocks of
//! 7 rounds of 32-bit arithmetic — both cost several times more instructions
//! on the M4F for a 120-byte frame, and give security margins (128/256-bit
//! tags) this link does not need: a forger without the key succeeds with
//! probability 2⁻⁶⁴ per attempt, and each attempt costs a control period
//! (it is a miss of its kind, counted, never applied).
//!
//! ## What it protects against
//! Another process (of the same user or not) that can read and write a run's
//! shared memory or sockets but does not hold the key: it cannot make a
//! command, a state or a configuration that the other side accepts, and it
//! cannot replay a frame of another run. It does **not** hide the frames
//! (no encryption: anyone who can read the segment reads the states) and it
//! does not protect against root or a debugger attached to either process,
//! which can read the key.
//!
//! The comparison of tags does not stop at the first differing byte.

// The iceoryx2 derive on [`Seal`] expands to `unsafe impl ZeroCopySend`; nothing else here is unsafe.
#![cfg_attr(feature = "ipc", allow(unsafe_code))]

use crate::guard::Reject;
#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use siphasher::sip::SipHasher24;

/// Bytes of a run key.
pub const KEY_BYTES: usize = 16;
/// A key with fewer distinct byte values than this is refused ([`Key::is_degenerate`]).
pub const MIN_DISTINCT_BYTES: usize = 5;
/// Bytes of a tag.
pub const TAG_BYTES: usize = 8;
/// Hex characters of a key in a key file.
pub const KEY_HEX_LEN: usize = 2 * KEY_BYTES;

const CONTEXT: &[u8; 8] = b"odin-ftc";

/// The run's 128-bit secret. `Debug` never prints it.
#[derive(Clone, PartialEq, Eq)]
pub struct Key(pub [u8; KEY_BYTES]);

impl core::fmt::Debug for Key {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Key(<secret>)")
    }
}

/// Which kind of frame a tag covers (domain separation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Domain {
    /// [`crate::frame::ConfigFrame`].
    Config = 1,
    /// [`crate::frame::ConfigAck`].
    Ack = 2,
    /// [`crate::frame::StateFrame`].
    State = 3,
    /// [`crate::frame::CommandFrame`].
    Command = 4,
    /// A datagram controller's hello ([`HELLO_BYTES`], session 0).
    Hello = 5,
    /// A serial-line frame ([`crate::serial`]): its header (version, kind,
    /// length, seq) and body; the kind byte inside separates the kinds.
    Serial = 6,
    /// A key's public id ([`Key::id`]).
    KeyId = 7,
    /// A run's frame session from both nonces ([`Key::run_session`]).
    Session = 8,
    /// A controller nonce derived from the plant's, for a board without an
    /// entropy source ([`Key::derived_nonce`]).
    Nonce = 9,
}

/// Why a key could not be parsed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum KeyParseError {
    /// Not exactly [`KEY_HEX_LEN`] hex digits (after trimming whitespace); the length found.
    Length(usize),
    /// A character that is not a hex digit, at this index.
    NotHex(usize),
}

impl core::fmt::Display for KeyParseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            KeyParseError::Length(n) => write!(f, "a key is {KEY_HEX_LEN} hex digits, found {n} characters"),
            KeyParseError::NotHex(i) => write!(f, "character {} is not a hex digit", i + 1),
        }
    }
}

fn nibble(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

impl Key {
    /// Parses [`KEY_HEX_LEN`] hex digits (surrounding ASCII whitespace ignored).
    pub fn from_hex(s: &[u8]) -> Result<Self, KeyParseError> {
        let s = s.trim_ascii();
        if s.len() != KEY_HEX_LEN {
            return Err(KeyParseError::Length(s.len()));
        }
        let mut k = [0u8; KEY_BYTES];
        for (i, b) in k.iter_mut().enumerate() {
            let hi = nibble(s[2 * i]).ok_or(KeyParseError::NotHex(2 * i))?;
            let lo = nibble(s[2 * i + 1]).ok_or(KeyParseError::NotHex(2 * i + 1))?;
            *b = (hi << 4) | lo;
        }
        Ok(Key(k))
    }

    /// The key as lower-case hex digits.
    pub fn to_hex(&self) -> [u8; KEY_HEX_LEN] {
        const D: &[u8; 16] = b"0123456789abcdef";
        let mut o = [0u8; KEY_HEX_LEN];
        for (i, b) in self.0.iter().enumerate() {
            o[2 * i] = D[(b >> 4) as usize];
            o[2 * i + 1] = D[(b & 15) as usize];
        }
        o
    }

    /// The tag of `bytes` as a frame of kind `domain` in session `session`.
    #[inline]
    pub fn tag(&self, domain: Domain, session: u64, bytes: &[u8]) -> u64 {
        use core::hash::Hasher;
        let mut h = SipHasher24::new_with_key(&self.0);
        let mut head = [0u8; 17];
        head[..8].copy_from_slice(CONTEXT);
        head[8] = domain as u8;
        head[9..].copy_from_slice(&session.to_le_bytes());
        h.write(&head);
        h.write(bytes);
        h.finish()
    }

    /// The SipHash state after the tag's fixed head (`"odin-ftc" ‖ domain ‖
    /// session`, 17 bytes), for a link that tags many frames in one session:
    /// [`Prefixed::tag`] gives exactly [`Key::tag`]'s value and saves the two
    /// head words' compressions per frame (≈ 200 Cortex-M4F instructions).
    pub fn prefixed(&self, domain: Domain, session: u64) -> Prefixed {
        use core::hash::Hasher;
        let mut h = SipHasher24::new_with_key(&self.0);
        let mut head = [0u8; 17];
        head[..8].copy_from_slice(CONTEXT);
        head[8] = domain as u8;
        head[9..].copy_from_slice(&session.to_le_bytes());
        h.write(&head);
        Prefixed { h, session }
    }

    /// **The run's frame session** (issue 20): every state and command of a
    /// run is sealed in session
    ///
    /// ```text
    /// s = SipHash-2-4_k( "odin-ftc" ‖ 8 ‖ p ‖ bytes(c) )   (p, c: u64 LE)
    /// ```
    ///
    /// where `p` is the plant's fresh nonce (the configuration's `nonce`) and
    /// `c` the controller's (its acknowledgement's `controller_nonce`). A frame
    /// recorded in another run carries another session and is refused
    /// ([`Reject::Session`]) even under a reused key: for the plant because
    /// `p` is new, for the controller because `c` is. The configuration and
    /// the acknowledgement are sealed in session `p` (the handshake).
    pub fn run_session(&self, plant_nonce: u64, controller_nonce: u64) -> u64 {
        self.tag(Domain::Session, plant_nonce, &controller_nonce.to_le_bytes())
    }

    /// A controller nonce for a controller with no entropy source (a board
    /// without a TRNG): `SipHash-2-4_k("odin-ftc" ‖ 9 ‖ p ‖ bytes(n))` of the
    /// plant's nonce `p` and the board's count `n` of configurations taken
    /// since boot. Its run sessions are then as fresh as the plant's nonces
    /// (the plant's view of freshness is whole; the board's rests on the plant).
    pub fn derived_nonce(&self, plant_nonce: u64, count: u64) -> u64 {
        match self.tag(Domain::Nonce, plant_nonce, &count.to_le_bytes()) {
            0 => 1,
            n => n,
        }
    }

    /// Whether the key is too regular to be a secret (issue 20): fewer than
    /// [`MIN_DISTINCT_BYTES`] distinct byte values — all `00`, all `ff`,
    /// `0101…`, `abab…`. A key from a CSPRNG has ≥ 8 distinct bytes with
    /// probability ≈ 1 − 2⁻⁶³; these are typed, copied or blank keys.
    pub fn is_degenerate(&self) -> bool {
        let mut seen = [false; 256];
        let mut n = 0;
        for &b in &self.0 {
            if !seen[b as usize] {
                seen[b as usize] = true;
                n += 1;
            }
        }
        n < MIN_DISTINCT_BYTES
    }

    /// A public id of the key (its tag of the empty message in domain
    /// [`Domain::KeyId`]): tells two keys apart in a message, reveals
    /// nothing of the key (SipHash is a PRF).
    pub fn id(&self) -> u64 {
        self.tag(Domain::KeyId, 0, &[])
    }

    /// Whether `tag` is the tag of `bytes` (compared without an early exit).
    #[inline]
    pub fn verify(&self, domain: Domain, session: u64, bytes: &[u8], tag: u64) -> bool {
        ct_eq(self.tag(domain, session, bytes), tag)
    }

    /// Tag of a state frame (over [`crate::frame::StateFrame::to_bytes`]).
    #[inline]
    pub fn tag_state(&self, session: u64, f: &crate::frame::StateFrame) -> u64 {
        self.tag(Domain::State, session, &f.to_bytes())
    }

    /// Tag of a command frame (over [`crate::frame::CommandFrame::to_bytes`]).
    #[inline]
    pub fn tag_command(&self, session: u64, f: &crate::frame::CommandFrame) -> u64 {
        self.tag(Domain::Command, session, &f.to_bytes())
    }

    /// Tag of a configuration frame (over [`crate::frame::ConfigFrame::to_bytes`]).
    #[inline]
    pub fn tag_config(&self, session: u64, f: &crate::frame::ConfigFrame) -> u64 {
        self.tag(Domain::Config, session, &f.to_bytes())
    }

    /// Tag of an acknowledgement (over [`crate::frame::ConfigAck::to_bytes`]).
    #[inline]
    pub fn tag_ack(&self, session: u64, f: &crate::frame::ConfigAck) -> u64 {
        self.tag(Domain::Ack, session, &f.to_bytes())
    }
}

/// [`Key::tag`] with its head already absorbed ([`Key::prefixed`]). `Debug`
/// does not print the state (it is derived from the key).
#[derive(Clone, Copy)]
pub struct Prefixed {
    h: SipHasher24,
    session: u64,
}

impl core::fmt::Debug for Prefixed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Prefixed {{ session: {:#x}, .. }}", self.session)
    }
}

impl Prefixed {
    /// The session it was made for.
    pub fn session(&self) -> u64 {
        self.session
    }
    /// `Key::tag(domain, session, bytes)`.
    #[inline]
    pub fn tag(&self, bytes: &[u8]) -> u64 {
        use core::hash::Hasher;
        let mut h = self.h;
        h.write(bytes);
        h.finish()
    }
    /// Whether `tag` is [`Prefixed::tag`] of `bytes` (compared without an early exit).
    #[inline]
    pub fn verify(&self, bytes: &[u8], tag: u64) -> bool {
        ct_eq(self.tag(bytes), tag)
    }
}

/// Bytes of a [`Seal`] on the wire.
pub const SEAL_BYTES: usize = 16;

/// What travels beside every frame: the run's session nonce and the tag.
/// Over iceoryx2 it is the samples' user header (frame layouts unchanged);
/// over a datagram or serial link it follows the frame's bytes
/// ([`Seal::to_bytes`], little-endian).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("odin_ftc::Seal::v1"))]
pub struct Seal {
    /// The run's session nonce (the configuration's `nonce`).
    pub session: u64,
    /// [`Key::tag`] of the frame's bytes under this session.
    pub tag: u64,
}

impl Seal {
    /// Little-endian bytes: session, tag.
    pub fn to_bytes(&self) -> [u8; SEAL_BYTES] {
        let mut b = [0u8; SEAL_BYTES];
        b[..8].copy_from_slice(&self.session.to_le_bytes());
        b[8..].copy_from_slice(&self.tag.to_le_bytes());
        b
    }
    /// Decodes [`Seal::to_bytes`].
    pub fn from_bytes(b: &[u8; SEAL_BYTES]) -> Self {
        let mut s = [0u8; 8];
        let mut t = [0u8; 8];
        s.copy_from_slice(&b[..8]);
        t.copy_from_slice(&b[8..]);
        Self { session: u64::from_le_bytes(s), tag: u64::from_le_bytes(t) }
    }
}

impl Key {
    /// The seal of a frame's bytes sent in `session`.
    #[inline]
    pub fn seal(&self, domain: Domain, session: u64, bytes: &[u8]) -> Seal {
        Seal { session, tag: self.tag(domain, session, bytes) }
    }

    /// Checks a received frame's seal: its tag must verify
    /// ([`Reject::Mac`]), then its session must be this run's
    /// ([`Reject::Session`]: a genuine frame of another run).
    #[inline]
    pub fn open(&self, domain: Domain, session: u64, bytes: &[u8], seal: &Seal) -> Result<(), Reject> {
        if !self.verify(domain, seal.session, bytes, seal.tag) {
            return Err(Reject::Mac);
        }
        if seal.session != session {
            return Err(Reject::Session);
        }
        Ok(())
    }
}

/// A frame that travels sealed: its kind, its byte encoding.
pub trait WireFrame: Sized {
    /// Which kind of frame it is (the tag's domain).
    const DOMAIN: Domain;
    /// Bytes of its encoding (`to_bytes`).
    const BYTES: usize;
    /// Writes its little-endian encoding into `out[..Self::BYTES]`.
    fn encode(&self, out: &mut [u8]);
    /// Decodes `b` (exactly [`Self::BYTES`] long).
    fn decode(b: &[u8]) -> Self;
}

macro_rules! wire_frame {
    ($t:ty, $d:expr, $n:expr) => {
        impl WireFrame for $t {
            const DOMAIN: Domain = $d;
            const BYTES: usize = $n;
            #[inline]
            fn encode(&self, out: &mut [u8]) {
                out[..$n].copy_from_slice(&self.to_bytes());
            }
            #[inline]
            fn decode(b: &[u8]) -> Self {
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                <$t>::from_bytes(&a)
            }
        }
    };
}
wire_frame!(crate::frame::StateFrame, Domain::State, crate::frame::STATE_BYTES);
wire_frame!(crate::frame::CommandFrame, Domain::Command, crate::frame::COMMAND_BYTES);
wire_frame!(crate::frame::ConfigFrame, Domain::Config, crate::frame::CONFIG_BYTES);
wire_frame!(crate::frame::ConfigAck, Domain::Ack, crate::frame::ACK_BYTES);

/// Bytes of the largest sealed frame on a byte transport.
pub const MAX_SEALED_BYTES: usize = crate::frame::CONFIG_BYTES + SEAL_BYTES;

/// Bytes of a sealed frame of type `F` on a byte transport.
pub const fn sealed_len<F: WireFrame>() -> usize {
    F::BYTES + SEAL_BYTES
}

impl Key {
    /// The seal of frame `f` in `session` (what an iceoryx2 sample carries
    /// as its user header).
    #[inline]
    pub fn seal_frame<F: WireFrame>(&self, session: u64, f: &F) -> Seal {
        let mut b = [0u8; crate::frame::CONFIG_BYTES];
        f.encode(&mut b);
        self.seal(F::DOMAIN, session, &b[..F::BYTES])
    }

    /// Checks the seal of a received frame `f`. `session`: `Some(s)` — it
    /// must be run `s`'s; `None` — any session whose tag verifies (the
    /// controller before it knows the run's nonce). Returns the session.
    #[inline]
    pub fn open_frame<F: WireFrame>(&self, session: Option<u64>, f: &F, seal: &Seal) -> Result<u64, Reject> {
        let mut b = [0u8; crate::frame::CONFIG_BYTES];
        f.encode(&mut b);
        self.open(F::DOMAIN, session.unwrap_or(seal.session), &b[..F::BYTES], seal)?;
        Ok(seal.session)
    }

    /// **The seal of a byte transport** (datagrams, Zenoh, serial): writes
    /// `bytes(f) ‖ session (u64 LE) ‖ tag (u64 LE)` into `out` and returns
    /// its length ([`sealed_len::<F>()`](sealed_len)). `out` must hold it.
    #[inline]
    pub fn seal_wire<F: WireFrame>(&self, session: u64, f: &F, out: &mut [u8]) -> usize {
        let n = F::BYTES;
        f.encode(&mut out[..n]);
        let seal = self.seal(F::DOMAIN, session, &out[..n]);
        out[n..n + SEAL_BYTES].copy_from_slice(&seal.to_bytes());
        n + SEAL_BYTES
    }

    /// **The check of a byte transport**: `msg` is one received message
    /// that should be a sealed `F` ([`Key::seal_wire`]). Returns the frame
    /// and its session, or why it must be dropped: [`Reject::Length`] (not a
    /// sealed `F` at all), [`Reject::Mac`], [`Reject::Session`] (see
    /// [`Key::open_frame`] for `session`).
    #[inline]
    pub fn open_wire<F: WireFrame>(&self, session: Option<u64>, msg: &[u8]) -> Result<(F, u64), Reject> {
        let n = F::BYTES;
        if msg.len() != n + SEAL_BYTES {
            return Err(Reject::Length);
        }
        let mut sb = [0u8; SEAL_BYTES];
        sb.copy_from_slice(&msg[n..]);
        let seal = Seal::from_bytes(&sb);
        self.open(F::DOMAIN, session.unwrap_or(seal.session), &msg[..n], &seal)?;
        Ok((F::decode(&msg[..n]), seal.session))
    }

    /// A datagram controller's hello: `"ODINHELO" ‖ tag` (session 0): only
    /// a holder of the run key can make the plant talk to it.
    pub fn hello(&self) -> [u8; HELLO_BYTES] {
        let mut h = [0u8; HELLO_BYTES];
        h[..8].copy_from_slice(HELLO_MAGIC);
        h[8..].copy_from_slice(&self.tag(Domain::Hello, 0, HELLO_MAGIC).to_le_bytes());
        h
    }

    /// Checks a received hello ([`Key::hello`]).
    pub fn open_hello(&self, msg: &[u8]) -> Result<(), Reject> {
        if msg.len() != HELLO_BYTES || &msg[..8] != HELLO_MAGIC {
            return Err(Reject::Length);
        }
        let mut t = [0u8; 8];
        t.copy_from_slice(&msg[8..]);
        if self.verify(Domain::Hello, 0, HELLO_MAGIC, u64::from_le_bytes(t)) {
            Ok(())
        } else {
            Err(Reject::Mac)
        }
    }
}

/// The hello's first 8 bytes.
pub const HELLO_MAGIC: &[u8; 8] = b"ODINHELO";
/// Bytes of a sealed hello.
pub const HELLO_BYTES: usize = 8 + TAG_BYTES;

/// Equality of two tags in time independent of where they differ.
#[inline]
pub fn ct_eq(a: u64, b: u64) -> bool {
    // Fold the difference to one bit without a data-dependent branch.
    let d = a ^ b;
    let folded = d | d.wrapping_neg();
    core::hint::black_box(folded >> 63) == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{CommandFrame, StateFrame};
    extern crate std;

    /// The key and 15-byte message of the SipHash paper's appendix A.
    fn paper_key() -> Key {
        let mut k = [0u8; 16];
        for (i, b) in k.iter_mut().enumerate() {
            *b = i as u8;
        }
        Key(k)
    }

    #[test]
    fn siphash_is_the_papers() {
        // Aumasson & Bernstein, "SipHash: a fast short-input PRF", appendix A:
        // key 00 01 … 0f, message 00 01 … 0e → a129ca6149be45e5.
        use core::hash::Hasher;
        let msg: [u8; 15] = core::array::from_fn(|i| i as u8);
        let mut h = SipHasher24::new_with_key(&paper_key().0);
        h.write(&msg);
        assert_eq!(h.finish(), 0xa129_ca61_49be_45e5);
    }

    #[test]
    fn tag_is_siphash_of_context_domain_session_bytes() {
        // Rebuild the input by hand and hash it in one piece.
        use core::hash::Hasher;
        let k = paper_key();
        let body = b"frame bytes";
        let mut all = [0u8; 17 + 11];
        all[..8].copy_from_slice(b"odin-ftc");
        all[8] = 4;
        all[9..17].copy_from_slice(&0x0102_0304_0506_0708u64.to_le_bytes());
        all[17..].copy_from_slice(body);
        let mut h = SipHasher24::new_with_key(&k.0);
        h.write(&all);
        assert_eq!(k.tag(Domain::Command, 0x0102_0304_0506_0708, body), h.finish());
    }

    #[test]
    fn prefixed_tag_is_the_tag() {
        let k = paper_key();
        for (d, session) in [(Domain::Serial, 0u64), (Domain::State, 77), (Domain::Serial, u64::MAX)] {
            let p = k.prefixed(d, session);
            assert_eq!(p.session(), session);
            for n in [0usize, 1, 7, 8, 9, 116, 144, 904] {
                let b: std::vec::Vec<u8> = (0..n).map(|i| (i * 31 % 251) as u8).collect();
                assert_eq!(p.tag(&b), k.tag(d, session, &b), "{d:?} {session} {n}");
                assert!(p.verify(&b, k.tag(d, session, &b)));
                assert!(!p.verify(&b, k.tag(d, session ^ 1, &b)));
            }
        }
        assert!(!std::format!("{:?}", k.prefixed(Domain::Serial, 5)).contains("v0"));
    }

    #[test]
    fn any_change_breaks_the_tag() {
        let k = paper_key();
        let mut c = CommandFrame { version: 1, seq: 7, ..Default::default() };
        c.u[3] = 12.5;
        let t = k.tag_command(42, &c);
        assert!(k.verify(Domain::Command, 42, &c.to_bytes(), t));
        // Another session, another domain, another key, another frame, another tag.
        assert!(!k.verify(Domain::Command, 43, &c.to_bytes(), t));
        assert!(!k.verify(Domain::State, 42, &c.to_bytes(), t));
        let mut k2 = k.clone();
        k2.0[15] ^= 1;
        assert!(!k2.verify(Domain::Command, 42, &c.to_bytes(), t));
        let bytes = c.to_bytes();
        for i in 0..bytes.len() {
            for bit in [0x01u8, 0x80] {
                let mut b = bytes;
                b[i] ^= bit;
                assert!(!k.verify(Domain::Command, 42, &b, t), "flipping byte {i} bit {bit:#x} kept the tag");
            }
        }
        assert!(!k.verify(Domain::Command, 42, &c.to_bytes(), t ^ 1));
        let s = StateFrame::new(7, [1.0; 6], [0.5; 6]);
        assert_ne!(k.tag_state(42, &s), k.tag_state(42, &StateFrame::new(8, [1.0; 6], [0.5; 6])));
    }

    #[test]
    fn seal_open_and_rejections() {
        let k = paper_key();
        let s = StateFrame::new(3, [1.0; 6], [0.0; 6]).to_bytes();
        let seal = k.seal(Domain::State, 77, &s);
        assert_eq!(Seal::from_bytes(&seal.to_bytes()), seal);
        assert_eq!(seal.to_bytes()[..8], 77u64.to_le_bytes());
        assert_eq!(k.open(Domain::State, 77, &s, &seal), Ok(()));
        // A genuine frame of session 78 (another run under the same key).
        let other = k.seal(Domain::State, 78, &s);
        assert_eq!(k.open(Domain::State, 77, &s, &other), Err(Reject::Session));
        // A session rewritten without the key: the tag no longer verifies.
        assert_eq!(k.open(Domain::State, 77, &s, &Seal { session: 77, ..other }), Err(Reject::Mac));
        assert_eq!(k.open(Domain::Command, 77, &s, &seal), Err(Reject::Mac));
        let mut t = s;
        t[40] ^= 4;
        assert_eq!(k.open(Domain::State, 77, &t, &seal), Err(Reject::Mac));
        assert_eq!(k.open(Domain::State, 77, &s, &Seal::default()), Err(Reject::Mac));
    }

    #[test]
    fn wire_seal_round_trip_and_rejections() {
        use crate::frame::{ConfigAck, ConfigFrame, CONFIG_BYTES, STATE_BYTES};
        let k = paper_key();
        let st = StateFrame::new(9, [1.0, 2.0, 3.0, 0.1, 0.2, 0.3], [0.5; 6]);
        let mut buf = [0u8; MAX_SEALED_BYTES];
        let n = k.seal_wire(55, &st, &mut buf);
        assert_eq!(n, STATE_BYTES + SEAL_BYTES);
        assert_eq!(n, sealed_len::<StateFrame>());
        // The layout other clients compute: bytes ‖ session LE ‖ SipHash tag LE.
        assert_eq!(&buf[..STATE_BYTES], &st.to_bytes());
        assert_eq!(&buf[STATE_BYTES..STATE_BYTES + 8], &55u64.to_le_bytes());
        assert_eq!(&buf[STATE_BYTES + 8..n], &k.tag(Domain::State, 55, &st.to_bytes()).to_le_bytes());
        let (back, s) = k.open_wire::<StateFrame>(Some(55), &buf[..n]).unwrap();
        assert_eq!((back.to_bytes(), s), (st.to_bytes(), 55));
        assert_eq!(k.open_wire::<StateFrame>(None, &buf[..n]).map(|x| x.1), Ok(55));
        assert_eq!(k.open_wire::<StateFrame>(Some(56), &buf[..n]).err(), Some(Reject::Session));
        assert_eq!(k.open_wire::<StateFrame>(Some(55), &buf[..n - 1]).err(), Some(Reject::Length));
        // The same bytes read as another kind never verify (domain separation).
        assert_eq!(k.open_wire::<CommandFrame>(Some(55), &buf[..n]).err(), Some(Reject::Length));
        for i in [0, 17, STATE_BYTES - 1, STATE_BYTES, n - 1] {
            let mut b = buf;
            b[i] ^= 0x10;
            assert!(k.open_wire::<StateFrame>(Some(55), &b[..n]).is_err(), "byte {i}");
        }
        let mut k2 = k.clone();
        k2.0[0] ^= 1;
        assert_eq!(k2.open_wire::<StateFrame>(Some(55), &buf[..n]).err(), Some(Reject::Mac));
        // The seal an iceoryx2 sample carries is the same trailer.
        let seal = k.seal_frame(55, &st);
        assert_eq!(seal.to_bytes(), buf[STATE_BYTES..n]);
        assert_eq!(k.open_frame(Some(55), &st, &seal), Ok(55));
        assert_eq!(k.open_frame(Some(54), &st, &seal), Err(Reject::Session));
        // The largest frame fits the largest buffer.
        let cfg = ConfigFrame::default();
        assert_eq!(k.seal_wire(1, &cfg, &mut buf), CONFIG_BYTES + SEAL_BYTES);
        assert!(k.open_wire::<ConfigFrame>(None, &buf).is_ok());
        let ack = ConfigAck::default();
        let n = k.seal_wire(1, &ack, &mut buf);
        assert!(k.open_wire::<ConfigAck>(Some(1), &buf[..n]).is_ok());
    }

    #[test]
    fn hello_needs_the_key() {
        let k = paper_key();
        let h = k.hello();
        assert_eq!(&h[..8], b"ODINHELO");
        assert_eq!(k.open_hello(&h), Ok(()));
        assert_eq!(k.open_hello(b"ODINHELO"), Err(Reject::Length));
        let mut k2 = k.clone();
        k2.0[3] ^= 1;
        assert_eq!(k2.open_hello(&h), Err(Reject::Mac));
    }

    #[test]
    fn hex_round_trip_and_errors() {
        let k = paper_key();
        let h = k.to_hex();
        assert_eq!(&h, b"000102030405060708090a0b0c0d0e0f");
        assert_eq!(Key::from_hex(&h).unwrap(), k);
        assert_eq!(Key::from_hex(b"  000102030405060708090A0B0C0D0E0F\n").unwrap(), k);
        assert_eq!(Key::from_hex(b"0001"), Err(KeyParseError::Length(4)));
        assert_eq!(Key::from_hex(b"000102030405060708090a0b0c0d0e0g"), Err(KeyParseError::NotHex(31)));
        assert_eq!(Key::from_hex(b""), Err(KeyParseError::Length(0)));
    }

    #[test]
    fn debug_hides_the_secret() {
        extern crate std;
        let s = std::format!("{:?}", paper_key());
        assert!(!s.contains("0102"), "{s}");
    }

    #[test]
    fn run_session_is_the_tag_of_both_nonces_and_moves_with_either() {
        use core::hash::Hasher;
        let k = paper_key();
        let (p, c) = (0x1122_3344_5566_7788u64, 0x99aa_bbcc_ddee_ff00u64);
        // Rebuilt by hand: SipHash over "odin-ftc" ‖ 8 ‖ p LE ‖ c LE.
        let mut all = [0u8; 25];
        all[..8].copy_from_slice(b"odin-ftc");
        all[8] = 8;
        all[9..17].copy_from_slice(&p.to_le_bytes());
        all[17..].copy_from_slice(&c.to_le_bytes());
        let mut h = SipHasher24::new_with_key(&k.0);
        h.write(&all);
        assert_eq!(k.run_session(p, c), h.finish());
        assert_ne!(k.run_session(p, c), k.run_session(p, c ^ 1));
        assert_ne!(k.run_session(p, c), k.run_session(p ^ 1, c));
        assert_ne!(k.derived_nonce(p, 0), k.derived_nonce(p, 1));
        assert_ne!(k.derived_nonce(p, 0), 0);
    }

    #[test]
    fn degenerate_keys_are_told_apart() {
        for bad in [[0u8; 16], [0xff; 16], core::array::from_fn(|i| (i % 2) as u8), core::array::from_fn(|i| [0xab, 0xcd, 0xef, 0x01][i % 4])] {
            assert!(Key(bad).is_degenerate(), "{bad:?}");
        }
        assert!(!paper_key().is_degenerate());
        assert!(!Key(core::array::from_fn(|i| [1, 2, 3, 4, 5][i % 5])).is_degenerate());
    }

    #[test]
    fn ct_eq_is_equality() {
        for (a, b) in [(0u64, 0u64), (1, 0), (0, 1 << 63), (u64::MAX, u64::MAX), (u64::MAX, 0), (5, 5)] {
            assert_eq!(ct_eq(a, b), a == b, "{a} {b}");
        }
    }
}
