//! The reference path: the swarm's nodes in one thread, messages passed as
//! values, every message delivered ([`super::run_in_memory`]).

use dgcc_core::wire::WireScalar;

use super::member::{Global, Member};
use super::membership::Schedule;
use super::plan::{Plan, Rows};
use super::stats::count_fusion;
use super::{NodeStats, SwarmConfig, SwarmError, SwarmOutput, Timing};
use crate::engine::ProcessedEpoch;

/// The global-state swarm in memory ([`memory`] with [`Global`] nodes).
pub(super) fn memory_global<
    T: WireScalar + Send,
    const L: usize,
    const N: usize,
    const M: usize,
>(
    plan: &Plan,
    cfg: &SwarmConfig,
    schedule: &Schedule,
) -> Result<SwarmOutput, SwarmError> {
    memory::<T, N, Global<T, L, N, M>>(plan, cfg, schedule)
}

/// Every processed epoch of `plan`: all nodes present predict, update and
/// form their messages, then each fuses all of them (spec §6a); a node
/// that joins or restarts is built anew from its coarse start first.
pub(super) fn memory<T: WireScalar, const N: usize, Mb: Member<T, N>>(
    plan: &Plan,
    cfg: &SwarmConfig,
    schedule: &Schedule,
) -> Result<SwarmOutput, SwarmError> {
    let uavs = plan.uavs();
    let mut nodes = (0..uavs)
        .map(|id| Mb::build(plan, cfg, id, 0, &plan.start.states, None))
        .collect::<Result<Vec<_>, _>>()?;
    let rows: Vec<Rows<T>> = (0..uavs).map(|id| plan.rows(id, schedule)).collect();
    let c = schedule.coarse;
    let mut stats: Vec<NodeStats> = (0..uavs)
        .map(|uav| NodeStats {
            uav,
            ..NodeStats::default()
        })
        .collect();
    let mut estimates = Vec::with_capacity(plan.epochs().len() * uavs);
    let mut present = vec![false; uavs];
    for (slot, &ProcessedEpoch { epoch, t_s }) in plan.epochs().iter().enumerate() {
        let filter = |uav, source| SwarmError::Filter { uav, epoch, source };
        let mut messages = Vec::with_capacity(uavs);
        for (id, node) in nodes.iter_mut().enumerate() {
            if let Some(start) = schedule.start(id, slot) {
                let sigma = Some((c.pos_std_m, c.vel_std_m_s));
                *node = Mb::build(plan, cfg, id, slot, &start.states, sigma)?;
            }
            present[id] = schedule.present(id, slot);
            if !present[id] {
                continue;
            }
            node.predict(epoch, T::lit(t_s))
                .map_err(|e| filter(id, e))?;
            let (uu, ub) = &rows[id][slot];
            let updated = node.update(uu, ub).map_err(|e| filter(id, e))?;
            stats[id].epochs += 1;
            stats[id].update_skipped += u32::from(!updated);
            match node.message() {
                Some(m) => {
                    messages.push(m);
                    stats[id].sent += 1;
                }
                None => stats[id].no_message += 1,
            }
        }
        for (id, node) in nodes.iter_mut().enumerate() {
            if !present[id] {
                continue;
            }
            let fused = node.fuse(&messages).map_err(|e| filter(id, e))?;
            count_fusion(&mut stats[id], uavs, &fused);
            estimates.extend(node.row(epoch, t_s));
        }
    }
    Ok(SwarmOutput {
        estimates,
        nodes: stats,
        timing: (0..uavs)
            .map(|uav| Timing {
                uav,
                samples: Vec::new(),
            })
            .collect(),
    })
}
