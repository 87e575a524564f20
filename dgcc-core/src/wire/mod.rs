//! The fusion [`Message`] on the wire: a postcard payload, a CRC-32, an
//! optional key id, HMAC-SHA256-128 tag and replay counter, COBS-framed.
//!
//! Nothing here allocates or panics on data: [`encode`] and
//! [`Signer::encode`] write into the caller's buffer and return the used
//! length; [`Receiver::receive`] (or [`Receiver::receive_into`], which
//! decodes into the caller's message) decodes and checks one frame and
//! returns a checked [`Message`] or a [`WireError`], counted in
//! [`WireDrops`]. [`content_len`] and [`max_frame_len`] give the sizes.
//!
//! Signed frames carry the id of the key they are signed with. A receiver
//! finds that key in its [`KeyStore`]: one [`SwarmKey`] for every sender
//! (key id 0; [`Receiver::with_key`]), or a [`KeyTable`] of per-sender keys
//! ([`Receiver::with_keys`]), in which a sender's keys are installed and
//! retired by id, so that keys rotate in flight and a frame is accepted
//! only under a key held for the sender it claims to be from.
//!
//! The frame layout, the order of the checks, the sizes, the cost, the
//! replay rule of signed frames ([`Receiver::set_counter_floor`]), the
//! rotation procedure and the threat model are documented in
//! `docs/wire.md`.
//!
//! One module each: `checksum` (the CRC-32), `cobs` (the COBS writer),
//! `encode` (frames out), `decode` (frames in: COBS, CRC, payload),
//! `keys` (the key stores), `peek` (a frame's sender, epoch and first
//! states before the decode: [`peek_sender`], [`peek`]) and `receiver`
//! (the replay-protected receiving end); this file holds the sizes, the scalar trait, the key and the
//! error and counter types.

mod checksum;
mod cobs;
mod decode;
mod encode;
mod keys;
mod peek;
mod receiver;

pub use decode::blank;
pub use encode::{Signer, encode, encode_signed, encode_signed_with_id};
pub use keys::{KeyError, KeyId, KeyStore, KeyTable, SwarmKey};
pub use peek::{Peek, peek, peek_sender};
pub use receiver::{KeyedReceiver, Receiver};

use crate::fusion::{Checked, Message, Rejection};
use crate::real::Real;
use checksum::{CRC_RESIDUE, Crc32};
use cobs::CobsWriter;
use core::fmt;
use crc::{CRC_32_ISO_HDLC, Crc};
use decode::{Decoded, parse_payload, scan_frame};
use hmac::digest::KeyInit;
use hmac::{Hmac, Mac};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use sha2::Sha256;

/// The length of the header (format byte and `N`).
pub const HEADER_LEN: usize = 2;
/// The length of the key id of a signed frame (right after the header).
pub const KEY_ID_LEN: usize = 1;
/// The length of the replay counter of a signed frame.
pub const COUNTER_LEN: usize = 8;
/// The length of the truncated HMAC-SHA256 tag of a signed frame (128 bits).
pub const TAG_LEN: usize = 16;
/// The length of the CRC-32.
pub const CRC_LEN: usize = 4;
/// The length of a swarm key (256 bits).
pub const KEY_LEN: usize = 32;
/// The largest `N` a frame can carry (it travels as one byte).
pub const MAX_N: usize = 255;
/// The largest swarm a [`Receiver`] can serve (the sender travels as one byte).
pub const MAX_SENDERS: usize = 256;

/// The format byte's fixed part of an unsigned frame: magic `0xD` (bits
/// 7..4) and version 0 (bits 3..2).
const MAGIC: u8 = 0xD0;
/// The format byte's fixed part of a signed frame: magic `0xD` and
/// version 1 (signed frames carry a key id since version 1).
const MAGIC_SIGNED: u8 = 0xD4;
const FLAG_AUTH: u8 = 0x01;
const FLAG_F64: u8 = 0x02;

type HmacSha256 = Hmac<Sha256>;

/// Whether a frame carries a counter and a tag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Auth {
    /// CRC only.
    None,
    /// Key id, 64-bit counter and HMAC-SHA256 tag truncated to 128 bits.
    HmacSha256,
}

impl Auth {
    /// The bytes a frame of this kind adds to an unsigned one (25 for
    /// [`Auth::HmacSha256`]: key id, counter, tag).
    pub const fn overhead(self) -> usize {
        match self {
            Auth::None => 0,
            Auth::HmacSha256 => KEY_ID_LEN + COUNTER_LEN + TAG_LEN,
        }
    }
}

/// The encoded length of a postcard varint `u32` (1 to 5 bytes).
pub const fn varint_len(v: u32) -> usize {
    match v {
        0..=0x7F => 1,
        0x80..=0x3FFF => 2,
        0x4000..=0x1F_FFFF => 3,
        0x20_0000..=0xFFF_FFFF => 4,
        _ => 5,
    }
}

