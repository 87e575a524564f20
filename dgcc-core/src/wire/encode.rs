//! Frames out: the payload staged a chunk at a time through the CRC, the
//! optional key id and tag, and COBS ([`encode`], [`encode_signed`],
//! [`encode_signed_with_id`], [`Signer`]).

use super::*;

/// Size of the encoder's staging buffer: frame bytes are gathered here and
/// go through the CRC, the tag and COBS a chunk at a time.
pub(super) const CHUNK: usize = 128;

/// Everything written to a frame goes through here: COBS, CRC and tag.
pub(super) struct Sink<'o> {
    cobs: CobsWriter<'o>,
    crc: Crc32,
    mac: Option<HmacSha256>,
    buf: [u8; CHUNK],
    fill: usize,
}

impl Sink<'_> {
    /// Passes the staged bytes to the CRC, the tag (while it runs) and COBS.
    pub(super) fn flush(&mut self) -> Result<(), EncodeError> {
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
    pub(super) fn write(&mut self, data: &[u8]) -> Result<(), EncodeError> {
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
    pub(super) fn scalars<'a, T: WireScalar + 'a>(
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
    pub(super) fn payload<T: WireScalar, const N: usize>(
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

pub(super) fn encode_with<T: WireScalar, const N: usize>(
    msg: &Message<T, N>,
    signing: Option<(&Key, KeyId, u64)>,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    const { assert!(N <= MAX_N, "dgcc-core wire: N must fit in one byte") };
    let mut sink = Sink {
        cobs: CobsWriter::new(out)?,
        crc: Crc32::new(),
        mac: signing.map(|(k, _, _)| k.mac.clone()),
        buf: [0; CHUNK],
        fill: 0,
    };
    let (magic, auth) = match signing {
        None => (MAGIC, 0),
        Some(_) => (MAGIC_SIGNED, FLAG_AUTH),
    };
    sink.write(&[magic | T::FLAG | auth, N as u8])?;
    if let Some((_, key_id, _)) = signing {
        sink.write(&[key_id])?;
    }
    sink.payload(msg)?;
    if let Some((_, _, counter)) = signing {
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

/// Encodes a signed frame under key id 0 (a swarm key) with this
/// `counter`; see [`Signer`] for the counter bookkeeping. The caller must
/// never reuse a counter with a key.
pub fn encode_signed<T: WireScalar, const N: usize>(
    msg: &Message<T, N>,
    key: &Key,
    counter: u64,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    encode_with(msg, Some((key, 0, counter)), out)
}

/// Encodes a signed frame under `key`, announced as key id `key_id`, with
/// this `counter`. The receiver verifies it with the key it holds as key
/// `key_id` of the message's sender; the counter must increase per sender
/// across keys (see [`Signer`]).
pub fn encode_signed_with_id<T: WireScalar, const N: usize>(
    msg: &Message<T, N>,
    key: &Key,
    key_id: KeyId,
    counter: u64,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    encode_with(msg, Some((key, key_id, counter)), out)
}

/// A sender of signed frames: its key, the key's id and the next counter.
///
/// Start the counter above every counter this sender ever used: persist
/// it, or derive it from a clock (e.g. microseconds since a fixed date, as
/// MAVLink 2 does in 10 us units). The counter is the sender's, not the
/// key's: [`Signer::rotate`] keeps it, because receivers keep one replay
/// counter per sender across its keys.
#[derive(Clone, Debug)]
pub struct Signer {
    key: Key,
    key_id: KeyId,
    next: u64,
}

impl Signer {
    /// A signer with key id 0 (a swarm key, or a sender's first key) whose
    /// first frame carries `first_counter`.
    pub fn new(key: Key, first_counter: u64) -> Self {
        Self::with_key_id(key, 0, first_counter)
    }

    /// A signer whose frames announce `key_id` and whose first frame
    /// carries `first_counter`.
    pub fn with_key_id(key: Key, key_id: KeyId, first_counter: u64) -> Self {
        Signer {
            key,
            key_id,
            next: first_counter,
        }
    }

    /// The counter the next frame will carry.
    pub fn next_counter(&self) -> u64 {
        self.next
    }

    /// The key id the frames announce.
    pub fn key_id(&self) -> KeyId {
        self.key_id
    }

    /// Signs from the next frame on with `key` as key `key_id`, which must
    /// be above the current id ([`KeyError::IdNotNewer`] otherwise, and
    /// nothing changes). The counter carries on.
    pub fn rotate(&mut self, key: Key, key_id: KeyId) -> Result<(), KeyError> {
        if key_id <= self.key_id {
            return Err(KeyError::IdNotNewer);
        }
        self.key = key;
        self.key_id = key_id;
        Ok(())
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
        let len = encode_signed_with_id(msg, &self.key, self.key_id, self.next, out)?;
        self.next = after;
        Ok(len)
    }
}
