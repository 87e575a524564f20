//! Where a [`Receiver`] finds the key of a signed frame: one key for every
//! sender ([`SwarmKey`]) or a table of per-sender keys, installed and
//! retired by key id ([`KeyTable`]).
//!
//! A store hands its keys only to the receiver it is in (the lookup is
//! crate-private): no public method returns a held key, so code that holds
//! a receiver can verify every sender's frames but sign only with the key
//! of its own [`Signer`].

use super::*;

/// The id of a key, carried by every signed frame (byte 2, right after the
/// header). Per sender, a newer key has a higher id: retiring an id
/// retires every lower one too ([`KeyTable::retire`]), so a sender has at
/// most 256 keys in the life of a table.
pub type KeyId = u8;

/// The receiver's side of a store. The trait cannot be named outside the
/// crate, and what its lookup returns cannot be used there (its field is
/// private to `wire`), so no key leaves a store even through a generic
/// bound on [`KeyStore`].
pub(super) mod store {
    use super::{Key, KeyId, WireError};

    /// A key found in a store, usable by the receiver only.
    #[derive(Clone, Copy, Debug)]
    pub struct Held<'a>(pub(in crate::wire) &'a Key);

    /// How a [`super::Receiver`] uses its key store.
    pub trait Store {
        /// Whether the receiver requires signed frames (an unsigned one is
        /// then [`WireError::BadTag`]); if not, a signed frame is
        /// [`WireError::WrongFormat`].
        fn signed(&self) -> bool;
        /// The key of `sender`'s frames under `key_id` (the receiver has
        /// checked `sender < L`), or why there is none:
        /// [`WireError::UnknownSender`], [`WireError::RetiredKey`] or
        /// [`WireError::UnknownKeyId`].
        fn lookup(&self, sender: u8, key_id: KeyId) -> Result<Held<'_>, WireError>;
        /// An authentic frame from `sender` under `key_id` passed the
        /// replay check.
        fn used(&mut self, sender: u8, key_id: KeyId);
    }
}

/// A key store of a [`Receiver`]: [`SwarmKey`] or [`KeyTable`] (sealed).
pub trait KeyStore: store::Store + fmt::Debug {}

/// Why a key could not be installed, retired or switched to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum KeyError {
    /// The sender is not below the table's swarm size `L`.
    UnknownSender,
    /// The sender already holds `K` keys (the table's capacity per
    /// sender): retire one first.
    TableFull,
    /// The id is retired for this sender (at or below
    /// [`KeyTable::retired_through`]): a retired id is never installed again.
    Retired,
    /// The sender already holds a key of this id (an id names one key).
    IdInUse,
    /// [`Signer::rotate`] to an id that is not above the signer's current one.
    IdNotNewer,
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            KeyError::UnknownSender => "sender not below the swarm size",
            KeyError::TableFull => "the sender already holds as many keys as the table takes",
            KeyError::Retired => "key id retired for this sender",
            KeyError::IdInUse => "the sender already holds a key of this id",
            KeyError::IdNotNewer => "key id not above the signer's current one",
        })
    }
}

impl core::error::Error for KeyError {}

/// One key for every sender, as key id 0 (or none: unsigned frames only).
/// The store of [`Receiver::new`] and [`Receiver::with_key`]: every member
/// holding it can sign as any member. A signed frame under another key id
/// is [`WireError::UnknownKeyId`]; to rotate a swarm key, install it for
/// every sender of a [`KeyTable`].
#[derive(Clone, Debug)]
pub struct SwarmKey {
    key: Option<Key>,
}

impl SwarmKey {
    /// No key: the receiver takes unsigned frames only.
    pub const fn none() -> Self {
        SwarmKey { key: None }
    }

    /// The swarm key: the receiver takes frames signed with it (key id 0) only.
    pub const fn new(key: Key) -> Self {
        SwarmKey { key: Some(key) }
    }

    /// Whether frames must be signed (a key is held).
    pub fn is_signed(&self) -> bool {
        self.key.is_some()
    }
}

impl Default for SwarmKey {
    fn default() -> Self {
        Self::none()
    }
}

