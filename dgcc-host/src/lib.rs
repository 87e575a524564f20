//! Host harness for dgcc: datasets (docs/formats.md), simulation of the paper's
//! scenarios (spec §9), Monte Carlo, statistics, reports and plots.
//!
//! The filter itself lives in `dgcc-core`; this crate only drives it.
//! "The spec" and section numbers (§) refer to `docs/algorithm.md`.

pub mod cli;
pub mod consistency;
pub mod dataset;
pub mod dispatch;
pub mod engine;
pub mod error;
pub mod faultcost;
pub mod fixtures;
pub mod import;
pub mod montecarlo;
pub mod plots;
pub mod report;
pub mod sim;
pub mod stats;
pub mod swarm;
pub mod turns;
pub mod verdict;

pub use error::Error;
