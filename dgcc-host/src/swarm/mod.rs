//! A swarm whose filters talk only through wire frames over a lossy link.
//!
//! [`run_swarm`] runs a dataset's swarm with one [`HostNode`] per UAV, each
//! on its own thread with its own rows, its own [`wire::Receiver`] and (when
//! frames are signed) its own [`wire::Signer`]. Nodes share no state: the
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
//!    message with the accepted ones and reports its estimate.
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
//! Each node times its own work per epoch (predict to message and frame,
//! then decode to estimate; the waits on the air excluded) with
//! [`std::time::Instant`] ([`Timing`]).

mod cli;
pub mod link;
mod plan;

use std::sync::mpsc;
use std::time::{Duration, Instant};

use dgcc_core::wire::{self, Auth, Key, Receiver, Signer, WireDrops, WireScalar};
use dgcc_core::{Algorithm, FuseOutcome, Kinematic, Real, Rejections, UpdateOutcome, UpdateReport};

use crate::dataset::{Dataset, DatasetError};
use crate::dispatch::{HostNode, STATIONS};
use crate::dispatch_uavs;
use crate::engine::{EngineError, ProcessedEpoch};

pub use cli::{Scalar, SwarmArgs, drops_table, run_cli, timing_table};
pub use link::{Fate, LinkModel};
use plan::{Plan, Rows};

/// How to run a swarm.
#[derive(Clone, Debug)]
pub struct SwarmConfig {
    /// Any cooperative algorithm (S-EKF does not fuse, so has nothing to send).
    pub algorithm: Algorithm,
    /// The link between every ordered pair of nodes.
    pub link: LinkModel,
    /// Sign frames with this per-swarm key (HMAC-SHA256-128 and counters).
    pub key: Option<[u8; wire::KEY_LEN]>,
    /// Nodes that hold a wrong key (only meaningful with `key`): they refuse
    /// everyone's frames and everyone refuses theirs.
    pub wrong_key: Vec<usize>,
}

impl Default for SwarmConfig {
    fn default() -> Self {
        SwarmConfig {
            algorithm: Algorithm::DgccAkf,
            link: LinkModel::perfect(),
            key: None,
            wrong_key: Vec::new(),
        }
    }
}

/// Errors of a swarm run.
#[derive(Debug, thiserror::Error)]
pub enum SwarmError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The dataset cannot be cut into the nodes' rows and start (the
    /// engine's error: the same as `dgcc run`'s).
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error("{0} does not fuse: a swarm over the wire needs a cooperative algorithm")]
    NotCooperative(&'static str),
    #[error("bad swarm configuration: {0}")]
    Config(String),
    #[error("uav {uav}, epoch {epoch}: {source}")]
    Filter {
        uav: usize,
        epoch: u32,
        source: dgcc_core::Error,
    },
    #[error("uav {uav}, epoch {epoch}: cannot encode its frame: {reason}")]
    Encode {
        uav: usize,
        epoch: u32,
        reason: String,
    },
    #[error("a swarm thread stopped: {0}")]
    Thread(String),
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

/// One row of `estimates.csv` (docs/formats.md), widened to `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateRow {
    pub algo: Algorithm,
    pub run: u32,
    pub epoch: u32,
    pub t_s: f64,
    pub uav: usize,
    pub state: Kinematic<f64>,
    pub pos_std_m: f64,
    pub sigma_ub_m: Option<f64>,
    pub sigma_uu_m: Option<f64>,
    pub lambda_ub: Option<f64>,
    pub lambda_uu: Option<f64>,
    /// The own 3x3 position block of P, `[ee, en, eu, nn, nu, uu]`, m^2.
    pub pos_cov_m2: [f64; 6],
}

/// What the link did on its way to one receiver (the air's account).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Frames the neighbours transmitted towards this receiver.
    pub offered: u32,
    /// Lost on the way.
    pub lost: u32,
    /// Arrived after their epoch's deadline (or would have, past the end).
    pub delayed: u32,
    /// Extra copies.
    pub duplicated: u32,
    /// Copies with flipped bits.
    pub corrupted: u32,
    /// Copies handed to the node (late ones included).
    pub delivered: u32,
    /// Late copies still in flight when the run ended.
    pub in_flight_at_end: u32,
}

