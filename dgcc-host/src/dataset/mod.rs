//! Datasets in the docs/formats.md layout: reading, writing, validation, the
//! WGS-84 -> ENU conversion of geodetic sites, and the least-squares start of
//! docs/algorithm.md §9 for datasets without `init.csv`.
//!
//! * [`read_dataset`] reads a dataset directory into a [`Dataset`]; every
//!   bad-input rule of docs/formats.md is an error naming file, line and column
//!   ([`DatasetError`], [`Location`]).
//! * [`write_dataset`] writes the exact docs/formats.md layout; write-then-read
//!   gives back the same dataset.
//! * [`Dataset::validate`] checks an in-memory dataset (e.g. a simulated one)
//!   against the same rules.
//! * [`PeriodName`]: the names of the evaluation periods.
//! * [`geodetic`]: WGS-84 geodetic <-> ECEF <-> ENU.
//! * [`least_squares_init`]: per-UAV straight-line fits to single-epoch
//!   single-difference fixes ([`InitFix`], [`InitError`]).
//!
//! Units: metres, seconds, metres per second; degrees for geodetic latitude
//! and longitude.
mod error;
pub mod geodetic;
mod init;
mod model;
mod period;
mod read;
mod validate;
mod write;

pub use error::{DatasetError, Location};
pub use init::{InitError, InitFix, InitOptions, least_squares_init, least_squares_init_with};
pub use model::*;
pub use period::PeriodName;
pub use read::read_dataset;
pub use validate::{CROSS_FILE_TIME_TOL_S, MAX_UAVS};
pub use write::write_dataset;

#[cfg(test)]
mod tests;
