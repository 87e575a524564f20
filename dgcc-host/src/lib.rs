//! Host harness for dgcc: datasets (FORMATS.md), simulation of the paper's
//! scenarios (spec §9), Monte Carlo, statistics, reports and plots.
//!
//! The filter itself lives in `dgcc-core`; this crate only drives it.

pub mod dataset;
pub mod dispatch;
pub mod sim;
pub mod stats;
