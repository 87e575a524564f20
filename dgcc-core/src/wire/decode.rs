//! Frames in: the first pass over the COBS blocks and the CRC
//! ([`scan_frame`]), the decoded byte stream ([`Decoded`]) and the payload
//! parser ([`parse_payload`]).

use super::*;

/// First pass over a frame without its delimiter, block by block: the COBS
/// framing, the decoded length and whether the CRC matches. A block's data
/// bytes are contiguous in the frame, so the CRC runs over slices of it.
///
/// The CRC is checked through its residue: the CRC of the content
/// including its own trailing CRC-32 (little-endian) is a constant, and for
/// a given content exactly one trailing value reaches it, the correct one.
pub(super) fn scan_frame(body: &[u8]) -> Result<(usize, bool), WireError> {
    let mut crc = Crc32::new();
    let mut pos = 0;
    let mut len = 0;
    let mut zero = false;
    while let Some(&code) = body.get(pos) {
        if code == 0 {
            return Err(WireError::BadFraming);
        }
        if zero {
            crc.update_byte(0);
            len += 1;
        }
        let start = pos + 1;
        let end = start + code as usize - 1;
        let block = body.get(start..end).ok_or(WireError::BadFraming)?;
        // An empty block (a lone 0x00 of the content, frequent in the
        // exact zeros of an information matrix) costs no CRC call.
        if !block.is_empty() && crc.update(block) {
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
pub(super) struct Decoded<'a> {
    src: &'a [u8],
    /// The next data byte of the current block (or the next code byte).
    pos: usize,
    /// Data bytes left in the current block.
    left: usize,
    /// A 0x00 follows the current block (if another block follows it).
    zero: bool,
}

impl<'a> Decoded<'a> {
    pub(super) fn new(src: &'a [u8]) -> Self {
        Decoded {
            src,
            pos: 0,
            left: 0,
            zero: false,
        }
    }

    /// The next run of at most `max` (at least 1) contiguous decoded bytes.
    pub(super) fn chunk(&mut self, max: usize) -> Result<&'a [u8], WireError> {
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
    pub(super) fn fill(&mut self, dst: &mut [u8]) -> Result<(), WireError> {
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

    /// [`Decoded::fill`] across block boundaries (a scalar split by a
    /// 0x00 of the content or a full block), a byte at a time: `dst` is a
    /// few bytes, for which a copy call per run would cost more than the
    /// bytes (the exact zeros of an information matrix make runs of empty
    /// blocks).
    #[inline(never)]
    pub(super) fn fill_slow(&mut self, dst: &mut [u8]) -> Result<(), WireError> {
        for d in dst.iter_mut() {
            *d = self.byte()?;
        }
        Ok(())
    }

    /// Consumes the next `n` decoded bytes if they are all 0x00 coded as
    /// empty blocks at a block boundary (an exact zero scalar: the 0x00
    /// pending after the current block, if any, then one `0x01` code per
    /// further byte, each followed by another code byte), leaving the state
    /// [`Decoded::byte`] would have left; `false`, consuming nothing, for
    /// anything else.
    #[inline(always)]
    fn zeros(&mut self, n: usize) -> bool {
        if self.left != 0 || n == 0 {
            return false;
        }
        let need = n - usize::from(self.zero);
        match self.src.get(self.pos..self.pos + need + 1) {
            Some(codes) if codes[..need].iter().all(|&c| c == 1) => {
                self.pos += need;
                self.zero = false;
                true
            }
            _ => false,
        }
    }

    /// The next decoded byte ([`Decoded::chunk`] of one byte).
    #[inline(always)]
    fn byte(&mut self) -> Result<u8, WireError> {
        loop {
            if self.left > 0 {
                let &b = self.src.get(self.pos).ok_or(WireError::BadFraming)?;
                self.pos += 1;
                self.left -= 1;
                return Ok(b);
            }
            let &code = self.src.get(self.pos).ok_or(WireError::BadFraming)?;
            if self.zero {
                self.zero = false;
                return Ok(0);
            }
            if code == 0 {
                return Err(WireError::BadFraming);
            }
            self.pos += 1;
            self.left = code as usize - 1;
            self.zero = code < 0xFF;
        }
    }

    pub(super) fn take<const K: usize>(&mut self) -> Result<[u8; K], WireError> {
        let mut a = [0u8; K];
        self.fill(&mut a)?;
        Ok(a)
    }

    #[inline(always)]
    pub(super) fn scalar<T: WireScalar>(&mut self) -> Result<T, WireError> {
        let mut b = T::Bytes::default();
        self.fill(b.as_mut())?;
        Ok(T::from_wire(b))
    }

    /// Fills `dst` with the next scalars, whole runs of a block at a time.
    pub(super) fn scalars<T: WireScalar>(&mut self, mut dst: &mut [T]) -> Result<(), WireError> {
        while !dst.is_empty() {
            let k = (self.left / T::BYTES).min(dst.len());
            if k == 0 {
                // A scalar across a block boundary (or a 0x00 in it).
                let (first, rest) = core::mem::take(&mut dst)
                    .split_first_mut()
                    .ok_or(WireError::BadFraming)?;
                *first = if self.zeros(T::BYTES) {
                    T::from_wire(T::Bytes::default())
                } else {
                    self.scalar()?
                };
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
    pub(super) fn feed(
        &mut self,
        mut count: usize,
        mut f: impl FnMut(&[u8]),
    ) -> Result<(), WireError> {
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
pub(super) fn parse_payload<T: WireScalar, const N: usize>(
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
