//! The receiving end: key store, per-sender replay tables, drop counters.

use super::*;

/// The receiving end: the key store `S` (a [`SwarmKey`], none for unsigned
/// frames, or a [`KeyTable`] of per-sender keys), the per-sender replay
/// tables and the drop counters of a swarm of `L` UAVs. Fixed size, no
/// allocation.
#[derive(Clone)]
pub struct Receiver<const L: usize, S: KeyStore = SwarmKey> {
    keys: S,
    last_counter: [Option<u64>; L],
    last_epoch: [Option<u32>; L],
    drops: WireDrops,
    accepted: u32,
}

/// A receiver of frames signed with per-sender keys, up to `K` per sender.
pub type KeyedReceiver<const L: usize, const K: usize> = Receiver<L, KeyTable<L, K>>;

impl<const L: usize, S: KeyStore> fmt::Debug for Receiver<L, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Receiver")
            .field("signed", &self.keys.signed())
            .field("keys", &self.keys)
            .field("last_counter", &self.last_counter)
            .field("last_epoch", &self.last_epoch)
            .field("drops", &self.drops)
            .field("accepted", &self.accepted)
            .finish()
    }
}

impl<const L: usize> Default for Receiver<L> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const L: usize> Receiver<L> {
    /// A receiver of unsigned frames (signed ones are refused as
    /// [`WireError::WrongFormat`]).
    pub const fn new() -> Self {
        Self::with_keys(SwarmKey::none())
    }

    /// A receiver that accepts only frames signed with the swarm `key` as
    /// key id 0 (unsigned ones are refused as [`WireError::BadTag`], other
    /// key ids as [`WireError::UnknownKeyId`]).
    pub fn with_key(key: Key) -> Self {
        Self::with_keys(SwarmKey::new(key))
    }
}

impl<const L: usize, S: KeyStore> Receiver<L, S> {
    const SIZE_FITS: () = assert!(
        L >= 1 && L <= MAX_SENDERS,
        "dgcc-core wire: Receiver<L> needs 1 <= L <= 256"
    );

    /// A receiver with this key store: with a [`KeyTable`], it accepts only
    /// signed frames whose tag verifies under the key it holds for the
    /// claimed sender and the frame's key id.
    pub const fn with_keys(keys: S) -> Self {
        let () = Self::SIZE_FITS;
        Receiver {
            keys,
            last_counter: [None; L],
            last_epoch: [None; L],
            drops: WireDrops::ZERO,
            accepted: 0,
        }
    }

    /// The key store.
    pub fn keys(&self) -> &S {
        &self.keys
    }

    /// The key store, to install and retire keys in flight
    /// ([`KeyTable::install`], [`KeyTable::retire`]): the replay tables and
    /// counters are kept.
    pub fn keys_mut(&mut self) -> &mut S {
        &mut self.keys
    }

    /// Accept from `sender` only counters above `floor` from now on (e.g.
    /// a persisted table, or the local clock minus a window, after a
    /// restart), under any of its keys. Never lowers the table. Ignored for
    /// an unknown sender.
    pub fn set_counter_floor(&mut self, sender: u8, floor: u64) {
        if let Some(c) = self.last_counter.get_mut(sender as usize) {
            *c = Some(c.map_or(floor, |c| c.max(floor)));
        }
    }

    /// The counter of the last authentic frame from `sender` (under any key).
    pub fn last_counter(&self, sender: u8) -> Option<u64> {
        self.last_counter.get(sender as usize).copied().flatten()
    }

    /// The epoch of the last accepted message from `sender`.
    pub fn last_epoch(&self, sender: u8) -> Option<u32> {
        self.last_epoch.get(sender as usize).copied().flatten()
    }

    /// Drops so far, by reason.
    pub fn drops(&self) -> &WireDrops {
        &self.drops
    }

    /// Messages accepted so far (saturating).
    pub fn accepted(&self) -> u32 {
        self.accepted
    }