/// One node's account of its run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodeStats {
    pub uav: usize,
    /// Processed epochs.
    pub epochs: u32,
    /// Frames this node transmitted.
    pub sent: u32,
    /// Epochs at which it had no message to send (posterior not SPD).
    pub no_message: u32,
    /// Frames its receiver accepted.
    pub accepted: u32,
    /// Frames its receiver refused, by reason.
    pub wire: WireDrops,
    /// Decoded messages its filter refused to fuse, by reason.
    pub fusion: Rejections,
    /// Neighbour messages of an epoch that were not fused, whatever the
    /// reason (lost, late, corrupted, refused): `(L - 1) epochs - fused`.
    pub not_fused: u32,
    /// Epochs whose local update was skipped.
    pub update_skipped: u32,
    /// Epochs whose fusion fell back to the local posterior.
    pub fusion_fallback: u32,
    /// The link's account towards this node (framed runs only).
    pub link: LinkCounts,
}

/// Per-epoch compute times of one node.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timing {
    pub uav: usize,
    /// One per processed epoch.
    pub samples: Vec<Duration>,
}

/// Quantiles of a set of epoch times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimingSummary {
    pub samples: usize,
    pub p50: Duration,
    pub p99: Duration,
    pub max: Duration,
    /// Epochs above the budget.
    pub over_budget: usize,
}

impl TimingSummary {
    /// Nearest-rank p50 / p99 and the maximum of `samples` (`None` if empty).
    pub fn of(samples: &[Duration], budget: Duration) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        let mut s = samples.to_vec();
        s.sort_unstable();
        let rank = |q: f64| s[((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1];
        Some(TimingSummary {
            samples: s.len(),
            p50: rank(0.50),
            p99: rank(0.99),
            max: s[s.len() - 1],
            over_budget: s.iter().filter(|d| **d > budget).count(),
        })
    }
}

/// The result of a swarm run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SwarmOutput {
    /// Sorted by (epoch, uav).
    pub estimates: Vec<EstimateRow>,
    /// Indexed by UAV.
    pub nodes: Vec<NodeStats>,
    /// Indexed by UAV.
    pub timing: Vec<Timing>,
}

/// Runs the swarm of `ds` over the wire in scalar type `T` (`f32` or `f64`).
pub fn run_swarm<T: WireScalar + Send>(
    ds: &Dataset,
    cfg: &SwarmConfig,
) -> Result<SwarmOutput, SwarmError> {
    check(ds, cfg)?;
    let plan = Plan::new(ds)?;
    let uavs = plan.uavs();
    dispatch_uavs!(uavs, T, framed(&plan, cfg); else Err(EngineError::Uavs(uavs).into()))
}

/// The reference path: the nodes of [`run_swarm`] in one thread, messages
/// passed as values, every message delivered (the link model and the keys
/// are ignored; no timing).
pub fn run_in_memory<T: WireScalar + Send>(
    ds: &Dataset,
    cfg: &SwarmConfig,
) -> Result<SwarmOutput, SwarmError> {
    check(ds, cfg)?;
    let plan = Plan::new(ds)?;
    let uavs = plan.uavs();
    dispatch_uavs!(uavs, T, memory(&plan, cfg); else Err(EngineError::Uavs(uavs).into()))
}

fn check(ds: &Dataset, cfg: &SwarmConfig) -> Result<(), SwarmError> {
    if !cfg.algorithm.variant().cooperative {
        return Err(SwarmError::NotCooperative(cfg.algorithm.name()));
    }
    cfg.link.validate().map_err(SwarmError::Config)?;
    if let Some(&w) = cfg.wrong_key.iter().find(|&&w| w >= ds.meta.uavs) {
        return Err(SwarmError::Config(format!(
            "wrong-key node {w} is not a UAV"
        )));
    }
    if !cfg.wrong_key.is_empty() && cfg.key.is_none() {
        return Err(SwarmError::Config("a wrong key needs a swarm key".into()));
    }
    Ok(())
}

/// The estimate row of node `node` after its epoch.
fn estimate_row<T: Real, const L: usize, const N: usize, const M: usize>(
    node: &HostNode<T, L, N, M>,
    epoch: u32,
    t_s: f64,
    update: &UpdateReport<T, L, STATIONS>,
) -> EstimateRow {
    let e = node.estimate();
    let f = |v: T| v.to_f64();
    EstimateRow {
        algo: node.algorithm(),
        run: 0,
        epoch,
        t_s,
        uav: node.id(),
        state: Kinematic {
            pos: e.state.pos.map(f),
            vel: e.state.vel.map(f),
        },
        pos_std_m: f(e.pos_std_m),
        sigma_ub_m: update.ub.map(|g| f(g.sigma_m)),
        sigma_uu_m: update.uu.map(|g| f(g.sigma_m)),
        lambda_ub: update.ub.and_then(|g| g.lambda).map(f),
        lambda_uu: update.uu.and_then(|g| g.lambda).map(f),
        pos_cov_m2: e.pos_cov_m2.map(f),
    }
}

