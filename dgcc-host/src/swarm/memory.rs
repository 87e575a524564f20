//! The reference path: the swarm's nodes in one thread, messages passed as
//! values, every message delivered ([`super::run_in_memory`]).

use dgcc_core::UpdateOutcome;
use dgcc_core::wire::WireScalar;

use super::membership::Schedule;
use super::output::estimate_row;
use super::plan::{Plan, Rows};
use super::stats::count_fusion;
use super::{NodeStats, SwarmConfig, SwarmError, SwarmOutput, Timing};
use crate::engine::ProcessedEpoch;

/// Every processed epoch of `plan`: all nodes present predict, update and
/// form their messages, then each fuses all of them (spec §6a); a node
/// that joins or restarts is built anew from its coarse start first.
pub(super) fn memory<T: WireScalar, const L: usize, const N: usize, const M: usize>(
    plan: &Plan,
    cfg: &SwarmConfig,
    schedule: &Schedule,
) -> Result<SwarmOutput, SwarmError> {
    let mut nodes = (0..L)
        .map(|id| plan.node::<T, L, N, M>(id, cfg))
        .collect::<Result<Vec<_>, _>>()?;
    let rows: Vec<Rows<T>> = (0..L).map(|id| plan.rows(id, schedule)).collect();
    let c = schedule.coarse;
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
            if let Some(start) = schedule.start(id, slot) {
                let sigma = Some((c.pos_std_m, c.vel_std_m_s));
                *node = plan.node_from(id, cfg, slot, &start.states, sigma)?;
            }
            if !schedule.present(id, slot) {
                reports.push(None);
                continue;
            }
            node.predict(epoch, T::lit(t_s))
                .map_err(|e| filter(id, e))?;
            let (uu, ub) = &rows[id][slot];
            let rep = node.update(uu, ub).map_err(|e| filter(id, e))?;
            stats[id].epochs += 1;
            stats[id].update_skipped += u32::from(rep.outcome != UpdateOutcome::Updated);
            reports.push(Some(rep));
            match node.message() {
                Some(m) => {
                    messages.push(m);
                    stats[id].sent += 1;
                }
                None => stats[id].no_message += 1,
            }
        }
        for (id, node) in nodes.iter_mut().enumerate() {
            let Some(rep) = &reports[id] else { continue };
            let fr = node.fuse(&messages).map_err(|e| filter(id, e))?;
            count_fusion(&mut stats[id], id, &fr);
            estimates.push(estimate_row(node, epoch, t_s, rep));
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
