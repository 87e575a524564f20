//! The firmware's data slice (`dgcc-fw/data/slice.bin`): its deterministic
//! generator, its parser, and a host replay of the firmware's epoch loop.
//!
//! Shared by `examples/fw_slice.rs` (writes the file) and
//! `tests/firmware.rs` (the agreement test). The scenario is the one of
//! `dgcc-core/tests/common/mod.rs` (the §9 site, UAVs on a 6 km circle at
//! ~90 m/s and ~4500 m, Gaussian range noise 2 m U-B / 1.5 m U-U) extended
//! to four UAVs, with a U-U bias fault on UAV 3 (index 2) and an outage of
//! the master station for UAV 2 (index 1), so that the reference switches.
//! All transcendental functions come from the `libm` crate (pure Rust), so
//! the bytes do not depend on the platform's C library.
//!
//! # Format (all little-endian)
//!
//! ```text
//! header  magic "DGCCSLC1" (8 bytes), then u32: version (1), epochs,
//!         uavs (4), stations (6), reference station, fault uav,
//!         fault first epoch, fault end epoch (exclusive)
//! site    stations x [e, n, u] f32, m
//! initial uavs x [pe, pn, pu, ve, vn, vu] f32 (m, m/s)
//! epochs  epochs x { t f32 (s);
//!                    uavs x { (uavs - 1) U-U ranges f32, to the peers in
//!                             ascending id (self skipped);
//!                             stations U-B ranges f32, by station id } }
//! ```
//!
//! A NaN range is an absent link (not passed to the filter). A
//! configuration with `L < uavs` UAVs uses UAVs `0..L` and their U-U ranges
//! to peers below `L`.
#![allow(dead_code)]

use dgcc_core::{Algorithm, Kinematic, Node, Params, Real, Site, UbRange, UuRange};

pub const MAGIC: &[u8; 8] = b"DGCCSLC1";
pub const VERSION: u32 = 1;
pub const EPOCHS: u32 = 300;
pub const UAVS: usize = 4;
pub const STATIONS: usize = 6;
pub const REFERENCE: usize = 0;
/// UAV 3 of the paper's prose (0-based 2): its own U-U ranges are biased.
pub const FAULT_UAV: usize = 2;
pub const FAULT_EPOCHS: core::ops::Range<u32> = 100..150;
/// UAV 2 (0-based 1) does not see the master station in these epochs.
pub const OUTAGE_UAV: usize = 1;
pub const OUTAGE_EPOCHS: core::ops::Range<u32> = 200..230;
pub const SEED: u64 = 0x00D6_CC00_F1A5_0001;
pub const S_UB: f64 = 2.0;
pub const S_UU: f64 = 1.5;

pub const SITE: [[f64; 3]; STATIONS] = dgcc_core::SPEC_SITE_ENU;

/// The shared stream, truth and distance (`dgcc-test-support`, the core
/// tests' scenario): SplitMix64, Box-Muller normals and the truth's
/// trigonometry with `libm`, so the slice is the same bytes on every host.
use dgcc_test_support::{Rng, dist};

/// Truth of UAV `u` at `t` s: the core tests' circle (radius 6 km, 90 m/s).
pub fn truth(u: usize, t: f64) -> Kinematic<f64> {
    let s = dgcc_test_support::truth(u, t);
    Kinematic {
        pos: s.pos,
        vel: s.vel,
    }
}

/// Epoch time of epoch `k`, s (rounded to f32 once: every run reads this).
fn epoch_time(k: u32) -> f32 {
    (k as f64 * 0.1) as f32
}

