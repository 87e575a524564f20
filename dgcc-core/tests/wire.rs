//! The fusion message on the wire (`dgcc_core::wire`): sizes, bit-exact
//! round trips, every rejection reason from a crafted frame and its count,
//! compatibility with postcard's own decoder and standard HMAC/CRC, and
//! property tests of arbitrary bytes and single-bit flips.

use dgcc_core::Message;
use dgcc_core::wire::{
    self, Auth, EncodeError, Key, KeyError, KeyStore, KeyTable, KeyedReceiver, Receiver, Signer,
    WireDrops, WireError, WireScalar,
};
use hmac::{Hmac, Mac};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use sha2::Sha256;

const KEY: [u8; 32] = [
    0x3a, 0x91, 0x5c, 0x07, 0xee, 0x42, 0x18, 0xd6, 0x7b, 0x20, 0x9f, 0x64, 0xc3, 0x0d, 0x55, 0xa8,
    0x11, 0xf2, 0x6e, 0x83, 0x4c, 0xb7, 0x29, 0x90, 0xd1, 0x05, 0x7a, 0xe8, 0x36, 0x5f, 0xc4, 0x1b,
];

use dgcc_test_support::Rng;

/// A valid message: random x (positions ~ km, velocities ~ 100 m/s) and a
/// random SPD `P = A A^T + N I` (scaled), through `Message::from_posterior`.
fn message<T: WireScalar, const N: usize>(sender: u8, epoch: u32, seed: u64) -> Message<T, N> {
    let mut rng = Rng::new(seed);
    let x = SVector::<T, N>::from_fn(|i, _| {
        T::lit(rng.unit() * if i % 6 < 3 { 5000.0 } else { 100.0 })
    });
    let a = SMatrix::<T, N, N>::from_fn(|_, _| T::lit(rng.unit()));
    let mut p = a * a.transpose() + SMatrix::<T, N, N>::identity() * T::lit(N as f64);
    // Make P exactly symmetric in T.
    for i in 0..N {
        for j in 0..i {
            p[(i, j)] = p[(j, i)];
        }
    }
    Message::from_posterior(sender, epoch, &x, &p).expect("SPD by construction")
}

