//! A frame's first bytes before the full decode ([`peek_sender`],
//! [`peek`]): the claimed sender, the epoch and the first state entries,
//! read by undoing COBS only up to them. Nothing of the frame is checked
//! beyond its kind and the bytes read (no CRC, no tag, no length): what a
//! peek returns is a hint, to decide whether the frame is worth decoding.
//! On a frame that [`Receiver::receive`] accepts, a peek returns exactly
//! what the decode gives (sender, epoch, the scalars bit for bit).

use super::*;

/// What the first bytes of a frame of `T` scalars say ([`peek`]), before
/// any check of the frame: a hint, not a checked value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peek<T, const P: usize> {
    /// The format byte says signed (a key id follows the header).
    pub signed: bool,
    /// `N`, the state dimension of the header.
    pub n: u8,
    /// The key id of a signed frame (0 for an unsigned one).
    pub key_id: u8,
    /// The claimed sender (the payload's first byte).
    pub sender: u8,
    /// The epoch.
    pub epoch: u32,
    /// The first `P` entries of the state `x` (in the local-state mode,
    /// `P = 3`: the sender's ENU position, m).
    pub x: [T; P],
}

/// The body of a frame (its trailing 0x00, if any, cut as the receiver
/// cuts it).
fn body(frame: &[u8]) -> &[u8] {
    match frame.split_last() {
        Some((0, rest)) => rest,
        _ => frame,
    }
}

/// The header and key id: `(signed, n, key_id)`, for a format byte of a
/// defined kind (of the scalar `flag`, when given).
fn head(r: &mut Decoded<'_>, flag: Option<u8>) -> Option<(bool, u8, u8)> {
    let [format, n] = r.take::<HEADER_LEN>().ok()?;
    let signed = match format & !FLAG_F64 {
        MAGIC => false,
        f if f == MAGIC_SIGNED | FLAG_AUTH => true,
        _ => return None,
    };
    if flag.is_some_and(|f| format & FLAG_F64 != f) {
        return None;
    }
    let key_id = if signed {
        r.take::<KEY_ID_LEN>().ok()?[0]
    } else {
        0
    };
    Some((signed, n, key_id))
}

/// The claimed sender of a frame of either scalar type, signed or not,
/// read from its first 3 or 4 decoded bytes (COBS undone that far only):
/// `None` when those bytes are missing, break the COBS framing or do not
/// start a frame of a defined format. A hint: the frame may still fail
/// every check of [`Receiver::receive`]; when it passes them, its sender
/// is this one. Never panics, whatever the bytes.
pub fn peek_sender(frame: &[u8]) -> Option<u8> {
    let mut r = Decoded::new(body(frame));
    head(&mut r, None)?;
    let [sender] = r.take::<1>().ok()?;
    Some(sender)
}

/// The sender, epoch and first `P` state entries of a frame of `T`
/// scalars ([`Peek`]), read from its first decoded bytes (header, key id,
/// sender, epoch varint, `tr P` and `P` scalars of `x`: at most
/// `3 + 1 + 5 + (P + 1) S` bytes; COBS undone that far only). `None` when
/// those bytes are missing or break the COBS framing, the format byte is
/// not a defined format of `T`, `N < P`, or the epoch varint is one postcard
/// refuses. A hint: the frame may still fail every check of
/// [`Receiver::receive`]; when it passes them, the decoded message's
/// sender, epoch and `x[..P]` are these, bit for bit. Never panics,
/// whatever the bytes.
pub fn peek<T: WireScalar, const P: usize>(frame: &[u8]) -> Option<Peek<T, P>> {
    let mut r = Decoded::new(body(frame));
    let (signed, n, key_id) = head(&mut r, Some(T::FLAG))?;
    if (n as usize) < P {
        return None;
    }
    let [sender] = r.take::<1>().ok()?;
    // The varint as `parse_payload` reads it: at most 5 bytes, the fifth
    // at most 0x0F.
    let mut epoch = 0u32;
    for i in 0..5 {
        let [b] = r.take::<1>().ok()?;
        epoch |= ((b & 0x7F) as u32) << (7 * i);
        if b & 0x80 == 0 {
            if i == 4 && b > 0x0F {
                return None;
            }
            let mut trace = T::zero();
            r.scalars(core::slice::from_mut(&mut trace)).ok()?;
            let mut x = [T::zero(); P];
            r.scalars(&mut x).ok()?;
            return Some(Peek {
                signed,
                n,
                key_id,
                sender,
                epoch,
                x,
            });
        }
    }
    None
}
