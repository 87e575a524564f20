//! The filter a swarm node runs, as the harness drives it ([`Member`]):
//! the global-state node ([`Global`]) or the local-state node
//! ([`Local`]); one epoch is predict, update with
//! the own rows, the message to send, then the fusion of what arrived.

use dgcc_core::{
    Algorithm, CoopOutcome, CoopSkip, Error, FuseOutcome, GroupReport, Kinematic, Message, Real,
    Rejections, UbRange, UpdateOutcome, UpdateReport, UuRange,
};

use super::output::estimate_row;
use super::plan::Plan;
use super::{EstimateRow, SwarmConfig, SwarmError};
use crate::dispatch::{HostNode, LOCAL_NEIGHBOURS, LocalHostNode, STATIONS};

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

/// The messages a local-state node uses at its epoch ([`Member::nearest`]):
/// of those of `epoch` from the other UAVs (not `id`), the `keep` nearest
/// to `pos`, nearest first ([`crate::engine::nearest_neighbours`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Nearest<T> {
    /// The node's id (its own messages are not used).
    pub id: u8,
    /// The node's epoch (messages of another epoch are not used).
    pub epoch: u32,
    /// The node's own position estimate, ENU m.
    pub pos: [T; 3],
    /// How many it uses, at most.
    pub keep: usize,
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

    /// What the filter will use of this epoch's messages, asked after
    /// [`Member::update`] and before [`Member::fuse`], so that a node
    /// decodes only those frames: `None` (the default) every message that
    /// arrives; `Some` the nearest few of the epoch
    /// ([`crate::engine::nearest_neighbours`]).
    fn nearest(&self) -> Option<Nearest<T>> {
        None
    }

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
        let u = self.update.as_ref()?;
        let e = self.node.estimate();
        let (algo, id) = (self.node.algorithm(), self.node.id());
        Some(estimate_row(algo, id, epoch, t_s, &e, u.ub, u.uu))
    }
}

/// The local-state node (docs/algorithm.md §13): its own 6-state, the
/// U-U ranges used with the neighbours' messages by covariance
/// intersection in the update (plain CI: split CI's second frame is not
/// sent over the swarm's link). Of the messages of its epoch that arrive it
/// uses the nearest [`LOCAL_NEIGHBOURS`] by its own estimate, as `dgcc run
/// --mode local` does ([`Member::nearest`]: the framed node decodes only
/// their frames).
pub(crate) struct Local<T> {
    node: LocalHostNode<T>,
    algorithm: Algorithm,
    /// The epoch's U-U ranges, held from the update to the U-U step.
    uu: Vec<UuRange<T>>,
    ub: Option<GroupReport<T>>,
    uu_group: Option<GroupReport<T>>,
    updated: bool,
    heard: Vec<(T, Message<T, 6>)>,
}

impl<T: Real + Send> Member<T, 6> for Local<T> {
    fn build(
        plan: &Plan,
        cfg: &SwarmConfig,
        id: usize,
        slot: usize,
        states: &[Kinematic<f64>],
        sigma: Option<(f64, f64)>,
    ) -> Result<Self, SwarmError> {
        Ok(Local {
            node: plan.local_node_from(id, cfg, slot, states, sigma)?,
            algorithm: cfg.algorithm,
            uu: Vec::new(),
            ub: None,
            uu_group: None,
            updated: false,
            heard: Vec::new(),
        })
    }

    fn predict(&mut self, epoch: u32, t_s: T) -> Result<(), Error> {
        self.node.predict(epoch, t_s).map(|_| ())
    }

    fn update(&mut self, uu: &[UuRange<T>], ub: &[UbRange<T>]) -> Result<bool, Error> {
        let rep = self.node.update(ub)?;
        self.uu.clear();
        self.uu.extend_from_slice(uu);
        self.ub = rep.ub;
        self.updated = true;
        Ok(rep.outcome == UpdateOutcome::Updated)
    }

    fn message(&self) -> Option<Message<T, 6>> {
        self.node.message()
    }

    fn nearest(&self) -> Option<Nearest<T>> {
        Some(Nearest {
            id: self.node.id(),
            epoch: self.node.epoch(),
            pos: self.node.estimate().state.pos,
            keep: LOCAL_NEIGHBOURS,
        })
    }

    fn fuse(&mut self, messages: &[Message<T, 6>]) -> Result<Fused, Error> {
        crate::engine::nearest_neighbours(&self.node, messages, &mut self.heard);
        let msgs: Vec<Message<T, 6>> = self.heard.iter().map(|h| h.1).collect();
        let coop = self.node.cooperate(&self.uu, &msgs)?;
        self.uu_group = coop.uu;
        let r = &coop.rejected;
        // The local step's reasons in the swarm's account: an own id or a
        // full table counts as an unknown sender, an asymmetric matrix as
        // not positive definite.
        let rejected = Rejections {
            unknown_sender: r.own_id.saturating_add(r.table_full),
            stale: r.stale,
            future: r.future,
            duplicate: r.duplicate,
            non_finite: r.non_finite,
            not_positive_definite: r.not_positive_definite.saturating_add(r.asymmetric),
        };
        Ok(Fused {
            // Heard: every neighbour's message that the step accepted
            // (with or without a range to it).
            neighbours: msgs.len().saturating_sub(r.total() as usize),
            rejected,
            fallback: matches!(coop.outcome, CoopOutcome::Skipped(CoopSkip::Update(_))),
        })
    }

    fn row(&self, epoch: u32, t_s: f64) -> Option<EstimateRow> {
        if !self.updated {
            return None;
        }
        let e = self.node.estimate();
        let id = usize::from(self.node.id());
        Some(estimate_row(
            self.algorithm,
            id,
            epoch,
            t_s,
            &e,
            self.ub,
            self.uu_group,
        ))
    }
}
