#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
//! # dgcc-core
//!
//! The DGCC-AKF family of distributed Kalman filters for a UAV swarm that
//! ranges to ground pseudolite stations (U-B, as single differences) and to
//! each other (U-U), with no allocator, no `unsafe` and no panics on data.
//! The mathematics is `docs/algorithm.md` ("the spec"); section numbers (§) refer to it.
//!
//! One epoch of one UAV, in the order of spec §6a:
//!
//! ```
//! use dgcc_core::{node, Algorithm, Kinematic, Node, Params, Site, UbRange, UuRange};
//!
//! let site = Site::<f64, 6>::new(&[
//!     [0.0, 0.0, 52.0], [8000.0, 6000.0, 47.0], [-12000.0, 17000.0, 61.0],
//!     [-21000.0, -11000.0, 44.0], [8000.0, -19000.0, 58.0], [33000.0, -4000.0, 39.0],
//! ], 0).unwrap();
//! let start = [
//!     Kinematic { pos: [1000.0, 2000.0, 4500.0], vel: [90.0, 0.0, 0.0] },
//!     Kinematic { pos: [3000.0, 2000.0, 4500.0], vel: [90.0, 0.0, 0.0] },
//!     Kinematic { pos: [2000.0, 5000.0, 4500.0], vel: [90.0, 0.0, 0.0] },
//! ];
//! let mut uav: node!(f64, 3, 6) = Node::new(0, Algorithm::DgccAkf, Params::default(), site, &start).unwrap();
//! uav.predict(0, 0.0).unwrap();
//! let report = uav.update(
//!     &[UuRange::new(1, 2000.4)],
//!     &[UbRange::new(0, 4975.0), UbRange::new(1, 8630.0),
//!       UbRange::new(2, 22170.0)],
//! ).unwrap();
//! assert_eq!(report.links.reference, Some(0));
//! let own = uav.message().unwrap();          // broadcast this ...
//! let fused = uav.fuse(&[own]).unwrap();     // ... and fuse what arrived
//! let est = uav.estimate();
//! assert!(est.pos_std_m > 0.0);
//! # let _ = fused;
//! ```
//!
//! Layout, bottom up: [`kernels`](crate) (sparse H products, small Cholesky,
//! Joseph form), `motion` (§2), [`observation`] (§3), `noise` (§4),
//! [`update`] (§5, App. A-B), [`adaptive`] (§5.1), [`fusion`] (§6), and
//! [`Node`] which drives them in the order of §6a; [`wire`] puts a fusion
//! message on the wire (postcard, CRC-32, optional HMAC tag, COBS).

mod config;
mod error;
mod fmt;
mod height;
mod input;
mod kernels;
mod motion;
mod node;
mod noise;
mod real;
mod site;

pub mod adaptive;
pub mod fusion;
pub mod local;
pub mod observation;
pub mod robust;
pub mod update;
pub mod wire;

pub use config::{
    Algorithm, LocalParams, LocalUpdate, MAX_ITERATIONS, MAX_ROBUST_ITERATIONS, NoiseModel, Params,
    RobustParams, Variant,
};
pub use error::{ConfigError, Error};
pub use fusion::{Checked, CheckedRef, Incoming, Message, Rejection, Rejections};
pub use height::{HeightDrop, HeightObs, HeightParams, HeightReport};
pub use input::InputEstimate;
pub use local::{
    CoopOutcome, CoopReport, CoopSkip, LocalMessage, LocalNode, Neighbour, NeighbourRejection,
    NeighbourRejections,
};
pub use node::{
    Estimate, FuseOutcome, FuseReport, GroupReport, Kinematic, Node, PredictReport, UpdateOutcome,
    UpdateReport,
};
pub use observation::{DropReason, LinkReport, LinkStatus, UbRange, UuRange};
pub use real::Real;
pub use site::{SPEC_SITE_ENU, Site};
pub use update::{Iterations, SkipReason};