/// Scalars in a payload of dimension `n`: `trace_p`, `x`, the upper triangle.
pub const fn scalars(n: usize) -> usize {
    1 + n + n * (n + 1) / 2
}

/// The exact postcard payload length (sender to the last scalar) for
/// `scalar_bytes`-byte scalars, dimension `n` and this epoch.
pub const fn payload_len(scalar_bytes: usize, n: usize, epoch: u32) -> usize {
    1 + varint_len(epoch) + scalar_bytes * scalars(n)
}

/// The exact frame content length before COBS (header to CRC).
pub const fn content_len(scalar_bytes: usize, n: usize, auth: Auth, epoch: u32) -> usize {
    HEADER_LEN + payload_len(scalar_bytes, n, epoch) + auth.overhead() + CRC_LEN
}

/// The largest frame content length before COBS (5-byte epoch).
pub const fn max_content_len(scalar_bytes: usize, n: usize, auth: Auth) -> usize {
    content_len(scalar_bytes, n, auth, u32::MAX)
}

/// The largest COBS encoding of `len` bytes, without the delimiter.
pub const fn max_cobs_len(len: usize) -> usize {
    len + len / 254 + 1
}

/// A buffer length that holds any frame of `scalar_bytes`-byte scalars
/// (4 for `f32`, 8 for `f64`), dimension `n` and this [`Auth`], delimiter
/// included: `[u8; max_frame_len(4, 18, Auth::None)]` holds an `f32`
/// message of a swarm of 3.
pub const fn max_frame_len(scalar_bytes: usize, n: usize, auth: Auth) -> usize {
    max_cobs_len(max_content_len(scalar_bytes, n, auth)) + 1
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A scalar that has a wire encoding: `f32` and `f64`.
pub trait WireScalar: Real + Serialize + for<'de> Deserialize<'de> + sealed::Sealed {
    /// Bytes per scalar on the wire.
    const BYTES: usize;
    /// The scalar's bit in the format byte.
    const FLAG: u8;
    /// The scalar's wire bytes (`[u8; BYTES]`).
    #[doc(hidden)]
    type Bytes: AsRef<[u8]> + AsMut<[u8]> + Default + Copy;
    /// The little-endian bytes, as postcard writes them.
    #[doc(hidden)]
    fn to_wire(self) -> Self::Bytes;
    /// The scalar of these little-endian bytes (every bit pattern, as postcard reads them).
    #[doc(hidden)]
    fn from_wire(b: Self::Bytes) -> Self;
}

impl WireScalar for f32 {
    const BYTES: usize = 4;
    const FLAG: u8 = 0;
    type Bytes = [u8; 4];
    #[inline(always)]
    fn to_wire(self) -> [u8; 4] {
        self.to_le_bytes()
    }
    #[inline(always)]
    fn from_wire(b: [u8; 4]) -> Self {
        f32::from_le_bytes(b)
    }
}

impl WireScalar for f64 {
    const BYTES: usize = 8;
    const FLAG: u8 = FLAG_F64;
    type Bytes = [u8; 8];
    #[inline(always)]
    fn to_wire(self) -> [u8; 8] {
        self.to_le_bytes()
    }
    #[inline(always)]
    fn from_wire(b: [u8; 8]) -> Self {
        f64::from_le_bytes(b)
    }
}

/// A 256-bit key for signed frames: a swarm key ([`SwarmKey`]) or one
/// sender's key ([`KeyTable`], [`Signer`]). Holds the keyed HMAC state
/// only; its `Debug` prints no key material.
#[derive(Clone)]
pub struct Key {
    mac: HmacSha256,
}

impl Key {
    /// The key of these 32 bytes (use a uniformly random key).
    pub fn new(bytes: &[u8; KEY_LEN]) -> Self {
        // HMAC pads a key shorter than the block (64 bytes) with zeros
        // (RFC 2104), so this is HMAC keyed with the 32 bytes, without the
        // fallible `new_from_slice`.
        let mut block = [0u8; 64];
        block[..KEY_LEN].copy_from_slice(bytes);
        Key {
            mac: <HmacSha256 as KeyInit>::new(&block.into()),
        }
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Key(..)")
    }
}

/// Why a message could not be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum EncodeError {
    /// The output buffer is too small; [`max_frame_len`] always suffices.
    BufferTooSmall,
    /// The [`Signer`]'s counter reached `u64::MAX`.
    CounterExhausted,
}