fn frame<T: WireScalar, const N: usize>(m: &Message<T, N>) -> Vec<u8> {
    let mut buf = vec![0u8; wire::max_frame_len(T::BYTES, N, Auth::None)];
    let n = wire::encode(m, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

fn signed<T: WireScalar, const N: usize>(
    m: &Message<T, N>,
    key: &[u8; 32],
    counter: u64,
) -> Vec<u8> {
    let mut buf = vec![0u8; wire::max_frame_len(T::BYTES, N, Auth::HmacSha256)];
    let n = wire::encode_signed(m, &Key::new(key), counter, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

/// A signed frame under key id `id`.
fn signed_as<T: WireScalar, const N: usize>(
    m: &Message<T, N>,
    key: &[u8; 32],
    id: u8,
    counter: u64,
) -> Vec<u8> {
    let mut buf = vec![0u8; wire::max_frame_len(T::BYTES, N, Auth::HmacSha256)];
    let n = wire::encode_signed_with_id(m, &Key::new(key), id, counter, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

// Independent (test-side) COBS and CRC, to craft frames.

fn cobs_decode(frame: &[u8]) -> Vec<u8> {
    let body = frame.strip_suffix(&[0]).unwrap_or(frame);
    let mut out = Vec::new();
    let mut i = 0;
    while i < body.len() {
        let code = body[i] as usize;
        assert!(code > 0);
        out.extend_from_slice(&body[i + 1..i + code]);
        i += code;
        if code < 0xFF && i < body.len() {
            out.push(0);
        }
    }
    out
}

fn cobs_encode(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8];
    let mut code_at = 0;
    for &b in data {
        if b == 0 {
            out[code_at] = (out.len() - code_at) as u8;
            code_at = out.len();
            out.push(0);
        } else {
            out.push(b);
            if out.len() - code_at == 0xFF {
                out[code_at] = 0xFF;
                code_at = out.len();
                out.push(0);
            }
        }
    }
    out[code_at] = (out.len() - code_at) as u8;
    out.push(0);
    out
}

/// Positions of the COBS code bytes of a frame.
fn code_positions(frame: &[u8]) -> Vec<usize> {
    let body = frame.strip_suffix(&[0]).unwrap_or(frame);
    let mut v = Vec::new();
    let mut i = 0;
    while i < body.len() {
        v.push(i);
        i += body[i] as usize;
    }
    v
}

/// The first position at or after `from` that holds a data byte.
fn data_position(frame: &[u8], from: usize) -> usize {
    let codes = code_positions(frame);
    (from..frame.len() - 1)
        .find(|i| !codes.contains(i))
        .unwrap()
}

fn crc32(data: &[u8]) -> u32 {
    crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(data)
}

/// The content of a frame without its CRC (checking the CRC).
fn open(frame: &[u8]) -> Vec<u8> {
    let mut c = cobs_decode(frame);
    let crc = c.split_off(c.len() - 4);
    assert_eq!(crc32(&c).to_le_bytes().as_slice(), crc.as_slice());
    c
}

/// A frame of this content with a fresh CRC.
fn close(content: &[u8]) -> Vec<u8> {
    let mut c = content.to_vec();
    c.extend_from_slice(&crc32(content).to_le_bytes());
    cobs_encode(&c)
}

/// Re-tag a signed content (header .. counter, tag stripped) with `key`.
fn retag(body: &[u8], key: &[u8; 32]) -> Vec<u8> {
    let mut mac = Hmac::<Sha256>::new_from_slice(key).unwrap();
    mac.update(body);
    let mut c = body.to_vec();
    c.extend_from_slice(&mac.finalize().into_bytes()[..16]);
    close(&c)
}

fn assert_bits<T: WireScalar, const N: usize>(a: &Message<T, N>, b: &Message<T, N>) {
    let bits = |v: T| v.to_f64().to_bits();
    assert_eq!(a.sender, b.sender);
    assert_eq!(a.epoch, b.epoch);
    assert_eq!(bits(a.trace_p), bits(b.trace_p));
    for i in 0..N {
        assert_eq!(bits(a.x[i]), bits(b.x[i]), "x[{i}]");
        for j in 0..N {
            // The wire carries the upper triangle.
            let (r, c) = if i <= j { (i, j) } else { (j, i) };
            assert_eq!(bits(a.info[(r, c)]), bits(b.info[(i, j)]), "info[{i},{j}]");
        }
    }
}

fn bits_eq<T: WireScalar, const N: usize>(a: &Message<T, N>, b: &Message<T, N>) -> bool {
    let bits = |v: T| v.to_f64().to_bits();
    a.sender == b.sender
        && a.epoch == b.epoch
        && bits(a.trace_p) == bits(b.trace_p)
        && a.x
            .iter()
            .zip(b.x.iter())
            .all(|(p, q)| bits(*p) == bits(*q))
        && a.info
            .iter()
            .zip(b.info.iter())
            .all(|(p, q)| bits(*p) == bits(*q))
}

// ------------------------------------------------------------------ sizes

#[test]
fn sizes_for_three_uavs() {
    // L = 3, N = 18: 1 + 18 + 171 = 190 scalars.
    assert_eq!(wire::scalars(18), 190);
    let cases = [
        ("f32", 4, Auth::None, 768, 772, 777),
        ("f32", 4, Auth::HmacSha256, 793, 797, 802),
        ("f64", 8, Auth::None, 1528, 1532, 1540),
        ("f64", 8, Auth::HmacSha256, 1553, 1557, 1565),
    ];
    for (name, s, auth, min, max, frame) in cases {
        assert_eq!(wire::content_len(s, 18, auth, 0), min);
        assert_eq!(wire::max_content_len(s, 18, auth), max);
        assert_eq!(wire::max_frame_len(s, 18, auth), frame);
        let per_uav = 10 * frame;
        let kbit = |bytes: usize| bytes as f64 * 8.0 / 1000.0;
        println!("{name} {auth:?}: content {min}..{max} B, frame <= {frame} B");
        println!(
            "  10 Hz: {per_uav} B/s = {:.1} kbit/s per UAV, {} B/s = {:.1} kbit/s for 3 UAVs",
            kbit(per_uav),
            3 * per_uav,
            kbit(3 * per_uav)
        );
    }
    // Usable as an array length in a concrete context.
    let buf = [0u8; wire::max_frame_len(4, 18, Auth::None)];
    assert_eq!(buf.len(), 777);
}

#[test]
fn actual_frames_fit_the_bounds() {
    fn check<T: WireScalar>(name: &str) {
        for (epoch, v) in [(5u32, 1usize), (1000, 2), (100_000, 3), (u32::MAX, 5)] {
            let m = message::<T, 18>(1, epoch, 7 + epoch as u64);
            let plain = frame(&m);
            let sig = signed(&m, &KEY, 1);
            let c = wire::content_len(T::BYTES, 18, Auth::None, epoch);
            assert_eq!(cobs_decode(&plain).len(), c);
            assert_eq!(cobs_decode(&sig).len(), c + 25);
            assert_eq!(wire::varint_len(epoch), v);
            // The test-side COBS encoder gives the same bytes.
            assert_eq!(close(&open(&plain)), plain);
            assert_eq!(close(&open(&sig)), sig);
            for (f, auth) in [(&plain, Auth::None), (&sig, Auth::HmacSha256)] {
                let cc = wire::content_len(T::BYTES, 18, auth, epoch);
                assert!(f.len() >= cc + 2 && f.len() <= wire::max_frame_len(T::BYTES, 18, auth));
            }
            println!(
                "{name}, epoch {epoch} ({v}-byte varint): content {c} B, frames {} B / {} B signed",
                plain.len(),
                sig.len()
            );
        }
    }
    check::<f32>("f32");
    check::<f64>("f64");
}

#[test]
fn buffer_too_small_and_exact() {
    let m = message::<f32, 18>(0, 42, 1);
    let f = frame(&m);
    let mut buf = vec![0u8; f.len()];
    assert_eq!(wire::encode(&m, &mut buf), Ok(f.len()));
    assert_eq!(buf, f);
    for short in [0, 1, 2, 100, f.len() / 2, f.len() - 2, f.len() - 1] {
        let mut buf = vec![0u8; short];
        assert_eq!(
            wire::encode(&m, &mut buf),
            Err(EncodeError::BufferTooSmall),
            "{short}"
        );
        let mut buf = vec![0u8; short];
        assert_eq!(
            wire::encode_signed(&m, &Key::new(&KEY), 9, &mut buf),
            Err(EncodeError::BufferTooSmall)
        );
    }
    // A signer does not consume a counter on failure.
    let mut s = Signer::new(Key::new(&KEY), 5);
    assert!(s.encode(&m, &mut [0u8; 10]).is_err());
    assert_eq!(s.next_counter(), 5);
    let mut big = [0u8; wire::max_frame_len(4, 18, Auth::HmacSha256)];
    assert!(s.encode(&m, &mut big).is_ok());
    assert_eq!(s.next_counter(), 6);
    let mut last = Signer::new(Key::new(&KEY), u64::MAX);
    assert_eq!(
        last.encode(&m, &mut big),
        Err(EncodeError::CounterExhausted)
    );
}

// ------------------------------------------------------------- round trips

#[test]
fn round_trip_bit_exact_f32_f64() {
    fn check<T: WireScalar>() {
        let mut rx = Receiver::<3>::new();
        let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
        let mut signer = Signer::new(Key::new(&KEY), 1_000_000);
        for (k, epoch) in [
            0u32,
            1,
            127,
            128,
            16_383,
            16_384,
            2_000_000,
            u32::MAX - 1,
            u32::MAX,
        ]
        .into_iter()
        .enumerate()
        {
            for sender in 0..3u8 {
                let m = message::<T, 18>(sender, epoch, (k as u64) << 8 | sender as u64);
                // Symmetric by construction, so the whole matrix round-trips.
                assert_eq!(m.info, m.info.transpose());
                let mut f = frame(&m);
                if k % 2 == 1 {
                    f.pop(); // without the delimiter
                }
                let got: Message<T, 18> = rx.receive(&f).unwrap();
                assert_bits(&m, &got);
                assert!(bits_eq(&m, &got));
                let mut buf = [0u8; 2000];
                let n = signer.encode(&m, &mut buf).unwrap();
                let got: Message<T, 18> = srx.receive(&buf[..n]).unwrap();
                assert!(bits_eq(&m, &got));
            }
        }
        assert_eq!(rx.accepted(), 27);
        assert_eq!(srx.accepted(), 27);
        assert_eq!(rx.drops().total(), 0);
        assert_eq!(srx.drops().total(), 0);
        assert_eq!(srx.last_counter(2), Some(1_000_000 + 26));
        assert_eq!(rx.last_epoch(1), Some(u32::MAX));
    }
    check::<f32>();
    check::<f64>();
}

/// Unsigned frames are byte for byte those of the encoder before signed
/// frames had key ids (FNV-1a 64 of whole frames, computed with commit
/// 3e3f2f0's encoder and test messages).
#[test]
fn unsigned_frames_are_unchanged() {
    let fnv = |b: &[u8]| {
        b.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &x| {
            (h ^ u64::from(x)).wrapping_mul(0x0000_0100_0000_01b3)
        })
    };
    for (f, len, hash) in [
        (
            frame(&message::<f32, 18>(1, 300, 11)),
            772,
            0xf480_42d1_9dd6_1566,
        ),
        (
            frame(&message::<f64, 18>(2, 7, 5)),
            1535,
            0x078f_9f1e_1d9d_597b,
        ),
        (
            frame(&message::<f32, 6>(0, u32::MAX, 3)),
            126,
            0xa51e_fc3e_9655_fc59,
        ),
    ] {
        assert_eq!((f.len(), fnv(&f)), (len, hash));
    }
}

#[test]
fn round_trip_special_values_and_zeros() {
    // Bit patterns survive even where the content check would refuse them:
    // the encoder does not judge; here the CRC'd bytes are compared.
    let mut m = message::<f32, 6>(2, 9, 3);
    m.x[0] = -0.0;
    m.x[1] = 0.0; // zero bytes exercise COBS
    m.x[2] = f32::from_bits(1); // subnormal
    m.x[3] = f32::MAX;
    m.x[4] = f32::MIN_POSITIVE;
    let f = frame(&m);
    let got: Message<f32, 6> = Receiver::<3>::new().receive(&f).unwrap();
    assert!(bits_eq(&m, &got));
    // All-zero x: long zero runs.
    let mut z = message::<f64, 18>(0, 0, 4);
    z.x = SVector::zeros();
    let f = frame(&z);
    assert!(bits_eq(
        &z,
        &Receiver::<3>::new().receive::<f64, 18>(&f).unwrap()
    ));
}

/// The information matrix of a diagonal covariance (epoch 0): every
/// off-diagonal an exact zero, i.e. runs of empty COBS blocks that the
/// receiver decodes a scalar at a time; with negative zeros (bytes
/// `00 00 00 80`, not a run) and zeros of `x` beside them, in both precisions.
#[test]
fn round_trip_exact_zeros_of_a_diagonal_information() {
    fn check<T: WireScalar>() {
        let mut m = message::<T, 18>(1, 0, 7);
        for j in 0..18 {
            for i in 0..18 {
                if i != j {
                    m.info[(i, j)] = T::zero();
                }
            }
        }
        m.info[(3, 5)] = -T::zero();
        m.info[(5, 3)] = -T::zero();
        for i in [0, 1, 2, 9, 17] {
            m.x[i] = T::zero();
        }
        m.x[4] = -T::zero();
        let f = frame(&m);
        let got: Message<T, 18> = Receiver::<3>::new().receive(&f).unwrap();
        assert!(bits_eq(&m, &got));
        // And the same bytes as a plain COBS decoder sees.
        let content = open(&f);
        assert_eq!(close(&content), f);
    }
    check::<f32>();
    check::<f64>();
}

#[test]
fn postcard_and_standards_compatible() {
    // The payload is plain postcard: postcard's own COBS decoder and
    // deserializer read the frame as a tuple (N = 6: 21 upper-triangle scalars).
    let m = message::<f32, 6>(1, 300, 11);
    let mut f = frame(&m);
    type Frame = (u8, u8, u8, u32, f32, [f32; 6], [f32; 21], [u8; 4]);
    let (fmt, n, sender, epoch, trace_p, x, upper, crc): Frame =
        postcard::from_bytes_cobs(&mut f).unwrap();
    assert_eq!((fmt, n, sender, epoch), (0xD0, 6, 1, 300));
    assert_eq!(trace_p.to_bits(), m.trace_p.to_bits());
    for i in 0..6 {
        assert_eq!(x[i].to_bits(), m.x[i].to_bits());
    }
    let mut k = 0;
    for i in 0..6 {
        for j in i..6 {
            assert_eq!(upper[k].to_bits(), m.info[(i, j)].to_bits(), "({i},{j})");
            k += 1;
        }
    }
    let content = open(&frame(&m));
    assert_eq!(u32::from_le_bytes(crc), crc32(&content));

    // The tag is standard HMAC-SHA256 (RFC 2104 keyed with the 32 bytes),
    // truncated to its first 16 bytes, over header .. counter. A signed
    // frame is version 1 (0xD5): the key id follows the header, then the
    // payload of the unsigned frame, byte for byte.
    let s = signed_as(&m, &KEY, 9, 0x0102_0304_0506_0708);
    let c = open(&s);
    assert_eq!((c[0], c[1], c[2]), (0xD5, 6, 9));
    let plain = open(&frame(&m));
    assert_eq!(&c[3..c.len() - 24], &plain[2..]);
    let (body, tag) = c.split_at(c.len() - 16);
    assert_eq!(
        &body[body.len() - 8..],
        &0x0102_0304_0506_0708u64.to_le_bytes()
    );
    let mut mac = Hmac::<Sha256>::new_from_slice(&KEY).unwrap();
    mac.update(body);
    assert_eq!(tag, &mac.finalize().into_bytes()[..16]);
    // f64 format bytes.
    assert_eq!(open(&frame(&message::<f64, 6>(0, 0, 1)))[0], 0xD2);
    assert_eq!(open(&signed(&message::<f64, 6>(0, 0, 1), &KEY, 1))[0], 0xD7);
}

#[test]
fn through_the_filter() {
    // A node's own message, on the wire and back, fuses like the original.
    use dgcc_core::{Algorithm, Kinematic, Node, Params, Site, UbRange, UuRange, node};
    let site =
        Site::<f32, 6>::new(&dgcc_core::SPEC_SITE_ENU.map(|s| s.map(|v| v as f32)), 0).unwrap();
    let start = [
        Kinematic {
            pos: [1000.0, 2000.0, 4500.0],
            vel: [90.0, 0.0, 0.0],
        },
        Kinematic {
            pos: [3000.0, 2000.0, 4500.0],
            vel: [90.0, 0.0, 0.0],
        },
        Kinematic {
            pos: [2000.0, 5000.0, 4500.0],
            vel: [90.0, 0.0, 0.0],
        },
    ];
    let mut uav: node!(f32, 3, 6) =
        Node::new(0, Algorithm::DgccAkf, Params::default(), site, &start).unwrap();
    uav.predict(0, 0.0).unwrap();
    uav.update(
        &[UuRange::new(1, 2000.4)],
        &[
            UbRange::new(0, 4975.0),
            UbRange::new(1, 8630.0),
            UbRange::new(2, 22170.0),
        ],
    )
    .unwrap();
    let own = uav.message().unwrap();
    let mut buf = [0u8; wire::max_frame_len(4, 18, Auth::HmacSha256)];
    let n = Signer::new(Key::new(&KEY), 1)
        .encode(&own, &mut buf)
        .unwrap();
    let got: dgcc_core::message!(f32, 3) = Receiver::<3>::with_key(Key::new(&KEY))
        .receive(&buf[..n])
        .unwrap();
    assert!(bits_eq(&own, &got));
    assert!(uav.fuse(&[got]).is_ok());
}

// ------------------------------------------------------ every rejection

fn one<T: WireScalar, const N: usize, const L: usize>(
    rx: &mut Receiver<L, impl KeyStore>,
    f: &[u8],
) -> Result<(), WireError> {
    rx.receive::<T, N>(f).map(|_| ())
}

#[test]
fn bad_framing() {
    let mut rx = Receiver::<3>::new();
    let f = frame(&message::<f32, 18>(0, 1, 1));
    let mut zero_inside = f.clone();
    zero_inside[10] = 0;
    let mut bad_code = f.clone();
    bad_code[0] = 0xFE; // first block runs past a zero / the end
    let cases: Vec<Vec<u8>> = vec![
        vec![],
        vec![0],
        vec![0, 0],
        vec![1, 0],       // decodes to nothing
        vec![3, 1, 1, 0], // 2 bytes, shorter than header + CRC
        vec![5, 1, 2, 3], // block runs past the end
        vec![0, 2, 0xD0], // leading delimiter
        zero_inside,
        [f.as_slice(), &[0]].concat(), // two delimiters
        [f.as_slice(), &f].concat(),   // two frames
    ];
    let n = cases.len() as u32;
    for c in &cases {
        assert_eq!(
            one::<f32, 18, 3>(&mut rx, c),
            Err(WireError::BadFraming),
            "{c:?}"
        );
    }
    // A corrupted code byte breaks the framing or the CRC.
    let r = one::<f32, 18, 3>(&mut rx, &bad_code);
    assert!(
        matches!(r, Err(WireError::BadFraming | WireError::BadCrc)),
        "{r:?}"
    );
    assert_eq!(rx.drops().bad_framing + rx.drops().bad_crc, n + 1);
    assert_eq!(rx.accepted(), 0);
}

#[test]
fn truncated_and_extended_frames() {
    for auth in [false, true] {
        let m = message::<f32, 18>(1, 77, 5);
        let f = if auth { signed(&m, &KEY, 3) } else { frame(&m) };
        let mut rx = if auth {
            Receiver::<3>::with_key(Key::new(&KEY))
        } else {
            Receiver::<3>::new()
        };
        let mut drops = 0;
        for cut in 0..f.len() - 1 {
            let r = one::<f32, 18, 3>(&mut rx, &f[..cut]);
            assert!(
                matches!(r, Err(WireError::BadFraming | WireError::BadCrc)),
                "cut {cut}: {r:?}"
            );
            drops += 1;
        }
        for extra in [&[1u8][..], &[0x42, 0x17], &[1, 0]] {
            let r = one::<f32, 18, 3>(&mut rx, &[&f[..f.len() - 1], extra].concat());
            assert!(r.is_err(), "{extra:?}: {r:?}");
            drops += 1;
        }
        assert_eq!(rx.drops().total(), drops);
        // The valid frame is still accepted afterwards: nothing advanced.
        assert!(one::<f32, 18, 3>(&mut rx, &f).is_ok());
    }
}

#[test]
fn bad_crc() {
    let mut rx = Receiver::<3>::new();
    let f = frame(&message::<f32, 18>(0, 1, 2));
    let mut n = 0;
    let codes = code_positions(&f);
    assert!(codes.len() >= 4, "{codes:?}");
    for i in [1, 5, 100, 253, 254, 255, 500, f.len() - 3, f.len() - 2] {
        if codes.contains(&i) {
            continue;
        }
        for bit in 0..8 {
            let mut g = f.clone();
            g[i] ^= 1 << bit;
            if g[i] == 0 {
                continue;
            }
            assert_eq!(
                one::<f32, 18, 3>(&mut rx, &g),
                Err(WireError::BadCrc),
                "byte {i} bit {bit}"
            );
            n += 1;
        }
    }
    assert_eq!(rx.drops().bad_crc, n);
    assert!(one::<f32, 18, 3>(&mut rx, &f).is_ok());
}

#[test]
fn wrong_format() {
    let m = message::<f32, 18>(0, 1, 3);
    let mut rx = Receiver::<3>::new();
    // An f32 frame read as f64, and the reverse.
    assert_eq!(
        one::<f64, 18, 3>(&mut rx, &frame(&m)),
        Err(WireError::WrongFormat)
    );
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &frame(&message::<f64, 18>(0, 1, 3))),
        Err(WireError::WrongFormat)
    );
    // Another magic or version, with a valid CRC (0xD4: version 1 is
    // signed only).
    for fmt in [0x00, 0xC0, 0xD4, 0xD8, 0xE0, 0xFF] {
        let mut c = open(&frame(&m));
        c[0] = fmt;
        assert_eq!(
            one::<f32, 18, 3>(&mut rx, &close(&c)),
            Err(WireError::WrongFormat),
            "{fmt:#x}"
        );
    }
    // A signed frame at a receiver without a key.
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed(&m, &KEY, 1)),
        Err(WireError::WrongFormat)
    );
    assert_eq!(rx.drops().wrong_format, 9);
    assert_eq!(rx.drops().total(), 9);
    // A version-0 signed frame (0xD1: no key id) is no longer a format,
    // even correctly tagged, at a signing receiver too.
    let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
    let c = open(&signed(&m, &KEY, 1));
    let mut v0 = vec![0xD1, c[1]];
    v0.extend_from_slice(&c[3..c.len() - 16]);
    assert_eq!(
        one::<f32, 18, 3>(&mut srx, &retag(&v0, &KEY)),
        Err(WireError::WrongFormat)
    );
    assert_eq!(srx.drops().wrong_format, 1);
}