    /// Decodes and checks one frame (with or without its trailing 0x00;
    /// nothing may follow it) into a message of dimension `N`, ready for
    /// [`crate::Node::fuse`]. A refused frame is counted in
    /// [`Receiver::drops`] and changes nothing else, except that an
    /// authentic signed frame advances its sender's counter (see the
    /// replay rule in `docs/wire.md`). A wrapper of [`Receiver::receive_into`].
    pub fn receive<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
    ) -> Result<Message<T, N>, WireError> {
        // Built in place in the result (no copy of the message on return).
        let mut r = Ok(blank());
        if let Ok(m) = &mut r
            && let Err(e) = self.receive_into(frame, m)
        {
            r = Err(e);
        }
        r
    }

    /// [`Receiver::receive`] as a [`Checked`] message: the content check ran
    /// here, so [`crate::Node::fuse_checked`] does not factorise it again.
    pub fn receive_checked<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
    ) -> Result<Checked<T, N>, WireError> {
        let mut m = blank::<T, N>();
        self.receive_into(frame, &mut m)?;
        Ok(Checked::trusted(m))
    }

    /// [`Receiver::receive_checked`] into `out` without moving the message.
    /// On `Err` the slot's sender is set to 255, which no swarm has, so
    /// fusing it anyway is refused as an unknown sender.
    pub fn receive_into_checked<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
        out: &mut Checked<T, N>,
    ) -> Result<(), WireError> {
        let m = out.slot();
        let r = self.receive_into(frame, m);
        if r.is_err() {
            m.sender = u8::MAX;
        }
        r
    }

    /// [`Receiver::receive`] into `out`, without moving the message around
    /// (it is 1380 bytes for `f32` and `N = 18`): on `Ok` `out` holds the
    /// checked message; on `Err` its content is unspecified (but some
    /// message: every field written or left as it was).
    pub fn receive_into<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
        out: &mut Message<T, N>,
    ) -> Result<(), WireError> {
        let r = self.check(frame, out, true);
        self.count(r)
    }

    /// [`Receiver::receive_into`] without the content check (finite values,
    /// positive trace, positive definite information matrix): framing, CRC,
    /// format, dimension, tag, sender, replay and epoch are checked here,
    /// the content by [`crate::Node::fuse_refs`] / [`crate::Node::fuse`],
    /// which must follow. For dgcc-robust, whose containment test
    /// factorises every neighbour's information matrix anyway: its
    /// factorisation is then the only one (one 18 x 18 Cholesky per message
    /// fewer). A message refused there still advanced its sender's epoch
    /// here and counts in [`Receiver::accepted`]. On `Err` the slot's sender
    /// is set to 255, which no swarm has, so fusing it is refused.
    pub fn receive_raw_into<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
        out: &mut Message<T, N>,
    ) -> Result<(), WireError> {
        let r = self.check(frame, out, false);
        if r.is_err() {
            out.sender = u8::MAX;
        }
        self.count(r)
    }

    fn count(&mut self, r: Result<(), WireError>) -> Result<(), WireError> {
        match r {
            Ok(()) => self.accepted = self.accepted.saturating_add(1),
            Err(e) => self.drops.count(e),
        }
        r
    }

    fn check<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
        out: &mut Message<T, N>,
        content: bool,
    ) -> Result<(), WireError> {
        const { assert!(N <= MAX_N, "dgcc-core wire: N must fit in one byte") };
        let body = match frame.split_last() {
            Some((0, rest)) => rest,
            _ => frame,
        };

        // Pass 1: framing, decoded length, CRC.
        let (len, crc_ok) = scan_frame(body)?;
        if len < HEADER_LEN + CRC_LEN {
            return Err(WireError::BadFraming);
        }
        if !crc_ok {
            return Err(WireError::BadCrc);
        }

        // Header.
        let mut r = Decoded::new(body);
        let [format, n] = r.take::<HEADER_LEN>()?;
        let signed = if format == MAGIC | T::FLAG {
            false
        } else if format == MAGIC_SIGNED | T::FLAG | FLAG_AUTH {
            true
        } else {
            return Err(WireError::WrongFormat);
        };
        match (signed, self.keys.signed()) {
            (false, true) => return Err(WireError::BadTag),
            (true, false) => return Err(WireError::WrongFormat),
            _ => {}
        }
        let auth = if signed { Auth::HmacSha256 } else { Auth::None };
        if n as usize != N
            || len < content_len(T::BYTES, N, auth, 0)
            || len > max_content_len(T::BYTES, N, auth)
        {
            return Err(WireError::WrongDimension);
        }
        let payload = len - HEADER_LEN - auth.overhead() - CRC_LEN;

        // Pass 2 (signed frames): the tag, under the key of the frame's key
        // id held for the claimed sender.
        let mut counter = [0u8; COUNTER_LEN];
        let mut key_id = 0;
        if signed {
            [key_id] = r.take::<KEY_ID_LEN>()?;
            let mut t = r;
            let [sender] = t.take::<1>()?;
            if sender as usize >= L {
                return Err(WireError::UnknownSender);
            }
            let mut mac = self.keys.lookup(sender, key_id)?.0.mac.clone();
            mac.update(&[format, n, key_id, sender]);
            t.feed(payload - 1, |c| mac.update(c))?;
            counter = t.take::<COUNTER_LEN>()?;
            mac.update(&counter);
            let tag = t.take::<TAG_LEN>()?;
            if mac.verify_truncated_left(&tag).is_err() {
                return Err(WireError::BadTag);
            }
        }

        // Pass 3: the payload.
        parse_payload(&mut r, payload, out)?;

        let s = out.sender as usize;
        if s >= L {
            return Err(WireError::UnknownSender);
        }
        if signed {
            let counter = u64::from_le_bytes(counter);
            if self.last_counter[s].is_some_and(|c| counter <= c) {
                return Err(WireError::Replayed);
            }
            self.last_counter[s] = Some(counter);
            self.keys.used(out.sender, key_id);
        }
        if content {
            // `parse_payload` mirrored the upper triangle it decoded.
            out.check_content_mirrored().map_err(|e| match e {
                Rejection::NonFinite => WireError::NonFinite,
                _ => WireError::NotPositiveDefinite,
            })?;
        }
        match self.last_epoch[s] {
            Some(e) if out.epoch < e => return Err(WireError::Stale),
            Some(e) if out.epoch == e => return Err(WireError::Duplicate),
            _ => {}
        }
        self.last_epoch[s] = Some(out.epoch);
        Ok(())
    }
}
