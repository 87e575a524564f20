//! The fusion message on the wire (`dgcc_core::wire`): sizes, bit-exact
//! round trips, every rejection reason from a crafted frame and its count,
//! compatibility with postcard's own decoder and standard HMAC/CRC, and
//! property tests of arbitrary bytes and single-bit flips.

use dgcc_core::Message;
use dgcc_core::wire::{
    self, Auth, EncodeError, Key, Receiver, Signer, WireDrops, WireError, WireScalar,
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
        ("f32", 4, Auth::HmacSha256, 792, 796, 801),
        ("f64", 8, Auth::None, 1528, 1532, 1540),
        ("f64", 8, Auth::HmacSha256, 1552, 1556, 1564),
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
            assert_eq!(cobs_decode(&sig).len(), c + 24);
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
    // truncated to its first 16 bytes, over header .. counter.
    let s = signed(&m, &KEY, 0x0102_0304_0506_0708);
    let c = open(&s);
    assert_eq!(c[0], 0xD1);
    let (body, tag) = c.split_at(c.len() - 16);
    assert_eq!(
        &body[body.len() - 8..],
        &0x0102_0304_0506_0708u64.to_le_bytes()
    );
    let mut mac = Hmac::<Sha256>::new_from_slice(&KEY).unwrap();
    mac.update(body);
    assert_eq!(tag, &mac.finalize().into_bytes()[..16]);
    // f64 format byte.
    assert_eq!(open(&frame(&message::<f64, 6>(0, 0, 1)))[0], 0xD2);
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
    rx: &mut Receiver<L>,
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
    // Another magic or version, with a valid CRC.
    for fmt in [0x00, 0xC0, 0xD4, 0xE0, 0xFF] {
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
    assert_eq!(rx.drops().wrong_format, 8);
    assert_eq!(rx.drops().total(), 8);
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
    // Each bit of the tag flipped, and a payload bit flipped, with the CRC fixed.
    let c = open(&signed(&m, &KEY, 1));
    let mut n = 2;
    for i in (c.len() - 16..c.len()).chain([2, 3, 40, c.len() - 20]) {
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
    later[3] = 11; // epoch 11
    assert!(one::<f32, 18, 3>(&mut rx, &retag(&later, &KEY)).is_ok());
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
        replayed: 1,
        non_finite: 1,
        not_positive_definite: 1,
        stale: 1,
        duplicate: 1,
    };
    assert_eq!(*d, expect);
    assert_eq!(d.total(), 11);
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

// ------------------------------------------------------------ properties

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

    /// Arbitrary bytes never panic and are never accepted.
    #[test]
    fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let mut rx = Receiver::<3>::new();
        let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
        prop_assert!(rx.receive::<f32, 18>(&bytes).is_err());
        prop_assert!(rx.receive::<f64, 6>(&bytes).is_err());
        prop_assert!(srx.receive::<f32, 18>(&bytes).is_err());
        prop_assert_eq!(rx.drops().total() + srx.drops().total(), 3);
    }

    /// Arbitrary content behind a valid COBS framing and CRC (what a buggy
    /// or hostile unsigned sender can send) never panics; with a key, never
    /// accepted.
    #[test]
    fn arbitrary_content(
        mut content in proptest::collection::vec(any::<u8>(), 0..900),
        fmt in prop_oneof![Just(0xD0u8), Just(0xD1), any::<u8>()],
        n in prop_oneof![Just(18u8), any::<u8>()],
    ) {
        content.splice(0..0, [fmt, n]);
        let f = close(&content);
        let mut rx = Receiver::<3>::new();
        let mut srx = Receiver::<3>::with_key(Key::new(&KEY));
        let _ = rx.receive::<f32, 18>(&f);
        prop_assert!(srx.receive::<f32, 18>(&f).is_err());
        prop_assert_eq!(rx.drops().total() + rx.accepted(), 1);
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
/// empty replay tables.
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
        let tail = 8 + 16 + 4;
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
        if format & 0xFC != 0xD0 || format & 2 != t_flag {
            return Err(WireError::WrongFormat);
        }
        let signed = format & 1 != 0;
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
        if !tag_ok {
            return Err(WireError::BadTag);
        }
        let mut r = CobsReader::new(body);
        r.take(2)?;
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
    for (at, v) in [(2, 7u8), (4, 0xFF), (body.len() - 1, 0xAA)] {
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
        content.splice(0..0, [0xD0 | auth as u8, 18]);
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