#[test]
fn wrong_dimension() {
    let mut rx = Receiver::<3>::new();
    // Encoded with N = 12 (L = 2), decoded as N = 18.
    let small = frame(&message::<f32, 12>(0, 1, 4));
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &small),
        Err(WireError::WrongDimension)
    );
    // ... and with the header's N patched to 18 (CRC fixed): the length gives it away.
    let mut c = open(&small);
    c[1] = 18;
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &close(&c)),
        Err(WireError::WrongDimension)
    );
    // The reverse: N = 18 read as N = 12.
    let big = frame(&message::<f32, 18>(0, 1, 4));
    assert_eq!(
        one::<f32, 12, 3>(&mut rx, &big),
        Err(WireError::WrongDimension)
    );
    // Payload one scalar short, one byte short, one byte and one scalar long (CRC fixed).
    let c = open(&big);
    for bad in [
        c[..c.len() - 4].to_vec(),
        c[..c.len() - 1].to_vec(),
        [c.as_slice(), &[7]].concat(),
        [c.as_slice(), &[1, 2, 3, 4]].concat(),
        c[..8].to_vec(),
        c[..2].to_vec(),
    ] {
        assert_eq!(
            one::<f32, 18, 3>(&mut rx, &close(&bad)),
            Err(WireError::WrongDimension),
            "{}",
            bad.len()
        );
    }
    // A 5-byte epoch varint that overflows u32 (the length still fits).
    let m = message::<f32, 18>(0, u32::MAX, 4);
    let mut c = open(&frame(&m));
    assert_eq!(&c[3..8], &[0xFF, 0xFF, 0xFF, 0xFF, 0x0F]);
    c[7] = 0x1F;
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &close(&c)),
        Err(WireError::WrongDimension)
    );
    // A varint that runs on: epoch bytes 2.. taken as continuation.
    let mut c = open(&frame(&message::<f32, 18>(0, 5, 4)));
    c[3] |= 0x80;
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &close(&c)),
        Err(WireError::WrongDimension)
    );
    assert_eq!(rx.drops().wrong_dimension, 11);
    assert_eq!(rx.drops().total(), 11);
}

#[test]
fn bad_tag() {
    let m = message::<f32, 18>(1, 10, 5);
    let mut rx = Receiver::<3>::with_key(Key::new(&KEY));
    let mut other = KEY;
    other[31] ^= 1;
    // Wrong key.
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed(&m, &other, 1)),
        Err(WireError::BadTag)
    );
    // Unsigned frame at a signing receiver (no downgrade).
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &frame(&m)),
        Err(WireError::BadTag)
    );
    // Each bit of the tag flipped, and a payload bit flipped, with the CRC
    // fixed (byte 2 is the key id, 3 the sender: see below).
    let c = open(&signed(&m, &KEY, 1));
    let mut n = 2;
    for i in (c.len() - 16..c.len()).chain([4, 40, c.len() - 20]) {
        for bit in [0, 3, 7] {
            let mut d = c.clone();
            d[i] ^= 1 << bit;
            assert_eq!(
                one::<f32, 18, 3>(&mut rx, &close(&d)),
                Err(WireError::BadTag),
                "byte {i}"
            );
            n += 1;
        }
    }
    // A forged frame re-tagged with the wrong key and a huge counter.
    let mut body = c[..c.len() - 16].to_vec();
    let k = body.len();
    body[k - 8..].copy_from_slice(&u64::MAX.to_le_bytes());
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &retag(&body, &other)),
        Err(WireError::BadTag)
    );
    n += 1;
    assert_eq!(rx.drops().bad_tag, n);
    assert_eq!(rx.drops().total(), n);
    // None of it moved the table: counter 1 is still fresh.
    assert_eq!(rx.last_counter(1), None);
    assert!(one::<f32, 18, 3>(&mut rx, &signed(&m, &KEY, 1)).is_ok());
    // Re-tagging with the right key is what a key holder can do.
    body[k - 8..].copy_from_slice(&2u64.to_le_bytes());
    let mut later = body.clone();
    later[4] = 11; // epoch 11
    assert!(one::<f32, 18, 3>(&mut rx, &retag(&later, &KEY)).is_ok());
    // Another sender claimed (byte 3, CRC fixed): the tag covers it.
    let mut d = c.clone();
    d[3] = 2;
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &close(&d)),
        Err(WireError::BadTag)
    );
}

#[test]
fn unknown_sender() {
    let mut rx = Receiver::<3>::new();
    for s in [3u8, 4, 200, 255] {
        assert_eq!(
            one::<f32, 18, 3>(&mut rx, &frame(&message::<f32, 18>(s, 1, 6))),
            Err(WireError::UnknownSender)
        );
    }
    let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
    assert_eq!(
        one::<f32, 18, 3>(&mut srx, &signed(&message::<f32, 18>(3, 1, 6), &KEY, 1)),
        Err(WireError::UnknownSender)
    );
    assert_eq!(rx.drops().unknown_sender, 4);
    assert_eq!(srx.drops().unknown_sender, 1);
    // A swarm of 256 knows every sender.
    let mut all = Receiver::<256>::new();
    assert!(one::<f32, 18, 256>(&mut all, &frame(&message::<f32, 18>(255, 1, 6))).is_ok());
}