/// Why a frame was dropped. Every variant is counted in [`WireDrops`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum WireError {
    /// Not a COBS frame: empty, a 0x00 inside, a block running past the end,
    /// or shorter than a header and a CRC once decoded.
    BadFraming,
    /// The CRC-32 does not match.
    BadCrc,
    /// Unknown format byte (magic, version, scalar type; the version-0
    /// signed format without a key id is no longer known), or a signed
    /// frame at a receiver without a key.
    WrongFormat,
    /// The frame is not one of dimension `N`: the header's `N` differs, the
    /// length does not fit, the payload ends early, has trailing bytes or
    /// does not parse.
    WrongDimension,
    /// The tag does not verify under the key the receiver holds for the
    /// frame's claimed sender and key id: signed with another key (another
    /// member's, a wrong swarm key) or altered after signing; or an
    /// unsigned frame arrived at a receiver that requires signatures.
    BadTag,
    /// The sender index is not below the swarm size `L`.
    UnknownSender,
    /// A signed frame under a key id that the receiver holds no key for,
    /// for the claimed sender, and that is not retired (a key not yet
    /// installed, or a made-up id).
    UnknownKeyId,
    /// A signed frame under a key id that the receiver has retired for the
    /// claimed sender ([`KeyTable::retire`]).
    RetiredKey,
    /// A signed frame whose counter is not above the last authentic one
    /// from that sender.
    Replayed,
    /// A non-finite value in the state, the information matrix or the trace.
    NonFinite,
    /// The information matrix is not positive definite or the trace not positive.
    NotPositiveDefinite,
    /// The epoch is below the last accepted one from that sender.
    Stale,
    /// The epoch equals the last accepted one from that sender.
    Duplicate,
}

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            WireError::BadFraming => "bad COBS framing",
            WireError::BadCrc => "CRC mismatch",
            WireError::WrongFormat => "unknown frame format",
            WireError::WrongDimension => "wrong dimension or malformed payload",
            WireError::BadTag => "bad or missing authentication tag",
            WireError::UnknownSender => "unknown sender",
            WireError::UnknownKeyId => "unknown key id for the sender",
            WireError::RetiredKey => "retired key",
            WireError::Replayed => "replayed counter",
            WireError::NonFinite => "non-finite value",
            WireError::NotPositiveDefinite => "information matrix not positive definite",
            WireError::Stale => "stale epoch",
            WireError::Duplicate => "duplicate epoch",
        })
    }
}

/// Counts of dropped frames, by reason (saturating).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WireDrops {
    /// [`WireError::BadFraming`].
    pub bad_framing: u32,
    /// [`WireError::BadCrc`].
    pub bad_crc: u32,
    /// [`WireError::WrongFormat`].
    pub wrong_format: u32,
    /// [`WireError::WrongDimension`].
    pub wrong_dimension: u32,
    /// [`WireError::BadTag`].
    pub bad_tag: u32,
    /// [`WireError::UnknownSender`].
    pub unknown_sender: u32,
    /// [`WireError::UnknownKeyId`].
    pub unknown_key_id: u32,
    /// [`WireError::RetiredKey`].
    pub retired_key: u32,
    /// [`WireError::Replayed`].
    pub replayed: u32,
    /// [`WireError::NonFinite`].
    pub non_finite: u32,
    /// [`WireError::NotPositiveDefinite`].
    pub not_positive_definite: u32,
    /// [`WireError::Stale`].
    pub stale: u32,
    /// [`WireError::Duplicate`].
    pub duplicate: u32,
}

impl WireDrops {
    /// No drops.
    pub const ZERO: WireDrops = WireDrops {
        bad_framing: 0,
        bad_crc: 0,
        wrong_format: 0,
        wrong_dimension: 0,
        bad_tag: 0,
        unknown_sender: 0,
        unknown_key_id: 0,
        retired_key: 0,
        replayed: 0,
        non_finite: 0,
        not_positive_definite: 0,
        stale: 0,
        duplicate: 0,
    };

    fn slot(&mut self, e: WireError) -> &mut u32 {
        match e {
            WireError::BadFraming => &mut self.bad_framing,
            WireError::BadCrc => &mut self.bad_crc,
            WireError::WrongFormat => &mut self.wrong_format,
            WireError::WrongDimension => &mut self.wrong_dimension,
            WireError::BadTag => &mut self.bad_tag,
            WireError::UnknownSender => &mut self.unknown_sender,
            WireError::UnknownKeyId => &mut self.unknown_key_id,
            WireError::RetiredKey => &mut self.retired_key,
            WireError::Replayed => &mut self.replayed,
            WireError::NonFinite => &mut self.non_finite,
            WireError::NotPositiveDefinite => &mut self.not_positive_definite,
            WireError::Stale => &mut self.stale,
            WireError::Duplicate => &mut self.duplicate,
        }
    }

    /// Counts one drop.
    pub fn count(&mut self, e: WireError) {
        let c = self.slot(e);
        *c = c.saturating_add(1);
    }

    /// The drops for one reason.
    pub fn get(&self, e: WireError) -> u32 {
        let mut copy = *self;
        *copy.slot(e)
    }

    /// All drops (saturating).
    pub fn total(&self) -> u32 {
        [
            self.bad_framing,
            self.bad_crc,
            self.wrong_format,
            self.wrong_dimension,
            self.bad_tag,
            self.unknown_sender,
            self.unknown_key_id,
            self.retired_key,
            self.replayed,
            self.non_finite,
            self.not_positive_definite,
            self.stale,
            self.duplicate,
        ]
        .iter()
        .fold(0u32, |a, &c| a.saturating_add(c))
    }
}
