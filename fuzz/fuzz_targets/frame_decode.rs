//! Frame decoding: `Receiver::<3>::receive::<f32, 18>` and `<f64, 18>`,
//! unsigned and signed.
//!
//! The first input byte picks what the rest is:
//!
//! * `0 mod 3`: a raw frame, as it would come off the air;
//! * `1 mod 3`: the content of an unsigned frame before its CRC: the target
//!   appends the CRC-32 and COBS-frames it, so that mutations reach the
//!   header, length and payload checks instead of dying at the CRC;
//! * `2 mod 3`: the content of a signed frame before its tag (header,
//!   payload, counter): the target appends the HMAC tag of the fuzzer's
//!   key, the CRC, and frames it, so that mutations reach the replay,
//!   content and epoch checks.
//!
//! The receivers persist across the inputs of one process (their replay and
//! epoch tables are state worth reaching). Every outcome is checked against
//! what the wire promises: exactly one counter moves, and an accepted
//! message has a known sender, checked content, a symmetric information
//! matrix, and re-encodes to a frame that decodes to the same message.
//! `wire::peek` and `wire::peek_sender` read every input too (no panic on
//! any bytes) and, on an accepted frame, must give its sender, epoch,
//! state dimension, signedness and first three states bit for bit.
#![no_main]

use std::sync::Mutex;

use crc::{CRC_32_ISO_HDLC, Crc};
use dgcc_core::Message;
use dgcc_core::wire::{self, Auth, Key, Receiver, WireScalar};
use hmac::{Hmac, Mac};
use libfuzzer_sys::fuzz_target;
use sha2::Sha256;

const KEY: [u8; 32] = [0x5A; 32];

struct Receivers {
    plain: Receiver<3>,
    signed: Receiver<3>,
}

static STATE: Mutex<Option<Receivers>> = Mutex::new(None);

fn cobs(content: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8];
    let (mut code_at, mut code) = (0usize, 1u8);
    for &b in content {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
    out.push(0);
    out
}

fn with_crc(mut content: Vec<u8>) -> Vec<u8> {
    let crc = Crc::<u32>::new(&CRC_32_ISO_HDLC).checksum(&content);
    content.extend_from_slice(&crc.to_le_bytes());
    cobs(&content)
}

fn check<T: WireScalar, const N: usize>(r: &mut Receiver<3>, frame: &[u8], signed: bool) {
    let before = *r.drops();
    let accepted = r.accepted();
    // The peeks take any bytes (a hint, no panic); on an accepted frame
    // they must say what the decode says.
    let hint = wire::peek::<T, 3>(frame);
    let hint_sender = wire::peek_sender(frame);
    match r.receive::<T, N>(frame) {
        Ok(m) => {
            let h = hint.expect("an accepted frame peeks");
            assert_eq!(hint_sender, Some(m.sender));
            assert_eq!((h.sender, h.epoch, h.n as usize), (m.sender, m.epoch, N));
            assert_eq!(h.signed, signed);
            for i in 0..3 {
                assert_eq!(h.x[i].to_f64().to_bits(), m.x[i].to_f64().to_bits());
            }
            assert_eq!(r.accepted(), accepted.saturating_add(1));
            assert_eq!(r.drops(), &before);
            assert!((m.sender as usize) < 3);
            assert!(m.check_content().is_ok());
            for i in 0..N {
                for j in 0..N {
                    assert_eq!(
                        m.info[(i, j)].to_f64().to_bits(),
                        m.info[(j, i)].to_f64().to_bits()
                    );
                }
            }
            assert_eq!(r.last_epoch(m.sender), Some(m.epoch));
            let mut buf = [0u8; wire::max_frame_len(8, 18, Auth::HmacSha256)];
            let len = if signed {
                wire::encode_signed(&m, &Key::new(&KEY), u64::MAX, &mut buf)
            } else {
                wire::encode(&m, &mut buf)
            }
            .expect("max_frame_len suffices");
            let mut fresh = if signed {
                Receiver::<3>::with_key(Key::new(&KEY))
            } else {
                Receiver::<3>::new()
            };
            let back: Message<T, N> = fresh
                .receive(&buf[..len])
                .expect("a re-encoded frame decodes");
            assert_eq!(back, m);
        }
        Err(e) => {
            assert_eq!(r.accepted(), accepted);
            assert_eq!(r.drops().total(), before.total().saturating_add(1));
            assert_eq!(r.drops().get(e), before.get(e).saturating_add(1));
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let frame = match mode % 3 {
        0 => rest.to_vec(),
        1 => with_crc(rest.to_vec()),
        _ => {
            let mut mac = <Hmac<Sha256> as Mac>::new_from_slice(&KEY).unwrap();
            mac.update(rest);
            let tag = mac.finalize().into_bytes();
            let mut content = rest.to_vec();
            content.extend_from_slice(&tag[..16]);
            with_crc(content)
        }
    };
    let mut guard = STATE.lock().unwrap();
    let s = guard.get_or_insert_with(|| Receivers {
        plain: Receiver::new(),
        signed: Receiver::with_key(Key::new(&KEY)),
    });
    check::<f32, 18>(&mut s.plain, &frame, false);
    check::<f64, 18>(&mut s.plain, &frame, false);
    check::<f32, 18>(&mut s.signed, &frame, true);
    check::<f64, 18>(&mut s.signed, &frame, true);
    // A fresh receiver: no history, so nothing is stale or replayed.
    let mut fresh = Receiver::<3>::new();
    check::<f32, 18>(&mut fresh, &frame, false);
    check::<f64, 12>(&mut fresh, &frame, false);
});