#[test]
fn replayed() {
    let key = Key::new(&KEY);
    let mut rx = Receiver::<3>::with_key(key.clone());
    let m1 = message::<f32, 18>(0, 1, 7);
    let m2 = message::<f32, 18>(0, 2, 7);
    let f1 = signed(&m1, &KEY, 100);
    assert!(one::<f32, 18, 3>(&mut rx, &f1).is_ok());
    // The same frame again.
    assert_eq!(one::<f32, 18, 3>(&mut rx, &f1), Err(WireError::Replayed));
    // A new epoch with an old or equal counter.
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed(&m2, &KEY, 100)),
        Err(WireError::Replayed)
    );
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed(&m2, &KEY, 99)),
        Err(WireError::Replayed)
    );
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed(&m2, &KEY, 0)),
        Err(WireError::Replayed)
    );
    // The counter is per sender.
    assert!(one::<f32, 18, 3>(&mut rx, &signed(&message::<f32, 18>(1, 1, 7), &KEY, 5)).is_ok());
    assert!(one::<f32, 18, 3>(&mut rx, &signed(&m2, &KEY, 101)).is_ok());
    assert_eq!(rx.last_counter(0), Some(101));
    assert_eq!(rx.last_counter(1), Some(5));
    // An authentic frame refused for its content still advances the table,
    // so its replay is refused as a replay.
    let mut bad = message::<f32, 18>(0, 3, 7);
    bad.x[0] = f32::NAN;
    let fb = signed(&bad, &KEY, 200);
    assert_eq!(one::<f32, 18, 3>(&mut rx, &fb), Err(WireError::NonFinite));
    assert_eq!(rx.last_counter(0), Some(200));
    assert_eq!(one::<f32, 18, 3>(&mut rx, &fb), Err(WireError::Replayed));
    // A floor after a restart.
    let mut fresh = Receiver::<3>::with_key(key);
    fresh.set_counter_floor(0, 150);
    fresh.set_counter_floor(7, 1); // unknown sender: ignored
    assert_eq!(one::<f32, 18, 3>(&mut fresh, &f1), Err(WireError::Replayed));
    fresh.set_counter_floor(0, 10); // never lowers
    assert_eq!(fresh.last_counter(0), Some(150));
    assert!(one::<f32, 18, 3>(&mut fresh, &fb).is_err());
    assert_eq!(rx.drops().replayed, 5);
    assert_eq!(rx.drops().non_finite, 1);
    assert_eq!(fresh.drops().replayed, 1);
    assert_eq!(rx.accepted(), 3);
}

#[test]
fn non_finite_and_not_positive_definite() {
    let mut rx = Receiver::<3>::new();
    let good = message::<f32, 18>(2, 4, 8);
    let mut cases_nf = Vec::new();
    for v in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut m = good;
        m.x[17] = v;
        cases_nf.push(m);
        let mut m = good;
        m.info[(3, 9)] = v;
        m.info[(9, 3)] = v;
        cases_nf.push(m);
        let mut m = good;
        m.info[(0, 0)] = v;
        cases_nf.push(m);
        let mut m = good;
        m.trace_p = v;
        cases_nf.push(m);
    }
    for m in &cases_nf {
        assert_eq!(
            one::<f32, 18, 3>(&mut rx, &frame(m)),
            Err(WireError::NonFinite)
        );
    }
    let mut cases_pd = Vec::new();
    let mut m = good;
    m.info[(5, 5)] = -1.0;
    cases_pd.push(m);
    let mut m = good;
    m.info = SMatrix::zeros();
    cases_pd.push(m);
    let mut m = good;
    m.info[(0, 1)] = 1e6; // |off-diagonal| >> diagonal
    m.info[(1, 0)] = 1e6;
    cases_pd.push(m);
    for t in [0.0, -0.0, -1.0] {
        let mut m = good;
        m.trace_p = t;
        cases_pd.push(m);
    }
    for m in &cases_pd {
        assert_eq!(
            one::<f32, 18, 3>(&mut rx, &frame(m)),
            Err(WireError::NotPositiveDefinite)
        );
    }
    // f64 too.
    let mut m = message::<f64, 18>(0, 1, 9);
    m.x[0] = f64::NAN;
    assert_eq!(
        one::<f64, 18, 3>(&mut rx, &frame(&m)),
        Err(WireError::NonFinite)
    );
    assert_eq!(rx.drops().non_finite, 13);
    assert_eq!(rx.drops().not_positive_definite, 6);
    // No epoch was recorded by any of them.
    assert_eq!(rx.last_epoch(2), None);
    assert!(one::<f32, 18, 3>(&mut rx, &frame(&good)).is_ok());
}

/// `receive_raw_into` leaves the content check to fusion: a non-finite or
/// not positive definite message passes it (and advances its sender's
/// epoch), everything else is still refused, and the same frames through
/// `receive_into` are refused for their content.
#[test]
fn raw_receive_leaves_the_content_to_fusion() {
    let mut raw = Receiver::<3>::new();
    let mut checked = Receiver::<3>::new();
    let good = message::<f32, 18>(1, 4, 8);
    let mut npd = good;
    npd.info[(5, 5)] = -1.0;
    let mut nan = good;
    nan.epoch = 5;
    nan.x[3] = f32::NAN;
    let mut out = dgcc_core::Checked::<f32, 18>::empty().into_message();
    assert_eq!(raw.receive_raw_into(&frame(&npd), &mut out), Ok(()));
    assert!(bits_eq(&out, &npd));
    assert_eq!(
        out.check_content(),
        Err(dgcc_core::Rejection::NotPositiveDefinite)
    );
    assert_eq!(raw.last_epoch(1), Some(4));
    assert_eq!(raw.receive_raw_into(&frame(&nan), &mut out), Ok(()));
    assert_eq!(out.check_content(), Err(dgcc_core::Rejection::NonFinite));
    assert_eq!(raw.accepted(), 2);
    // Replay and framing are still the receiver's.
    assert_eq!(
        raw.receive_raw_into(&frame(&npd), &mut out),
        Err(WireError::Stale)
    );
    let mut bad = frame(&good);
    bad[3] ^= 0x40;
    assert!(matches!(
        raw.receive_raw_into(&bad, &mut out),
        Err(WireError::BadCrc | WireError::BadFraming)
    ));
    assert_eq!(out.sender, u8::MAX, "a refused frame empties the slot");
    assert_eq!(raw.drops().stale, 1);
    // The checked path refuses both for their content.
    assert_eq!(
        checked.receive_into(&frame(&npd), &mut out),
        Err(WireError::NotPositiveDefinite)
    );
    assert_eq!(
        checked.receive_into(&frame(&nan), &mut out),
        Err(WireError::NonFinite)
    );
    assert_eq!(checked.last_epoch(1), None);
}

#[test]
fn stale_and_duplicate_epochs() {
    for auth in [false, true] {
        let mut rx = if auth {
            Receiver::<3>::with_key(Key::new(&KEY))
        } else {
            Receiver::<3>::new()
        };
        let mut counter = 0;
        let mut send = |sender: u8, epoch: u32, rx: &mut Receiver<3>| {
            counter += 1;
            let m = message::<f32, 18>(sender, epoch, epoch as u64);
            let f = if auth {
                signed(&m, &KEY, counter)
            } else {
                frame(&m)
            };
            one::<f32, 18, 3>(rx, &f)
        };
        assert!(send(0, 10, &mut rx).is_ok());
        assert_eq!(send(0, 10, &mut rx), Err(WireError::Duplicate));
        assert_eq!(send(0, 9, &mut rx), Err(WireError::Stale));
        assert_eq!(send(0, 0, &mut rx), Err(WireError::Stale));
        assert!(send(1, 3, &mut rx).is_ok()); // per sender
        assert!(send(0, 12, &mut rx).is_ok()); // gaps are fine
        assert_eq!(send(0, 11, &mut rx), Err(WireError::Stale));
        assert_eq!(send(1, 3, &mut rx), Err(WireError::Duplicate));
        assert_eq!(rx.drops().stale, 3);
        assert_eq!(rx.drops().duplicate, 2);
        assert_eq!(rx.accepted(), 3);
        assert_eq!(rx.last_epoch(0), Some(12));
        assert_eq!(rx.last_epoch(2), None);
    }
}

#[test]
fn every_reason_counted_once() {
    // One receiver, one crafted frame per reason, each counted exactly once.
    let mut rx = Receiver::<3>::with_key(Key::new(&KEY));
    let good = message::<f32, 18>(0, 5, 1);
    let mut nan = message::<f32, 18>(0, 6, 1);
    nan.info[(1, 1)] = f32::NAN;
    let mut npd = message::<f32, 18>(0, 7, 1);
    npd.info[(2, 2)] = -3.0;
    let valid = signed(&good, &KEY, 10);
    let mut flipped = valid.clone();
    let at = data_position(&valid, 300);
    flipped[at] ^= 0x10;
    if flipped[at] == 0 {
        flipped[at] = 0x55;
    }
    let mut other = KEY;
    other[0] ^= 0x80;
    let plan: Vec<(Vec<u8>, Option<WireError>)> = vec![
        (vec![0], Some(WireError::BadFraming)),
        (flipped, Some(WireError::BadCrc)),
        (
            signed(&message::<f64, 18>(0, 5, 1), &KEY, 11),
            Some(WireError::WrongFormat),
        ),
        (
            signed(&message::<f32, 12>(0, 5, 1), &KEY, 12),
            Some(WireError::WrongDimension),
        ),
        (signed(&good, &other, 13), Some(WireError::BadTag)),
        (signed_as(&good, &KEY, 1, 13), Some(WireError::UnknownKeyId)),
        (
            signed(&message::<f32, 18>(3, 5, 1), &KEY, 14),
            Some(WireError::UnknownSender),
        ),
        (valid.clone(), None),
        (valid, Some(WireError::Replayed)),
        (signed(&nan, &KEY, 20), Some(WireError::NonFinite)),
        (signed(&npd, &KEY, 21), Some(WireError::NotPositiveDefinite)),
        (
            signed(&message::<f32, 18>(0, 4, 1), &KEY, 22),
            Some(WireError::Stale),
        ),
        (
            signed(&message::<f32, 18>(0, 5, 2), &KEY, 23),
            Some(WireError::Duplicate),
        ),
    ];
    for (f, want) in &plan {
        let got = one::<f32, 18, 3>(&mut rx, f).err();
        assert_eq!(got, *want);
    }
    let d = rx.drops();
    let expect = WireDrops {
        bad_framing: 1,
        bad_crc: 1,
        wrong_format: 1,
        wrong_dimension: 1,
        bad_tag: 1,
        unknown_sender: 1,
        unknown_key_id: 1,
        retired_key: 0, // a swarm key retires nothing (see the table test)
        replayed: 1,
        non_finite: 1,
        not_positive_definite: 1,
        stale: 1,
        duplicate: 1,
    };
    assert_eq!(*d, expect);
    assert_eq!(d.total(), 12);
    for (_, want) in &plan {
        if let Some(e) = want {
            assert_eq!(d.get(*e), 1, "{e}");
        }
    }
    assert_eq!(rx.accepted(), 1);
}