impl store::Store for SwarmKey {
    #[inline(always)]
    fn signed(&self) -> bool {
        self.key.is_some()
    }

    fn lookup(&self, _sender: u8, key_id: KeyId) -> Result<store::Held<'_>, WireError> {
        match &self.key {
            Some(k) if key_id == 0 => Ok(store::Held(k)),
            Some(_) => Err(WireError::UnknownKeyId),
            None => Err(WireError::WrongFormat),
        }
    }

    #[inline(always)]
    fn used(&mut self, _sender: u8, _key_id: KeyId) {}
}

impl KeyStore for SwarmKey {}

/// A held key and its id.
#[derive(Clone)]
struct Entry {
    id: KeyId,
    key: Key,
}

/// Per-sender keys of a swarm of `L` UAVs, up to `K` keys per sender
/// (typically 2: the current key and the next one). Fixed size, no
/// allocation: `L * K` slots of a keyed HMAC state and its id, and per
/// sender the highest retired id and the id of the last accepted frame.
///
/// A frame claiming sender `s` under key id `k` is verified with the key
/// `(s, k)` and with no other: a member that signs with its own key cannot
/// pass for another. Per sender, ids only increase: [`KeyTable::retire`]
/// drops a key and every older one, and a retired id is refused on the
/// wire ([`WireError::RetiredKey`]) and at [`KeyTable::install`]
/// ([`KeyError::Retired`]) from then on. The replay counter is the
/// receiver's, per sender and not per key, so it carries across a
/// rotation.
///
/// Only the owner of the table (the receiving node's key management, fed
/// over a trusted channel before or during the flight) installs and
/// retires keys, through `&mut` ([`Receiver::keys_mut`]); nothing on the
/// wire does. Its `Debug` prints ids, no key material. Retired keys are
/// dropped, not zeroised.
#[derive(Clone)]
pub struct KeyTable<const L: usize, const K: usize> {
    held: [[Option<Entry>; K]; L],
    retired: [Option<KeyId>; L],
    last_used: [Option<KeyId>; L],
}

impl<const L: usize, const K: usize> Default for KeyTable<L, K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const L: usize, const K: usize> KeyTable<L, K> {
    const SIZE_FITS: () = assert!(
        L >= 1 && L <= MAX_SENDERS && K >= 1,
        "dgcc-core wire: KeyTable<L, K> needs 1 <= L <= 256 and K >= 1"
    );

    /// An empty table: every signed frame is [`WireError::UnknownKeyId`]
    /// until its sender's key is installed.
    pub const fn new() -> Self {
        let () = Self::SIZE_FITS;
        KeyTable {
            held: [const { [const { None }; K] }; L],
            retired: [None; L],
            last_used: [None; L],
        }
    }

    /// Holds `key` as key `id` of `sender` (next to the keys it holds):
    /// from now on a frame from `sender` under `id` is verified with it.
    ///
    /// Errors: [`KeyError::UnknownSender`] (`sender >= L`),
    /// [`KeyError::Retired`] (`id` at or below
    /// [`KeyTable::retired_through`]), [`KeyError::IdInUse`] (the sender
    /// holds a key of this id), [`KeyError::TableFull`] (it holds `K`
    /// keys). On an error the table is unchanged.
    pub fn install(&mut self, sender: u8, id: KeyId, key: Key) -> Result<(), KeyError> {
        let s = sender as usize;
        let (Some(held), Some(&retired)) = (self.held.get_mut(s), self.retired.get(s)) else {
            return Err(KeyError::UnknownSender);
        };
        if retired.is_some_and(|r| id <= r) {
            return Err(KeyError::Retired);
        }
        if held.iter().flatten().any(|e| e.id == id) {
            return Err(KeyError::IdInUse);
        }
        let free = held
            .iter_mut()
            .find(|e| e.is_none())
            .ok_or(KeyError::TableFull)?;
        *free = Some(Entry { id, key });
        Ok(())
    }

