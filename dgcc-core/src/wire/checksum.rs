//! The frame check: CRC-32/ISO-HDLC, sliced by four, and its residue.

use super::*;

/// The CRC-32 of any content followed by its own CRC-32 (little-endian):
/// that of four zero bytes, the CRC of the empty content being 0.
pub(super) const CRC_RESIDUE: u32 = Crc::<u32>::new(&CRC_32_ISO_HDLC).checksum(&[0; 4]);

/// CRC-32/ISO-HDLC tables for slicing by 4 (4 KiB of flash): `[0]` is the
/// `crc` crate's byte table, `[k][b]` the CRC of byte `b` followed by `k`
/// zero bytes.
pub(super) static CRC_TABLES: [[u32; 256]; 4] = {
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
pub(super) struct Crc32(u32);

impl Crc32 {
    pub(super) const fn new() -> Self {
        Crc32(!0)
    }

    /// Advances over `data`, a word at a time; whether `data` holds a 0x00
    /// (found on the way, for COBS).
    #[inline]
    pub(super) fn update(&mut self, data: &[u8]) -> bool {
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

    /// Advances over one byte.
    #[inline(always)]
    pub(super) fn update_byte(&mut self, b: u8) {
        self.0 = CRC_TABLES[0][((self.0 ^ b as u32) & 0xFF) as usize] ^ (self.0 >> 8);
    }

    pub(super) const fn finalize(self) -> u32 {
        !self.0
    }
}
