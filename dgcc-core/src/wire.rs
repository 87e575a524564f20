//! The fusion [`Message`] on the wire: a postcard payload, a CRC-32, an
//! optional HMAC-SHA256-128 tag and replay counter, COBS-framed.
//!
//! Nothing here allocates or panics on data: [`encode`] and
//! [`Signer::encode`] write into the caller's buffer and return the used
//! length, [`Receiver::receive`] decodes one frame from a byte slice in a
//! streaming fashion (no copy, no scratch buffer) and returns a checked
//! [`Message`] or a [`WireError`], counting every drop by reason in
//! [`WireDrops`].
//!
//! # Frame layout
//!
//! Before COBS (all multi-byte integers and floats little-endian; `S` is the
//! scalar size, 4 for `f32` and 8 for `f64`; `v` is the varint length of the
//! epoch, 1 to 5 bytes):
//!
//! ```text
//!  offset            size        field
//!  0                 1           format: 0xD0 | f64 << 1 | auth   (0xD0 f32, 0xD1 f32 signed,
//!                                                                  0xD2 f64, 0xD3 f64 signed)
//!  1                 1           N, the state dimension (6 L)
//!  --- postcard payload: a tuple, no length prefixes --------------------------------
//!  2                 1           sender (u8)
//!  3                 v           epoch (u32, postcard varint: 7 bits a byte, low first)
//!  3+v               S           trace_p = tr P
//!  3+v+S             N S         x[0], ..., x[N-1]
//!  3+v+(N+1)S        N(N+1)/2 S  info = P^-1, upper triangle row by row:
//!                                (0,0) (0,1) .. (0,N-1) (1,1) (1,2) .. (N-1,N-1)
//!  --- signed frames only -----------------------------------------------------------
//!  p                 8           counter (u64), strictly increasing per sender
//!  p+8               16          tag = HMAC-SHA256(key, bytes 0 .. p+8)[0..16]
//!  --- always -----------------------------------------------------------------------
//!  end-4             4           CRC-32/ISO-HDLC (the zlib / Ethernet CRC) of every byte before it
//! ```
//!
//! then COBS-encoded (no 0x00 inside) and closed by one 0x00 delimiter. The
//! receiver mirrors the upper triangle into the lower one, so a symmetric
//! `info` (as [`Message::from_posterior`] makes it) round-trips bit-exactly.
//!
//! # Sizes
//!
//! [`content_len`] is the exact length before COBS; [`max_frame_len`] bounds
//! the frame on the wire (COBS adds 1 byte plus at most 1 per 254, and the
//! delimiter) and is a `const fn` of plain numbers, usable as an array
//! length: `[u8; wire::max_frame_len(4, 18, Auth::None)]`. For `L = 3`
//! (`N = 18`, 190 scalars):
//!
//! | scalar | auth | content (v = 1..5) | max frame | 10 Hz, 1 UAV          | 10 Hz, 3 UAVs         |
//! |--------|------|--------------------|-----------|-----------------------|-----------------------|
//! | f32    | none | 768..772 B         | 777 B     | 7770 B/s, 62.2 kbit/s | 23310 B/s, 186.5 kbit/s |
//! | f32    | HMAC | 792..796 B         | 801 B     | 8010 B/s, 64.1 kbit/s | 24030 B/s, 192.2 kbit/s |
//! | f64    | none | 1528..1532 B       | 1540 B    | 15400 B/s, 123.2 kbit/s | 46200 B/s, 369.6 kbit/s |
//! | f64    | HMAC | 1552..1556 B       | 1564 B    | 15640 B/s, 125.1 kbit/s | 46920 B/s, 375.4 kbit/s |
//!
//! (`tests/wire.rs` asserts these numbers.) COBS adds 1 byte plus 1 per
//! run of 254 bytes without a zero; frames of real messages measure
//! 772..775 B (f32) and 1533..1537 B (f64) unsigned, 24 B more signed.
//!
//! # Checks, in order
//!
//! COBS framing ([`WireError::BadFraming`]), CRC ([`WireError::BadCrc`]),
//! format byte ([`WireError::WrongFormat`]; an unsigned frame at a receiver
//! holding a key is [`WireError::BadTag`]), `N` and the length
//! ([`WireError::WrongDimension`]), the tag ([`WireError::BadTag`]), the
//! payload parse (exactly `N`: [`WireError::WrongDimension`]), the sender
//! ([`WireError::UnknownSender`]), the counter ([`WireError::Replayed`]),
//! the content ([`Message::check_content`]: [`WireError::NonFinite`],
//! [`WireError::NotPositiveDefinite`]), the epoch ([`WireError::Stale`],
//! [`WireError::Duplicate`]). The tag is checked before anything of the
//! payload is parsed.
//!
//! # Replay rule (signed frames)
//!
//! A receiver keeps, per sender, the counter of the last authentic frame
//! (correct tag, right size, known sender). A frame is accepted only if its
//! counter is strictly greater; an authentic frame advances the table even
//! if its content or epoch is then refused, and nothing else does (a forged
//! or corrupted frame cannot move it). The table is `[Option<u64>; L]`.
//! Independently, per sender, the epoch of the last accepted message must
//! increase ([`WireError::Stale`] / [`WireError::Duplicate`]); this is the
//! only replay protection of unsigned frames.
//!
//! Compared with MAVLink 2 signing (48-bit timestamp per (system, component,
//! link) stream, 48-bit truncated SHA-256 of key + message, `==` tag
//! comparison, a new stream accepted within one minute of the local clock):
//! the tag here is 128 bits (forgery 2^-128 a try instead of 2^-48), is an
//! HMAC (no length-extension structure of a bare `SHA-256(key || m)`), and
//! is compared in constant time (`hmac`'s `verify_truncated_left`, built on
//! `subtle`); the counter is 64 bits (no wrap); the rule is the same strict
//! increase with only authentic frames advancing it. MAVLink's one-minute
//! window needs a shared clock; here a receiver that restarts with an empty
//! table would accept one old frame per sender, so a deployment either
//! persists the table or derives counters from a clock and sets a floor per
//! sender with [`Receiver::set_counter_floor`] (the equivalent of the
//! window).
//!
//! # Threat model
//!
//! The CRC catches link noise (every error of up to 3 bits in a content of
//! up to 11 KB, i.e. f32 up to `L = 12`, f64 up to `L = 8`;
//! a flipped COBS code byte breaks the framing or garbles the content and is
//! caught but for a 2^-32 chance). It is no defence: anyone can forge an
//! unsigned frame. Signed frames resist an outside attacker who can read,
//! drop, replay, reorder and inject frames but lacks the swarm key: he can
//! drop and delay (delay is bounded by the epoch check downstream) but not
//! forge, alter or replay. The key is per swarm, so a captured UAV can
//! impersonate any other (per-sender keys would fix that at the cost of key
//! distribution). Frames are authenticated, not encrypted: positions are
//! readable.