#[test]
fn key_and_receiver_debug_leak_nothing() {
    let k = Key::new(&KEY);
    assert_eq!(format!("{k:?}"), "Key(..)");
    let rx = Receiver::<2>::with_key(k.clone());
    let s = format!("{rx:?} {:?}", Signer::new(k, 0));
    assert!(!s.contains("3a") && !s.contains("58"), "{s}");
}

// ------------------------------------------- per-sender keys and rotation

/// Member `s`'s key number `id` (distinct for every pair).
fn member_key(s: u8, id: u8) -> [u8; 32] {
    let mut k = KEY;
    k[0] = s;
    k[1] = id;
    k
}

/// A table holding key 0 of senders `0..3`.
fn table_rx() -> KeyedReceiver<3, 2> {
    let mut t = KeyTable::new();
    for s in 0..3 {
        t.install(s, 0, Key::new(&member_key(s, 0))).unwrap();
    }
    Receiver::with_keys(t)
}

#[test]
fn a_member_cannot_sign_for_another() {
    let mut rx = table_rx();
    // Member 2 sends a message claiming to be member 1, signed with its own
    // key (id 0, and its key under an id it does not have), with a huge
    // counter that would lock member 1 out if it were taken.
    let forged = message::<f32, 18>(1, 5, 3);
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed_as(&forged, &member_key(2, 0), 0, u64::MAX)),
        Err(WireError::BadTag)
    );
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed_as(&forged, &member_key(2, 0), 1, 7)),
        Err(WireError::UnknownKeyId)
    );
    // ... or with the old swarm key, which every member held.
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed(&forged, &KEY, 8)),
        Err(WireError::BadTag)
    );
    assert_eq!((rx.drops().bad_tag, rx.drops().unknown_key_id), (2, 1));
    assert_eq!(rx.drops().total(), 3);
    // Nothing moved: member 1's own frames (counter 1) and member 2's own
    // are accepted.
    assert_eq!(rx.last_counter(1), None);
    assert_eq!(rx.keys().last_used(1), None);
    let own1 = message::<f32, 18>(1, 5, 4);
    assert!(one::<f32, 18, 3>(&mut rx, &signed_as(&own1, &member_key(1, 0), 0, 1)).is_ok());
    let own2 = message::<f32, 18>(2, 5, 5);
    assert!(one::<f32, 18, 3>(&mut rx, &signed_as(&own2, &member_key(2, 0), 0, 1)).is_ok());
    assert_eq!(rx.accepted(), 2);
    // With one swarm key the same forgery passes as member 1's: that is
    // what per-sender keys prevent.
    let mut swarm = Receiver::<3>::with_key(Key::new(&KEY));
    let got = swarm.receive::<f32, 18>(&signed(&forged, &KEY, 8)).unwrap();
    assert_eq!(got.sender, 1);
}

#[test]
fn retired_keys_are_refused() {
    let mut rx = table_rx();
    rx.keys_mut()
        .install(0, 1, Key::new(&member_key(0, 1)))
        .unwrap();
    let m = |epoch| message::<f32, 18>(0, epoch, 9);
    assert!(one::<f32, 18, 3>(&mut rx, &signed_as(&m(1), &member_key(0, 0), 0, 1)).is_ok());
    assert_eq!(rx.keys_mut().retire(0, 0), Ok(1));
    assert_eq!(rx.keys().retired_through(0), Some(0));
    assert!(!rx.keys().holds(0, 0) && rx.keys().holds(0, 1));
    // A fresh frame under the retired key: refused, before its tag.
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed_as(&m(2), &member_key(0, 0), 0, 2)),
        Err(WireError::RetiredKey)
    );
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed_as(&m(2), &member_key(2, 0), 0, 2)),
        Err(WireError::RetiredKey)
    );
    assert!(one::<f32, 18, 3>(&mut rx, &signed_as(&m(3), &member_key(0, 1), 1, 3)).is_ok());
    // A retired id is never installed again, a held one not twice.
    let k = || Key::new(&member_key(0, 0));
    assert_eq!(rx.keys_mut().install(0, 0, k()), Err(KeyError::Retired));
    assert_eq!(rx.keys_mut().install(0, 1, k()), Err(KeyError::IdInUse));
    // Revoking the sender retires every id: held, not held, future.
    assert_eq!(rx.keys_mut().revoke(0), Ok(1));
    assert_eq!(rx.keys().retired_through(0), Some(255));
    for id in [1, 2, 255] {
        assert_eq!(
            one::<f32, 18, 3>(&mut rx, &signed_as(&m(10), &member_key(0, id), id, 10)),
            Err(WireError::RetiredKey)
        );
    }
    assert_eq!(rx.keys_mut().install(0, 200, k()), Err(KeyError::Retired));
    assert_eq!(rx.drops().retired_key, 5);
    assert_eq!(rx.drops().total(), 5);
    // The others are untouched.
    assert!(
        one::<f32, 18, 3>(
            &mut rx,
            &signed_as(&message::<f32, 18>(1, 1, 9), &member_key(1, 0), 0, 1)
        )
        .is_ok()
    );
    assert_eq!(rx.accepted(), 3);
}

#[test]
fn the_replay_counter_carries_across_a_rotation() {
    let mut rx = table_rx();
    rx.keys_mut()
        .install(0, 1, Key::new(&member_key(0, 1)))
        .unwrap();
    let mut s0 = Signer::new(Key::new(&member_key(0, 0)), 1);
    let mut buf = [0u8; wire::max_frame_len(4, 18, Auth::HmacSha256)];
    let mut old = Vec::new();
    for epoch in 1..=5 {
        let n = s0
            .encode(&message::<f32, 18>(0, epoch, 2), &mut buf)
            .unwrap();
        old.push(buf[..n].to_vec());
        assert!(one::<f32, 18, 3>(&mut rx, &buf[..n]).is_ok());
    }
    assert_eq!(rx.last_counter(0), Some(5));
    assert_eq!(rx.keys().last_used(0), Some(0));
    // Rotation: the signer keeps its counter.
    assert_eq!(
        s0.rotate(Key::new(&member_key(0, 0)), 0),
        Err(KeyError::IdNotNewer)
    );
    assert_eq!(s0.rotate(Key::new(&member_key(0, 1)), 1), Ok(()));
    assert_eq!((s0.key_id(), s0.next_counter()), (1, 6));
    assert_eq!(
        s0.rotate(Key::new(&member_key(0, 2)), 1),
        Err(KeyError::IdNotNewer)
    );
    assert_eq!(s0.key_id(), 1);
    // Old frames replayed, and a used counter under the new key: replays.
    let m6 = message::<f32, 18>(0, 6, 2);
    for f in [
        old[4].clone(),
        old[2].clone(),
        signed_as(&m6, &member_key(0, 1), 1, 5),
        signed_as(&m6, &member_key(0, 1), 1, 1),
    ] {
        assert_eq!(one::<f32, 18, 3>(&mut rx, &f), Err(WireError::Replayed));
    }
    let n = s0.encode(&m6, &mut buf).unwrap();
    assert!(one::<f32, 18, 3>(&mut rx, &buf[..n]).is_ok());
    assert_eq!(rx.last_counter(0), Some(6));
    assert_eq!(rx.keys().last_used(0), Some(1));
    // Once the old key is retired its frames are refused as such.
    rx.keys_mut().retire(0, 0).unwrap();
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &old[4]),
        Err(WireError::RetiredKey)
    );
    assert_eq!(rx.drops().replayed, 4);
    assert_eq!(rx.drops().retired_key, 1);
    // A floor after a restart holds for every key of the sender.
    let mut fresh = table_rx();
    fresh
        .keys_mut()
        .install(0, 1, Key::new(&member_key(0, 1)))
        .unwrap();
    fresh.set_counter_floor(0, 6);
    assert_eq!(
        one::<f32, 18, 3>(&mut fresh, &old[0]),
        Err(WireError::Replayed)
    );
    assert_eq!(
        one::<f32, 18, 3>(&mut fresh, &buf[..n]),
        Err(WireError::Replayed)
    );
}

