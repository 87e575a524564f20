//! The fusion [`Message`] on the wire: a postcard payload, a CRC-32, an
//! optional HMAC-SHA256-128 tag and replay counter, COBS-framed.
//!
//! Nothing here allocates or panics on data: [`encode`] and
//! [`Signer::encode`] write into the caller's buffer and return the used
//! length; [`Receiver::receive`] (or [`Receiver::receive_into`], which
//! decodes into the caller's message) decodes and checks one frame and
//! returns a checked [`Message`] or a [`WireError`], counted in
//! [`WireDrops`]. [`content_len`] and [`max_frame_len`] give the sizes.
//!
//! The frame layout, the order of the checks, the sizes, the cost, the
//! replay rule of signed frames ([`Receiver::set_counter_floor`]) and the
//! threat model are documented in `docs/wire.md`.

use crate::fusion::{Checked, Message, Rejection};
use crate::real::Real;
use core::fmt;
use crc::{CRC_32_ISO_HDLC, Crc};
use hmac::digest::KeyInit;
use hmac::{Hmac, Mac};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use sha2::Sha256;

/// The length of the header (format byte and `N`).
pub const HEADER_LEN: usize = 2;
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

/// The format byte's fixed part (magic and version 0).
const MAGIC: u8 = 0xD0;
/// Mask of the format byte's fixed part.
const MAGIC_MASK: u8 = 0xFC;
const FLAG_AUTH: u8 = 0x01;
const FLAG_F64: u8 = 0x02;

/// The CRC-32 of any content followed by its own CRC-32 (little-endian):
/// that of four zero bytes, the CRC of the empty content being 0.
const CRC_RESIDUE: u32 = Crc::<u32>::new(&CRC_32_ISO_HDLC).checksum(&[0; 4]);

/// CRC-32/ISO-HDLC tables for slicing by 4 (4 KiB of flash): `[0]` is the
/// `crc` crate's byte table, `[k][b]` the CRC of byte `b` followed by `k`
/// zero bytes.
static CRC_TABLES: [[u32; 256]; 4] = {
    let crc = Crc::<u32>::new(&CRC_32_ISO_HDLC);
    let mut t = [[0u32; 256]; 4];
    t[0] = crc.table()[0];
    let mut k = 1;
    while k < 4 {
        let mut b = 0;
        while b < 256 {
            let p = t[k - 1][b];
            t[k][b] = (p >> 8) ^ t[0][(p & 0xFF) as usize];
            b += 1;
        }
        k += 1;
    }
    t
};

/// A running CRC-32/ISO-HDLC (the register: starts at all ones, ends
/// inverted).
#[derive(Clone, Copy)]
struct Crc32(u32);

impl Crc32 {
    const fn new() -> Self {
        Crc32(!0)
    }

    /// Advances over `data`, a word at a time; whether `data` holds a 0x00
    /// (found on the way, for COBS).
    #[inline]
    fn update(&mut self, data: &[u8]) -> bool {
        let [t0, t1, t2, t3] = &CRC_TABLES;
        let mut crc = self.0;
        let mut zero = 0u32;
        let mut words = data.chunks_exact(4);
        for w in &mut words {
            let v = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
            zero |= v.wrapping_sub(0x0101_0101) & !v;
            let x = crc ^ v;
            crc = t3[(x & 0xFF) as usize]
                ^ t2[((x >> 8) & 0xFF) as usize]
                ^ t1[((x >> 16) & 0xFF) as usize]
                ^ t0[(x >> 24) as usize];
        }
        let mut has_zero = zero & 0x8080_8080 != 0;
        for &b in words.remainder() {
            has_zero |= b == 0;
            crc = t0[((crc ^ b as u32) & 0xFF) as usize] ^ (crc >> 8);
        }
        self.0 = crc;
        has_zero
    }

    const fn finalize(self) -> u32 {
        !self.0
    }
}

type HmacSha256 = Hmac<Sha256>;

/// Whether a frame carries a counter and a tag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Auth {
    /// CRC only.
    None,
    /// 64-bit counter and HMAC-SHA256 tag truncated to 128 bits.
    HmacSha256,
}