    /// Retires key `through` of `sender` and every older one (lower id):
    /// they are dropped, and a frame or an [`KeyTable::install`] under any
    /// of them is refused from now on. Never lowers
    /// [`KeyTable::retired_through`]. The number of keys dropped (0 if the
    /// table held none of them: the ids are retired anyway).
    ///
    /// Error: [`KeyError::UnknownSender`] (`sender >= L`).
    pub fn retire(&mut self, sender: u8, through: KeyId) -> Result<usize, KeyError> {
        let s = sender as usize;
        let (Some(held), Some(retired)) = (self.held.get_mut(s), self.retired.get_mut(s)) else {
            return Err(KeyError::UnknownSender);
        };
        *retired = Some(retired.map_or(through, |r| r.max(through)));
        let mut dropped = 0;
        for e in held.iter_mut() {
            if e.as_ref().is_some_and(|e| e.id <= through) {
                *e = None;
                dropped += 1;
            }
        }
        Ok(dropped)
    }

    /// Retires every key id of `sender` (a compromised member): none of
    /// its frames is accepted again by this table. The keys dropped.
    ///
    /// Error: [`KeyError::UnknownSender`] (`sender >= L`).
    pub fn revoke(&mut self, sender: u8) -> Result<usize, KeyError> {
        self.retire(sender, KeyId::MAX)
    }

    /// Whether the table holds key `id` of `sender`.
    pub fn holds(&self, sender: u8, id: KeyId) -> bool {
        self.held
            .get(sender as usize)
            .is_some_and(|h| h.iter().flatten().any(|e| e.id == id))
    }

    /// The number of keys held for `sender` (0 for an unknown sender).
    pub fn held(&self, sender: u8) -> usize {
        self.held
            .get(sender as usize)
            .map_or(0, |h| h.iter().flatten().count())
    }

    /// The highest retired key id of `sender` (every id up to it is retired).
    pub fn retired_through(&self, sender: u8) -> Option<KeyId> {
        self.retired.get(sender as usize).copied().flatten()
    }

    /// The key id of the last frame from `sender` that was authentic and
    /// fresh (passed the replay check): once it is a sender's new key, its
    /// older ones can be retired here.
    pub fn last_used(&self, sender: u8) -> Option<KeyId> {
        self.last_used.get(sender as usize).copied().flatten()
    }
}

impl<const L: usize, const K: usize> store::Store for KeyTable<L, K> {
    #[inline(always)]
    fn signed(&self) -> bool {
        true
    }

    fn lookup(&self, sender: u8, key_id: KeyId) -> Result<store::Held<'_>, WireError> {
        let s = sender as usize;
        let (Some(held), Some(&retired)) = (self.held.get(s), self.retired.get(s)) else {
            return Err(WireError::UnknownSender);
        };
        if retired.is_some_and(|r| key_id <= r) {
            return Err(WireError::RetiredKey);
        }
        held.iter()
            .flatten()
            .find(|e| e.id == key_id)
            .map(|e| store::Held(&e.key))
            .ok_or(WireError::UnknownKeyId)
    }

    fn used(&mut self, sender: u8, key_id: KeyId) {
        if let Some(u) = self.last_used.get_mut(sender as usize) {
            *u = Some(key_id);
        }
    }
}

impl<const L: usize, const K: usize> KeyStore for KeyTable<L, K> {}

impl<const L: usize, const K: usize> fmt::Debug for KeyTable<L, K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        /// The ids one sender holds.
        struct Ids<'a, const K: usize>(&'a [Option<Entry>; K]);
        impl<const K: usize> fmt::Debug for Ids<'_, K> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.debug_list()
                    .entries(self.0.iter().flatten().map(|e| e.id))
                    .finish()
            }
        }
        /// The ids of every sender.
        struct Held<'a, const L: usize, const K: usize>(&'a [[Option<Entry>; K]; L]);
        impl<const L: usize, const K: usize> fmt::Debug for Held<'_, L, K> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.debug_list().entries(self.0.iter().map(Ids)).finish()
            }
        }
        f.debug_struct("KeyTable")
            .field("held_ids", &Held(&self.held))
            .field("retired_through", &self.retired)
            .field("last_used", &self.last_used)
            .finish()
    }
}
