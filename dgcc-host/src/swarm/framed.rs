//! The framed path ([`super::run_swarm`]): one thread per node, its own
//! rows, receiver and signer, exchanging only wire frames through the air
//! thread ([`super::air`]).

use std::sync::mpsc;
use std::time::Instant;

use dgcc_core::UpdateOutcome;
use dgcc_core::wire::{self, Auth, Key, Receiver, Signer, WireScalar};

use super::air::{Down, Up, air};
use super::output::estimate_row;
use super::plan::{Plan, Rows};
use super::stats::count_fusion;
use super::{EstimateRow, NodeStats, SwarmConfig, SwarmError, SwarmOutput, Timing};
use crate::dispatch::HostNode;
use crate::engine::ProcessedEpoch;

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

/// What a node thread hands back when the run ends.
struct NodeResult {
    estimates: Vec<EstimateRow>,
    stats: NodeStats,
    timing: Timing,
}

/// Node `id`'s key: the swarm key (every byte XORed with 0xA5 for a
/// wrong-key node); `None` when frames are not signed.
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

/// Runs `plan` with one thread per node and the air thread; the estimates
/// come back sorted by (epoch, uav).
pub(super) fn framed<T: WireScalar + Send, const L: usize, const N: usize, const M: usize>(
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
