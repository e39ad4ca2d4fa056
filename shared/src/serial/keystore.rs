//! The board's key store: where a board keeps its run key, provisioned by
//! the flasher (never sent over the line).
//!
//! A 32-byte record at a fixed address of the board (its `memory.x` region
//! `KEYSTORE`; QEMU's generic loader writes it there at reset):
//!
//! ```text
//! "ODINKEY1" (8 B) · key (16 B) · CRC-32/ISO-HDLC of the 24 bytes before (u32 LE) · 4 reserved bytes (0)
//! ```
//!
//! Erased flash (all `0xFF`), zeroed RAM, a missing magic, a CRC that does
//! not match (a partial write) or a degenerate key (fewer than five
//! distinct byte values: all `0x00`, all `0xFF`, …) is no key: the firmware refuses every configuration with the reason.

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
            KeystoreError::WeakKey => "the provisioned key is degenerate (fewer than 5 distinct byte values, e.g. all 0x00 or all 0xFF)",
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
    let k = Key(k);
    if k.is_degenerate() {
        return Err(KeystoreError::WeakKey);
    }
    Ok(k)
}
