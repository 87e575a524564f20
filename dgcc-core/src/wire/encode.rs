//! Frames out: the payload staged a chunk at a time through the CRC, the
//! optional tag and COBS ([`encode`], [`encode_signed`], [`Signer`]).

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