impl Auth {
    /// The bytes a frame of this kind adds to an unsigned one.
    pub const fn overhead(self) -> usize {
        match self {
            Auth::None => 0,
            Auth::HmacSha256 => COUNTER_LEN + TAG_LEN,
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

/// A per-swarm 256-bit key for signed frames. Holds the keyed HMAC state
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
pub enum EncodeError {
    /// The output buffer is too small; [`max_frame_len`] always suffices.
    BufferTooSmall,
    /// The [`Signer`]'s counter reached `u64::MAX`.
    CounterExhausted,
}

/// Why a frame was dropped. Every variant is counted in [`WireDrops`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum WireError {
    /// Not a COBS frame: empty, a 0x00 inside, a block running past the end,
    /// or shorter than a header and a CRC once decoded.
    BadFraming,
    /// The CRC-32 does not match.
    BadCrc,
    /// Unknown format byte (magic, version, scalar type), or a signed frame
    /// at a receiver without a key.
    WrongFormat,
    /// The frame is not one of dimension `N`: the header's `N` differs, the
    /// length does not fit, the payload ends early, has trailing bytes or
    /// does not parse.
    WrongDimension,
    /// The tag does not match the swarm key, or an unsigned frame arrived at
    /// a receiver that requires signatures.
    BadTag,
    /// The sender index is not below the swarm size `L`.
    UnknownSender,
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
    fn slot(&mut self, e: WireError) -> &mut u32 {
        match e {
            WireError::BadFraming => &mut self.bad_framing,
            WireError::BadCrc => &mut self.bad_crc,
            WireError::WrongFormat => &mut self.wrong_format,
            WireError::WrongDimension => &mut self.wrong_dimension,
            WireError::BadTag => &mut self.bad_tag,
            WireError::UnknownSender => &mut self.unknown_sender,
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

// ---------------------------------------------------------------- encoding

/// COBS encoder into a slice (a code byte reserved ahead of each block of
/// up to 254 non-zero bytes), fed whole runs at a time.
struct CobsWriter<'o> {
    out: &'o mut [u8],
    code_at: usize,
    pos: usize,
    code: u8,
}

impl<'o> CobsWriter<'o> {
    fn new(out: &'o mut [u8]) -> Result<Self, EncodeError> {
        if out.is_empty() {
            return Err(EncodeError::BufferTooSmall);
        }
        Ok(CobsWriter {
            out,
            code_at: 0,
            pos: 1,
            code: 1,
        })
    }

    fn put(&mut self, at: usize, b: u8) -> Result<(), EncodeError> {
        *self.out.get_mut(at).ok_or(EncodeError::BufferTooSmall)? = b;
        Ok(())
    }

    fn close_block(&mut self) -> Result<(), EncodeError> {
        self.put(self.code_at, self.code)?;
        self.code_at = self.pos;
        self.pos += 1;
        self.code = 1;
        Ok(())
    }

    /// Encodes `data`: each run of non-zero bytes is copied at once, a zero
    /// or a full block (254 bytes) closes the block.
    fn write(&mut self, mut data: &[u8]) -> Result<(), EncodeError> {
        while !data.is_empty() {
            // `code` is 1 + the bytes in the open block, below 0xFF here.
            let room = 0xFF - self.code as usize;
            let span = &data[..data.len().min(room)];
            let run = find_zero(span).unwrap_or(span.len());
            let end = self.pos + run;
            self.out
                .get_mut(self.pos..end)
                .ok_or(EncodeError::BufferTooSmall)?
                .copy_from_slice(&span[..run]);
            self.pos = end;
            self.code += run as u8;
            if run < span.len() {
                data = &data[run + 1..];
                self.close_block()?;
            } else {
                data = &data[run..];
                if self.code == 0xFF {
                    self.close_block()?;
                }
            }
        }
        Ok(())
    }

    /// [`CobsWriter::write`] of `data` known to hold no 0x00.
    fn write_nonzero(&mut self, mut data: &[u8]) -> Result<(), EncodeError> {
        while !data.is_empty() {
            let room = 0xFF - self.code as usize;
            let run = data.len().min(room);
            let end = self.pos + run;
            self.out
                .get_mut(self.pos..end)
                .ok_or(EncodeError::BufferTooSmall)?
                .copy_from_slice(&data[..run]);
            self.pos = end;
            self.code += run as u8;
            data = &data[run..];
            if self.code == 0xFF {
                self.close_block()?;
            }
        }
        Ok(())
    }

    /// Writes the last code byte and the delimiter; the frame length.
    fn finish(mut self) -> Result<usize, EncodeError> {
        self.put(self.code_at, self.code)?;
        self.put(self.pos, 0)?;
        Ok(self.pos + 1)
    }
}

/// The index of the first 0x00 in `s`, four bytes at a time.
#[inline]
fn find_zero(s: &[u8]) -> Option<usize> {
    let mut words = s.chunks_exact(4);
    let mut at = 0;
    for w in &mut words {
        let v = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
        if v.wrapping_sub(0x0101_0101) & !v & 0x8080_8080 != 0 {
            break;
        }
        at += 4;
    }
    s[at..].iter().position(|&b| b == 0).map(|i| at + i)
}

/// Size of the encoder's staging buffer: frame bytes are gathered here and
/// go through the CRC, the tag and COBS a chunk at a time.
const CHUNK: usize = 128;

/// Everything written to a frame goes through here: COBS, CRC and tag.
struct Sink<'o> {
    cobs: CobsWriter<'o>,
    crc: Crc32,
    mac: Option<HmacSha256>,
    buf: [u8; CHUNK],
    fill: usize,
}

impl Sink<'_> {
    /// Passes the staged bytes to the CRC, the tag (while it runs) and COBS.
    fn flush(&mut self) -> Result<(), EncodeError> {
        let data = &self.buf[..self.fill];
        let zero = self.crc.update(data);
        if let Some(mac) = &mut self.mac {
            mac.update(data);
        }
        if zero {
            self.cobs.write(data)?;
        } else {
            self.cobs.write_nonzero(data)?;
        }
        self.fill = 0;
        Ok(())
    }

    /// Frame bytes covered by the CRC and (while it runs) the tag; at most
    /// [`CHUNK`] at a time.
    #[inline(always)]
    fn write(&mut self, data: &[u8]) -> Result<(), EncodeError> {
        if self.fill + data.len() > CHUNK {
            self.flush()?;
        }
        let end = self.fill + data.len();
        self.buf
            .get_mut(self.fill..end)
            .ok_or(EncodeError::BufferTooSmall)?
            .copy_from_slice(data);
        self.fill = end;
        Ok(())
    }

    /// Stages the wire bytes of `vals`.
    #[inline(always)]
    fn scalars<'a, T: WireScalar + 'a>(
        &mut self,
        vals: impl Iterator<Item = &'a T>,
    ) -> Result<(), EncodeError> {
        for v in vals {
            if self.fill + T::BYTES > CHUNK {
                self.flush()?;
            }
            let end = self.fill + T::BYTES;
            self.buf
                .get_mut(self.fill..end)
                .ok_or(EncodeError::BufferTooSmall)?
                .copy_from_slice(v.to_wire().as_ref());
            self.fill = end;
        }
        Ok(())
    }

    /// The postcard payload (a tuple: sender, varint epoch, `trace_p`, `x`,
    /// the upper triangle of `info` row by row).
    fn payload<T: WireScalar, const N: usize>(
        &mut self,
        m: &Message<T, N>,
    ) -> Result<(), EncodeError> {
        let mut head = [0u8; 6];
        head[0] = m.sender;
        let mut v = m.epoch;
        let mut at = 1;
        while v >= 0x80 {
            head[at] = (v as u8) | 0x80;
            v >>= 7;
            at += 1;
        }
        head[at] = v as u8;
        self.write(&head[..at + 1])?;
        self.scalars(core::iter::once(&m.trace_p))?;
        self.scalars(m.x.iter())?;
        // Row i of the upper triangle, (i, i..N), is row i of the
        // column-major storage from column i on: every N-th element.
        let info = m.info.as_slice();
        for i in 0..N {
            self.scalars(info[i * N + i..].iter().step_by(N))?;
        }
        Ok(())
    }
}

fn encode_with<T: WireScalar, const N: usize>(
    msg: &Message<T, N>,
    signing: Option<(&Key, u64)>,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    const { assert!(N <= MAX_N, "dgcc-core wire: N must fit in one byte") };
    let auth = if signing.is_some() { FLAG_AUTH } else { 0 };
    let mut sink = Sink {
        cobs: CobsWriter::new(out)?,
        crc: Crc32::new(),
        mac: signing.map(|(k, _)| k.mac.clone()),
        buf: [0; CHUNK],
        fill: 0,
    };
    sink.write(&[MAGIC | T::FLAG | auth, N as u8])?;
    sink.payload(msg)?;
    if let Some((_, counter)) = signing {
        sink.write(&counter.to_le_bytes())?;
        sink.flush()?;
        if let Some(mac) = sink.mac.take() {
            let full = mac.finalize().into_bytes();
            sink.write(&full[..TAG_LEN])?;
        }
    }
    sink.flush()?;
    let crc = sink.crc.finalize().to_le_bytes();
    let mut cobs = sink.cobs;
    cobs.write(&crc)?;
    cobs.finish()
}

/// Encodes an unsigned frame of `msg` into `out`, delimiter included; the
/// frame length. The content is not judged: the receiver does that.
pub fn encode<T: WireScalar, const N: usize>(
    msg: &Message<T, N>,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    encode_with(msg, None, out)
}

/// Encodes a signed frame with this `counter`; see [`Signer`] for the
/// counter bookkeeping. The caller must never reuse a counter with a key.
pub fn encode_signed<T: WireScalar, const N: usize>(
    msg: &Message<T, N>,
    key: &Key,
    counter: u64,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    encode_with(msg, Some((key, counter)), out)
}

/// A sender of signed frames: the swarm key and the next counter.
///
/// Start the counter above every counter this sender ever used with this
/// key: persist it, or derive it from a clock (e.g. microseconds since a
/// fixed date, as MAVLink 2 does in 10 us units).
#[derive(Clone, Debug)]
pub struct Signer {
    key: Key,
    next: u64,
}

impl Signer {
    /// A signer whose first frame carries `first_counter`.
    pub fn new(key: Key, first_counter: u64) -> Self {
        Signer {
            key,
            next: first_counter,
        }
    }

    /// The counter the next frame will carry.
    pub fn next_counter(&self) -> u64 {
        self.next
    }

    /// Encodes a signed frame and advances the counter (only on success).
    pub fn encode<T: WireScalar, const N: usize>(
        &mut self,
        msg: &Message<T, N>,
        out: &mut [u8],
    ) -> Result<usize, EncodeError> {
        let after = self
            .next
            .checked_add(1)
            .ok_or(EncodeError::CounterExhausted)?;
        let len = encode_signed(msg, &self.key, self.next, out)?;
        self.next = after;
        Ok(len)
    }
}

// ---------------------------------------------------------------- decoding

/// First pass over a frame without its delimiter, block by block: the COBS
/// framing, the decoded length and whether the CRC matches. A block's data
/// bytes are contiguous in the frame, so the CRC runs over slices of it.
///
/// The CRC is checked through its residue: the CRC of the content
/// including its own trailing CRC-32 (little-endian) is a constant, and for
/// a given content exactly one trailing value reaches it, the correct one.
fn scan_frame(body: &[u8]) -> Result<(usize, bool), WireError> {
    let mut crc = Crc32::new();
    let mut pos = 0;
    let mut len = 0;
    let mut zero = false;
    while let Some(&code) = body.get(pos) {
        if code == 0 {
            return Err(WireError::BadFraming);
        }
        if zero {
            crc.update(&[0]);
            len += 1;
        }
        let start = pos + 1;
        let end = start + code as usize - 1;
        let block = body.get(start..end).ok_or(WireError::BadFraming)?;
        if crc.update(block) {
            return Err(WireError::BadFraming);
        }
        len += block.len();
        pos = end;
        zero = code < 0xFF;
    }
    Ok((len, crc.finalize() == CRC_RESIDUE))
}

/// Reader of the decoded bytes of a frame whose framing [`scan_frame`] has
/// accepted (its `Err`s are then unreachable; they keep it panic-free).
#[derive(Clone, Copy)]
struct Decoded<'a> {
    src: &'a [u8],
    /// The next data byte of the current block (or the next code byte).
    pos: usize,
    /// Data bytes left in the current block.
    left: usize,
    /// A 0x00 follows the current block (if another block follows it).
    zero: bool,
}

impl<'a> Decoded<'a> {
    fn new(src: &'a [u8]) -> Self {
        Decoded {
            src,
            pos: 0,
            left: 0,
            zero: false,
        }
    }