/// The slice file's bytes. Deterministic: same bytes on every platform.
pub fn generate() -> Vec<u8> {
    let mut out = Vec::new();
    let u32le = |out: &mut Vec<u8>, v: u32| out.extend_from_slice(&v.to_le_bytes());
    let f32le = |out: &mut Vec<u8>, v: f32| out.extend_from_slice(&v.to_le_bytes());
    out.extend_from_slice(MAGIC);
    for v in [
        VERSION,
        EPOCHS,
        UAVS as u32,
        STATIONS as u32,
        REFERENCE as u32,
        FAULT_UAV as u32,
        FAULT_EPOCHS.start,
        FAULT_EPOCHS.end,
    ] {
        u32le(&mut out, v);
    }
    for s in SITE {
        for c in s {
            f32le(&mut out, c as f32);
        }
    }
    let off = [
        [6.0, -4.0, 3.0],
        [-5.0, 7.0, -2.0],
        [3.0, 3.0, -6.0],
        [-4.0, -3.0, 5.0],
    ];
    for u in 0..UAVS {
        let k = truth(u, 0.0);
        for a in 0..3 {
            f32le(&mut out, (k.pos[a] + off[u][a]) as f32);
        }
        for a in 0..3 {
            f32le(&mut out, (k.vel[a] + 0.5 * off[u][a]) as f32);
        }
    }
    let mut rng = Rng::new(SEED);
    for k in 0..EPOCHS {
        let t = k as f64 * 0.1;
        f32le(&mut out, epoch_time(k));
        let pos: Vec<[f64; 3]> = (0..UAVS).map(|u| truth(u, t).pos).collect();
        for i in 0..UAVS {
            for j in 0..UAVS {
                if i == j {
                    continue;
                }
                let mut r = dist(pos[i], pos[j]) + S_UU * rng.normal();
                if i == FAULT_UAV && FAULT_EPOCHS.contains(&k) {
                    r += 15.0 + 8.0 * rng.normal();
                }
                f32le(&mut out, r as f32);
            }
            for (b, p) in SITE.iter().enumerate() {
                let r = dist(pos[i], *p) + S_UB * rng.normal();
                let absent = i == OUTAGE_UAV && b == REFERENCE && OUTAGE_EPOCHS.contains(&k);
                f32le(&mut out, if absent { f32::NAN } else { r as f32 });
            }
        }
    }
    out
}

/// A parsed slice.
#[derive(Clone, Debug)]
pub struct Slice {
    pub epochs: u32,
    pub uavs: usize,
    pub stations: usize,
    pub reference: usize,
    pub site: Vec<[f32; 3]>,
    pub initial: Vec<Kinematic<f32>>,
    /// Per epoch: time, then per UAV the U-U ranges (to peers ascending,
    /// self skipped) and the U-B ranges.
    pub records: Vec<Record>,
}

#[derive(Clone, Debug)]
pub struct Record {
    pub t: f32,
    pub uu: Vec<Vec<f32>>,
    pub ub: Vec<Vec<f32>>,
}

pub fn parse(bytes: &[u8]) -> Slice {
    assert_eq!(&bytes[..8], MAGIC, "slice magic");
    let mut pos = 8;
    let mut u32_ = || {
        let v = u32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap());
        pos += 4;
        v
    };
    let hdr: Vec<u32> = (0..8).map(|_| u32_()).collect();
    assert_eq!(hdr[0], VERSION);
    let (epochs, uavs, stations, reference) =
        (hdr[1], hdr[2] as usize, hdr[3] as usize, hdr[4] as usize);
    let mut fpos = 8 + 32;
    let mut f = || {
        let v = f32::from_le_bytes(bytes[fpos..fpos + 4].try_into().unwrap());
        fpos += 4;
        v
    };
    let site = (0..stations).map(|_| [f(), f(), f()]).collect();
    let initial = (0..uavs)
        .map(|_| Kinematic {
            pos: [f(), f(), f()],
            vel: [f(), f(), f()],
        })
        .collect();
    let records = (0..epochs)
        .map(|_| {
            let t = f();
            let mut uu = Vec::new();
            let mut ub = Vec::new();
            for _ in 0..uavs {
                uu.push((0..uavs - 1).map(|_| f()).collect());
                ub.push((0..stations).map(|_| f()).collect());
            }
            Record { t, uu, ub }
        })
        .collect();
    assert_eq!(fpos, bytes.len(), "slice length");
    Slice {
        epochs,
        uavs,
        stations,
        reference,
        site,
        initial,
        records,
    }
}

impl Slice {
    /// UAV `i`'s U-U rows in a swarm of `l` UAVs (peers below `l`, NaN skipped).
    pub fn uu<T: Real>(&self, k: usize, i: usize, l: usize) -> Vec<UuRange<T>> {
        let mut v = Vec::new();
        let mut slot = 0;
        for j in 0..self.uavs {
            if j == i {
                continue;
            }
            let r = self.records[k].uu[i][slot];
            slot += 1;
            if j < l && !r.is_nan() {
                v.push(UuRange::new(j, T::lit(r as f64)));
            }
        }
        v
    }

    /// UAV `i`'s U-B rows (NaN skipped).
    pub fn ub<T: Real>(&self, k: usize, i: usize) -> Vec<UbRange<T>> {
        self.records[k].ub[i]
            .iter()
            .enumerate()
            .filter(|(_, r)| !r.is_nan())
            .map(|(b, &r)| UbRange::new(b, T::lit(r as f64)))
            .collect()
    }

