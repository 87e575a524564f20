//! Simulation of the paper's evaluation protocol (spec §9): the six-station
//! site ([`site`]), the three fixed-wing routes ([`trajectory`]), the
//! scenarios, their twins and the dataset of one run ([`scenario`]), the
//! fault families ([`families`]), the range rows with their Monte Carlo
//! noise ([`rows`], the faults' errors in [`fault`]), the evaluation periods
//! a simulated dataset names ([`periods`](mod@periods)), the semi-physical
//! replay with its Monte Carlo redraw of the U-U rows ([`replay`]), and what
//! a dataset lets the filters see per UAV-epoch ([`visibility`]); the
//! barometric height rows of `alt.csv` ([`baro`]) and the true positions
//! between epochs for time-tagged ranges ([`track`]); swarms of up to 32
//! UAVs in a formation or a search pattern, with their U-U link rule
//! ([`fleet`]).
//!
//! Every random draw is addressed by `(seed, run, stream, epoch, uav, link)`
//! ([`rng`]), so a run is reproducible, independent of thread count, and run
//! `k` of two scenarios shares the noise of the rows they have in common.

pub mod baro;
pub mod families;
pub mod fault;
pub mod fleet;
pub mod periods;
pub mod replay;
pub mod rng;
pub mod rows;
pub mod scenario;
pub mod site;
pub mod track;
pub mod trajectory;
pub mod visibility;

#[cfg(test)]
pub(crate) mod tests;

#[cfg(test)]
mod aids_tests;

pub use baro::{BaroModel, alt_rows};
pub use families::*;
pub use fleet::{MAX_SWARM_UAVS, Pattern, UuLinks};
pub use periods::{POST_CONVERGENCE_EPOCH, periods};
pub use rows::{initial_estimate, ub_rows, uu_rows};
pub use scenario::{
    FRAME, FaultModel, LOWALT_DROP_M, Scenario, SimConfig, Twin, simulate, simulate_on_truth,
    simulate_swarm, simulate_with,
};

/// Errors of the simulator's public API.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SimError {
    /// The epoch count is 0 or above the generators' limit.
    #[error("epoch count {0} is outside 1..={max}", max = trajectory::MAX_EPOCHS)]
    BadEpochs(u32),
    /// A station subset or site that cannot be used.
    #[error("bad site: {0}")]
    BadSite(String),
    /// A configuration value out of its domain (named in the message).
    #[error("bad simulator parameter: {0}")]
    BadParameter(String),
    /// An unknown scenario name.
    #[error(
        "unknown scenario {0:?} (expected exp1, exp2, exp3, exp4, exp1-faults, faults-ref, faults-multi, faults-nlos or lowalt)"
    )]
    UnknownScenario(String),
    /// An unknown swarm pattern name.
    #[error("unknown pattern {0:?} (expected formation or search)")]
    UnknownPattern(String),
    /// An unknown route name.
    #[error("unknown route {0:?} (expected paper or east)")]
    UnknownRoute(String),
    /// A dataset row the redraw cannot regenerate.
    #[error("cannot redraw: {0}")]
    Redraw(String),
}
