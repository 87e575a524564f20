//! The receiving end: key, per-sender replay tables, drop counters.

use super::*;

/// The receiving end: the swarm key (if frames are signed), the per-sender
/// replay tables and the drop counters of a swarm of `L` UAVs. Fixed size,
/// no allocation.
#[derive(Clone)]
pub struct Receiver<const L: usize> {
    key: Option<Key>,
    last_counter: [Option<u64>; L],
    last_epoch: [Option<u32>; L],
    drops: WireDrops,
    accepted: u32,
}

impl<const L: usize> fmt::Debug for Receiver<L> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Receiver")
            .field("signed", &self.key.is_some())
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
    const SIZE_FITS: () = assert!(
        L >= 1 && L <= MAX_SENDERS,
        "dgcc-core wire: Receiver<L> needs 1 <= L <= 256"
    );

    /// A receiver of unsigned frames (signed ones are refused as
    /// [`WireError::WrongFormat`]).
    pub const fn new() -> Self {
        let () = Self::SIZE_FITS;
        Receiver {
            key: None,
            last_counter: [None; L],
            last_epoch: [None; L],
            drops: WireDrops {
                bad_framing: 0,
                bad_crc: 0,
                wrong_format: 0,
                wrong_dimension: 0,
                bad_tag: 0,
                unknown_sender: 0,
                replayed: 0,
                non_finite: 0,
                not_positive_definite: 0,
                stale: 0,
                duplicate: 0,
            },
            accepted: 0,
        }
    }

    /// A receiver that accepts only frames signed with `key` (unsigned ones
    /// are refused as [`WireError::BadTag`]).
    pub fn with_key(key: Key) -> Self {
        let mut r = Self::new();
        r.key = Some(key);
        r
    }

    /// Accept from `sender` only counters above `floor` from now on (e.g.
    /// a persisted table, or the local clock minus a window, after a
    /// restart). Never lowers the table. Ignored for an unknown sender.
    pub fn set_counter_floor(&mut self, sender: u8, floor: u64) {
        if let Some(c) = self.last_counter.get_mut(sender as usize) {
            *c = Some(c.map_or(floor, |c| c.max(floor)));
        }
    }

    /// The counter of the last authentic frame from `sender`.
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
        if format & MAGIC_MASK != MAGIC || format & FLAG_F64 != T::FLAG {
            return Err(WireError::WrongFormat);
        }
        let signed = format & FLAG_AUTH != 0;
        let key = match (signed, &self.key) {
            (true, Some(k)) => Some(k),
            (false, None) => None,
            (false, Some(_)) => return Err(WireError::BadTag),
            (true, None) => return Err(WireError::WrongFormat),
        };
        let auth = if signed { Auth::HmacSha256 } else { Auth::None };
        if n as usize != N
            || len < content_len(T::BYTES, N, auth, 0)
            || len > max_content_len(T::BYTES, N, auth)
        {
            return Err(WireError::WrongDimension);
        }
        let payload = len - HEADER_LEN - auth.overhead() - CRC_LEN;

        // Pass 2 (signed frames): the tag over everything before it.
        let mut counter = [0u8; COUNTER_LEN];
        if let Some(k) = key {
            let mut t = r;
            let mut mac = k.mac.clone();
            mac.update(&[format, n]);
            t.feed(payload, |c| mac.update(c))?;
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
        }
        if content {
            out.check_content().map_err(|e| match e {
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