    /// The next run of at most `max` (at least 1) contiguous decoded bytes.
    fn chunk(&mut self, max: usize) -> Result<&'a [u8], WireError> {
        while self.left == 0 {
            let &code = self.src.get(self.pos).ok_or(WireError::BadFraming)?;
            if self.zero {
                self.zero = false;
                return Ok(&[0]);
            }
            if code == 0 {
                return Err(WireError::BadFraming);
            }
            self.pos += 1;
            self.left = code as usize - 1;
            self.zero = code < 0xFF;
        }
        let n = self.left.min(max);
        let s = self
            .src
            .get(self.pos..self.pos + n)
            .ok_or(WireError::BadFraming)?;
        self.pos += n;
        self.left -= n;
        Ok(s)
    }

    /// Fills `dst` with the next decoded bytes.
    #[inline(always)]
    fn fill(&mut self, dst: &mut [u8]) -> Result<(), WireError> {
        let n = dst.len();
        if self.left >= n
            && let Some(s) = self.src.get(self.pos..self.pos + n)
        {
            dst.copy_from_slice(s);
            self.pos += n;
            self.left -= n;
            return Ok(());
        }
        self.fill_slow(dst)
    }

    #[inline(never)]
    fn fill_slow(&mut self, dst: &mut [u8]) -> Result<(), WireError> {
        let mut at = 0;
        while at < dst.len() {
            let s = self.chunk(dst.len() - at)?;
            dst.get_mut(at..at + s.len())
                .ok_or(WireError::BadFraming)?
                .copy_from_slice(s);
            at += s.len();
        }
        Ok(())
    }