use crate::fusion::{Message, Rejection};
use crate::real::Real;
use core::fmt;
use core::marker::PhantomData;
use crc::{CRC_32_ISO_HDLC, Crc};
use hmac::digest::KeyInit;
use hmac::{Hmac, Mac};
use nalgebra::{SMatrix, SVector};
use serde::de::{self, Deserialize, Deserializer, SeqAccess, Visitor};
use serde::ser::{Serialize, SerializeTuple, Serializer};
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

static CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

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
}

impl WireScalar for f32 {
    const BYTES: usize = 4;
    const FLAG: u8 = 0;
}

impl WireScalar for f64 {
    const BYTES: usize = 8;
    const FLAG: u8 = FLAG_F64;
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

/// Streaming COBS encoder into a slice (a code byte reserved ahead of each
/// block of up to 254 non-zero bytes).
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

    fn push(&mut self, b: u8) -> Result<(), EncodeError> {
        if b == 0 {
            return self.close_block();
        }
        self.put(self.pos, b)?;
        self.pos += 1;
        self.code += 1;
        if self.code == 0xFF {
            self.close_block()?;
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

/// Everything written to a frame goes through here: COBS, CRC and tag.
struct Sink<'o> {
    cobs: CobsWriter<'o>,
    crc: crc::Digest<'static, u32>,
    mac: Option<HmacSha256>,
}

impl Sink<'_> {
    /// Frame bytes covered by the CRC and (while it runs) the tag.
    fn write(&mut self, data: &[u8]) -> Result<(), EncodeError> {
        for &b in data {
            self.cobs.push(b)?;
        }
        self.crc.update(data);
        if let Some(mac) = &mut self.mac {
            mac.update(data);
        }
        Ok(())
    }
}

impl postcard::ser_flavors::Flavor for &mut Sink<'_> {
    type Output = ();

    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        self.write(&[data])
            .map_err(|_| postcard::Error::SerializeBufferFull)
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.write(data)
            .map_err(|_| postcard::Error::SerializeBufferFull)
    }

    fn finalize(self) -> postcard::Result<()> {
        Ok(())
    }
}

