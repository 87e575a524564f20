#![no_std]
#![forbid(unsafe_code)]
//! dgcc-core (placeholder while the engine is written).
