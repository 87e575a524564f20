//! The data slice embedded in flash (`data/slice.bin`, written by
//! `cargo run -p dgcc-tests --example fw_slice`; format in
//! `tests/fw_slice/mod.rs`), read in place without allocation.
//!
//! All values are little-endian `u32` / `f32`; a NaN range is an absent link.

use dgcc_core::{Kinematic, UbRange, UuRange};
use heapless::Vec;

static BYTES: &[u8] = include_bytes!("../data/slice.bin");

const MAGIC: &[u8; 8] = b"DGCCSLC1";
const HEADER: usize = 8 + 8 * 4;

/// Largest swarm and station count the firmware reads (the file's).
pub const MAX_UAVS: usize = 4;
pub const MAX_STATIONS: usize = 6;

/// Why the slice was refused.
#[derive(Debug, Clone, Copy)]
pub enum SliceError {
    Magic,
    Version,
    Shape,
    Length,
}

/// A view of the embedded slice.
#[derive(Debug, Clone, Copy)]
pub struct Slice {
    bytes: &'static [u8],
    pub epochs: u32,
    pub uavs: usize,
    pub stations: usize,
    pub reference: usize,
}

fn u32_at(b: &[u8], off: usize) -> u32 {
    let mut w = [0u8; 4];
    w.copy_from_slice(&b[off..off + 4]);
    u32::from_le_bytes(w)
}

fn f32_at(b: &[u8], off: usize) -> f32 {
    f32::from_bits(u32_at(b, off))
}

impl Slice {
    /// Checks the header and the length of the embedded file.
    pub fn embedded() -> Result<Self, SliceError> {
        Self::parse(BYTES)
    }

    fn parse(bytes: &'static [u8]) -> Result<Self, SliceError> {
        if bytes.len() < HEADER || &bytes[..8] != MAGIC {
            return Err(SliceError::Magic);
        }
        if u32_at(bytes, 8) != 1 {
            return Err(SliceError::Version);
        }
        let epochs = u32_at(bytes, 12);
        let uavs = u32_at(bytes, 16) as usize;
        let stations = u32_at(bytes, 20) as usize;
        let reference = u32_at(bytes, 24) as usize;
        if !(2..=MAX_UAVS).contains(&uavs)
            || !(1..=MAX_STATIONS).contains(&stations)
            || reference >= stations
        {
            return Err(SliceError::Shape);
        }
        let s = Slice {
            bytes,
            epochs,
            uavs,
            stations,
            reference,
        };
        if bytes.len() != s.epoch_off(epochs) {
            return Err(SliceError::Length);
        }
        Ok(s)
    }

    /// Epochs to run: all, or the build-time `DGCC_FW_EPOCHS` if smaller
    /// (for profiling runs; the agreement test needs all).
    pub fn epochs_to_run(&self) -> u32 {
        let limit = match option_env!("DGCC_FW_EPOCHS") {
            Some(v) => parse_u32(v),
            None => u32::MAX,
        };
        self.epochs.min(limit)
    }

    /// Byte size of the whole file (for the `SIZE` report).
    pub fn len_bytes(&self) -> usize {
        self.bytes.len()
    }

    fn site_off(&self) -> usize {
        HEADER
    }
    fn init_off(&self) -> usize {
        self.site_off() + 12 * self.stations
    }
    fn record_len(&self) -> usize {
        4 + 4 * self.uavs * (self.uavs - 1 + self.stations)
    }
    fn epoch_off(&self, k: u32) -> usize {
        self.init_off() + 24 * self.uavs + k as usize * self.record_len()
    }

    /// Station positions, ENU m.
    pub fn site(&self) -> Vec<[f32; 3], MAX_STATIONS> {
        let mut v = Vec::new();
        for b in 0..self.stations {
            let o = self.site_off() + 12 * b;
            let _ = v.push([
                f32_at(self.bytes, o),
                f32_at(self.bytes, o + 4),
                f32_at(self.bytes, o + 8),
            ]);
        }
        v
    }

    /// Initial state of UAV `u`.
    pub fn initial(&self, u: usize) -> Kinematic<f32> {
        let o = self.init_off() + 24 * u;
        let f = |i: usize| f32_at(self.bytes, o + 4 * i);
        Kinematic {
            pos: [f(0), f(1), f(2)],
            vel: [f(3), f(4), f(5)],
        }
    }

    /// Time of epoch `k`, s.
    pub fn t(&self, k: u32) -> f32 {
        f32_at(self.bytes, self.epoch_off(k))
    }

    fn uav_off(&self, k: u32, i: usize) -> usize {
        self.epoch_off(k) + 4 + 4 * i * (self.uavs - 1 + self.stations)
    }

    /// UAV `i`'s U-U ranges at epoch `k` to peers below `l` (absent skipped).
    pub fn uu(&self, k: u32, i: usize, l: usize) -> Vec<UuRange<f32>, { MAX_UAVS - 1 }> {
        let mut v = Vec::new();
        let o = self.uav_off(k, i);
        let mut slot = 0;
        for j in 0..self.uavs {
            if j == i {
                continue;
            }
            let r = f32_at(self.bytes, o + 4 * slot);
            slot += 1;
            if j < l && !r.is_nan() {
                let _ = v.push(UuRange::new(j, r));
            }
        }
        v
    }

    /// UAV `i`'s U-B ranges at epoch `k` (absent skipped).
    pub fn ub(&self, k: u32, i: usize) -> Vec<UbRange<f32>, MAX_STATIONS> {
        let mut v = Vec::new();
        let o = self.uav_off(k, i) + 4 * (self.uavs - 1);
        for b in 0..self.stations {
            let r = f32_at(self.bytes, o + 4 * b);
            if !r.is_nan() {
                let _ = v.push(UbRange::new(b, r));
            }
        }
        v
    }
}

const fn parse_u32(s: &str) -> u32 {
    let b = s.as_bytes();
    let mut v: u32 = 0;
    let mut i = 0;
    while i < b.len() {
        if b[i] < b'0' || b[i] > b'9' {
            return u32::MAX;
        }
        v = v.saturating_mul(10).saturating_add((b[i] - b'0') as u32);
        i += 1;
    }
    v
}