    fn take<const K: usize>(&mut self) -> Result<[u8; K], WireError> {
        let mut a = [0u8; K];
        self.fill(&mut a)?;
        Ok(a)
    }

    #[inline(always)]
    fn scalar<T: WireScalar>(&mut self) -> Result<T, WireError> {
        let mut b = T::Bytes::default();
        self.fill(b.as_mut())?;
        Ok(T::from_wire(b))
    }

    /// Fills `dst` with the next scalars, whole runs of a block at a time.
    fn scalars<T: WireScalar>(&mut self, mut dst: &mut [T]) -> Result<(), WireError> {
        while !dst.is_empty() {
            let k = (self.left / T::BYTES).min(dst.len());
            if k == 0 {
                // A scalar across a block boundary (or a 0x00 in it).
                let (first, rest) = core::mem::take(&mut dst)
                    .split_first_mut()
                    .ok_or(WireError::BadFraming)?;
                *first = self.scalar()?;
                dst = rest;
                continue;
            }
            let end = self.pos + k * T::BYTES;
            let src = self.src.get(self.pos..end).ok_or(WireError::BadFraming)?;
            let (head, rest) = core::mem::take(&mut dst).split_at_mut(k);
            for (d, c) in head.iter_mut().zip(src.chunks_exact(T::BYTES)) {
                let mut b = T::Bytes::default();
                b.as_mut().copy_from_slice(c);
                *d = T::from_wire(b);
            }
            self.pos = end;
            self.left -= k * T::BYTES;
            dst = rest;
        }
        Ok(())
    }

