//! The framed path ([`super::run_swarm`]): one thread per node, its own
//! rows, receiver and signer, exchanging only wire frames through the air
//! thread ([`super::air`]).

use std::sync::mpsc;
use std::time::Instant;

use dgcc_core::wire::{
    self, Auth, Key, KeyError, KeyTable, KeyedReceiver, Receiver, Signer, WireDrops, WireError,
    WireScalar,
};
use dgcc_core::{Message, UpdateOutcome};

use super::air::{Down, Up, air};
use super::config::member_key;
use super::output::estimate_row;
use super::plan::{Plan, Rows};
use super::stats::count_fusion;
use super::{EstimateRow, KeyMode, NodeStats, SwarmConfig, SwarmError, SwarmOutput, Timing};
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

/// A node's receiving end: one swarm key (or none), or a table of
/// per-member keys (per-sender keys, or any key rotation).
enum Rx<const L: usize> {
    Shared(Receiver<L>),
    Table(KeyedReceiver<L, 2>),
}

impl<const L: usize> Rx<L> {
    fn receive<T: WireScalar, const N: usize>(
        &mut self,
        frame: &[u8],
    ) -> Result<Message<T, N>, WireError> {
        match self {
            Rx::Shared(r) => r.receive(frame),
            Rx::Table(r) => r.receive(frame),
        }
    }

    fn drops(&self) -> WireDrops {
        match self {
            Rx::Shared(r) => *r.drops(),
            Rx::Table(r) => *r.drops(),
        }
    }

    fn accepted(&self) -> u32 {
        match self {
            Rx::Shared(r) => r.accepted(),
            Rx::Table(r) => r.accepted(),
        }
    }

    /// Retires key id 0 of every member (no-op without a table).
    fn retire_first_keys(&mut self) -> Result<(), KeyError> {
        if let Rx::Table(r) = self {
            for s in 0..L {
                r.keys_mut().retire(s as u8, 0)?;
            }
        }
        Ok(())
    }
}

/// What node `id` signs and verifies with, built before its thread starts.
struct NodeKeys<const L: usize> {
    rx: Rx<L>,
    /// Its signer, if frames are signed.
    signer: Option<Signer>,
    /// Its key id 1, to rotate to at [`SwarmConfig::rotate_at`].
    next: Option<Key>,
}

/// Node `id`'s keys. Its master is the configured key (every byte XORed
/// with 0xA5 for a wrong-key node); it signs with its key id 0 of
/// [`member_key`] and, with per-sender keys or a rotation, verifies with a
/// table holding every member's key 0 (and key 1 when rotating).
fn node_keys<const L: usize>(cfg: &SwarmConfig, id: usize) -> Result<NodeKeys<L>, SwarmError> {
    let Some(mut master) = cfg.key else {
        return Ok(NodeKeys {
            rx: Rx::Shared(Receiver::new()),
            signer: None,
            next: None,
        });
    };
    if cfg.wrong_key.contains(&id) {
        for b in master.iter_mut() {
            *b ^= 0xA5;
        }
    }
    let key =
        |member: usize, key_id| Key::new(&member_key(&master, cfg.keys, member as u8, key_id));
    let rotating = cfg.rotate_at.is_some();
    let rx = if cfg.keys == KeyMode::Swarm && !rotating {
        Rx::Shared(Receiver::with_key(key(0, 0)))
    } else {
        let mut table = KeyTable::new();
        for member in 0..L {
            for key_id in 0..=u8::from(rotating) {
                table
                    .install(member as u8, key_id, key(member, key_id))
                    .map_err(|source| SwarmError::Key {
                        uav: id,
                        what: "install",
                        source,
                    })?;
            }
        }
        Rx::Table(Receiver::with_keys(table))
    };
    Ok(NodeKeys {
        rx,
        signer: Some(Signer::new(key(id, 0), 1)),
        next: rotating.then(|| key(id, 1)),
    })
}

/// One node's thread: its filter, its receiver, its signer, its rows.
fn node_thread<T: WireScalar, const L: usize, const N: usize, const M: usize>(
    id: usize,
    mut node: HostNode<T, L, N, M>,
    epochs: Vec<ProcessedEpoch>,
    rows: Rows<T>,
    keys: NodeKeys<L>,
    cfg: &SwarmConfig,
    up: mpsc::Sender<Up>,
    down: mpsc::Receiver<Down>,
) -> Result<NodeResult, SwarmError> {
    let mut guard = FailGuard {
        up: up.clone(),
        done: false,
    };
    let NodeKeys {
        rx: mut receiver,
        mut signer,
        mut next,
    } = keys;
    let auth = if signer.is_some() {
        Auth::HmacSha256
    } else {
        Auth::None
    };
    // Impostor: its frames claim another member's id.
    let claim = cfg
        .impersonate
        .iter()
        .find(|&&(c, _)| c == id)
        .map(|&(_, v)| v as u8);
    let rotate_at = cfg.rotate_at;
    let retire_at = rotate_at.map(|r| r.saturating_add(cfg.retire_after));
    let mut retired = false;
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
        // Key management, outside the timed phases: switch to key 1, retire
        // every member's key 0.
        if rotate_at.is_some_and(|r| epoch >= r)
            && let (Some(s), Some(k)) = (&mut signer, next.take())
        {
            s.rotate(k, 1).map_err(|source| SwarmError::Key {
                uav: id,
                what: "rotation",
                source,
            })?;
        }
        if !retired && retire_at.is_some_and(|r| epoch >= r) {
            receiver
                .retire_first_keys()
                .map_err(|source| SwarmError::Key {
                    uav: id,
                    what: "retirement",
                    source,
                })?;
            retired = true;
        }
        // Phase 1: predict, update, message, frame.
        let t0 = Instant::now();
        node.predict(epoch, T::lit(t_s)).map_err(filter)?;
        let (uu, ub) = &rows[slot];
        let update = node.update(uu, ub).map_err(filter)?;
        let own = node.message();
        let frame = match &own {
            None => None,
            Some(m) => {
                let forged;
                let sent = match claim {
                    Some(v) => {
                        forged = Message { sender: v, ..*m };
                        &forged
                    }
                    None => m,
                };
                let len = match &mut signer {
                    Some(s) => s.encode(sent, &mut buf),
                    None => wire::encode(sent, &mut buf),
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
    stats.wire = receiver.drops();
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
        inputs.push((node, plan.rows::<T>(id), node_keys::<L>(cfg, id)?));
    }
    std::thread::scope(|s| {
        let (up_tx, up_rx) = mpsc::channel();
        let mut downs = Vec::with_capacity(L);
        let mut handles = Vec::with_capacity(L);
        for (id, (node, rows, keys)) in inputs.into_iter().enumerate() {
            let (down_tx, down_rx) = mpsc::channel();
            downs.push(down_tx);
            let up = up_tx.clone();
            let epochs = plan.epochs().to_vec();
            let h = std::thread::Builder::new()
                .name(format!("uav{id}"))
                .stack_size(8 << 20)
                .spawn_scoped(s, move || {
                    node_thread::<T, L, N, M>(id, node, epochs, rows, keys, cfg, up, down_rx)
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
