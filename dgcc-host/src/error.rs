//! The host's one error type: every module's error converts into it
//! (`#[from]`), so the commands propagate with `?` and print one line.

use std::path::PathBuf;

use crate::dataset::DatasetError;
use crate::dataset::InitError;
use crate::engine::EngineError;
use crate::faultcost::FaultCostError;
use crate::fixtures::FixtureError;
use crate::import::ImportError;
use crate::sim::SimError;
use crate::sim::visibility::VisibilityError;
use crate::stats::StatsError;
use crate::swarm::SwarmError;

/// An error of the `dgcc` command or of the host library. Its `Display` is
/// the one line the binary prints after `dgcc: error: `.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Reading, validating or writing a dataset.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The initial state of a dataset.
    #[error(transparent)]
    Init(#[from] InitError),
    /// Running a dataset through the filters.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Simulating a scenario.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The visibility of a route.
    #[error(transparent)]
    Visibility(#[from] VisibilityError),
    /// The fault cost against a twin.
    #[error(transparent)]
    FaultCost(#[from] FaultCostError),
    /// The committed fixtures.
    #[error(transparent)]
    Fixture(#[from] FixtureError),
    /// Importing a range log (`dgcc import`).
    #[error(transparent)]
    Import(#[from] ImportError),
    /// A statistic.
    #[error(transparent)]
    Stats(#[from] StatsError),
    /// The threaded swarm.
    #[error(transparent)]
    Swarm(#[from] SwarmError),
    /// A file or directory.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Anything else: an argument out of range, an inconsistent input.
    #[error("{0}")]
    Invalid(String),
}

impl From<String> for Error {
    fn from(s: String) -> Self {
        Error::Invalid(s)
    }
}

impl From<&str> for Error {
    fn from(s: &str) -> Self {
        Error::Invalid(s.into())
    }
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