/// The postcard payload of a message: one tuple, no length prefixes.
struct PayloadRef<'m, T, const N: usize>(&'m Message<T, N>);

impl<T: WireScalar, const N: usize> Serialize for PayloadRef<'_, T, N> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let m = self.0;
        let mut t = s.serialize_tuple(2 + scalars(N))?;
        t.serialize_element(&m.sender)?;
        t.serialize_element(&m.epoch)?;
        t.serialize_element(&m.trace_p)?;
        for v in m.x.iter() {
            t.serialize_element(v)?;
        }
        for i in 0..N {
            for j in i..N {
                t.serialize_element(&m.info[(i, j)])?;
            }
        }
        t.end()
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
        crc: CRC32.digest(),
        mac: signing.map(|(k, _)| k.mac.clone()),
    };
    sink.write(&[MAGIC | T::FLAG | auth, N as u8])?;
    postcard::serialize_with_flavor::<_, _, ()>(&PayloadRef(msg), &mut sink)
        .map_err(|_| EncodeError::BufferTooSmall)?;
    if let Some((_, counter)) = signing {
        sink.write(&counter.to_le_bytes())?;
        if let Some(mac) = sink.mac.take() {
            let full = mac.finalize().into_bytes();
            sink.write(&full[..TAG_LEN])?;
        }
    }
    let crc = sink.crc.finalize().to_le_bytes();
    let mut cobs = sink.cobs;
    for b in crc {
        cobs.push(b)?;
    }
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

/// Streaming COBS decoder over a frame without its delimiter.
#[derive(Clone)]
struct CobsReader<'a> {
    src: &'a [u8],
    pos: usize,
    left: usize,
    zero_pending: bool,
}

impl<'a> CobsReader<'a> {
    fn new(src: &'a [u8]) -> Self {
        CobsReader {
            src,
            pos: 0,
            left: 0,
            zero_pending: false,
        }
    }

    /// The next decoded byte, `Ok(None)` at the end, `Err` on bad framing.
    fn next(&mut self) -> Result<Option<u8>, WireError> {
        loop {
            if self.left > 0 {
                let b = *self.src.get(self.pos).ok_or(WireError::BadFraming)?;
                if b == 0 {
                    return Err(WireError::BadFraming);
                }
                self.pos += 1;
                self.left -= 1;
                return Ok(Some(b));
            }
            let Some(&code) = self.src.get(self.pos) else {
                return Ok(None);
            };
            if self.zero_pending {
                self.zero_pending = false;
                return Ok(Some(0));
            }
            if code == 0 {
                return Err(WireError::BadFraming);
            }
            self.pos += 1;
            self.left = code as usize - 1;
            if self.src.len() - self.pos < self.left {
                return Err(WireError::BadFraming);
            }
            self.zero_pending = code < 0xFF;
        }
    }
}

/// postcard input over the decoded payload bytes.
struct Source<'a> {
    cobs: CobsReader<'a>,
    left: usize,
    tmp: [u8; 8],
}

