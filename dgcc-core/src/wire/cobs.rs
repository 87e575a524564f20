//! Consistent overhead byte stuffing on the encoding side: blocks of up to
//! 254 non-zero bytes behind a code byte, a 0x00 delimiter at the end.

use super::*;

/// COBS encoder into a slice (a code byte reserved ahead of each block of
/// up to 254 non-zero bytes), fed whole runs at a time.
pub(super) struct CobsWriter<'o> {
    out: &'o mut [u8],
    code_at: usize,
    pos: usize,
    code: u8,
}

impl<'o> CobsWriter<'o> {
    pub(super) fn new(out: &'o mut [u8]) -> Result<Self, EncodeError> {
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

    pub(super) fn put(&mut self, at: usize, b: u8) -> Result<(), EncodeError> {
        *self.out.get_mut(at).ok_or(EncodeError::BufferTooSmall)? = b;
        Ok(())
    }

    pub(super) fn close_block(&mut self) -> Result<(), EncodeError> {
        self.put(self.code_at, self.code)?;
        self.code_at = self.pos;
        self.pos += 1;
        self.code = 1;
        Ok(())
    }

    /// Encodes `data`: each run of non-zero bytes is copied at once, a zero
    /// or a full block (254 bytes) closes the block.
    pub(super) fn write(&mut self, mut data: &[u8]) -> Result<(), EncodeError> {
        while let Some(&first) = data.first() {
            if first == 0 {
                // A 0x00 right away (the exact zeros of an information
                // matrix): close the block, no search, no copy.
                data = &data[1..];
                self.close_block()?;
                continue;
            }
            // `code` is 1 + the bytes in the open block, below 0xFF here.
            let room = 0xFF - self.code as usize;
            let span = &data[..data.len().min(room)];
            let run = find_zero(span).unwrap_or(span.len());
            let end = self.pos + run;
            let dst = self
                .out
                .get_mut(self.pos..end)
                .ok_or(EncodeError::BufferTooSmall)?;
            if run <= 8 {
                // Short runs (between the 0x00 bytes of exact zeros) by
                // hand: a copy call costs more than the bytes.
                for (d, b) in dst.iter_mut().zip(&span[..run]) {
                    *d = *b;
                }
            } else {
                dst.copy_from_slice(&span[..run]);
            }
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
    pub(super) fn write_nonzero(&mut self, mut data: &[u8]) -> Result<(), EncodeError> {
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
    pub(super) fn finish(mut self) -> Result<usize, EncodeError> {
        self.put(self.code_at, self.code)?;
        self.put(self.pos, 0)?;
        Ok(self.pos + 1)
    }
}

/// The index of the first 0x00 in `s`, four bytes at a time.
#[inline]
pub(super) fn find_zero(s: &[u8]) -> Option<usize> {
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
