//! The framed path ([`super::run_swarm`]): one thread per node, its own
//! rows, receiver and signer, exchanging only wire frames through the air
//! thread ([`super::air`]).

use std::sync::mpsc;
use std::time::Instant;

use dgcc_core::Message;
use dgcc_core::wire::{
    self, Auth, Key, KeyError, KeyTable, KeyedReceiver, Receiver, Signer, WireDrops, WireError,
    WireScalar,
};

use super::air::{Down, Up, air};
use super::config::member_key;
use super::member::{Global, Member, Nearest};
use super::membership::Schedule;
use super::plan::{Plan, Rows};
use super::stats::count_fusion;
use super::{EstimateRow, KeyMode, NodeStats, SwarmConfig, SwarmError, SwarmOutput, Timing};
use crate::engine::{ProcessedEpoch, distance2, nearer};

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
    /// Per slot; `None` while the node is absent.
    estimates: Vec<Option<EstimateRow>>,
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

    fn last_counter(&self, sender: u8) -> Option<u64> {
        match self {
            Rx::Shared(r) => r.last_counter(sender),
            Rx::Table(r) => r.last_counter(sender),
        }
    }

    fn set_counter_floor(&mut self, sender: u8, floor: u64) {
        match self {
            Rx::Shared(r) => r.set_counter_floor(sender, floor),
            Rx::Table(r) => r.set_counter_floor(sender, floor),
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
/// [`member_key`] from counter `first_counter` and, with per-sender keys
/// or a rotation, verifies with a table holding every member's key 0 (and
/// key 1 when rotating).
fn node_keys<const L: usize>(
    cfg: &SwarmConfig,
    id: usize,
    first_counter: u64,
) -> Result<NodeKeys<L>, SwarmError> {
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
        signer: Some(Signer::new(key(id, 0), first_counter)),
        next: rotating.then(|| key(id, 1)),
    })
}

/// What a node thread works with besides its own filter, rows and keys.
struct Shared<'a> {
    plan: &'a Plan,
    cfg: &'a SwarmConfig,
    schedule: &'a Schedule,
}

/// Node `id`'s keys after a restart: new ones, with the replay state of
/// `old` carried over when it `persisted` (the signer resumes above its
/// counter, the receiver restores its floors; `super::membership`).
fn restarted_keys<const L: usize>(
    cfg: &SwarmConfig,
    id: usize,
    old: &NodeKeys<L>,
    persisted: bool,
) -> Result<NodeKeys<L>, SwarmError> {
    if !persisted {
        return node_keys(cfg, id, 1);
    }
    let next = old.signer.as_ref().map_or(1, Signer::next_counter);
    let mut keys = node_keys(cfg, id, Schedule::resume_counter(next))?;
    for s in 0..L {
        if let Some(last) = old.rx.last_counter(s as u8) {
            keys.rx
                .set_counter_floor(s as u8, Schedule::restored_floor(last));
        }
    }
    Ok(keys)
}