impl<'a> postcard::de_flavors::Flavor<'a> for Source<'a> {
    type Remainder = usize;
    type Source = ();

    fn pop(&mut self) -> postcard::Result<u8> {
        if self.left == 0 {
            return Err(postcard::Error::DeserializeUnexpectedEnd);
        }
        self.left -= 1;
        match self.cobs.next() {
            Ok(Some(b)) => Ok(b),
            _ => Err(postcard::Error::DeserializeUnexpectedEnd),
        }
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.left)
    }

    fn try_take_n(&mut self, _ct: usize) -> postcard::Result<&'a [u8]> {
        // Only borrowed strings and byte slices need this; the payload has none.
        Err(postcard::Error::DeserializeBadEncoding)
    }

    fn try_take_n_temp<'b>(&'b mut self, ct: usize) -> postcard::Result<&'b [u8]>
    where
        'a: 'b,
    {
        if ct > self.tmp.len() {
            return Err(postcard::Error::DeserializeBadEncoding);
        }
        for i in 0..ct {
            self.tmp[i] = self.pop()?;
        }
        Ok(&self.tmp[..ct])
    }

    fn finalize(self) -> postcard::Result<usize> {
        Ok(self.left)
    }
}

/// A decoded payload.
struct PayloadOut<T, const N: usize>(Message<T, N>);

struct PayloadVisitor<T, const N: usize>(PhantomData<T>);

fn element<'de, A: SeqAccess<'de>, E: Deserialize<'de>>(seq: &mut A) -> Result<E, A::Error> {
    seq.next_element()?
        .ok_or_else(|| de::Error::custom("payload too short"))
}

impl<'de, T: WireScalar, const N: usize> Visitor<'de> for PayloadVisitor<T, N> {
    type Value = PayloadOut<T, N>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a DGCC fusion message payload")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let sender: u8 = element(&mut seq)?;
        let epoch: u32 = element(&mut seq)?;
        let trace_p: T = element(&mut seq)?;
        let mut x = SVector::<T, N>::zeros();
        for v in x.iter_mut() {
            *v = element(&mut seq)?;
        }
        let mut info = SMatrix::<T, N, N>::zeros();
        for i in 0..N {
            for j in i..N {
                let v: T = element(&mut seq)?;
                info[(i, j)] = v;
                info[(j, i)] = v;
            }
        }
        Ok(PayloadOut(Message {
            sender,
            epoch,
            x,
            info,
            trace_p,
        }))
    }
}

impl<'de, T: WireScalar, const N: usize> Deserialize<'de> for PayloadOut<T, N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_tuple(2 + scalars(N), PayloadVisitor::<T, N>(PhantomData))
    }
}

/// What the second pass over a frame collects.
struct Scan {
    format: u8,
    n: u8,
    crc_ok: bool,
    tag_ok: bool,
    counter: [u8; COUNTER_LEN],
}

/// Feeds the decoded bytes in `range` of `r` to `f` in chunks.
fn feed(
    r: &mut CobsReader<'_>,
    mut count: usize,
    mut f: impl FnMut(&[u8]),
) -> Result<(), WireError> {
    let mut chunk = [0u8; 64];
    while count > 0 {
        let n = count.min(chunk.len());
        for b in chunk.iter_mut().take(n) {
            *b = r.next()?.ok_or(WireError::BadFraming)?;
        }
        f(&chunk[..n]);
        count -= n;
    }
    Ok(())
}

