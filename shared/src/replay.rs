//! The layout of the firmware's replay recording, defined once: `plant-sim
//! mcu` writes it (its recorder) and the replay firmware (`odin_fw`) reads
//! it, both through this module. `no_std`, no allocation.
//!
//! ## Layout (little-endian)
//!
//! | offset | what |
//! |---|---|
//! | 0 | magic [`MAGIC`] (`ODINRPL1`) |
//! | 8 | `u32` layout version ([`VERSION`]) |
//! | 12 | `u32` number of methods |
//! | 16 | `u32` steps per method |
//! | 20 | `u32` [`CONFIG_BYTES`], [`STATE_BYTES`], [`OUT32`], [`OUT64`], 0 |
//! | [`HEADER_BYTES`] | per method: a configuration frame, `steps` state frames, `steps` f32 out-records, `steps` f64 out-records |
//!
//! An out-record is `status: u32`, `u: [T; 8]`, `z2hat: [T; 6]` at the
//! record's precision `T` (floats as IEEE-754 bits). A reader checks the
//! header against its own frame sizes ([`Header::parse`]): a recording made
//! by another build is refused with the field that differs, never misread.

use crate::frame::{CONFIG_BYTES, STATE_BYTES};

/// The first 8 bytes.
pub const MAGIC: [u8; 8] = *b"ODINRPL1";
/// Layout version.
pub const VERSION: u32 = 1;
/// Bytes of the header.
pub const HEADER_BYTES: usize = 40;
/// Values in an out-record after the status word: `u` (8) and `ẑ2` (6).
pub const OUT_VALUES: usize = 8 + 6;

/// Bytes of an out-record whose values are `scalar_bytes` wide.
pub const fn out_bytes(scalar_bytes: usize) -> usize {
    4 + OUT_VALUES * scalar_bytes
}
/// Bytes of an f32 out-record.
pub const OUT32: usize = out_bytes(4);
/// Bytes of an f64 out-record.
pub const OUT64: usize = out_bytes(8);
/// Bytes per method and step (a state frame and both out-records).
pub const STEP_BYTES: usize = STATE_BYTES + OUT32 + OUT64;

/// Bytes of a recording of `methods` × `steps`.
pub const fn recording_bytes(methods: usize, steps: usize) -> usize {
    HEADER_BYTES + methods * method_bytes(steps)
}

/// Bytes of one method's block.
pub const fn method_bytes(steps: usize) -> usize {
    CONFIG_BYTES + steps * STEP_BYTES
}

/// Why a recording was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ReplayError {
    /// Shorter than the header, or another magic.
    Magic,
    /// Another layout version (found).
    Version(u32),
    /// A frame or record size differs from this build's (field, found, expected).
    Size(&'static str, u32, u32),
    /// The length does not match the header (found, expected).
    Length(usize, usize),
}

impl core::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ReplayError::Magic => write!(f, "recording: bad magic (not an ODINRPL1 recording)"),
            ReplayError::Version(v) => write!(f, "recording: layout version {v} (this build speaks {VERSION})"),
            ReplayError::Size(what, found, want) => write!(f, "recording: {what} is {found} B, this build's is {want} B"),
            ReplayError::Length(found, want) => write!(f, "recording: {found} B, its header says {want} B"),
        }
    }
}

/// The header's counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Methods recorded.
    pub methods: usize,
    /// Steps per method.
    pub steps: usize,
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

impl Header {
    /// The header bytes, with this build's sizes.
    pub fn to_bytes(&self) -> [u8; HEADER_BYTES] {
        let mut out = [0u8; HEADER_BYTES];
        out[..8].copy_from_slice(&MAGIC);
        let words = [VERSION, self.methods as u32, self.steps as u32, CONFIG_BYTES as u32, STATE_BYTES as u32, OUT32 as u32, OUT64 as u32, 0];
        for (i, w) in words.iter().enumerate() {
            out[8 + 4 * i..12 + 4 * i].copy_from_slice(&w.to_le_bytes());
        }
        out
    }

    /// Reads and checks the header of a whole recording `b`.
    pub fn parse(b: &[u8]) -> Result<Self, ReplayError> {
        if b.len() < HEADER_BYTES || b[..8] != MAGIC {
            return Err(ReplayError::Magic);
        }
        let v = u32_at(b, 8);
        if v != VERSION {
            return Err(ReplayError::Version(v));
        }
        for (what, at, want) in [
            ("the configuration frame", 20, CONFIG_BYTES),
            ("the state frame", 24, STATE_BYTES),
            ("the f32 out-record", 28, OUT32),
            ("the f64 out-record", 32, OUT64),
        ] {
            let found = u32_at(b, at);
            if found as usize != want {
                return Err(ReplayError::Size(what, found, want as u32));
            }
        }
        let h = Header { methods: u32_at(b, 12) as usize, steps: u32_at(b, 16) as usize };
        let want = (h.methods as u64).saturating_mul(method_bytes(h.steps) as u64).saturating_add(HEADER_BYTES as u64);
        if want != b.len() as u64 {
            return Err(ReplayError::Length(b.len(), want.min(usize::MAX as u64) as usize));
        }
        Ok(h)
    }

    /// Where method `m`'s block starts.
    pub fn method_at(&self, m: usize) -> usize {
        HEADER_BYTES + m * method_bytes(self.steps)
    }

    /// Offsets inside a method's block: (state frames, f32 out-records, f64 out-records).
    pub fn block_offsets(&self) -> (usize, usize, usize) {
        let states = CONFIG_BYTES;
        let out32 = states + self.steps * STATE_BYTES;
        (states, out32, out32 + self.steps * OUT32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_reads_back_and_every_mismatch_is_named() {
        let h = Header { methods: 3, steps: 2 };
        let mut b = [0u8; recording_bytes(3, 2)];
        b[..HEADER_BYTES].copy_from_slice(&h.to_bytes());
        assert_eq!(Header::parse(&b), Ok(h));
        assert_eq!(h.method_at(1), HEADER_BYTES + CONFIG_BYTES + 2 * (STATE_BYTES + 4 + 14 * 4 + 4 + 14 * 8));
        assert_eq!(Header::parse(&b[..b.len() - 1]), Err(ReplayError::Length(b.len() - 1, b.len())));
        assert_eq!(Header::parse(&b[..7]), Err(ReplayError::Magic));
        let mut c = b;
        c[8] = 2;
        assert_eq!(Header::parse(&c), Err(ReplayError::Version(2)));
        let mut c = b;
        c[24] ^= 1;
        assert!(matches!(Header::parse(&c), Err(ReplayError::Size("the state frame", _, _))));
        // A header claiming u32::MAX steps cannot overflow the length check.
        let mut c = b;
        c[16..20].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(Header::parse(&c), Err(ReplayError::Length(..))));
    }
}