/// Counts the fusion report into `stats`.
fn count_fusion<T: Real, const L: usize>(
    stats: &mut NodeStats,
    id: usize,
    report: &dgcc_core::FuseReport<T, L>,
) {
    let fused = (0..L)
        .filter(|&j| j != id && report.weights[j] > T::zero())
        .count();
    stats.not_fused += (L - 1 - fused) as u32;
    stats.fusion_merge(&report.rejected);
    if report.outcome == FuseOutcome::FusedNotPositiveDefinite {
        stats.fusion_fallback += 1;
    }
}

impl NodeStats {
    fn fusion_merge(&mut self, r: &Rejections) {
        let f = &mut self.fusion;
        f.unknown_sender = f.unknown_sender.saturating_add(r.unknown_sender);
        f.stale = f.stale.saturating_add(r.stale);
        f.future = f.future.saturating_add(r.future);
        f.duplicate = f.duplicate.saturating_add(r.duplicate);
        f.non_finite = f.non_finite.saturating_add(r.non_finite);
        f.not_positive_definite = f
            .not_positive_definite
            .saturating_add(r.not_positive_definite);
    }
}

// ------------------------------------------------------------- in memory

fn memory<T: WireScalar, const L: usize, const N: usize, const M: usize>(
    plan: &Plan,
    cfg: &SwarmConfig,
) -> Result<SwarmOutput, SwarmError> {
    let mut nodes = (0..L)
        .map(|id| plan.node::<T, L, N, M>(id, cfg.algorithm))
        .collect::<Result<Vec<_>, _>>()?;
    let rows: Vec<Rows<T>> = (0..L).map(|id| plan.rows(id)).collect();
    let mut stats: Vec<NodeStats> = (0..L)
        .map(|uav| NodeStats {
            uav,
            ..NodeStats::default()
        })
        .collect();
    let mut estimates = Vec::with_capacity(plan.epochs().len() * L);
    let mut reports = Vec::with_capacity(L);
    for (slot, &ProcessedEpoch { epoch, t_s }) in plan.epochs().iter().enumerate() {
        let filter = |uav, source| SwarmError::Filter { uav, epoch, source };
        reports.clear();
        let mut messages = Vec::with_capacity(L);
        for (id, node) in nodes.iter_mut().enumerate() {
            node.predict(epoch, T::lit(t_s))
                .map_err(|e| filter(id, e))?;
            let (uu, ub) = &rows[id][slot];
            let rep = node.update(uu, ub).map_err(|e| filter(id, e))?;
            stats[id].epochs += 1;
            stats[id].update_skipped += u32::from(rep.outcome != UpdateOutcome::Updated);
            reports.push(rep);
            match node.message() {
                Some(m) => {
                    messages.push(m);
                    stats[id].sent += 1;
                }
                None => stats[id].no_message += 1,
            }
        }
        for (id, node) in nodes.iter_mut().enumerate() {
            let fr = node.fuse(&messages).map_err(|e| filter(id, e))?;
            count_fusion(&mut stats[id], id, &fr);
            estimates.push(estimate_row(node, epoch, t_s, &reports[id]));
        }
    }
    Ok(SwarmOutput {
        estimates,
        nodes: stats,
        timing: (0..L)
            .map(|uav| Timing {
                uav,
                samples: Vec::new(),
            })
            .collect(),
    })
}

// ---------------------------------------------------------------- framed

/// A node's transmission in one slot.
enum Up {
    Frame {
        slot: usize,
        sender: usize,
        frame: Option<Vec<u8>>,
    },
    /// The node stopped (error or panic); the air stops the run.
    Failed,
}

/// What arrives at a node by the deadline of one slot.
struct Down {
    slot: usize,
    frames: Vec<Vec<u8>>,
}

/// Sends [`Up::Failed`] unless the node finished.
struct FailGuard {
    up: mpsc::Sender<Up>,
    done: bool,
}

impl Drop for FailGuard {
    fn drop(&mut self) {
        if !self.done {
            let _ = self.up.send(Up::Failed);
        }
    }
}

struct NodeResult {
    estimates: Vec<EstimateRow>,
    stats: NodeStats,
    timing: Timing,
}