    /// Feeds the next `count` decoded bytes to `f`, a run at a time.
    fn feed(&mut self, mut count: usize, mut f: impl FnMut(&[u8])) -> Result<(), WireError> {
        while count > 0 {
            let s = self.chunk(count)?;
            f(s);
            count -= s.len();
        }
        Ok(())
    }
}

/// Parses a postcard payload of exactly `len` bytes (sender, varint epoch,
/// `trace_p`, `x`, the upper triangle of `info` row by row) into `out`,
/// mirroring the triangle. Refuses what postcard refuses: a varint longer
/// than 5 bytes or above `u32::MAX`, a payload too short or too long.
fn parse_payload<T: WireScalar, const N: usize>(
    r: &mut Decoded<'_>,
    len: usize,
    out: &mut Message<T, N>,
) -> Result<(), WireError> {
    let bad = |_| WireError::WrongDimension;
    let [sender] = r.take::<1>().map_err(bad)?;
    let mut used = 1;
    let mut epoch = 0u32;
    let mut i = 0;
    loop {
        if i == 5 || used >= len {
            return Err(WireError::WrongDimension);
        }
        let [b] = r.take::<1>().map_err(bad)?;
        used += 1;
        epoch |= ((b & 0x7F) as u32) << (7 * i);
        if b & 0x80 == 0 {
            if i == 4 && b > 0x0F {
                return Err(WireError::WrongDimension);
            }
            break;
        }
        i += 1;
    }
    if len - used != T::BYTES * scalars(N) {
        return Err(WireError::WrongDimension);
    }
    out.sender = sender;
    out.epoch = epoch;
    r.scalars(core::slice::from_mut(&mut out.trace_p))
        .map_err(bad)?;
    r.scalars(out.x.as_mut_slice()).map_err(bad)?;
    // Row i of the upper triangle, (i, i..N), lands in column i's lower
    // part (contiguous in the column-major storage), then is mirrored.
    let info = out.info.as_mut_slice();
    for i in 0..N {
        r.scalars(&mut info[i * N + i..(i + 1) * N]).map_err(bad)?;
    }
    for i in 0..N {
        for j in i + 1..N {
            info[j * N + i] = info[i * N + j];
        }
    }
    Ok(())
}

