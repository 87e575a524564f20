//! How to run a swarm: the algorithm, the link, the keys, and the check of
//! a configuration against a dataset.

use dgcc_core::Algorithm;
use dgcc_core::wire::{self, KeyId};
use sha2::{Digest, Sha256};

use super::{Coarse, LinkModel, MemberEvent, SwarmError};
use crate::dataset::Dataset;
use crate::dispatch::MAX_LOCAL_UAVS;
use crate::engine::Mode;

/// Whose key signs a frame (with [`SwarmConfig::key`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum KeyMode {
    /// One swarm key for every member: any member can sign as any other.
    #[default]
    Swarm,
    /// Every member signs with its own key; every receiver holds each
    /// member's key in a [`wire::KeyTable`] and verifies a frame with the
    /// key of the member it claims to be from. The keys are derived from
    /// [`SwarmConfig::key`] ([`member_key`]), the simulation's stand-in
    /// for keys provisioned per member.
    PerSender,
}

/// How to run a swarm.
#[derive(Clone, Debug)]
pub struct SwarmConfig {
    /// Any cooperative algorithm (S-EKF does not fuse, so has nothing to send).
    pub algorithm: Algorithm,
    /// The link between every ordered pair of nodes.
    pub link: LinkModel,
    /// Sign frames (HMAC-SHA256-128, key ids and counters): the swarm key,
    /// or with [`KeyMode::PerSender`] the master of the members' keys.
    pub key: Option<[u8; wire::KEY_LEN]>,
    /// Whose key signs a frame (only meaningful with `key`).
    pub keys: KeyMode,
    /// Rotate keys at this dataset epoch (needs `key`). Every receiver
    /// holds key ids 0 and 1 of every member from the start (the next key
    /// is distributed before the flight); from its first processed epoch at
    /// or after `rotate_at` every member signs with key id 1, its counter
    /// carrying on; from `rotate_at + retire_after` every receiver retires
    /// key id 0 of every member (before it decodes that epoch's frames), so
    /// a key-0 frame that arrives later is refused as a retired key.
    pub rotate_at: Option<u32>,
    /// Epochs from `rotate_at` to the retirement of key id 0: at least the
    /// link's largest delay, or late key-0 frames are refused.
    pub retire_after: u32,
    /// Nodes that hold a wrong key (only meaningful with `key`): they refuse
    /// everyone's frames and everyone refuses theirs.
    pub wrong_key: Vec<usize>,
    /// Impostors, `(impostor, victim)`: the impostor sends its message
    /// under the victim's id instead of its own, signed with its own key
    /// (a compromised member). With one swarm key its frames pass as the
    /// victim's; with per-sender keys they are refused as bad tags.
    pub impersonate: Vec<(usize, usize)>,
    /// Membership changes during the run: joins, leaves, restarts
    /// (`super::membership`).
    pub events: Vec<MemberEvent>,
    /// The coarse start of a node that joins or restarts.
    pub coarse: Coarse,
    /// The paper's global-state nodes, or local-state nodes
    /// (docs/algorithm.md §13: messages of one UAV's state, any swarm size).
    pub mode: Mode,
    /// Local mode: decode every frame that arrives, as before the nearest
    /// first decode (by default a local node decodes only the frames of the
    /// neighbours it will use, known from their first bytes, and skips the
    /// rest, [`super::NodeStats::skipped`]). The estimates are the same
    /// either way; the cost of decoding all grows with the swarm. No effect
    /// in global mode, which uses every message.
    pub decode_all: bool,
}

impl Default for SwarmConfig {
    fn default() -> Self {
        SwarmConfig {
            algorithm: Algorithm::DgccAkf,
            link: LinkModel::perfect(),
            key: None,
            keys: KeyMode::Swarm,
            rotate_at: None,
            retire_after: 3,
            wrong_key: Vec::new(),
            impersonate: Vec::new(),
            events: Vec::new(),
            coarse: Coarse::default(),
            mode: Mode::Global,
            decode_all: false,
        }
    }
}

/// The bytes of key `id` of member `member` under `master` (a wrong-key
/// node's master already altered): with [`KeyMode::Swarm`] the master
/// itself for id 0, `SHA-256("dgcc swarm key" | master | id)` for a later
/// id; with [`KeyMode::PerSender`] `SHA-256("dgcc member key" | master |
/// member | id)`. Knowing one member's key gives no other's.
pub fn member_key(
    master: &[u8; wire::KEY_LEN],
    mode: KeyMode,
    member: u8,
    id: KeyId,
) -> [u8; wire::KEY_LEN] {
    let mut h = Sha256::new();
    match mode {
        KeyMode::Swarm if id == 0 => return *master,
        KeyMode::Swarm => {
            h.update(b"dgcc swarm key");
            h.update(master);
        }
        KeyMode::PerSender => {
            h.update(b"dgcc member key");
            h.update(master);
            h.update([member]);
        }
    }
    h.update([id]);
    h.finalize().into()
}

/// Refuses a configuration that cannot run on `ds`: a non-cooperative
/// algorithm, an invalid link model, a wrong-key node or an impostor that
/// is not a UAV, a wrong key, per-sender keys or a rotation without a key.
pub(super) fn check(ds: &Dataset, cfg: &SwarmConfig) -> Result<(), SwarmError> {
    if !cfg.algorithm.variant().cooperative {
        return Err(SwarmError::NotCooperative(cfg.algorithm.name()));
    }
    if cfg.mode == Mode::Local && !dgcc_core::local::supported(cfg.algorithm) {
        return Err(SwarmError::Config(format!(
            "{} has no local-state form (local mode runs d-ekf, dg-akf, dgcc-akf, dgcc-robust)",
            cfg.algorithm.name()
        )));
    }
    if cfg.mode == Mode::Local && ds.meta.uavs > MAX_LOCAL_UAVS {
        return Err(SwarmError::Config(format!(
            "{} UAVs; the local-state mode's ids are one byte (at most {MAX_LOCAL_UAVS})",
            ds.meta.uavs
        )));
    }
    cfg.link.validate().map_err(SwarmError::Config)?;
    let uavs = ds.meta.uavs;
    if let Some(&w) = cfg.wrong_key.iter().find(|&&w| w >= uavs) {
        return Err(SwarmError::Config(format!(
            "wrong-key node {w} is not a UAV"
        )));
    }
    for &(c, v) in &cfg.impersonate {
        if c >= uavs || v >= uavs || c == v {
            return Err(SwarmError::Config(format!(
                "impostor {c}:{v} needs two different UAVs"
            )));
        }
    }
    if cfg.key.is_none() {
        let needs = if !cfg.wrong_key.is_empty() {
            Some("a wrong key")
        } else if cfg.keys == KeyMode::PerSender {
            Some("per-sender keys")
        } else if cfg.rotate_at.is_some() {
            Some("a key rotation")
        } else {
            None
        };
        if let Some(what) = needs {
            return Err(SwarmError::Config(format!("{what} needs a key")));
        }
    }
    Ok(())
}