fn node_key(cfg: &SwarmConfig, id: usize) -> Option<Key> {
    cfg.key.map(|mut k| {
        if cfg.wrong_key.contains(&id) {
            for b in k.iter_mut() {
                *b ^= 0xA5;
            }
        }
        Key::new(&k)
    })
}

/// One node's thread: its filter, its receiver, its signer, its rows.
fn node_thread<T: WireScalar, const L: usize, const N: usize, const M: usize>(
    id: usize,
    mut node: HostNode<T, L, N, M>,
    epochs: Vec<ProcessedEpoch>,
    rows: Rows<T>,
    key: Option<Key>,
    up: mpsc::Sender<Up>,
    down: mpsc::Receiver<Down>,
) -> Result<NodeResult, SwarmError> {
    let mut guard = FailGuard {
        up: up.clone(),
        done: false,
    };
    let auth = if key.is_some() {
        Auth::HmacSha256
    } else {
        Auth::None
    };
    let mut receiver: Receiver<L> = match &key {
        Some(k) => Receiver::with_key(k.clone()),
        None => Receiver::new(),
    };
    let mut signer = key.map(|k| Signer::new(k, 1));
    let mut buf = vec![0u8; wire::max_frame_len(T::BYTES, N, auth)];
    let mut stats = NodeStats {
        uav: id,
        ..NodeStats::default()
    };
    let mut estimates = Vec::with_capacity(epochs.len());
    let mut timing = Timing {
        uav: id,
        samples: Vec::with_capacity(epochs.len()),
    };
    let mut messages = Vec::with_capacity(2 * L);
    for (slot, &ProcessedEpoch { epoch, t_s }) in epochs.iter().enumerate() {
        let filter = |source| SwarmError::Filter {
            uav: id,
            epoch,
            source,
        };
        // Phase 1: predict, update, message, frame.
        let t0 = Instant::now();
        node.predict(epoch, T::lit(t_s)).map_err(filter)?;
        let (uu, ub) = &rows[slot];
        let update = node.update(uu, ub).map_err(filter)?;
        let own = node.message();
        let frame = match &own {
            None => None,
            Some(m) => {
                let len = match &mut signer {
                    Some(s) => s.encode(m, &mut buf),
                    None => wire::encode(m, &mut buf),
                }
                .map_err(|e| SwarmError::Encode {
                    uav: id,
                    epoch,
                    reason: format!("{e:?}"),
                })?;
                Some(buf[..len].to_vec())
            }
        };
        let phase1 = t0.elapsed();
        stats.epochs += 1;
        stats.update_skipped += u32::from(update.outcome != UpdateOutcome::Updated);
        if frame.is_some() {
            stats.sent += 1;
        } else {
            stats.no_message += 1;
        }
        up.send(Up::Frame {
            slot,
            sender: id,
            frame,
        })
        .map_err(|_| SwarmError::Thread(format!("uav {id}: the air is gone")))?;

        // The deadline: what the air hands over for this slot.
        let arrived = down
            .recv()
            .map_err(|_| SwarmError::Thread(format!("uav {id}: the air is gone")))?;
        if arrived.slot != slot {
            return Err(SwarmError::Thread(format!(
                "uav {id}: slot {} delivered at slot {slot}",
                arrived.slot
            )));
        }

        // Phase 2: decode, fuse, estimate.
        let t1 = Instant::now();
        messages.clear();
        messages.extend(own);
        for f in &arrived.frames {
            if let Ok(m) = receiver.receive::<T, N>(f) {
                messages.push(m);
            }
        }
        let fused = node.fuse(&messages).map_err(filter)?;
        let row = estimate_row(&node, epoch, t_s, &update);
        timing.samples.push(phase1 + t1.elapsed());
        count_fusion(&mut stats, id, &fused);
        estimates.push(row);
    }
    stats.wire = *receiver.drops();
    stats.accepted = receiver.accepted();
    guard.done = true;
    Ok(NodeResult {
        estimates,
        stats,
        timing,
    })
}

struct InFlight {
    receiver: usize,
    sent_slot: usize,
    sender: usize,
    copy: usize,
    bytes: Vec<u8>,
}