/// An all-zero message (sender 0, epoch 0): a slot for
/// [`Receiver::receive_into`].
pub fn blank<T: WireScalar, const N: usize>() -> Message<T, N> {
    Message {
        sender: 0,
        epoch: 0,
        x: SVector::zeros(),
        info: SMatrix::zeros(),
        trace_p: T::zero(),
    }
}

/// The receiving end: the swarm key (if frames are signed), the per-sender
/// replay tables and the drop counters of a swarm of `L` UAVs. Fixed size,
/// no allocation.
#[derive(Clone)]
pub struct Receiver<const L: usize> {
    key: Option<Key>,
    last_counter: [Option<u64>; L],
    last_epoch: [Option<u32>; L],
    drops: WireDrops,
    accepted: u32,
}

impl<const L: usize> fmt::Debug for Receiver<L> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Receiver")
            .field("signed", &self.key.is_some())
            .field("last_counter", &self.last_counter)
            .field("last_epoch", &self.last_epoch)
            .field("drops", &self.drops)
            .field("accepted", &self.accepted)
            .finish()
    }
}

impl<const L: usize> Default for Receiver<L> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const L: usize> Receiver<L> {
    const SIZE_FITS: () = assert!(
        L >= 1 && L <= MAX_SENDERS,
        "dgcc-core wire: Receiver<L> needs 1 <= L <= 256"
    );

    /// A receiver of unsigned frames (signed ones are refused as
    /// [`WireError::WrongFormat`]).
    pub const fn new() -> Self {
        let () = Self::SIZE_FITS;
        Receiver {
            key: None,
            last_counter: [None; L],
            last_epoch: [None; L],
            drops: WireDrops {
                bad_framing: 0,
                bad_crc: 0,
                wrong_format: 0,
                wrong_dimension: 0,
                bad_tag: 0,
                unknown_sender: 0,
                replayed: 0,
                non_finite: 0,
                not_positive_definite: 0,
                stale: 0,
                duplicate: 0,
            },
            accepted: 0,
        }
    }

    /// A receiver that accepts only frames signed with `key` (unsigned ones
    /// are refused as [`WireError::BadTag`]).
    pub fn with_key(key: Key) -> Self {
        let mut r = Self::new();
        r.key = Some(key);
        r
    }

    /// Accept from `sender` only counters above `floor` from now on (e.g.
    /// a persisted table, or the local clock minus a window, after a
    /// restart). Never lowers the table. Ignored for an unknown sender.
    pub fn set_counter_floor(&mut self, sender: u8, floor: u64) {
        if let Some(c) = self.last_counter.get_mut(sender as usize) {
            *c = Some(c.map_or(floor, |c| c.max(floor)));
        }
    }

    /// The counter of the last authentic frame from `sender`.
    pub fn last_counter(&self, sender: u8) -> Option<u64> {
        self.last_counter.get(sender as usize).copied().flatten()
    }

    /// The epoch of the last accepted message from `sender`.
    pub fn last_epoch(&self, sender: u8) -> Option<u32> {
        self.last_epoch.get(sender as usize).copied().flatten()
    }

    /// Drops so far, by reason.
    pub fn drops(&self) -> &WireDrops {
        &self.drops
    }

    /// Messages accepted so far (saturating).
    pub fn accepted(&self) -> u32 {
        self.accepted
    }

