//! How to run a swarm: the algorithm, the link, the keys, and the check of
//! a configuration against a dataset.

use dgcc_core::Algorithm;
use dgcc_core::wire;

use super::{LinkModel, SwarmError};
use crate::dataset::Dataset;

/// How to run a swarm.
#[derive(Clone, Debug)]
pub struct SwarmConfig {
    /// Any cooperative algorithm (S-EKF does not fuse, so has nothing to send).
    pub algorithm: Algorithm,
    /// The link between every ordered pair of nodes.
    pub link: LinkModel,
    /// Sign frames with this per-swarm key (HMAC-SHA256-128 and counters).
    pub key: Option<[u8; wire::KEY_LEN]>,
    /// Nodes that hold a wrong key (only meaningful with `key`): they refuse
    /// everyone's frames and everyone refuses theirs.
    pub wrong_key: Vec<usize>,
}

impl Default for SwarmConfig {
    fn default() -> Self {
        SwarmConfig {
            algorithm: Algorithm::DgccAkf,
            link: LinkModel::perfect(),
            key: None,
            wrong_key: Vec::new(),
        }
    }
}

/// Refuses a configuration that cannot run on `ds`: a non-cooperative
/// algorithm, an invalid link model, a wrong-key node that is not a UAV, a
/// wrong key without a swarm key.
pub(super) fn check(ds: &Dataset, cfg: &SwarmConfig) -> Result<(), SwarmError> {
    if !cfg.algorithm.variant().cooperative {
        return Err(SwarmError::NotCooperative(cfg.algorithm.name()));
    }
    cfg.link.validate().map_err(SwarmError::Config)?;
    if let Some(&w) = cfg.wrong_key.iter().find(|&&w| w >= ds.meta.uavs) {
        return Err(SwarmError::Config(format!(
            "wrong-key node {w} is not a UAV"
        )));
    }
    if !cfg.wrong_key.is_empty() && cfg.key.is_none() {
        return Err(SwarmError::Config("a wrong key needs a swarm key".into()));
    }
    Ok(())
}