fn take<const K: usize>(r: &mut CobsReader<'_>) -> Result<[u8; K], WireError> {
    let mut a = [0u8; K];
    for b in a.iter_mut() {
        *b = r.next()?.ok_or(WireError::BadFraming)?;
    }
    Ok(a)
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
    /// module's replay rule).
    pub fn receive<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
    ) -> Result<Message<T, N>, WireError> {
        let r = self.check::<T, N>(frame);
        match r {
            Ok(_) => self.accepted = self.accepted.saturating_add(1),
            Err(e) => self.drops.count(e),
        }
        r
    }

    fn check<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
    ) -> Result<Message<T, N>, WireError> {
        const { assert!(N <= MAX_N, "dgcc-core wire: N must fit in one byte") };
        let body = match frame.split_last() {
            Some((0, rest)) => rest,
            _ => frame,
        };

        // Pass 1: framing and decoded length.
        let mut r = CobsReader::new(body);
        let mut len = 0usize;
        while r.next()?.is_some() {
            len += 1;
        }
        if len < HEADER_LEN + CRC_LEN {
            return Err(WireError::BadFraming);
        }

        // Pass 2: CRC, header, tag.
        let scan = self.scan(body, len)?;
        if !scan.crc_ok {
            return Err(WireError::BadCrc);
        }
        if scan.format & MAGIC_MASK != MAGIC || scan.format & FLAG_F64 != T::FLAG {
            return Err(WireError::WrongFormat);
        }
        let signed = scan.format & FLAG_AUTH != 0;
        let auth = match (signed, self.key.is_some()) {
            (true, true) => Auth::HmacSha256,
            (false, false) => Auth::None,
            (false, true) => return Err(WireError::BadTag),
            (true, false) => return Err(WireError::WrongFormat),
        };
        if scan.n as usize != N
            || len < content_len(T::BYTES, N, auth, 0)
            || len > max_content_len(T::BYTES, N, auth)
        {
            return Err(WireError::WrongDimension);
        }
        if !scan.tag_ok {
            return Err(WireError::BadTag);
        }

        // Pass 3: the payload.
        let mut r = CobsReader::new(body);
        take::<HEADER_LEN>(&mut r)?;
        let payload = len - HEADER_LEN - auth.overhead() - CRC_LEN;
        let mut de = postcard::Deserializer::from_flavor(Source {
            cobs: r,
            left: payload,
            tmp: [0; 8],
        });
        let PayloadOut(msg) =
            PayloadOut::<T, N>::deserialize(&mut de).map_err(|_| WireError::WrongDimension)?;
        if de.finalize() != Ok(0) {
            return Err(WireError::WrongDimension);
        }

        let s = msg.sender as usize;
        if s >= L {
            return Err(WireError::UnknownSender);
        }
        if signed {
            let counter = u64::from_le_bytes(scan.counter);
            if self.last_counter[s].is_some_and(|c| counter <= c) {
                return Err(WireError::Replayed);
            }
            self.last_counter[s] = Some(counter);
        }
        msg.check_content().map_err(|e| match e {
            Rejection::NonFinite => WireError::NonFinite,
            _ => WireError::NotPositiveDefinite,
        })?;
        match self.last_epoch[s] {
            Some(e) if msg.epoch < e => return Err(WireError::Stale),
            Some(e) if msg.epoch == e => return Err(WireError::Duplicate),
            _ => {}
        }
        self.last_epoch[s] = Some(msg.epoch);
        Ok(msg)
    }

    /// Second pass over a frame of `len` decoded bytes (at least a header
    /// and a CRC): the CRC, the header and, for a signed frame of a usable
    /// length at a receiver with a key, the counter and the tag.
    fn scan(&self, body: &[u8], len: usize) -> Result<Scan, WireError> {
        let mut r = CobsReader::new(body);
        let mut crc = CRC32.digest();
        let header = take::<HEADER_LEN>(&mut r)?;
        crc.update(&header);
        let [format, n] = header;
        let tail = COUNTER_LEN + TAG_LEN + CRC_LEN;
        let mac = match &self.key {
            Some(k) if format & FLAG_AUTH != 0 && len >= HEADER_LEN + tail => Some(k.mac.clone()),
            _ => None,
        };
        let mut scan = Scan {
            format,
            n,
            crc_ok: false,
            tag_ok: false,
            counter: [0; COUNTER_LEN],
        };
        if let Some(mut mac) = mac {
            mac.update(&header);
            feed(&mut r, len - HEADER_LEN - tail, |c| {
                crc.update(c);
                mac.update(c);
            })?;
            scan.counter = take::<COUNTER_LEN>(&mut r)?;
            crc.update(&scan.counter);
            mac.update(&scan.counter);
            let tag = take::<TAG_LEN>(&mut r)?;
            crc.update(&tag);
            scan.tag_ok = mac.verify_truncated_left(&tag).is_ok();
        } else {
            feed(&mut r, len - HEADER_LEN - CRC_LEN, |c| crc.update(c))?;
            scan.tag_ok = format & FLAG_AUTH == 0;
        }
        let sent = take::<CRC_LEN>(&mut r)?;
        scan.crc_ok = crc.finalize().to_le_bytes() == sent;
        Ok(scan)
    }
}
