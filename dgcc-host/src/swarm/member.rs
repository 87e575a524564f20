//! The filter a swarm node runs, as the harness drives it ([`Member`]):
//! the global-state node ([`Global`]); one epoch is predict, update with
//! the own rows, the message to send, then the fusion of what arrived.

use dgcc_core::{
    Error, FuseOutcome, Kinematic, Message, Real, Rejections, UbRange, UpdateOutcome, UpdateReport,
    UuRange,
};

use super::output::estimate_row;
use super::plan::Plan;
use super::{EstimateRow, SwarmConfig, SwarmError};
use crate::dispatch::{HostNode, STATIONS};

/// What one fusion did, for the node's account ([`super::NodeStats`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Fused {
    /// Neighbours whose message entered the estimate.
    pub neighbours: usize,
    /// Messages refused, by reason.
    pub rejected: Rejections,
    /// The fusion fell back to the local posterior.
    pub fallback: bool,
}

/// A swarm member's filter, sending messages of dimension `D`.
pub(crate) trait Member<T: Real, const D: usize>: Sized + Send {
    /// Node `id`'s filter at `slot` of the plan, from everyone's `states`,
    /// with `(sigma_p0 m, sigma_v0 m/s)` when given (defaults otherwise).
    fn build(
        plan: &Plan,
        cfg: &SwarmConfig,
        id: usize,
        slot: usize,
        states: &[Kinematic<f64>],
        sigma: Option<(f64, f64)>,
    ) -> Result<Self, SwarmError>;

    /// Prediction to the epoch.
    fn predict(&mut self, epoch: u32, t_s: T) -> Result<(), Error>;

    /// The own rows of the epoch; `true` if the update was applied.
    fn update(&mut self, uu: &[UuRange<T>], ub: &[UbRange<T>]) -> Result<bool, Error>;

    /// The message to broadcast, if the filter has one.
    fn message(&self) -> Option<Message<T, D>>;

    /// Fuses the epoch's messages (the own one may be among them).
    fn fuse(&mut self, messages: &[Message<T, D>]) -> Result<Fused, Error>;

    /// The estimate row of the epoch (after [`Member::fuse`]; `None`
    /// before the first update).
    fn row(&self, epoch: u32, t_s: f64) -> Option<EstimateRow>;
}

/// The paper's global-state node (every UAV's state, Fast CI fusion).
pub(crate) struct Global<T, const L: usize, const N: usize, const M: usize> {
    node: HostNode<T, L, N, M>,
    update: Option<UpdateReport<T, L, STATIONS>>,
}

impl<T: Real + Send, const L: usize, const N: usize, const M: usize> Member<T, N>
    for Global<T, L, N, M>
{
    fn build(
        plan: &Plan,
        cfg: &SwarmConfig,
        id: usize,
        slot: usize,
        states: &[Kinematic<f64>],
        sigma: Option<(f64, f64)>,
    ) -> Result<Self, SwarmError> {
        Ok(Global {
            node: plan.node_from(id, cfg, slot, states, sigma)?,
            update: None,
        })
    }

    fn predict(&mut self, epoch: u32, t_s: T) -> Result<(), Error> {
        self.node.predict(epoch, t_s).map(|_| ())
    }

    fn update(&mut self, uu: &[UuRange<T>], ub: &[UbRange<T>]) -> Result<bool, Error> {
        let rep = self.node.update(uu, ub)?;
        let applied = rep.outcome == UpdateOutcome::Updated;
        self.update = Some(rep);
        Ok(applied)
    }

    fn message(&self) -> Option<Message<T, N>> {
        self.node.message()
    }

    fn fuse(&mut self, messages: &[Message<T, N>]) -> Result<Fused, Error> {
        let rep = self.node.fuse(messages)?;
        let id = self.node.id();
        Ok(Fused {
            neighbours: (0..L)
                .filter(|&j| j != id && rep.weights[j] > T::zero())
                .count(),
            rejected: rep.rejected,
            fallback: rep.outcome == FuseOutcome::FusedNotPositiveDefinite,
        })
    }

    fn row(&self, epoch: u32, t_s: f64) -> Option<EstimateRow> {
        let update = self.update.as_ref()?;
        Some(estimate_row(&self.node, epoch, t_s, update))
    }
}