    /// Decodes and checks one frame (with or without its trailing 0x00;
    /// nothing may follow it) into a message of dimension `N`, ready for
    /// [`crate::Node::fuse`]. A refused frame is counted in
    /// [`Receiver::drops`] and changes nothing else, except that an
    /// authentic signed frame advances its sender's counter (see the
    /// replay rule in `docs/wire.md`). A wrapper of [`Receiver::receive_into`].
    pub fn receive<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
    ) -> Result<Message<T, N>, WireError> {
        // Built in place in the result (no copy of the message on return).
        let mut r = Ok(blank());
        if let Ok(m) = &mut r
            && let Err(e) = self.receive_into(frame, m)
        {
            r = Err(e);
        }
        r
    }

    /// [`Receiver::receive`] as a [`Checked`] message: the content check ran
    /// here, so [`crate::Node::fuse_checked`] does not factorise it again.
    pub fn receive_checked<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
    ) -> Result<Checked<T, N>, WireError> {
        let mut m = blank::<T, N>();
        self.receive_into(frame, &mut m)?;
        Ok(Checked::trusted(m))
    }

    /// [`Receiver::receive_checked`] into `out` without moving the message.
    /// On `Err` the slot's sender is set to 255, which no swarm has, so
    /// fusing it anyway is refused as an unknown sender.
    pub fn receive_into_checked<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
        out: &mut Checked<T, N>,
    ) -> Result<(), WireError> {
        let m = out.slot();
        let r = self.receive_into(frame, m);
        if r.is_err() {
            m.sender = u8::MAX;
        }
        r
    }

    /// [`Receiver::receive`] into `out`, without moving the message around
    /// (it is 1380 bytes for `f32` and `N = 18`): on `Ok` `out` holds the
    /// checked message; on `Err` its content is unspecified (but some
    /// message: every field written or left as it was).
    pub fn receive_into<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
        out: &mut Message<T, N>,
    ) -> Result<(), WireError> {
        let r = self.check(frame, out);
        match r {
            Ok(()) => self.accepted = self.accepted.saturating_add(1),
            Err(e) => self.drops.count(e),
        }
        r
    }

    fn check<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
        out: &mut Message<T, N>,
    ) -> Result<(), WireError> {
        const { assert!(N <= MAX_N, "dgcc-core wire: N must fit in one byte") };
        let body = match frame.split_last() {
            Some((0, rest)) => rest,
            _ => frame,
        };

        // Pass 1: framing, decoded length, CRC.
        let (len, crc_ok) = scan_frame(body)?;
        if len < HEADER_LEN + CRC_LEN {
            return Err(WireError::BadFraming);
        }
        if !crc_ok {
            return Err(WireError::BadCrc);
        }

        // Header.
        let mut r = Decoded::new(body);
        let [format, n] = r.take::<HEADER_LEN>()?;
        if format & MAGIC_MASK != MAGIC || format & FLAG_F64 != T::FLAG {
            return Err(WireError::WrongFormat);
        }
        let signed = format & FLAG_AUTH != 0;
        let key = match (signed, &self.key) {
            (true, Some(k)) => Some(k),
            (false, None) => None,
            (false, Some(_)) => return Err(WireError::BadTag),
            (true, None) => return Err(WireError::WrongFormat),
        };
        let auth = if signed { Auth::HmacSha256 } else { Auth::None };
        if n as usize != N
            || len < content_len(T::BYTES, N, auth, 0)
            || len > max_content_len(T::BYTES, N, auth)
        {
            return Err(WireError::WrongDimension);
        }
        let payload = len - HEADER_LEN - auth.overhead() - CRC_LEN;

        // Pass 2 (signed frames): the tag over everything before it.
        let mut counter = [0u8; COUNTER_LEN];
        if let Some(k) = key {
            let mut t = r;
            let mut mac = k.mac.clone();
            mac.update(&[format, n]);
            t.feed(payload, |c| mac.update(c))?;
            counter = t.take::<COUNTER_LEN>()?;
            mac.update(&counter);
            let tag = t.take::<TAG_LEN>()?;
            if mac.verify_truncated_left(&tag).is_err() {
                return Err(WireError::BadTag);
            }
        }

        // Pass 3: the payload.
        parse_payload(&mut r, payload, out)?;

        let s = out.sender as usize;
        if s >= L {
            return Err(WireError::UnknownSender);
        }
        if signed {
            let counter = u64::from_le_bytes(counter);
            if self.last_counter[s].is_some_and(|c| counter <= c) {
                return Err(WireError::Replayed);
            }
            self.last_counter[s] = Some(counter);
        }
        out.check_content().map_err(|e| match e {
            Rejection::NonFinite => WireError::NonFinite,
            _ => WireError::NotPositiveDefinite,
        })?;
        match self.last_epoch[s] {
            Some(e) if out.epoch < e => return Err(WireError::Stale),
            Some(e) if out.epoch == e => return Err(WireError::Duplicate),
            _ => {}
        }
        self.last_epoch[s] = Some(out.epoch);
        Ok(())
    }
}