/// The medium and the clock: collects a slot's frames, applies the link,
/// delivers what arrives by the slot's deadline.
fn air(
    epochs: &[ProcessedEpoch],
    l: usize,
    link: &LinkModel,
    up: mpsc::Receiver<Up>,
    downs: Vec<mpsc::Sender<Down>>,
) -> Result<Vec<LinkCounts>, SwarmError> {
    let mut counts = vec![LinkCounts::default(); l];
    let mut pending: std::collections::BTreeMap<usize, Vec<InFlight>> = Default::default();
    let gone = || SwarmError::Thread("a node stopped".into());
    for (slot, &ProcessedEpoch { epoch, .. }) in epochs.iter().enumerate() {
        let mut frames: Vec<Option<Vec<u8>>> = vec![None; l];
        for _ in 0..l {
            match up.recv() {
                Ok(Up::Frame {
                    slot: s,
                    sender,
                    frame,
                }) if s == slot && sender < l => frames[sender] = frame,
                _ => return Err(gone()),
            }
        }
        for (sender, frame) in frames.iter().enumerate() {
            let Some(frame) = frame else { continue };
            for (receiver, c) in counts.iter_mut().enumerate() {
                if receiver == sender {
                    continue;
                }
                c.offered += 1;
                let fate = link.fate(epoch, sender, receiver, frame.len());
                if fate.lost {
                    c.lost += 1;
                    continue;
                }
                c.delayed += u32::from(fate.delay > 0);
                c.duplicated += fate.copies.len() as u32 - 1;
                for copy in 0..fate.copies.len() {
                    c.corrupted += u32::from(!fate.copies[copy].is_empty());
                    pending
                        .entry(slot + fate.delay as usize)
                        .or_default()
                        .push(InFlight {
                            receiver,
                            sent_slot: slot,
                            sender,
                            copy,
                            bytes: fate.apply(copy, frame),
                        });
                }
            }
        }
        let mut now = pending.remove(&slot).unwrap_or_default();
        now.sort_by_key(|f| (f.receiver, f.sent_slot, f.sender, f.copy));
        let mut per: Vec<Vec<Vec<u8>>> = vec![Vec::new(); l];
        for f in now {
            counts[f.receiver].delivered += 1;
            per[f.receiver].push(f.bytes);
        }
        for (down, frames) in downs.iter().zip(per) {
            down.send(Down { slot, frames }).map_err(|_| gone())?;
        }
    }
    for f in pending.values().flatten() {
        counts[f.receiver].in_flight_at_end += 1;
    }
    Ok(counts)
}

fn framed<T: WireScalar + Send, const L: usize, const N: usize, const M: usize>(
    plan: &Plan,
    cfg: &SwarmConfig,
) -> Result<SwarmOutput, SwarmError> {
    // Everything a node gets is built before its thread starts and moved in.
    let mut inputs = Vec::with_capacity(L);
    for id in 0..L {
        let node = plan.node::<T, L, N, M>(id, cfg.algorithm)?;
        inputs.push((node, plan.rows::<T>(id), node_key(cfg, id)));
    }
    std::thread::scope(|s| {
        let (up_tx, up_rx) = mpsc::channel();
        let mut downs = Vec::with_capacity(L);
        let mut handles = Vec::with_capacity(L);
        for (id, (node, rows, key)) in inputs.into_iter().enumerate() {
            let (down_tx, down_rx) = mpsc::channel();
            downs.push(down_tx);
            let up = up_tx.clone();
            let epochs = plan.epochs().to_vec();
            let h = std::thread::Builder::new()
                .name(format!("uav{id}"))
                .stack_size(8 << 20)
                .spawn_scoped(s, move || {
                    node_thread::<T, L, N, M>(id, node, epochs, rows, key, up, down_rx)
                })
                .map_err(|e| SwarmError::Thread(e.to_string()))?;
            handles.push(h);
        }
        drop(up_tx);
        let link = cfg.link;
        let epochs = plan.epochs();
        let air = s.spawn(move || air(epochs, L, &link, up_rx, downs));
        let mut results = Vec::with_capacity(L);
        let mut first_err: Option<SwarmError> = None;
        for h in handles {
            match h.join() {
                Ok(Ok(r)) => results.push(r),
                Ok(Err(e)) => {
                    // A node's own failure beats the others' "air is gone".
                    if first_err
                        .as_ref()
                        .is_none_or(|f| matches!(f, SwarmError::Thread(_)))
                    {
                        first_err = Some(e);
                    }
                }
                Err(_) => {
                    first_err.get_or_insert(SwarmError::Thread("a node panicked".into()));
                }
            }
        }
        let counts = match air.join() {
            Ok(Ok(c)) => c,
            Ok(Err(e)) => return Err(first_err.unwrap_or(e)),
            Err(_) => return Err(SwarmError::Thread("the air panicked".into())),
        };
        if let Some(e) = first_err {
            return Err(e);
        }
        let mut out = SwarmOutput::default();
        let n = plan.epochs().len();
        out.estimates.reserve(n * L);
        for slot in 0..n {
            for r in &results {
                out.estimates.push(r.estimates[slot]);
            }
        }
        for (r, c) in results.into_iter().zip(counts) {
            let mut stats = r.stats;
            stats.link = c;
            out.nodes.push(stats);
            out.timing.push(r.timing);
        }
        Ok(out)
    })
}

