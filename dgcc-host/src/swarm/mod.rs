//! A swarm whose filters talk only through wire frames over a lossy link.
//!
//! [`run_swarm`] runs a dataset's swarm with one [`HostNode`] per UAV, each
//! on its own thread with its own rows, its own [`wire::Receiver`] and (when
//! frames are signed) its own [`wire::Signer`]: one swarm key, or per-member
//! keys in a [`wire::KeyTable`] ([`KeyMode::PerSender`]), optionally rotated
//! in flight ([`SwarmConfig::rotate_at`]). Nodes share no state: the
//! only thing that passes between them is bytes. A further thread, the
//! *air*, plays the radio medium and the epoch clock. Per processed epoch
//! (spec §6a):
//!
//! 1. every node predicts, updates with its own rows, forms its message and
//!    encodes it into a frame ([`wire::encode`] or [`wire::Signer::encode`]),
//!    which it hands to the air (its transmit slot);
//! 2. once every node has transmitted (the slot's deadline), the air applies
//!    the [`LinkModel`] to each (sender, receiver) pair: loss, delay by whole
//!    epochs, duplication, flipped bits; it hands every node the bytes that
//!    arrive by this epoch's deadline: this epoch's frames in time plus
//!    frames of earlier epochs that were late (those first, in order of
//!    sending);
//! 3. every node decodes each arrival with its own receiver, fuses its own
//!    message with the accepted ones and reports its estimate. A
//!    local-state node decodes only the frames of the neighbours it will
//!    use, found from the frames' first bytes ([`dgcc_core::wire::peek`]),
//!    and counts the others as skipped ([`NodeStats::skipped`]); the
//!    messages it uses are those of a decode of every frame
//!    ([`SwarmConfig::decode_all`]).
//!
//! A late frame has missed its epoch: when it arrives the receiver refuses
//! it as [`wire::WireError::Stale`] if a newer message of its sender has
//! been accepted, otherwise [`dgcc_core::Node::fuse`] refuses it as
//! [`dgcc_core::Rejection::Stale`]. Every drop is counted by the node that
//! sees it ([`NodeStats`]): wire rejections ([`wire::WireDrops`]), fusion
//! rejections ([`dgcc_core::Rejections`]), and neighbour messages of an
//! epoch that were not fused for any reason (`not_fused`, which includes
//! frames the link lost: a receiver cannot see those); the air keeps the
//! link's own account per receiver ([`LinkCounts`]).
//!
//! The deadline is logical (the air's slot), not a wall-clock timeout: a
//! wall clock would make the drops depend on the host's load, and the runs
//! would not be reproducible. The link's delay models lateness
//! deterministically instead. Channels carry only `Vec<u8>` frames between
//! nodes, so this is the same as a real broadcast medium with a TDMA epoch.
//!
//! [`run_in_memory`] is the reference path: the same nodes, in one thread,
//! messages passed as values; with [`LinkModel::perfect`] the framed swarm
//! reproduces it bit for bit (the wire round-trips a message exactly).
//!
//! Membership can change during a run ([`MemberEvent`], `membership`):
//! a UAV joins from a coarse start, leaves, or restarts with or without
//! its persisted replay state; an absent UAV has no rows, sends nothing,
//! is ranged by nobody and reports no estimate.
//!
//! Each node times its own work per epoch (predict to message and frame,
//! then decode to estimate; the waits on the air excluded) with
//! [`std::time::Instant`] ([`Timing`]).
//!
//! Modules: `plan` (the nodes' rows and start, cut from the engine's
//! [`crate::engine::Prepared`] and [`crate::engine::Start`]), `config`
//! ([`SwarmConfig`]), `error` ([`SwarmError`]), `memory` (the in-memory
//! path), `framed` (the node threads), `air` (the simulated medium and
//! clock), `membership` (joins, leaves, restarts), [`link`] (the link model), `stats` ([`NodeStats`],
//! [`LinkCounts`]), `timing` ([`Timing`]), `output` ([`EstimateRow`],
//! [`SwarmOutput`]), `csv` (`estimates.csv`, `drops.csv`), `accuracy`
//! ([`rms3d_per_uav`]), `cli` (`dgcc swarm`).
//!
//! [`HostNode`]: crate::dispatch::HostNode
//! [`wire::Receiver`]: dgcc_core::wire::Receiver
//! [`wire::Signer`]: dgcc_core::wire::Signer
//! [`wire::KeyTable`]: dgcc_core::wire::KeyTable
//! [`wire::encode`]: dgcc_core::wire::encode
//! [`wire::Signer::encode`]: dgcc_core::wire::Signer::encode
//! [`wire::WireError::Stale`]: dgcc_core::wire::WireError::Stale
//! [`wire::WireDrops`]: dgcc_core::wire::WireDrops

mod accuracy;
mod air;
mod cli;
mod config;
mod csv;
mod error;
mod framed;
pub mod link;
mod member;
mod membership;
mod memory;
mod output;
mod plan;
mod stats;
mod timing;

use dgcc_core::wire::WireScalar;

use crate::dataset::Dataset;
use crate::dispatch::MAX_LOCAL_UAVS;
use crate::dispatch_uavs;
use crate::engine::{EngineError, Mode};

pub use accuracy::rms3d_per_uav;
pub use cli::{Scalar, SwarmArgs, drops_table, run_cli, timing_table};
pub use config::{KeyMode, SwarmConfig, member_key};
pub use csv::{drops_csv, estimates_csv};
pub use error::SwarmError;
use framed::{framed, framed_global};
pub use link::{Fate, LinkModel};
use member::Local;
use membership::Schedule;
pub use membership::{COUNTER_BLOCK, Coarse, MemberEvent};
use memory::{memory, memory_global};
pub use output::{EstimateRow, SwarmOutput};
use plan::Plan;
pub use stats::{LinkCounts, NodeStats};
pub use timing::{Timing, TimingSummary};

/// Runs the swarm of `ds` over the wire in scalar type `T` (`f32` or `f64`).
pub fn run_swarm<T: WireScalar + Send>(
    ds: &Dataset,
    cfg: &SwarmConfig,
) -> Result<SwarmOutput, SwarmError> {
    config::check(ds, cfg)?;
    let plan = Plan::new(ds)?;
    let schedule = Schedule::new(ds, cfg, plan.epochs())?;
    let uavs = plan.uavs();
    if cfg.mode == Mode::Local {
        return framed::<T, MAX_LOCAL_UAVS, 6, Local<T>>(&plan, cfg, &schedule);
    }
    dispatch_uavs!(uavs, T, framed_global(&plan, cfg, &schedule); else Err(EngineError::GlobalModeUavs { uavs }.into()))
}

/// The reference path: the nodes of [`run_swarm`] in one thread, messages
/// passed as values, every message delivered (the link model and the keys
/// are ignored; no timing).
pub fn run_in_memory<T: WireScalar + Send>(
    ds: &Dataset,
    cfg: &SwarmConfig,
) -> Result<SwarmOutput, SwarmError> {
    config::check(ds, cfg)?;
    let plan = Plan::new(ds)?;
    let schedule = Schedule::new(ds, cfg, plan.epochs())?;
    let uavs = plan.uavs();
    if cfg.mode == Mode::Local {
        return memory::<T, 6, Local<T>>(&plan, cfg, &schedule);
    }
    dispatch_uavs!(uavs, T, memory_global(&plan, cfg, &schedule); else Err(EngineError::GlobalModeUavs { uavs }.into()))
}