/// One node's thread: its filter, its receiver, its signer, its rows.
/// `L` is the receivers' sender capacity (at least the swarm's size), `N`
/// the messages' dimension.
#[allow(clippy::too_many_arguments)]
fn node_thread<T: WireScalar, const L: usize, const N: usize, Mb: Member<T, N>>(
    id: usize,
    mut node: Mb,
    epochs: Vec<ProcessedEpoch>,
    rows: Rows<T>,
    mut keys: NodeKeys<L>,
    shared: Shared<'_>,
    up: mpsc::Sender<Up>,
    down: mpsc::Receiver<Down>,
) -> Result<NodeResult, SwarmError> {
    let Shared {
        plan,
        cfg,
        schedule,
    } = shared;
    let uavs = plan.uavs();
    let mut guard = FailGuard {
        up: up.clone(),
        done: false,
    };
    let auth = if keys.signer.is_some() {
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
    let mut messages = Vec::with_capacity(2 * uavs);
    let mut work = NearestWork::default();
    // Receiver drops and acceptances of the nodes before a restart.
    let mut wire_before = WireDrops::ZERO;
    let mut accepted_before = 0u32;
    for (slot, &ProcessedEpoch { epoch, t_s }) in epochs.iter().enumerate() {
        let filter = |source| SwarmError::Filter {
            uav: id,
            epoch,
            source,
        };
        // Membership: a (re)start from the coarse start, an absent slot.
        if let Some(start) = schedule.start(id, slot) {
            let c = schedule.coarse;
            let sigma = Some((c.pos_std_m, c.vel_std_m_s));
            node = Mb::build(plan, cfg, id, slot, &start.states, sigma)?;
            if let Some(persisted) = start.restart {
                let new = restarted_keys::<L>(cfg, id, &keys, persisted)?;
                wire_before = add_drops(&wire_before, &keys.rx.drops());
                accepted_before = accepted_before.saturating_add(keys.rx.accepted());
                keys = new;
                retired = false;
            }
        }
        if !schedule.present(id, slot) {
            up.send(Up::Frame {
                slot,
                sender: id,
                frame: None,
            })
            .map_err(|_| SwarmError::Thread(format!("uav {id}: the air is gone")))?;
            down.recv()
                .map_err(|_| SwarmError::Thread(format!("uav {id}: the air is gone")))?;
            estimates.push(None);
            continue;
        }
        let NodeKeys {
            rx: receiver,
            signer,
            next,
        } = &mut keys;
        // Key management, outside the timed phases: switch to key 1, retire
        // every member's key 0.
        if rotate_at.is_some_and(|r| epoch >= r)
            && let (Some(s), Some(k)) = (signer.as_mut(), next.take())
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
        let updated = node.update(uu, ub).map_err(filter)?;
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
                let len = match signer {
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
        stats.update_skipped += u32::from(!updated);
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

        // Phase 2: decode (every frame, or only the nearest neighbours'
        // of a local node when more frames arrived than it uses: with at
        // most that many there is nothing to skip), fuse, estimate.
        let t1 = Instant::now();
        messages.clear();
        messages.extend(own);
        let nearest = node
            .nearest()
            .filter(|n| !cfg.decode_all && arrived.frames.len() > n.keep);
        let decoded = match nearest {
            Some(near) => {
                let (decoded, skipped) =
                    receive_nearest(receiver, &arrived.frames, &near, &mut work, &mut messages);
                stats.skipped = stats.skipped.saturating_add(skipped);
                decoded
            }
            None => {
                for f in &arrived.frames {
                    if let Ok(m) = receiver.receive::<T, N>(f) {
                        messages.push(m);
                    }
                }
                arrived.frames.len() as u32
            }
        };
        stats.max_decoded = stats.max_decoded.max(decoded);
        let fused = node.fuse(&messages).map_err(filter)?;
        let row = node.row(epoch, t_s);
        timing.samples.push(phase1 + t1.elapsed());
        count_fusion(&mut stats, uavs, &fused);
        estimates.push(row);
    }
    stats.wire = add_drops(&wire_before, &keys.rx.drops());
    stats.accepted = accepted_before.saturating_add(keys.rx.accepted());
    guard.done = true;
    Ok(NodeResult {
        estimates,
        stats,
        timing,
    })
}

/// A frame of the epoch that [`receive_nearest`] may decode: its index in
/// the arrivals, its claimed sender and its squared distance from the
/// node, m^2, all as its first bytes say ([`wire::peek`]).
struct Candidate<T> {
    at: usize,
    sender: u8,
    d2: T,
}

/// A candidate's decode: not decoded yet (`None`), or the message the
/// receiver accepted (`Some(None)` when it refused the frame).
type Outcome<T, const N: usize> = Option<Option<Message<T, N>>>;

/// The buffers of [`receive_nearest`], kept from epoch to epoch.
struct NearestWork<T, const N: usize> {
    /// In order of arrival.
    candidates: Vec<Candidate<T>>,
    /// Per candidate, in the same order.
    outcome: Vec<Outcome<T, N>>,
    /// Candidate indices, nearest first.
    order: Vec<usize>,
    /// Candidates per claimed sender.
    per_sender: Vec<u8>,
}

impl<T, const N: usize> Default for NearestWork<T, N> {
    fn default() -> Self {
        NearestWork {
            candidates: Vec::new(),
            outcome: Vec::new(),
            order: Vec::new(),
            per_sender: vec![0; 256],
        }
    }
}

/// Phase 2's decode for a node that uses only the nearest messages of its
/// epoch ([`Member::nearest`], local mode), when more frames arrived than
/// it uses (`near.keep`; with fewer, every frame is decoded, as there is
/// nothing to skip): it pushes onto `messages`
/// exactly the messages that [`crate::engine::nearest_neighbours`] picks
/// from a decode of every frame, nearest first, decoding as few frames as
/// it can. Returns (frames decoded, frames skipped). The first bytes of
/// every frame are read ([`wire::peek`]: sender, epoch, position; COBS
/// undone that far only) and
///
/// * a frame whose first bytes do not read as a frame of this kind is
///   decoded (it is refused, counted by reason; accepted, it is kept as a
///   candidate all the same);
/// * a frame claiming the node's own id or another epoch is skipped (the
///   node would not use it);
/// * the others, the candidates, are decoded nearest first by their peeked
///   position (ties in order of arrival) until `near.keep` are accepted,
///   each after any candidate that arrived before it claiming the same
///   sender (so that the receiver's per-sender replay and epoch tables see
///   them in order of arrival, as in a decode of every frame); the rest
///   are skipped.
///
/// A peek is a hint: what is used is what the receiver accepted, so an
/// accepted frame's sender, epoch and position are the peeked ones, and a
/// frame whose peek lied is refused by the decode and its place goes to
/// the next. The receiver sees only the frames decoded: its tables do not
/// advance on skipped frames. For a sender whose counter and epoch only
/// increase (every honest member, a restart with its persisted counters)
/// that changes no verdict on its later frames; for one whose counter went
/// back (a reboot without them, a member posing as another under one swarm
/// key) a node that skipped its frames can accept one that a node
/// decoding everything would refuse as replayed.
fn receive_nearest<T: WireScalar, const L: usize, const N: usize>(
    receiver: &mut Rx<L>,
    frames: &[Vec<u8>],
    near: &Nearest<T>,
    work: &mut NearestWork<T, N>,
    messages: &mut Vec<Message<T, N>>,
) -> (u32, u32) {
    let NearestWork {
        candidates,
        outcome,
        order,
        per_sender,
    } = work;
    candidates.clear();
    outcome.clear();
    per_sender.fill(0);
    let (mut decoded, mut skipped) = (0u32, 0u32);
    for (at, f) in frames.iter().enumerate() {
        let (sender, epoch, pos, done) = match wire::peek::<T, 3>(f) {
            Some(h) if usize::from(h.n) == N => (h.sender, h.epoch, h.x, None),
            _ => {
                decoded += 1;
                match receiver.receive::<T, N>(f) {
                    Ok(m) if N >= 3 => (m.sender, m.epoch, [m.x[0], m.x[1], m.x[2]], Some(m)),
                    _ => continue,
                }
            }
        };
        if sender == near.id || epoch != near.epoch {
            skipped += u32::from(done.is_none());
            continue;
        }
        per_sender[usize::from(sender)] = per_sender[usize::from(sender)].saturating_add(1);
        candidates.push(Candidate {
            at,
            sender,
            d2: distance2(&near.pos, &pos),
        });
        outcome.push(done.map(Some));
    }
    order.clear();
    order.extend(0..candidates.len());
    // A stable sort: equal distances keep the order of arrival.
    order.sort_by(|&a, &b| nearer(candidates[a].d2, candidates[b].d2));
    let mut decode = |i: usize, outcome: &mut Vec<Outcome<T, N>>| {
        if outcome[i].is_none() {
            decoded += 1;
            outcome[i] = Some(receiver.receive::<T, N>(&frames[candidates[i].at]).ok());
        }
    };
    let mut kept = 0;
    for &i in order.iter() {
        if kept == near.keep {
            break;
        }
        let s = candidates[i].sender;
        if per_sender[usize::from(s)] > 1 {
            for (j, c) in candidates.iter().enumerate().take(i) {
                if c.sender == s {
                    decode(j, outcome);
                }
            }
        }
        decode(i, outcome);
        if let Some(Some(m)) = outcome[i] {
            messages.push(m);
            kept += 1;
        }
    }
    skipped += outcome.iter().filter(|o| o.is_none()).count() as u32;
    (decoded, skipped)
}

/// The global-state swarm ([`framed`] with [`Global`] nodes).
pub(super) fn framed_global<
    T: WireScalar + Send,
    const L: usize,
    const N: usize,
    const M: usize,
>(
    plan: &Plan,
    cfg: &SwarmConfig,
    schedule: &Schedule,
) -> Result<SwarmOutput, SwarmError> {
    framed::<T, L, N, Global<T, L, N, M>>(plan, cfg, schedule)
}

/// Runs `plan` with one thread per node and the air thread; the estimates
/// come back sorted by (epoch, uav). `L` is the receivers' sender capacity
/// (at least the swarm's size), `N` the messages' dimension.
pub(super) fn framed<T: WireScalar + Send, const L: usize, const N: usize, Mb: Member<T, N>>(
    plan: &Plan,
    cfg: &SwarmConfig,
    schedule: &Schedule,
) -> Result<SwarmOutput, SwarmError> {
    let uavs = plan.uavs();
    if uavs > L {
        return Err(SwarmError::Config(format!(
            "{uavs} UAVs, but the receivers hold {L} senders"
        )));
    }
    // Everything a node gets is built before its thread starts and moved in.
    let mut inputs = Vec::with_capacity(uavs);
    for id in 0..uavs {
        let node = Mb::build(plan, cfg, id, 0, &plan.start.states, None)?;
        inputs.push((
            node,
            plan.rows::<T>(id, schedule),
            node_keys::<L>(cfg, id, 1)?,
        ));
    }
    std::thread::scope(|s| {
        let (up_tx, up_rx) = mpsc::channel();
        let mut downs = Vec::with_capacity(uavs);
        let mut handles = Vec::with_capacity(uavs);
        for (id, (node, rows, keys)) in inputs.into_iter().enumerate() {
            let (down_tx, down_rx) = mpsc::channel();
            downs.push(down_tx);
            let up = up_tx.clone();
            let epochs = plan.epochs().to_vec();
            let h = std::thread::Builder::new()
                .name(format!("uav{id}"))
                .stack_size(8 << 20)
                .spawn_scoped(s, move || {
                    let shared = Shared {
                        plan,
                        cfg,
                        schedule,
                    };
                    node_thread::<T, L, N, Mb>(id, node, epochs, rows, keys, shared, up, down_rx)
                })
                .map_err(|e| SwarmError::Thread(e.to_string()))?;
            handles.push(h);
        }
        drop(up_tx);
        let link = cfg.link;
        let epochs = plan.epochs();
        let air = s.spawn(move || air(epochs, uavs, &link, up_rx, downs));
        let mut results = Vec::with_capacity(uavs);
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
        out.estimates.reserve(n * uavs);
        for slot in 0..n {
            for r in &results {
                out.estimates.extend(r.estimates[slot]);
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

/// The sum of two drop counts, reason by reason (saturating).
fn add_drops(a: &WireDrops, b: &WireDrops) -> WireDrops {
    WireDrops {
        bad_framing: a.bad_framing.saturating_add(b.bad_framing),
        bad_crc: a.bad_crc.saturating_add(b.bad_crc),
        wrong_format: a.wrong_format.saturating_add(b.wrong_format),
        wrong_dimension: a.wrong_dimension.saturating_add(b.wrong_dimension),
        bad_tag: a.bad_tag.saturating_add(b.bad_tag),
        unknown_sender: a.unknown_sender.saturating_add(b.unknown_sender),
        unknown_key_id: a.unknown_key_id.saturating_add(b.unknown_key_id),
        retired_key: a.retired_key.saturating_add(b.retired_key),
        replayed: a.replayed.saturating_add(b.replayed),
        non_finite: a.non_finite.saturating_add(b.non_finite),
        not_positive_definite: a
            .not_positive_definite
            .saturating_add(b.not_positive_definite),
        stale: a.stale.saturating_add(b.stale),
        duplicate: a.duplicate.saturating_add(b.duplicate),
    }
}