/// Three members rotate one after the other while their frames interleave:
/// every frame is accepted at every receiver, under the old key or the new;
/// a receiver that did not get the new keys in time refuses the new-key
/// frames as unknown key ids until it does.
#[test]
fn rotation_mid_stream_loses_nothing() {
    const EPOCHS: u32 = 60;
    let mut signers: Vec<Signer> = (0..3)
        .map(|s| Signer::new(Key::new(&member_key(s, 0)), 1000 * u64::from(s) + 1))
        .collect();
    let mut rxs: Vec<KeyedReceiver<3, 2>> = (0..4).map(|_| table_rx()).collect();
    let mut buf = [0u8; wire::max_frame_len(4, 18, Auth::HmacSha256)];
    let mut captured_old = None;
    let mut late_refused = 0;
    for epoch in 1..=EPOCHS {
        // Key 1 of every sender reaches receivers 0..3 at epoch 10, the
        // last receiver (3) only at epoch 30.
        for (r, rx) in rxs.iter_mut().enumerate() {
            if epoch == if r == 3 { 30 } else { 10 } {
                for s in 0..3 {
                    rx.keys_mut()
                        .install(s, 1, Key::new(&member_key(s, 1)))
                        .unwrap();
                }
            }
        }
        // Sender s switches at epoch 20 + 7 s: 20, 27, 34.
        for (s, signer) in signers.iter_mut().enumerate() {
            if epoch == 20 + 7 * s as u32 {
                signer.rotate(Key::new(&member_key(s as u8, 1)), 1).unwrap();
            }
        }
        // The senders' frames, in an order that changes every epoch.
        let mut frames = Vec::new();
        for k in 0..3 {
            let s = (k + epoch as usize) % 3;
            let n = signers[s]
                .encode(
                    &message::<f32, 18>(s as u8, epoch, u64::from(epoch)),
                    &mut buf,
                )
                .unwrap();
            frames.push((s, signers[s].key_id(), buf[..n].to_vec()));
        }
        if epoch == 19 {
            captured_old = Some(frames[0].2.clone());
        }
        // Every sender whose new key has been seen is retired at epoch 45.
        for rx in rxs.iter_mut().take(3) {
            if epoch == 45 {
                for s in 0..3 {
                    assert_eq!(rx.keys().last_used(s), Some(1));
                    assert_eq!(rx.keys_mut().retire(s, 0), Ok(1));
                }
            }
        }
        for (r, rx) in rxs.iter_mut().enumerate() {
            for (s, id, f) in &frames {
                let got = one::<f32, 18, 3>(rx, f);
                if r == 3 && *id == 1 && epoch < 30 {
                    assert_eq!(
                        got,
                        Err(WireError::UnknownKeyId),
                        "epoch {epoch} sender {s}"
                    );
                    late_refused += 1;
                } else {
                    assert_eq!(
                        got,
                        Ok(()),
                        "receiver {r} epoch {epoch} sender {s} key {id}"
                    );
                }
            }
        }
    }
    for rx in &rxs[..3] {
        assert_eq!(rx.accepted(), 3 * EPOCHS);
        assert_eq!(rx.drops().total(), 0);
        for s in 0..3u8 {
            assert_eq!(rx.keys().retired_through(s), Some(0));
            assert_eq!(rx.keys().held(s), 1);
            assert_eq!(
                rx.last_counter(s),
                Some(1000 * u64::from(s) + u64::from(EPOCHS))
            );
        }
    }
    // Frames under key 1 before epoch 30: sender 0's of epochs 20..=29 and
    // sender 1's of 27..=29 (sender 2 switched at 34).
    assert_eq!(late_refused, 10 + 3);
    assert_eq!(rxs[3].drops().unknown_key_id, late_refused);
    assert_eq!(rxs[3].accepted(), 3 * EPOCHS - late_refused);
    // A frame of the old key, captured before the rotation, is refused.
    let old = captured_old.unwrap();
    assert_eq!(
        one::<f32, 18, 3>(&mut rxs[0], &old),
        Err(WireError::RetiredKey)
    );
    assert_eq!(
        one::<f32, 18, 3>(&mut rxs[3], &old),
        Err(WireError::Replayed)
    );
}

#[test]
fn key_table_errors() {
    let k = |b: u8| Key::new(&member_key(b, 0));
    let mut t = KeyTable::<3, 2>::new();
    assert_eq!(t.install(3, 0, k(3)), Err(KeyError::UnknownSender));
    assert_eq!(t.install(255, 0, k(3)), Err(KeyError::UnknownSender));
    assert_eq!(t.retire(3, 0), Err(KeyError::UnknownSender));
    assert_eq!(t.revoke(200), Err(KeyError::UnknownSender));
    assert_eq!(t.install(0, 0, k(0)), Ok(()));
    assert_eq!(t.install(0, 0, k(1)), Err(KeyError::IdInUse));
    assert_eq!(t.install(0, 5, k(0)), Ok(()));
    assert_eq!(t.install(0, 6, k(0)), Err(KeyError::TableFull));
    assert_eq!(t.held(0), 2);
    assert_eq!((t.held(1), t.held(3)), (0, 0));
    // Retiring through 3 drops key 0 (and would drop 1..=3), not key 5.
    assert_eq!(t.retire(0, 3), Ok(1));
    assert_eq!(t.retired_through(0), Some(3));
    assert_eq!(t.install(0, 2, k(0)), Err(KeyError::Retired));
    assert_eq!(t.install(0, 3, k(0)), Err(KeyError::Retired));
    assert_eq!(t.install(0, 4, k(0)), Ok(())); // above the floor, below 5
    assert_eq!(t.install(0, 7, k(0)), Err(KeyError::TableFull));
    // A lower retire changes nothing.
    assert_eq!(t.retire(0, 1), Ok(0));
    assert_eq!(t.retired_through(0), Some(3));
    assert!(t.holds(0, 4) && t.holds(0, 5) && !t.holds(0, 0) && !t.holds(7, 0));
    assert_eq!((t.retired_through(1), t.retired_through(9)), (None, None));
    assert_eq!(t.last_used(0), None);
    // Debug shows the ids only.
    let d = format!("{t:?}");
    assert!(d.contains("held_ids: [[4, 5], [], []]"), "{d}");
    assert!(!d.contains("58"), "{d}");
    for e in [
        KeyError::UnknownSender,
        KeyError::TableFull,
        KeyError::Retired,
        KeyError::IdInUse,
        KeyError::IdNotNewer,
    ] {
        assert!(!e.to_string().is_empty());
    }
    // A receiver with an empty table: every signed frame is an unknown key
    // id; an unsigned one a missing tag (no downgrade); a sender outside
    // the swarm is refused before its tag is even computed.
    let mut rx = Receiver::with_keys(KeyTable::<3, 2>::new());
    let m = message::<f32, 18>(1, 1, 1);
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &signed(&m, &KEY, 1)),
        Err(WireError::UnknownKeyId)
    );
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &frame(&m)),
        Err(WireError::BadTag)
    );
    let mut c = open(&signed(&message::<f32, 18>(3, 1, 1), &KEY, 1));
    let k = c.len();
    c[k - 16..].fill(0);
    assert_eq!(
        one::<f32, 18, 3>(&mut rx, &close(&c)),
        Err(WireError::UnknownSender)
    );
    assert_eq!(rx.drops().total(), 3);
}

#[test]
fn every_reason_counted_once_with_per_sender_keys() {
    let mut rx = table_rx();
    rx.keys_mut()
        .install(0, 1, Key::new(&member_key(0, 1)))
        .unwrap();
    rx.keys_mut().retire(1, 0).unwrap();
    let k0 = member_key(0, 0);
    let good = message::<f32, 18>(0, 5, 1);
    let valid = signed_as(&good, &k0, 0, 10);
    let mut flipped = valid.clone();
    let at = data_position(&valid, 300);
    flipped[at] ^= 0x10;
    if flipped[at] == 0 {
        flipped[at] = 0x55;
    }
    let mut nan = message::<f32, 18>(0, 6, 1);
    nan.x[4] = f32::INFINITY;
    let mut npd = message::<f32, 18>(0, 7, 1);
    npd.trace_p = -1.0;
    let plan: Vec<(Vec<u8>, Option<WireError>)> = vec![
        (vec![1, 1, 0], Some(WireError::BadFraming)),
        (flipped, Some(WireError::BadCrc)),
        (
            signed_as(&message::<f64, 18>(0, 5, 1), &k0, 0, 11),
            Some(WireError::WrongFormat),
        ),
        (
            signed_as(&message::<f32, 12>(0, 5, 1), &k0, 0, 12),
            Some(WireError::WrongDimension),
        ),
        (
            signed_as(&good, &member_key(2, 0), 0, 13),
            Some(WireError::BadTag),
        ),
        (
            signed_as(&message::<f32, 18>(3, 5, 1), &k0, 0, 14),
            Some(WireError::UnknownSender),
        ),
        (signed_as(&good, &k0, 4, 15), Some(WireError::UnknownKeyId)),
        (
            signed_as(&message::<f32, 18>(1, 5, 1), &member_key(1, 0), 0, 16),
            Some(WireError::RetiredKey),
        ),
        (valid.clone(), None),
        (valid, Some(WireError::Replayed)),
        (signed_as(&nan, &k0, 0, 20), Some(WireError::NonFinite)),
        (
            signed_as(&npd, &member_key(0, 1), 1, 21),
            Some(WireError::NotPositiveDefinite),
        ),
        (
            signed_as(&message::<f32, 18>(0, 4, 1), &k0, 0, 22),
            Some(WireError::Stale),
        ),
        (
            signed_as(&message::<f32, 18>(0, 5, 2), &member_key(0, 1), 1, 23),
            Some(WireError::Duplicate),
        ),
    ];
    for (f, want) in &plan {
        assert_eq!(one::<f32, 18, 3>(&mut rx, f).err(), *want);
    }
    let d = rx.drops();
    for (_, want) in &plan {
        if let Some(e) = want {
            assert_eq!(d.get(*e), 1, "{e}");
        }
    }
    assert_eq!(d.total(), 13);
    assert_eq!(rx.accepted(), 1);
    assert_eq!(rx.keys().last_used(0), Some(1));
}

// ------------------------------------------------------------ properties

/// A table receiver as `arbitrary_*` meet it: keys 0 and 1 of sender 0,
/// key 0 of sender 1, sender 2's key 0 retired.
fn keyed_rx() -> KeyedReceiver<3, 2> {
    let mut rx = table_rx();
    let t = rx.keys_mut();
    t.install(0, 1, Key::new(&member_key(0, 1))).unwrap();
    t.retire(2, 0).unwrap();
    rx
}

/// One step of `key_table_follows_the_model` (sender 3 is outside the
/// swarm; a retirement through 255 is a revocation).
#[derive(Clone, Copy, Debug)]
enum KeyOp {
    Install(u8, u8),
    Retire(u8, u8),
    Send {
        sender: u8,
        id: u8,
        counter: u64,
        forged: bool,
    },
}