// ---------------------------------------------------------------- output

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or(String::new(), |v| format!("{v:.prec$}"))
}

/// `estimates.csv` of docs/formats.md (the header and covariance fields of
/// `dgcc run`'s, [`crate::montecarlo::ESTIMATES_HEADER`]).
pub fn estimates_csv(rows: &[EstimateRow]) -> String {
    let mut s = String::from(crate::montecarlo::ESTIMATES_HEADER);
    s.push('\n');
    use std::fmt::Write as _;
    for r in rows {
        let (p, v) = (r.state.pos, r.state.vel);
        let _ = writeln!(
            s,
            "{},{},{},{:.6},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{}{}",
            r.algo.name(),
            r.run,
            r.epoch,
            r.t_s,
            r.uav,
            p[0],
            p[1],
            p[2],
            v[0],
            v[1],
            v[2],
            r.pos_std_m,
            opt(r.sigma_ub_m, 6),
            opt(r.sigma_uu_m, 6),
            opt(r.lambda_ub, 9),
            opt(r.lambda_uu, 9),
            crate::montecarlo::cov_fields(&r.pos_cov_m2),
        );
    }
    s
}

/// `drops.csv`: one row per node, every counter of [`NodeStats`].
pub fn drops_csv(nodes: &[NodeStats]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from(
        "uav,epochs,sent,no_message,accepted,not_fused,update_skipped,fusion_fallback,\
link_offered,link_lost,link_delayed,link_duplicated,link_corrupted,link_delivered,link_in_flight_at_end,\
wire_bad_framing,wire_bad_crc,wire_wrong_format,wire_wrong_dimension,wire_bad_tag,wire_unknown_sender,\
wire_replayed,wire_non_finite,wire_not_positive_definite,wire_stale,wire_duplicate,\
fuse_unknown_sender,fuse_stale,fuse_future,fuse_duplicate,fuse_non_finite,fuse_not_positive_definite\n",
    );
    for n in nodes {
        let (l, w, f) = (&n.link, &n.wire, &n.fusion);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            n.uav,
            n.epochs,
            n.sent,
            n.no_message,
            n.accepted,
            n.not_fused,
            n.update_skipped,
            n.fusion_fallback,
            l.offered,
            l.lost,
            l.delayed,
            l.duplicated,
            l.corrupted,
            l.delivered,
            l.in_flight_at_end,
            w.bad_framing,
            w.bad_crc,
            w.wrong_format,
            w.wrong_dimension,
            w.bad_tag,
            w.unknown_sender,
            w.replayed,
            w.non_finite,
            w.not_positive_definite,
            w.stale,
            w.duplicate,
            f.unknown_sender,
            f.stale,
            f.future,
            f.duplicate,
            f.non_finite,
            f.not_positive_definite,
        );
    }
    s
}

/// Per UAV, the 3D position RMS against `truth` over the estimates at
/// epochs `>= from_epoch` (`None` for a UAV without matched epochs).
pub fn rms3d_per_uav(
    estimates: &[EstimateRow],
    truth: &[crate::dataset::TruthRow],
    uavs: usize,
    from_epoch: u32,
) -> Vec<Option<f64>> {
    let t: std::collections::HashMap<(u32, usize), [f64; 3]> = truth
        .iter()
        .map(|r| ((r.epoch, r.uav), r.state.pos))
        .collect();
    let mut sum = vec![(0.0f64, 0usize); uavs];
    for e in estimates.iter().filter(|e| e.epoch >= from_epoch) {
        if let (Some(p), Some(acc)) = (t.get(&(e.epoch, e.uav)), sum.get_mut(e.uav)) {
            let d2: f64 = (0..3).map(|a| (e.state.pos[a] - p[a]).powi(2)).sum();
            acc.0 += d2;
            acc.1 += 1;
        }
    }
    sum.into_iter()
        .map(|(s, n)| (n > 0).then(|| (s / n as f64).sqrt()))
        .collect()
}