    pub fn site<T: Real, const B: usize>(&self) -> Site<T, B> {
        let p: Vec<[T; 3]> = self
            .site
            .iter()
            .map(|s| s.map(|c| T::lit(c as f64)))
            .collect();
        Site::new(&p, self.reference).unwrap()
    }

    pub fn initial<T: Real>(&self, uavs: core::ops::Range<usize>) -> Vec<Kinematic<T>> {
        self.initial[uavs]
            .iter()
            .map(|k| Kinematic {
                pos: k.pos.map(|c| T::lit(c as f64)),
                vel: k.vel.map(|c| T::lit(c as f64)),
            })
            .collect()
    }

    pub fn t<T: Real>(&self, k: usize) -> T {
        T::lit(self.records[k].t as f64)
    }
}

/// Per epoch and UAV: the estimate's position (of itself) in `T`.
pub type Track<T> = Vec<Vec<[T; 3]>>;

/// Replays the firmware's epoch loop for a cooperative algorithm with `L`
/// UAVs, in the firmware's call order: per epoch, every UAV predicts,
/// updates and forms its message (UAV 0 first) and, with `wire`, encodes it
/// into a frame; then every UAV fuses its own message followed by the
/// others in ascending sender id (with `wire`: decoded from the frames by
/// the receiver's own `wire::Receiver`), and reports its estimate.
pub fn replay<T, const L: usize, const N: usize, const B: usize, const M: usize>(
    slice: &Slice,
    algo: Algorithm,
    wire: bool,
) -> Track<T>
where
    T: Real + dgcc_core::wire::WireScalar,
{
    let site = slice.site::<T, B>();
    let init = slice.initial::<T>(0..L);
    let mut nodes: Vec<Node<T, L, N, B, M>> = (0..L)
        .map(|i| Node::new(i, algo, Params::default(), site.clone(), &init).unwrap())
        .collect();
    let mut receivers: Vec<dgcc_core::wire::Receiver<L>> =
        (0..L).map(|_| dgcc_core::wire::Receiver::new()).collect();
    let mut track = Vec::new();
    for k in 0..slice.epochs as usize {
        let t = slice.t::<T>(k);
        let mut msgs = Vec::new();
        let mut frames: Vec<Option<Vec<u8>>> = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            n.predict(k as u32, t).unwrap();
            n.update(&slice.uu::<T>(k, i, L), &slice.ub::<T>(k, i))
                .unwrap();
            let m = n.message();
            frames.push(m.as_ref().filter(|_| wire).map(|m| {
                let mut buf = vec![0u8; 4096];
                let len = dgcc_core::wire::encode(m, &mut buf).unwrap();
                buf.truncate(len);
                buf
            }));
            msgs.push(m);
        }
        let mut row = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            let mut inbox = Vec::new();
            if let Some(m) = &msgs[i] {
                inbox.push(*m);
            }
            for j in 0..L {
                if j == i {
                    continue;
                }
                if wire {
                    if let Some(f) = &frames[j] {
                        inbox.push(receivers[i].receive::<T, N>(f).unwrap());
                    }
                } else if let Some(m) = &msgs[j] {
                    inbox.push(*m);
                }
            }
            n.fuse(&inbox).unwrap();
            row.push(n.estimate().state.pos);
        }
        track.push(row);
    }
    track
}

/// S-EKF: every UAV of the first `l` runs its own one-UAV filter on its
/// U-B rows; no messages, no fusion.
pub fn replay_sekf<T: Real>(slice: &Slice, l: usize) -> Track<T> {
    let site = slice.site::<T, 6>();
    let mut nodes: Vec<Node<T, 1, 6, 6, 5>> = (0..l)
        .map(|i| {
            let init = slice.initial::<T>(i..i + 1);
            Node::new(0, Algorithm::SEkf, Params::default(), site.clone(), &init).unwrap()
        })
        .collect();
    let mut track = Vec::new();
    for k in 0..slice.epochs as usize {
        let t = slice.t::<T>(k);
        let mut row = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            n.predict(k as u32, t).unwrap();
            n.update(&[], &slice.ub::<T>(k, i)).unwrap();
            row.push(n.estimate().state.pos);
        }
        track.push(row);
    }
    track
}

/// FNV-1a over the f32 bits of every estimate (epoch, UAV, axis order):
/// what the firmware prints as `CHECK <config> <hash>`.
pub fn track_hash(track: &Track<f32>) -> u32 {
    let mut h: u32 = 0x811C_9DC5;
    for row in track {
        for p in row {
            for c in p {
                for b in c.to_bits().to_le_bytes() {
                    h ^= b as u32;
                    h = h.wrapping_mul(0x0100_0193);
                }
            }
        }
    }
    h
}