fn key_op() -> impl Strategy<Value = KeyOp> {
    let sender = || prop_oneof![6 => 0u8..3, 1 => Just(3u8)];
    prop_oneof![
        3 => (sender(), 0u8..4).prop_map(|(s, id)| KeyOp::Install(s, id)),
        1 => (sender(), prop_oneof![6 => 0u8..4, 1 => Just(u8::MAX)])
            .prop_map(|(s, id)| KeyOp::Retire(s, id)),
        8 => (sender(), 0u8..4, 0u64..48, prop::bool::weighted(0.15)).prop_map(
            |(sender, id, counter, forged)| KeyOp::Send { sender, id, counter, forged }
        ),
    ]
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(256),
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"),
        )),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// Arbitrary bytes never panic and are never accepted, with no key, a
    /// swarm key or per-sender keys (some retired).
    #[test]
    fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let mut rx = Receiver::<3>::new();
        let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
        let mut krx = keyed_rx();
        prop_assert!(rx.receive::<f32, 18>(&bytes).is_err());
        prop_assert!(rx.receive::<f64, 6>(&bytes).is_err());
        prop_assert!(srx.receive::<f32, 18>(&bytes).is_err());
        prop_assert!(krx.receive::<f32, 18>(&bytes).is_err());
        prop_assert!(krx.receive::<f64, 6>(&bytes).is_err());
        prop_assert_eq!(rx.drops().total() + srx.drops().total() + krx.drops().total(), 5);
    }

    /// Arbitrary content behind a valid COBS framing and CRC (what a buggy
    /// or hostile unsigned sender can send: any key id, any claimed sender)
    /// never panics; with a key or per-sender keys, never accepted.
    #[test]
    fn arbitrary_content(
        mut content in proptest::collection::vec(any::<u8>(), 0..900),
        fmt in prop_oneof![Just(0xD0u8), Just(0xD1), Just(0xD5), any::<u8>()],
        n in prop_oneof![Just(18u8), any::<u8>()],
        key_id in prop_oneof![0u8..3, any::<u8>()],
        sender in prop_oneof![0u8..4, any::<u8>()],
    ) {
        content.splice(0..0, [fmt, n, key_id, sender]);
        let f = close(&content);
        let mut rx = Receiver::<3>::new();
        let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
        let mut krx = keyed_rx();
        let _ = rx.receive::<f32, 18>(&f);
        prop_assert!(srx.receive::<f32, 18>(&f).is_err());
        prop_assert!(krx.receive::<f32, 18>(&f).is_err());
        prop_assert_eq!(rx.drops().total() + rx.accepted(), 1);
        prop_assert_eq!(krx.drops().total(), 1);
    }

    /// Random installs, retirements, revocations and frames (own key or
    /// another member's, fresh or used counters, any key id, unknown
    /// senders) at a table receiver starting with key 0 of every sender:
    /// every verdict and every table answer is that of a plain model of the
    /// rules, and nothing panics.
    #[test]
    fn key_table_follows_the_model(ops in proptest::collection::vec(key_op(), 1..40)) {
        let mut rx = table_rx();
        let mut held: [Vec<u8>; 3] = [vec![0], vec![0], vec![0]];
        let mut floor: [Option<u8>; 3] = [None; 3];
        let mut last: [Option<u64>; 3] = [None; 3];
        let mut used: [Option<u8>; 3] = [None; 3];
        let mut drops = WireDrops::ZERO;
        for (step, op) in ops.iter().enumerate() {
            match *op {
                KeyOp::Install(s, id) => {
                    let i = s as usize;
                    let want = if i >= 3 {
                        Err(KeyError::UnknownSender)
                    } else if floor[i].is_some_and(|f| id <= f) {
                        Err(KeyError::Retired)
                    } else if held[i].contains(&id) {
                        Err(KeyError::IdInUse)
                    } else if held[i].len() == 2 {
                        Err(KeyError::TableFull)
                    } else {
                        held[i].push(id);
                        Ok(())
                    };
                    let got = rx.keys_mut().install(s, id, Key::new(&member_key(s, id)));
                    prop_assert_eq!(got, want);
                }
                KeyOp::Retire(s, through) => {
                    let i = s as usize;
                    let want = if i >= 3 {
                        Err(KeyError::UnknownSender)
                    } else {
                        floor[i] = Some(floor[i].map_or(through, |f| f.max(through)));
                        let before = held[i].len();
                        held[i].retain(|&id| id > through);
                        Ok(before - held[i].len())
                    };
                    let got = if through == u8::MAX {
                        rx.keys_mut().revoke(s)
                    } else {
                        rx.keys_mut().retire(s, through)
                    };
                    prop_assert_eq!(got, want);
                }
                KeyOp::Send { sender, id, counter, forged } => {
                    let i = sender as usize;
                    let signer = if forged { (sender + 1) % 4 } else { sender };
                    let m = message::<f32, 6>(sender, step as u32, counter);
                    let f = signed_as(&m, &member_key(signer, id), id, counter);
                    let want = if i >= 3 {
                        Err(WireError::UnknownSender)
                    } else if floor[i].is_some_and(|f| id <= f) {
                        Err(WireError::RetiredKey)
                    } else if !held[i].contains(&id) {
                        Err(WireError::UnknownKeyId)
                    } else if forged {
                        Err(WireError::BadTag)
                    } else if last[i].is_some_and(|c| counter <= c) {
                        Err(WireError::Replayed)
                    } else {
                        last[i] = Some(counter);
                        used[i] = Some(id);
                        Ok(())
                    };
                    if let Err(e) = want {
                        drops.count(e);
                    }
                    let got = rx.receive::<f32, 6>(&f).map(|_| ());
                    prop_assert_eq!(got, want, "step {}", step);
                }
            }
            for s in 0..4u8 {
                let i = s as usize;
                let n = if i < 3 { held[i].len() } else { 0 };
                prop_assert_eq!(rx.keys().held(s), n);
                if i < 3 {
                    prop_assert_eq!(rx.keys().retired_through(s), floor[i]);
                    prop_assert_eq!(rx.keys().last_used(s), used[i]);
                    prop_assert_eq!(rx.last_counter(s), last[i]);
                    for &id in &held[i] {
                        prop_assert!(rx.keys().holds(s, id));
                    }
                }
            }
        }
        prop_assert_eq!(*rx.drops(), drops);
    }

    /// Random messages round-trip bit-exactly, in both precisions and modes.
    #[test]
    fn random_round_trip(
        seed in any::<u64>(),
        sender in 0u8..3,
        epoch in any::<u32>(),
        counter in 0u64..u64::MAX,
    ) {
        let m32 = message::<f32, 18>(sender, epoch, seed);
        let m64 = message::<f64, 12>(sender, epoch, seed);
        let mut rx = Receiver::<3>::new();
        prop_assert!(bits_eq(&m32, &rx.receive::<f32, 18>(&frame(&m32)).unwrap()));
        let mut rx = Receiver::<3>::new();
        prop_assert!(bits_eq(&m64, &rx.receive::<f64, 12>(&frame(&m64)).unwrap()));
        let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
        prop_assert!(bits_eq(&m32, &srx.receive::<f32, 18>(&signed(&m32, &KEY, counter)).unwrap()));
        let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
        prop_assert!(bits_eq(&m64, &srx.receive::<f64, 12>(&signed(&m64, &KEY, counter)).unwrap()));
    }

    /// A single flipped bit anywhere in a valid frame is always refused and
    /// counted, signed or not.
    #[test]
    fn single_bit_flip(
        seed in any::<u64>(),
        epoch in any::<u32>(),
        pos in any::<prop::sample::Index>(),
        bit in 0u8..8,
        auth in any::<bool>(),
    ) {
        let m = message::<f32, 18>(1, epoch, seed);
        let f = if auth { signed(&m, &KEY, seed) } else { frame(&m) };
        let mut g = f.clone();
        let i = pos.index(g.len());
        g[i] ^= 1 << bit;
        let mut rx = if auth {
            Receiver::<3>::with_key(Key::new(&KEY))
        } else {
            Receiver::<3>::new()
        };
        let r = rx.receive::<f32, 18>(&g);
        prop_assert!(r.is_err(), "accepted a flip at byte {} bit {}", i, bit);
        prop_assert_eq!(rx.drops().total(), 1);
        prop_assert_eq!(rx.accepted(), 0);
        // The receiver state is untouched: the original is accepted.
        prop_assert!(rx.receive::<f32, 18>(&f).is_ok());
    }

    /// Random multi-byte corruption of a signed frame is never accepted.
    #[test]
    fn corrupted_signed(
        seed in any::<u64>(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..6),
    ) {
        let m = message::<f32, 18>(0, 3, seed);
        let f = signed(&m, &KEY, 1);
        let mut g = f.clone();
        for (p, x) in &edits {
            let i = p.index(g.len());
            g[i] ^= x;
        }
        prop_assume!(g != f);
        let mut rx = Receiver::<3>::with_key(Key::new(&KEY));
        prop_assert!(rx.receive::<f32, 18>(&g).is_err());
    }
}

/// The previous, streaming implementation of `Receiver::check` (three
/// byte-by-byte COBS passes, postcard's deserializer), kept as the oracle of
/// the rejection behaviour: same verdict on every frame, for a receiver with
/// empty replay tables and a swarm key (or none). Signed frames are those
/// of version 1: the key id after the header, the claimed sender and the
/// key id checked before the tag.
mod reference {
    use super::*;
    use core::marker::PhantomData;
    use dgcc_core::Rejection;
    use serde::de::{self, Deserialize, Deserializer, SeqAccess, Visitor};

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

