//! A frame's first bytes before the decode (`wire::peek_sender`,
//! `wire::peek`, docs/wire.md "Peeking at a frame"): on every frame of a
//! simulated swarm (global and local nodes, f32 and f64, unsigned and
//! signed, epochs of every varint length) the peek gives the decode's
//! sender, epoch and leading states bit for bit; on arbitrary bytes,
//! truncations and corruptions it never panics, and whatever the receiver
//! accepts, the peek agrees with.

mod common;
use common::{Msg3, Node3, cast_ub, cast_uu, initial, observe, site, truth};
use dgcc_core::wire::{self, Auth, Key, Receiver, WireScalar};
use dgcc_core::{Algorithm, Kinematic, LocalNode, Message, Params, local_node};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

const KEY: [u8; 32] = [0x6d; 32];

type Local<T> = local_node!(T, 4, 6);

/// Epochs whose varints are 1 to 5 bytes long, at both ends of each length.
const EPOCHS: [u32; 10] = [
    0,
    0x7F,
    0x80,
    0x3FFF,
    0x4000,
    0x1F_FFFF,
    0x20_0000,
    0xFFF_FFFF,
    0x1000_0000,
    u32::MAX,
];

fn unsigned<T: WireScalar, const N: usize>(m: &Message<T, N>) -> Vec<u8> {
    let mut buf = vec![0u8; wire::max_frame_len(T::BYTES, N, Auth::None)];
    let n = wire::encode(m, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

fn signed<T: WireScalar, const N: usize>(m: &Message<T, N>, counter: u64) -> Vec<u8> {
    let mut buf = vec![0u8; wire::max_frame_len(T::BYTES, N, Auth::HmacSha256)];
    let n = wire::encode_signed(m, &Key::new(&KEY), counter, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

/// The peek of `f` against `m`, the message `f` decodes to: sender (both
/// peeks), epoch, kind and `x[..3]` and `x[..N]` bit for bit.
fn assert_agrees<T: WireScalar, const N: usize>(f: &[u8], m: &Message<T, N>, is_signed: bool) {
    assert_eq!(wire::peek_sender(f), Some(m.sender));
    let h = wire::peek::<T, 3>(f).expect("a valid frame peeks");
    assert_eq!(
        (h.signed, usize::from(h.n), h.sender, h.epoch),
        (is_signed, N, m.sender, m.epoch)
    );
    for a in 0..3 {
        assert_eq!(h.x[a].to_f64().to_bits(), m.x[a].to_f64().to_bits());
    }
    let all = wire::peek::<T, N>(f).expect("N states peek");
    for a in 0..N {
        assert_eq!(all.x[a].to_f64().to_bits(), m.x[a].to_f64().to_bits());
    }
    // Without the delimiter, the same.
    assert_eq!(wire::peek::<T, 3>(&f[..f.len() - 1]), Some(h));
}

/// Every message of `msgs`, re-stamped with every epoch of [`EPOCHS`],
/// framed unsigned and signed, decoded and peeked.
fn check_frames<T: WireScalar, const N: usize>(msgs: &[Message<T, N>]) -> usize {
    let mut n = 0;
    for (k, m) in msgs.iter().enumerate() {
        for (i, &epoch) in EPOCHS.iter().enumerate() {
            let m = Message { epoch, ..*m };
            let f = unsigned(&m);
            let got: Message<T, N> = Receiver::<256>::new().receive(&f).unwrap();
            assert_eq!(got, m);
            assert_agrees(&f, &got, false);
            let f = signed(&m, (k * EPOCHS.len() + i + 1) as u64);
            let got: Message<T, N> = Receiver::<256>::with_key(Key::new(&KEY))
                .receive(&f)
                .unwrap();
            assert_eq!(got, m);
            assert_agrees(&f, &got, true);
            n += 2;
        }
    }
    n
}

/// Every message of a 200-epoch run of the three-UAV scripted swarm in the
/// global-state mode (`N = 18`) and in the local-state mode (`N = 6`).
fn swarm_messages<T: WireScalar>() -> (Vec<Msg3<T>>, Vec<Message<T, 6>>) {
    let mut rng = common::Rng::new(7);
    let init = initial::<T>();
    let mut global: Vec<Node3<T>> = (0..3)
        .map(|i| Node3::<T>::new(i, Algorithm::DgccAkf, Params::default(), site(), &init).unwrap())
        .collect();
    let mut local: Vec<Local<T>> = (0..3)
        .map(|u| {
            let k = truth(u, 0.0);
            let start = Kinematic {
                pos: k.pos.map(|v| T::lit(v + 3.0)),
                vel: k.vel.map(T::lit),
            };
            LocalNode::new(
                u as u8,
                Algorithm::DgccAkf,
                Params::default(),
                site(),
                start,
            )
            .unwrap()
        })
        .collect();
    let (mut g, mut l) = (Vec::new(), Vec::new());
    for k in 0..200 {
        let obs = observe(k, &mut rng, 2.0, 1.5, false);
        let t = T::lit(f64::from(k) * 0.1);
        let first = g.len();
        for (i, n) in global.iter_mut().enumerate() {
            n.predict(k, t).unwrap();
            n.update(&cast_uu(&obs.uu[i]), &cast_ub(&obs.ub[i]))
                .unwrap();
            g.extend(n.message());
        }
        let msgs = g[first..].to_vec();
        for n in global.iter_mut() {
            n.fuse(&msgs).unwrap();
        }
        let first = l.len();
        for (u, n) in local.iter_mut().enumerate() {
            n.predict(k, t).unwrap();
            n.update(&cast_ub(&obs.ub[u])).unwrap();
            l.extend(n.message());
        }
        let msgs = l[first..].to_vec();
        for (u, n) in local.iter_mut().enumerate() {
            n.cooperate(&cast_uu(&obs.uu[u]), &msgs).unwrap();
        }
    }
    assert_eq!((g.len(), l.len()), (600, 600));
    (g, l)
}

#[test]
fn the_peek_agrees_with_the_decode_on_every_frame_of_a_swarm() {
    fn check<T: WireScalar>() -> usize {
        let (g, l) = swarm_messages::<T>();
        check_frames(&g) + check_frames(&l)
    }
    // 2 modes x 600 messages x 10 epochs x (unsigned, signed), per scalar.
    assert_eq!(check::<f32>(), 24_000);
    assert_eq!(check::<f64>(), 24_000);
}

#[test]
fn every_sender_and_exact_zeros_in_the_leading_states() {
    // A sender 0 is a 0x00 right after the header (a COBS block ends
    // there); exact zeros of x end blocks inside the peeked scalars.
    for sender in 0..=255u8 {
        for zeros in [0u8, 0b001, 0b010, 0b100, 0b111] {
            let mut m = message::<f32, 6>(sender, u32::from(sender) * 1000, u64::from(sender));
            let mut m64 = message::<f64, 6>(sender, u32::from(sender) * 1000, u64::from(sender));
            for a in 0..3 {
                if zeros & (1 << a) != 0 {
                    m.x[a] = 0.0;
                    m64.x[a] = 0.0;
                }
            }
            assert_agrees(&unsigned(&m), &m, false);
            assert_agrees(&signed(&m, 1), &m, true);
            assert_agrees(&unsigned(&m64), &m64, false);
            assert_agrees(&signed(&m64, 1), &m64, true);
        }
    }
}

#[test]
fn what_does_not_start_a_frame_peeks_as_nothing() {
    let m = message::<f32, 6>(3, 9, 1);
    let f = unsigned(&m);
    assert_eq!(wire::peek_sender(&[]), None);
    assert_eq!(wire::peek_sender(&[0]), None);
    // Cut inside the first bytes.
    for cut in 0..4 {
        assert_eq!(wire::peek_sender(&f[..cut]), None, "{cut}");
    }
    // Another scalar type: the sender peeks, the states do not.
    assert_eq!(wire::peek_sender(&f), Some(3));
    assert!(wire::peek::<f64, 3>(&f).is_none());
    // More leading states than the frame has.
    assert!(wire::peek::<f32, 7>(&f).is_none());
    // An undefined format byte (version-0 signed, version-1 unsigned, junk).
    for format in [0xD1u8, 0xD3, 0xD4, 0xD6, 0x00, 0xFF] {
        let mut g = f.clone();
        g[1] = format; // the first code byte is at 0, the format byte at 1
        assert_eq!(wire::peek_sender(&g), None, "{format:#x}");
        assert!(wire::peek::<f32, 3>(&g).is_none());
    }
}

/// A valid message: random x (positions ~ km, velocities ~ 100 m/s) and a
/// random SPD `P`.
fn message<T: WireScalar, const N: usize>(sender: u8, epoch: u32, seed: u64) -> Message<T, N> {
    let mut rng = common::Rng::new(seed);
    let x = SVector::<T, N>::from_fn(|i, _| {
        T::lit(rng.unit() * if i % 6 < 3 { 5000.0 } else { 100.0 })
    });
    let a = SMatrix::<T, N, N>::from_fn(|_, _| T::lit(rng.unit()));
    let mut p = a * a.transpose() + SMatrix::<T, N, N>::identity() * T::lit(N as f64);
    for i in 0..N {
        for j in 0..i {
            p[(i, j)] = p[(j, i)];
        }
    }
    Message::from_posterior(sender, epoch, &x, &p).expect("SPD by construction")
}

/// Every peek of `bytes` (no panic), and if a receiver accepts them, the
/// peek agrees with what it decoded.
fn peek_all(bytes: &[u8]) -> Result<(), TestCaseError> {
    let _ = wire::peek_sender(bytes);
    let _ = wire::peek::<f32, 3>(bytes);
    let _ = wire::peek::<f64, 3>(bytes);
    let _ = wire::peek::<f32, 6>(bytes);
    let _ = wire::peek::<f64, 0>(bytes);
    let _ = wire::peek::<f32, 255>(bytes);
    if let Ok(m) = Receiver::<256>::new().receive::<f32, 6>(bytes) {
        let agrees = wire::peek::<f32, 6>(bytes).is_some_and(|h| {
            h.sender == m.sender
                && h.epoch == m.epoch
                && h.x
                    .iter()
                    .zip(m.x.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        });
        prop_assert!(agrees, "the peek disagrees with the decode");
        prop_assert_eq!(wire::peek_sender(bytes), Some(m.sender));
    }
    if let Ok(m) = Receiver::<256>::with_key(Key::new(&KEY)).receive::<f64, 6>(bytes) {
        let agrees = wire::peek::<f64, 6>(bytes).is_some_and(|h| {
            h.sender == m.sender
                && h.epoch == m.epoch
                && h.x
                    .iter()
                    .zip(m.x.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        });
        prop_assert!(agrees, "the peek disagrees with the decode");
        prop_assert_eq!(wire::peek_sender(bytes), Some(m.sender));
    }
    Ok(())
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(512),
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"),
        )),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// Arbitrary bytes: no peek panics.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        peek_all(&bytes)?;
    }

    /// Arbitrary content behind a valid COBS framing (a defined format
    /// byte, `N = 6`, any sender and epoch bytes, any length): no peek
    /// panics, and what is accepted peeks as decoded.
    #[test]
    fn arbitrary_content_behind_a_valid_framing(
        mut content in proptest::collection::vec(any::<u8>(), 0..300),
        format in prop_oneof![Just(0xD0u8), Just(0xD2), Just(0xD5), Just(0xD7), any::<u8>()],
        n in prop_oneof![Just(6u8), any::<u8>()],
    ) {
        content.splice(0..0, [format, n]);
        // COBS by hand (blocks of up to 254 bytes), then the delimiter.
        let mut f = Vec::new();
        for run in content.split(|&b| b == 0) {
            let mut chunks = run.chunks(254).peekable();
            if chunks.peek().is_none() {
                f.push(1);
            }
            while let Some(c) = chunks.next() {
                f.push(c.len() as u8 + 1);
                f.extend_from_slice(c);
                if c.len() == 254 && chunks.peek().is_none() {
                    f.push(1);
                }
            }
        }
        f.push(0);
        peek_all(&f)?;
    }

    /// A valid frame (f32 or f64, unsigned or signed, any sender and epoch,
    /// exact zeros among the leading states) cut anywhere or with bytes
    /// changed: no panic; a cut frame peeks as the whole or as nothing; the
    /// whole always agrees with its decode.
    #[test]
    fn truncated_and_corrupted_frames(
        seed in any::<u64>(),
        sender in any::<u8>(),
        epoch in any::<u32>(),
        zeros in 0u8..8,
        f64_scalars in any::<bool>(),
        is_signed in any::<bool>(),
        cut in any::<prop::sample::Index>(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 0..4),
    ) {
        fn frames<T: WireScalar>(seed: u64, sender: u8, epoch: u32, zeros: u8, is_signed: bool) -> (Vec<u8>, Message<T, 6>) {
            let mut m = message::<T, 6>(sender, epoch, seed);
            for a in 0..3 {
                if zeros & (1 << a) != 0 {
                    m.x[a] = T::zero();
                }
            }
            let f = if is_signed { signed(&m, seed | 1) } else { unsigned(&m) };
            (f, m)
        }
        let f = if f64_scalars {
            let (f, m) = frames::<f64>(seed, sender, epoch, zeros, is_signed);
            assert_agrees(&f, &m, is_signed);
            f
        } else {
            let (f, m) = frames::<f32>(seed, sender, epoch, zeros, is_signed);
            assert_agrees(&f, &m, is_signed);
            f
        };
        let whole = (wire::peek_sender(&f), wire::peek::<f32, 3>(&f), wire::peek::<f64, 3>(&f));
        let g = &f[..cut.index(f.len())];
        peek_all(g)?;
        let s = wire::peek_sender(g);
        prop_assert!(s.is_none() || s == whole.0);
        let h = wire::peek::<f32, 3>(g);
        prop_assert!(h.is_none() || h == whole.1);
        let h = wire::peek::<f64, 3>(g);
        prop_assert!(h.is_none() || h.map(|h| h.x.map(f64::to_bits)) == whole.2.map(|h| h.x.map(f64::to_bits)));
        let mut g = f.clone();
        for (p, x) in &edits {
            let i = p.index(g.len());
            g[i] ^= x;
        }
        peek_all(&g)?;
    }
}
