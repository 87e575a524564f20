//! The swarm's error type.

use crate::dataset::DatasetError;
use crate::engine::EngineError;

/// Errors of a swarm run.
#[derive(Debug, thiserror::Error)]
pub enum SwarmError {
    /// The dataset breaks a docs/formats.md rule.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The dataset cannot be cut into the nodes' rows and start (the
    /// engine's error: the same as `dgcc run`'s).
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// The algorithm does not fuse (S-EKF): its name.
    #[error("{0} does not fuse: a swarm over the wire needs a cooperative algorithm")]
    NotCooperative(&'static str),
    /// The configuration cannot run: a link probability out of range, a
    /// wrong-key node that is no UAV, a bad `--key`, ...
    #[error("bad swarm configuration: {0}")]
    Config(String),
    /// A node's filter refused its site, start or an epoch's input.
    #[error("uav {uav}, epoch {epoch}: {source}")]
    Filter {
        /// The node's UAV id.
        uav: usize,
        /// The epoch (the first processed one when building the node).
        epoch: u32,
        /// What the core said.
        source: dgcc_core::Error,
    },
    /// A node could not encode its message into a frame.
    #[error("uav {uav}, epoch {epoch}: cannot encode its frame: {reason}")]
    Encode {
        /// The node's UAV id.
        uav: usize,
        /// The epoch.
        epoch: u32,
        /// The wire's error.
        reason: String,
    },
    /// A node's key table or signer refused a key operation (install,
    /// rotation, retirement).
    #[error("uav {uav}: key {what}: {source}")]
    Key {
        /// The node's UAV id.
        uav: usize,
        /// The operation: "install", "rotation" or "retirement".
        what: &'static str,
        /// What the wire said.
        source: dgcc_core::wire::KeyError,
    },
    /// A node or the air stopped, panicked or lost its channel.
    #[error("a swarm thread stopped: {0}")]
    Thread(String),
    /// Writing an output file of `dgcc swarm --out`.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
}