        fn take(&mut self, n: usize) -> Result<Vec<u8>, WireError> {
            (0..n)
                .map(|_| self.next()?.ok_or(WireError::BadFraming))
                .collect()
        }
    }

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

    struct PayloadOut<T, const N: usize>(Message<T, N>);
    struct PayloadVisitor<T, const N: usize>(PhantomData<T>);

    fn element<'de, A: SeqAccess<'de>, E: Deserialize<'de>>(seq: &mut A) -> Result<E, A::Error> {
        seq.next_element()?
            .ok_or_else(|| de::Error::custom("payload too short"))
    }

    impl<'de, T: WireScalar, const N: usize> Visitor<'de> for PayloadVisitor<T, N> {
        type Value = PayloadOut<T, N>;

        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a payload")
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
            d.deserialize_tuple(2 + wire::scalars(N), PayloadVisitor::<T, N>(PhantomData))
        }
    }

    /// The old verdict on `frame` at a fresh receiver of `L` senders
    /// (signed frames with `key`).
    pub fn check<T: WireScalar, const N: usize, const L: usize>(
        frame: &[u8],
        key: Option<&[u8; 32]>,
    ) -> Result<Message<T, N>, WireError> {
        let body = match frame.split_last() {
            Some((0, rest)) => rest,
            _ => frame,
        };
        let mut r = CobsReader::new(body);
        let mut len = 0usize;
        while r.next()?.is_some() {
            len += 1;
        }
        if len < 6 {
            return Err(WireError::BadFraming);
        }
        let content = CobsReader::new(body).take(len)?;
        let (data, sent) = content.split_at(len - 4);
        let crc_ok = crc32(data).to_le_bytes() == sent;
        let (format, n) = (content[0], content[1]);
        let tail = 1 + 8 + 16 + 4;
        let tag_ok = match key {
            Some(k) if format & 1 != 0 && len >= 2 + tail => {
                let mut mac = Hmac::<Sha256>::new_from_slice(k).unwrap();
                mac.update(&content[..len - 20]);
                mac.verify_truncated_left(&content[len - 20..len - 4])
                    .is_ok()
            }
            _ => format & 1 == 0,
        };
        if !crc_ok {
            return Err(WireError::BadCrc);
        }
        let t_flag = if T::BYTES == 8 { 2 } else { 0 };
        let signed = format & 1 != 0;
        let version = if signed { 0xD4 } else { 0xD0 };
        if format & 0xFC != version || format & 2 != t_flag {
            return Err(WireError::WrongFormat);
        }
        let auth = match (signed, key.is_some()) {
            (true, true) => Auth::HmacSha256,
            (false, false) => Auth::None,
            (false, true) => return Err(WireError::BadTag),
            (true, false) => return Err(WireError::WrongFormat),
        };
        if n as usize != N
            || len < wire::content_len(T::BYTES, N, auth, 0)
            || len > wire::max_content_len(T::BYTES, N, auth)
        {
            return Err(WireError::WrongDimension);
        }
        if signed {
            let (key_id, sender) = (content[2], content[3]);
            if sender as usize >= L {
                return Err(WireError::UnknownSender);
            }
            if key_id != 0 {
                return Err(WireError::UnknownKeyId);
            }
        }
        if !tag_ok {
            return Err(WireError::BadTag);
        }
        let mut r = CobsReader::new(body);
        r.take(2 + signed as usize)?;
        let payload = len - 2 - auth.overhead() - 4;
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
        if msg.sender as usize >= L {
            return Err(WireError::UnknownSender);
        }
        msg.check_content().map_err(|e| match e {
            Rejection::NonFinite => WireError::NonFinite,
            _ => WireError::NotPositiveDefinite,
        })?;
        Ok(msg)
    }
}

/// The new receiver's verdict equals the reference's, `receive` and
/// `receive_into` agree, and the drop is counted once.
fn same_verdict<T: WireScalar, const N: usize>(f: &[u8], key: Option<&[u8; 32]>) {
    let new_rx = || match key {
        Some(k) => Receiver::<3>::with_key(Key::new(k)),
        None => Receiver::<3>::new(),
    };
    let want = reference::check::<T, N, 3>(f, key);
    let mut rx = new_rx();
    let got = rx.receive::<T, N>(f);
    match (&want, &got) {
        (Ok(a), Ok(b)) => assert_bits(a, b),
        (Err(a), Err(b)) => assert_eq!(a, b, "frame {f:02x?}"),
        _ => panic!("verdicts differ: reference {want:?}, new {got:?}"),
    }
    assert_eq!(rx.drops().total() + rx.accepted(), 1);
    let mut rx = new_rx();
    let mut out = wire::blank::<T, N>();
    let got_into = rx.receive_into::<T, N>(f, &mut out);
    assert_eq!(got_into.err(), got.as_ref().err().copied());
    if let Ok(m) = &got {
        assert_bits(m, &out);
    }
}

#[test]
fn receive_into_and_blank() {
    let m = message::<f32, 18>(2, 77, 5);
    let f = frame(&m);
    let mut rx = Receiver::<3>::new();
    let mut out = wire::blank::<f32, 18>();
    assert_eq!(out.sender, 0);
    assert_eq!(out.epoch, 0);
    assert!(out.x.iter().chain(out.info.iter()).all(|v| *v == 0.0));
    assert_eq!(rx.receive_into(&f, &mut out), Ok(()));
    assert_bits(&m, &out);
    assert_eq!(rx.accepted(), 1);
    // Duplicate: refused, counted, `out` still some message.
    assert_eq!(rx.receive_into(&f, &mut out), Err(WireError::Duplicate));
    assert_eq!(rx.drops().duplicate, 1);
    same_verdict::<f32, 18>(&f, None);
    same_verdict::<f64, 12>(&frame(&message::<f64, 12>(1, u32::MAX, 9)), None);
    same_verdict::<f32, 18>(&signed(&m, &KEY, 3), Some(&KEY));
}

/// Crafted frames around every check: the verdict is the reference's.
#[test]
fn verdicts_match_reference_on_crafted_frames() {
    let m = message::<f32, 18>(1, 300, 11);
    let f = frame(&m);
    let c = open(&f);
    let mut cases: Vec<Vec<u8>> = vec![vec![], vec![0], vec![1], vec![1, 0], f.clone()];
    // Every truncation and one byte more, with and without the delimiter.
    for k in 0..f.len() {
        cases.push(f[..k].to_vec());
    }
    let mut longer = f.clone();
    longer.insert(f.len() - 1, 0x11);
    cases.push(longer);
    // Short contents, with a wrong and with a right CRC.
    for k in 0..12 {
        cases.push(cobs_encode(&c[..k]));
        cases.push(close(&c[..k]));
    }
    // Content edits with a fresh CRC: format, N, sender, varint, lengths.
    for (at, v) in [
        (0, 0xD1),
        (0, 0xD5),
        (0, 0xD2),
        (0, 0x00),
        (1, 17),
        (1, 0),
        (2, 3),
        (2, 255),
    ] {
        let mut d = c.clone();
        d[at] = v;
        cases.push(close(&d));
    }
    for varint in [
        &[0x80, 0x00][..],
        &[0xFF, 0xFF, 0xFF, 0xFF, 0x0F],
        &[0xFF, 0xFF, 0xFF, 0xFF, 0x10],
        &[0xFF, 0xFF, 0xFF, 0xFF, 0xFF],
        &[0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x01],
    ] {
        // c = header, sender, varint(300) = 2 bytes, scalars.
        let mut d = c[..3].to_vec();
        d.extend_from_slice(varint);
        d.extend_from_slice(&c[5..]);
        cases.push(close(&d));
        for cut in 1..6 {
            cases.push(close(&d[..d.len() - cut]));
        }
        let mut e = d.clone();
        e.push(0);
        cases.push(close(&e));
    }
    // Non-finite and not positive definite contents.
    for (at, v) in [(5, [0x00, 0x00, 0xC0, 0x7F]), (5, [0, 0, 0x80, 0xBF])] {
        let mut d = c.clone();
        d[at..at + 4].copy_from_slice(&v);
        cases.push(close(&d));
        let mut d = c.clone();
        let k = d.len() - 4;
        d[k..].copy_from_slice(&v);
        cases.push(close(&d));
    }
    // Zeros everywhere (blocks of one byte), and many long blocks.
    let zeros = Message::<f32, 18> {
        sender: 0,
        epoch: 0,
        x: SVector::zeros(),
        info: SMatrix::identity(),
        trace_p: 1.0,
    };
    cases.push(frame(&zeros));
    for f in &cases {
        same_verdict::<f32, 18>(f, None);
        same_verdict::<f32, 18>(f, Some(&KEY));
    }
    let s = signed(&m, &KEY, 9);
    let sc = open(&s);
    for k in 0..s.len() {
        same_verdict::<f32, 18>(&s[..k], Some(&KEY));
    }
    let body = &sc[..sc.len() - 16];
    for (at, v) in [
        (2, 7u8),
        (3, 1),
        (3, 0x80),
        (5, 0xFF),
        (body.len() - 1, 0xAA),
    ] {
        let mut d = body.to_vec();
        d[at] ^= v;
        same_verdict::<f32, 18>(&retag(&d, &KEY), Some(&KEY));
        same_verdict::<f32, 18>(&close(&[&d[..], &sc[sc.len() - 16..]].concat()), Some(&KEY));
    }
}

proptest! {
    #![proptest_config(config())]

    /// Arbitrary bytes, arbitrary contents with a valid CRC, and multi-byte
    /// edits of valid frames: the same verdict as the reference decoder.
    #[test]
    fn verdicts_match_reference(
        bytes in proptest::collection::vec(any::<u8>(), 0..900),
        seed in any::<u64>(),
        epoch in any::<u32>(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
        auth in any::<bool>(),
    ) {
        let key = if auth { Some(&KEY) } else { None };
        same_verdict::<f32, 18>(&bytes, key);
        let mut content = bytes.clone();
        content.splice(0..0, [if auth { 0xD5 } else { 0xD0 }, 18]);
        same_verdict::<f32, 18>(&close(&content), key);
        let m = message::<f32, 18>((seed % 4) as u8, epoch, seed);
        let f = if auth { signed(&m, &KEY, seed) } else { frame(&m) };
        let mut c = open(&f);
        let mut g = f.clone();
        for (p, x) in &edits {
            let i = p.index(g.len());
            g[i] ^= x;
            let j = p.index(c.len());
            c[j] ^= x;
        }
        same_verdict::<f32, 18>(&g, key);
        same_verdict::<f32, 18>(&close(&c), key);
    }
}
