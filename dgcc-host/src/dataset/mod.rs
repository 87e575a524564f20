//! Datasets in the FORMATS.md layout.
mod model;
pub use model::*;
