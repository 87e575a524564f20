//! The local-state mode (docs/algorithm.md "Local-state mode"): each UAV
//! estimates only its own 6-state and uses its neighbours' broadcast
//! estimates in the U-U update by covariance intersection in the update
//! (Carrillo-Arce et al. 2013), which is consistent whatever the unknown
//! cross-correlation between the own estimate and the neighbours'.
//!
//! One epoch of one UAV: [`LocalNode::predict`] -> [`LocalNode::update`]
//! (the U-B single differences, through the global mode's own update with
//! `L = 1`) -> [`LocalNode::message`] (broadcast: one UAV's state and
//! information matrix, a `Message<T, 6>` whatever the swarm's size) ->
//! [`LocalNode::cooperate`] (the U-U ranges with the neighbours' messages
//! of the epoch) -> [`LocalNode::estimate`].
//!
//! ```
//! use dgcc_core::{local_node, Algorithm, Kinematic, LocalNode, Params, Site, UbRange, UuRange};
//! let site = Site::<f64, 6>::new(&dgcc_core::SPEC_SITE_ENU, 0).unwrap();
//! let start = |e: f64| Kinematic { pos: [e, 2000.0, 4500.0], vel: [90.0, 0.0, 0.0] };
//! let mut a: local_node!(f64, 4, 6) =
//!     LocalNode::new(0, Algorithm::DgccAkf, Params::default(), site.clone(), start(1000.0)).unwrap();
//! let mut b: local_node!(f64, 4, 6) =
//!     LocalNode::new(1, Algorithm::DgccAkf, Params::default(), site, start(3000.0)).unwrap();
//! for n in [&mut a, &mut b] {
//!     n.predict(0, 0.0).unwrap();
//! }
//! a.update(&[UbRange::new(0, 4975.0), UbRange::new(1, 8630.0), UbRange::new(2, 22170.0)]).unwrap();
//! b.update(&[UbRange::new(0, 5590.0), UbRange::new(1, 6720.0), UbRange::new(2, 23300.0)]).unwrap();
//! let (ma, mb) = (a.message().unwrap(), b.message().unwrap());
//! let rep = a.cooperate(&[UuRange::new(1, 2000.4)], &[mb]).unwrap();
//! assert_eq!(rep.rows, 1);
//! b.cooperate(&[UuRange::new(0, 2000.4)], &[ma]).unwrap();
//! assert!(a.estimate().pos_std_m > 0.0);
//! ```

use crate::adaptive::Adaptive;
use crate::config::{Algorithm, LocalUpdate, NoiseModel, Params, Variant};
use crate::error::{ConfigError, Error};
use crate::fusion::Message;
use crate::node::{Estimate, GroupReport, Kinematic, Node, PredictReport, UpdateReport};
use crate::observation::{self, DropReason, Guards, Rows, UbRange, UuRange};
use crate::real::Real;
use crate::site::Site;
use crate::update::{self, Projection, SkipReason};
use heapless::Vec;
use nalgebra::{Matrix3, SMatrix, SVector};

/// The message of the local-state mode: one UAV's state `[p; v]` and its
/// information matrix `P^-1` (6x6), with sender and epoch. The same type
/// (and the same wire frame) as the global mode's message of a one-UAV
/// swarm, so `wire::encode` carries it unchanged.
pub type LocalMessage<T> = Message<T, 6>;

/// The bracket of the own CI weight `w_0` (the neighbours share `1 - w_0`).
const W_LO: f64 = 1e-3;
const W_HI: f64 = 1.0 - 1e-3;
/// Relative asymmetry of a received information matrix above which it is
/// refused: `|Y_ab - Y_ba| > ASYM (|Y_aa| + |Y_bb|)`. The wire carries the
/// full matrix, and a sender's `Y` is symmetric to rounding (f32: 1e-7).
const ASYM: f64 = 1e-4;

/// One entry of the neighbour table.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Neighbour<T> {
    /// The neighbour's UAV id (the message's sender).
    pub id: u8,
    /// The epoch of its last accepted message.
    pub last_epoch: u32,
    /// The receiver's time at that epoch, s.
    pub last_t_s: T,
    /// Its last state: position, velocity.
    pub state: Kinematic<T>,
    /// The 3x3 position block of its covariance (`(Y^-1)_pp`), m^2.
    pub pos_cov: [[T; 3]; 3],
    /// Split CI: the position block of its independent part at the same
    /// epoch (zero: none arrived, all taken as dependent), m^2.
    pub pos_cov_ind: [[T; 3]; 3],
}

/// Why a neighbour's message was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum NeighbourRejection {
    /// The sender is this UAV.
    OwnId,
    /// From an earlier epoch than the receiver's.
    Stale,
    /// From a later epoch than the receiver's.
    Future,
    /// A second message from the same sender in this call.
    Duplicate,
    /// A non-finite value in the state, the information matrix or the trace.
    NonFinite,
    /// The information matrix (or the position block of its inverse) is not
    /// positive definite, or the trace not positive.
    NotPositiveDefinite,
    /// The information matrix is not symmetric (beyond rounding).
    Asymmetric,
    /// An unknown sender and no room in the table (capacity `K`).
    TableFull,
}

/// Counts of rejected neighbour messages, by reason (saturating).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NeighbourRejections {
    /// [`NeighbourRejection::OwnId`].
    pub own_id: u32,
    /// [`NeighbourRejection::Stale`].
    pub stale: u32,
    /// [`NeighbourRejection::Future`].
    pub future: u32,
    /// [`NeighbourRejection::Duplicate`].
    pub duplicate: u32,
    /// [`NeighbourRejection::NonFinite`].
    pub non_finite: u32,
    /// [`NeighbourRejection::NotPositiveDefinite`].
    pub not_positive_definite: u32,
    /// [`NeighbourRejection::Asymmetric`].
    pub asymmetric: u32,
    /// [`NeighbourRejection::TableFull`].
    pub table_full: u32,
}

impl NeighbourRejections {
    /// Adds one rejection.
    pub fn count(&mut self, r: NeighbourRejection) {
        let c = match r {
            NeighbourRejection::OwnId => &mut self.own_id,
            NeighbourRejection::Stale => &mut self.stale,
            NeighbourRejection::Future => &mut self.future,
            NeighbourRejection::Duplicate => &mut self.duplicate,
            NeighbourRejection::NonFinite => &mut self.non_finite,
            NeighbourRejection::NotPositiveDefinite => &mut self.not_positive_definite,
            NeighbourRejection::Asymmetric => &mut self.asymmetric,
            NeighbourRejection::TableFull => &mut self.table_full,
        };
        *c = c.saturating_add(1);
    }

    /// All rejections.
    pub fn total(&self) -> u32 {
        [
            self.own_id,
            self.stale,
            self.future,
            self.duplicate,
            self.non_finite,
            self.not_positive_definite,
            self.asymmetric,
            self.table_full,
        ]
        .iter()
        .fold(0u32, |s, &c| s.saturating_add(c))
    }
}

/// Why the U-U step left the state as it was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum CoopSkip {
    /// No U-U range to a neighbour heard at this epoch.
    NoRows,
    /// The best CI weight gives no smaller position covariance trace than
    /// the prior: keeping the prior is the better consistent choice.
    NotInformative,
    /// The update failed (non-finite, not positive definite).
    Update(SkipReason),
}

/// Whether the U-U step was applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum CoopOutcome {
    /// Applied.
    Updated,
    /// Not applied; the state after the U-B update stands.
    Skipped(CoopSkip),
}

/// Report of [`LocalNode::cooperate`].
#[derive(Clone, Debug, PartialEq)]
pub struct CoopReport<T, const K: usize> {
    /// Applied or skipped.
    pub outcome: CoopOutcome,
    /// U-U rows used (one per neighbour heard at this epoch with a range).
    pub rows: u8,
    /// The own CI weight `w_0` (1 when not applied).
    pub w_own: T,
    /// Per neighbour used: its id and CI weight `w_j` (`w_0 + sum w_j = 1`).
    pub weights: Vec<(u8, T), K>,
    /// Messages not used, by reason.
    pub rejected: NeighbourRejections,
    /// Senders added to the table at this call.
    pub added: Vec<u8, K>,
    /// Neighbours dropped from the table at this call (silent for more
    /// than `Params::local.neighbour_timeout_s`).
    pub timed_out: Vec<u8, K>,
    /// U-U ranges to a peer not heard at this epoch (no row).
    pub unheard: u16,
    /// U-U ranges dropped by the guards of spec §3 (non-finite, implausible,
    /// too close, time offset, self link) or second ranges to one peer.
    pub dropped: u16,
    /// The U-U group's noise (and DGCC-AKF's lambda), when there were rows.
    pub uu: Option<GroupReport<T>>,
}

impl<T: Real, const K: usize> CoopReport<T, K> {
    fn new() -> Self {
        CoopReport {
            outcome: CoopOutcome::Skipped(CoopSkip::NoRows),
            rows: 0,
            w_own: T::one(),
            weights: Vec::new(),
            rejected: NeighbourRejections::default(),
            added: Vec::new(),
            timed_out: Vec::new(),
            unheard: 0,
            dropped: 0,
            uu: None,
        }
    }
}

/// One UAV's filter of its own 6-state (docs/algorithm.md "Local-state mode").
///
/// Const parameters: `K` neighbour capacity (1..=64), `B` station capacity,
/// `M = B - 1` the U-B row capacity (the [`crate::local_node!`] macro
/// spells it). The U-B update is the global mode's, run on a one-UAV
/// [`Node`]: one path for the single differences, the adaptive groups and
/// dgcc-robust's machinery.
#[derive(Clone, Debug)]
pub struct LocalNode<T, const K: usize, const B: usize, const M: usize> {
    id: u8,
    variant: Variant,
    inner: Node<T, 1, 6, B, M>,
    /// The U-U group of the grouped adaptation (the U-B group lives in
    /// `inner`).
    adaptive: Adaptive<T>,
    table: Vec<Neighbour<T>, K>,
    t_s: T,
    cooperated: bool,
    /// Split CI (`Params::local.split`): the dependent part of `P` (what
    /// came from neighbours); the independent part is `P - p_dep`.
    p_dep: SMatrix<T, 6, 6>,
}

/// The type of a local node with `K` neighbours and `B` stations:
/// `local_node!(f32, 8, 6)` is `LocalNode<f32, 8, 6, 5>`.
#[macro_export]
macro_rules! local_node {
    ($t:ty, $k:expr, $b:expr) => {
        $crate::LocalNode<$t, { $k }, { $b }, { $b - 1 }>
    };
}

/// Whether an algorithm has a local-state form: D-EKF, DG-AKF, DGCC-AKF
/// and dgcc-robust (docs/algorithm.md "Local-state mode").
pub fn supported(algorithm: Algorithm) -> bool {
    matches!(
        algorithm,
        Algorithm::DEkf | Algorithm::DgAkf | Algorithm::DgccAkf | Algorithm::DgccRobust
    )
}

impl<T: Real, const K: usize, const B: usize, const M: usize> LocalNode<T, K, B, M> {
    const SIZES_FIT: () = assert!(
        K >= 1 && K <= 64 && B >= 1 && B <= 32 && M + 1 == B,
        "dgcc-core: LocalNode<T, K, B, M> needs 1 <= K <= 64, 1 <= B <= 32 and M = B - 1"
    );

    /// A filter for UAV `id` started at `start` with `P0 = blkdiag(sigma_p0^2
    /// I, sigma_v0^2 I)` (spec §1). Algorithms without a local form are
    /// refused with [`ConfigError::NotInLocalMode`].
    pub fn new(
        id: u8,
        algorithm: Algorithm,
        params: Params<T>,
        site: Site<T, B>,
        start: Kinematic<T>,
    ) -> Result<Self, Error> {
        #[allow(clippy::let_unit_value)]
        let () = Self::SIZES_FIT;
        if !supported(algorithm) {
            return Err(Error::Config(ConfigError::NotInLocalMode));
        }
        let inner = Node::new(0, algorithm, params, site, &[start])?;
        Ok(LocalNode {
            id,
            variant: algorithm.variant(),
            inner,
            adaptive: Adaptive::default(),
            table: Vec::new(),
            t_s: T::zero(),
            cooperated: false,
            p_dep: SMatrix::zeros(),
        })
    }

    /// Prediction to epoch `epoch` at time `t_s` (spec §2; as
    /// [`Node::predict`]).
    pub fn predict(&mut self, epoch: u32, t_s: T) -> Result<PredictReport<T>, Error> {
        let r = self.inner.predict(epoch, t_s)?;
        self.t_s = t_s;
        self.cooperated = false;
        if let (PredictReport::Propagated { gap_s }, true) = (r, self.split()) {
            // Split CI: the dependent part propagates without Q (process
            // noise is the own UAV's: independent). Without split CI it is
            // not used, and not propagated.
            let mut no_q = *self.inner.params();
            no_q.sigma_qp = T::zero();
            no_q.sigma_qv = T::zero();
            let mut x = SVector::<T, 6>::zeros();
            crate::motion::predict(&mut x, &mut self.p_dep, gap_s, &no_q);
        }
        Ok(r)
    }

    /// The own-rows update with the epoch's U-B ranges (spec §3-§5; the
    /// global mode's update of a one-UAV swarm, so the single differences,
    /// the U-B adaptive group and dgcc-robust's weights are the same code).
    /// Must follow [`LocalNode::predict`].
    pub fn update(&mut self, ub: &[UbRange<T>]) -> Result<UpdateReport<T, 1, B>, Error> {
        let prior = *self.inner.covariance();
        let rep = self.inner.update(&[], ub)?;
        if rep.outcome == crate::node::UpdateOutcome::Updated && self.split() {
            // The dependent part goes through `I - K H = P+ P-^-1` (the
            // own U-B noise enters the independent part only). dgcc-robust
            // may inflate the prior it updates: with the uninflated `P-`
            // this factor is larger, so the dependent part is overstated
            // (conservative).
            let post = *self.inner.covariance();
            match nalgebra::Cholesky::new(prior) {
                Some(ch) => {
                    let t = ch.solve(&post).transpose();
                    self.p_dep = t * self.p_dep * t.transpose();
                    crate::kernels::symmetrize(&mut self.p_dep);
                }
                None => self.p_dep = post,
            }
            self.check_split();
        }
        Ok(rep)
    }

    fn split(&self) -> bool {
        self.inner.params().local.split
    }

    /// Keeps `0 <= p_dep <= P`: when the independent part `P - p_dep` is
    /// not positive definite (rounding, or a dependent part that grew to
    /// all of `P`), everything is taken as dependent (plain CI: consistent).
    fn check_split(&mut self) {
        let p_ind = self.inner.covariance() - self.p_dep;
        if !crate::kernels::all_finite(self.p_dep.as_slice())
            || nalgebra::Cholesky::new(p_ind).is_none()
        {
            self.p_dep = *self.inner.covariance();
        }
    }

    /// Split CI's second frame: the independent part of the current
    /// covariance as `(id, epoch, x, (P - P_dep)^-1)`; `None` without
    /// `Params::local.split`, before the update, or when everything is
    /// dependent.
    pub fn independent_message(&self) -> Option<LocalMessage<T>> {
        if !self.split() || !self.inner.is_updated() {
            return None;
        }
        let p_ind = self.inner.covariance() - self.p_dep;
        Message::from_posterior(self.id, self.inner.epoch(), self.inner.state(), &p_ind)
    }

    /// The broadcast: this UAV's current estimate (after [`LocalNode::update`],
    /// or after [`LocalNode::cooperate`]) as `(id, epoch, x, P^-1)`.
    /// `None` before the update of the epoch or if the inverse is not finite.
    pub fn message(&self) -> Option<LocalMessage<T>> {
        let mut m = self.inner.message()?;
        m.sender = self.id;
        Some(m)
    }

    /// The U-U step: the epoch's U-U ranges (`peer` = the neighbour's UAV
    /// id) with the neighbours' messages that arrived, in any order.
    /// Messages are checked (own id, epoch, duplicates, finite, symmetric,
    /// positive definite) and refresh the neighbour table; neighbours
    /// silent beyond the timeout leave it; then every range to a neighbour
    /// heard at this epoch is a row and the own state is updated by
    /// covariance intersection in the update with the weights of a bounded
    /// golden-section search. Any input is accepted; a failed step leaves
    /// the state of [`LocalNode::update`]. Must follow [`LocalNode::update`],
    /// once per epoch.
    pub fn cooperate(
        &mut self,
        uu: &[UuRange<T>],
        messages: &[LocalMessage<T>],
    ) -> Result<CoopReport<T, K>, Error> {
        self.cooperate_split(uu, messages, &[])
    }

    /// [`LocalNode::cooperate`] with the neighbours' independent parts
    /// ([`LocalNode::independent_message`]) for split CI
    /// (`Params::local.split`): a neighbour whose independent part did not
    /// arrive (or fails a check) is taken as all dependent. Without
    /// `split` the independent parts are ignored (plain CI).
    pub fn cooperate_split(
        &mut self,
        uu: &[UuRange<T>],
        messages: &[LocalMessage<T>],
        independent: &[LocalMessage<T>],
    ) -> Result<CoopReport<T, K>, Error> {
        if self.cooperated || !self.inner.is_updated() {
            return Err(Error::OutOfOrder);
        }
        self.cooperated = true;
        let mut rep = CoopReport::new();
        let epoch = self.inner.epoch();
        // 1. Messages into the table.
        let mut seen: Vec<u8, K> = Vec::new();
        for msg in messages {
            match self.accept(msg, epoch, &seen) {
                Ok(added) => {
                    let _ = seen.push(msg.sender);
                    if added {
                        let _ = rep.added.push(msg.sender);
                    }
                }
                Err(r) => rep.rejected.count(r),
            }
        }
        // 2. Timeouts.
        let timeout = self.inner.params().local.neighbour_timeout_s;
        let now = self.t_s;
        let mut i = 0;
        while i < self.table.len() {
            if now - self.table[i].last_t_s > timeout {
                let gone = self.table.swap_remove(i);
                let _ = rep.timed_out.push(gone.id);
            } else {
                i += 1;
            }
        }
        // 2b. Independent parts of this epoch's neighbours.
        if self.split() {
            for m in independent {
                if m.epoch != epoch {
                    continue;
                }
                let Some(n) = self
                    .table
                    .iter_mut()
                    .find(|n| n.id == m.sender && n.last_epoch == epoch)
                else {
                    continue;
                };
                if let Some(c) = position_cov(m) {
                    n.pos_cov_ind = c;
                }
            }
        }
        // 3. Rows, 4. noise, 5. weights and the update.
        self.uu_update(uu, epoch, &mut rep);
        Ok(rep)
    }

    /// Checks one message and enters it in the table; `Ok(true)` when its
    /// sender was added.
    fn accept(
        &mut self,
        msg: &LocalMessage<T>,
        epoch: u32,
        seen: &[u8],
    ) -> Result<bool, NeighbourRejection> {
        if msg.sender == self.id {
            return Err(NeighbourRejection::OwnId);
        }
        if msg.epoch < epoch {
            return Err(NeighbourRejection::Stale);
        }
        if msg.epoch > epoch {
            return Err(NeighbourRejection::Future);
        }
        if seen.contains(&msg.sender) {
            return Err(NeighbourRejection::Duplicate);
        }
        if !(crate::kernels::all_finite(msg.x.as_slice())
            && crate::kernels::all_finite(msg.info.as_slice())
            && msg.trace_p.finite())
        {
            return Err(NeighbourRejection::NonFinite);
        }
        let y = &msg.info;
        let asym = T::lit(ASYM);
        for a in 0..6 {
            for b in (a + 1)..6 {
                if (y[(a, b)] - y[(b, a)]).abs() > asym * (y[(a, a)].abs() + y[(b, b)].abs()) {
                    return Err(NeighbourRejection::Asymmetric);
                }
            }
        }
        let mut l = SMatrix::<T, 6, 6>::zeros();
        if msg.trace_p <= T::zero() || !crate::kernels::cholesky_into(y, &mut l) {
            return Err(NeighbourRejection::NotPositiveDefinite);
        }
        let mut p = SMatrix::<T, 6, 6>::zeros();
        crate::kernels::inverse_from_cholesky(&l, &mut p);
        let pos = Matrix3::from_fn(|a, b| (p[(a, b)] + p[(b, a)]) * T::lit(0.5));
        if !crate::kernels::all_finite(pos.as_slice()) || nalgebra::Cholesky::new(pos).is_none() {
            return Err(NeighbourRejection::NotPositiveDefinite);
        }
        let entry = Neighbour {
            id: msg.sender,
            last_epoch: msg.epoch,
            last_t_s: self.t_s,
            state: Kinematic {
                pos: [msg.x[0], msg.x[1], msg.x[2]],
                vel: [msg.x[3], msg.x[4], msg.x[5]],
            },
            pos_cov: core::array::from_fn(|a| core::array::from_fn(|b| pos[(a, b)])),
            pos_cov_ind: [[T::zero(); 3]; 3],
        };
        if let Some(slot) = self.table.iter_mut().find(|n| n.id == msg.sender) {
            *slot = entry;
            Ok(false)
        } else {
            self.table
                .push(entry)
                .map(|()| true)
                .map_err(|_| NeighbourRejection::TableFull)
        }
    }

    fn uu_update(&mut self, uu: &[UuRange<T>], epoch: u32, rep: &mut CoopReport<T, K>) {
        let params = *self.inner.params();
        let guards = Guards {
            min_predicted: params.min_predicted_range_m,
            max_range: params.max_range_m,
            max_time_offset: params.max_time_offset_s,
        };
        let x = *self.inner.state();
        let p = *self.inner.covariance();
        let p_own = [x[0], x[1], x[2]];
        let v_own = [x[3], x[4], x[5]];
        let mut rows = Rows::<T, K>::empty(0);
        // Per row: the neighbour's id and `a = g^T P_j g`.
        let mut nb = [0u8; K];
        let mut a_row = [T::zero(); K];
        let mut a_ind = [T::zero(); K];
        let mut used = [false; K];
        for o in uu {
            let Some(t) = self
                .table
                .iter()
                .position(|n| n.id as usize == o.peer && n.last_epoch == epoch)
            else {
                if o.peer == self.id as usize {
                    rep.dropped = rep.dropped.saturating_add(1);
                } else {
                    rep.unheard = rep.unheard.saturating_add(1);
                }
                continue;
            };
            if used[t] {
                rep.dropped = rep.dropped.saturating_add(1);
                continue;
            }
            let n = self.table[t];
            let row = observation::check_range(o.range_m, &guards)
                .and_then(|()| observation::check_time(o.dt_s, &guards))
                .and_then(|()| {
                    let mut d = [T::zero(); 3];
                    for k in 0..3 {
                        d[k] = p_own[k] - n.state.pos[k];
                        if o.dt_s != T::zero() {
                            d[k] += (v_own[k] - n.state.vel[k]) * o.dt_s;
                        }
                    }
                    let rho = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    if rho.finite() && rho >= guards.min_predicted {
                        Ok((d, rho))
                    } else {
                        Err(DropReason::TooClose)
                    }
                });
            let Ok((d, rho)) = row else {
                rep.dropped = rep.dropped.saturating_add(1);
                continue;
            };
            let g = [d[0] / rho, d[1] / rho, d[2] / rho];
            let r = rows.len();
            if !rows.push_own_only(g, o.range_m - rho, n.id) {
                rep.dropped = rep.dropped.saturating_add(1);
                continue;
            }
            used[t] = true;
            nb[r] = n.id;
            a_row[r] = quad(&g, &n.pos_cov);
            let ai = quad(&g, &n.pos_cov_ind);
            // The independent part is at most the whole (else: all dependent).
            if ai >= T::zero() && ai <= a_row[r] {
                a_ind[r] = ai;
                a_row[r] -= ai;
            }
        }
        let m = rows.len();
        rep.rows = m as u8;
        if m == 0 {
            return;
        }
        let a_own = Matrix3::from_fn(|i, j| (p[(i, j)] + p[(j, i)]) * T::lit(0.5));
        // The U-U noise: fixed (D-EKF, dgcc-robust) or the grouped
        // adaptation's U-U group (DG-AKF, DGCC-AKF), on the innovation's
        // state part `g^T P_i g + g^T P_j g` (no CI inflation: the
        // recursion estimates the noise from the innovation's actual power).
        let mut vtv = T::zero();
        let mut tr = T::zero();
        let mut hph = [T::zero(); K];
        for r in 0..m {
            let g = rows.g[r];
            hph[r] = quad_m(&g, &a_own) + a_row[r];
            vtv += rows.z[r] * rows.z[r];
            tr += hph[r];
        }
        let (var, step) = match self.variant.noise {
            NoiseModel::Grouped { compensate } => {
                let sums = crate::adaptive::Sums {
                    m_uu: m,
                    m_ub: 0,
                    vtv_uu: vtv,
                    vtv_ub: T::zero(),
                    tr_uu: tr,
                    tr_ub: T::zero(),
                };
                match self.adaptive.step_grouped(&sums, compensate, &params) {
                    Some((Some(s), _)) => (s.var, Some((s, compensate))),
                    _ => {
                        rep.outcome = CoopOutcome::Skipped(CoopSkip::Update(SkipReason::NonFinite));
                        return;
                    }
                }
            }
            _ => (params.s0_uu(), None),
        };
        rep.uu = Some(GroupReport {
            rows: m as u8,
            sigma_m: var.sqrt(),
            lambda: step.and_then(|(s, c)| c.then_some(s.lambda)),
            floored: step.is_some_and(|(s, _)| s.floored),
        });
        // dgcc-robust: IGG-III weights on the standardised innovations (one
        // pass: the rows are independent under the CI bound).
        let mut var_row = [var; K];
        let rp = &params.robust;
        if self.variant.local == LocalUpdate::Robust && rp.robust_weights {
            for r in 0..m {
                let t = rows.z[r] / (hph[r] + var).sqrt();
                var_row[r] = var / crate::robust::igg3(t, rp.k0, rp.k1, rp.weight_floor);
            }
        }
        let mut ci_rows = [CiRow {
            g: [T::zero(); 3],
            z: T::zero(),
            var: T::zero(),
            a: T::zero(),
        }; K];
        for r in 0..m {
            ci_rows[r] = CiRow {
                g: rows.g[r],
                z: rows.z[r],
                var: var_row[r],
                a: a_row[r],
            };
        }
        let (p_dep, p_ind) = if self.split() {
            (self.p_dep, p - self.p_dep)
        } else {
            (p, SMatrix::zeros())
        };
        match split_ci_update::<T, K>(
            &x,
            &p_dep,
            &p_ind,
            &ci_rows[..m],
            &a_ind[..m],
            Weights::Search(params.local.ci_steps),
        ) {
            Err(skip) => rep.outcome = CoopOutcome::Skipped(skip),
            Ok(post) => {
                if !self.inner.replace_posterior(&post.x, &post.p) {
                    rep.outcome = CoopOutcome::Skipped(CoopSkip::Update(
                        SkipReason::PosteriorNotPositiveDefinite,
                    ));
                    return;
                }
                rep.outcome = CoopOutcome::Updated;
                rep.w_own = post.w_own;
                if self.split() {
                    self.p_dep = post.p - post.p_ind;
                    crate::kernels::symmetrize(&mut self.p_dep);
                    self.check_split();
                }
                for r in 0..m {
                    let _ = rep.weights.push((nb[r], post.w[r]));
                }
            }
        }
    }

    /// This UAV's estimate of itself.
    pub fn estimate(&self) -> Estimate<T> {
        self.inner.estimate()
    }

    /// The UAV this filter runs on.
    pub fn id(&self) -> u8 {
        self.id
    }

    /// The own state `[p; v]`.
    pub fn state(&self) -> &SVector<T, 6> {
        self.inner.state()
    }

    /// The own 6x6 covariance.
    pub fn covariance(&self) -> &SMatrix<T, 6, 6> {
        self.inner.covariance()
    }

    /// The neighbour table.
    pub fn neighbours(&self) -> &[Neighbour<T>] {
        &self.table
    }

    /// The adaptive state: the U-B group (of the U-B update) and the U-U
    /// group (of the U-U step), as `(ub, uu)`.
    pub fn adaptive(&self) -> (&Adaptive<T>, &Adaptive<T>) {
        (self.inner.adaptive(), &self.adaptive)
    }

    /// The epoch of the last [`LocalNode::predict`].
    pub fn epoch(&self) -> u32 {
        self.inner.epoch()
    }

    /// The parameters.
    pub fn params(&self) -> &Params<T> {
        self.inner.params()
    }
}

/// One U-U row of the CI update: the own state's linearised range row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CiRow<T> {
    /// Unit line of sight `(p_i - p_j) / |p_i - p_j|` (H in the own
    /// position columns).
    pub g: [T; 3],
    /// Residual: measured range minus `|p_i - p_j|`, m.
    pub z: T,
    /// The range's noise variance (adaptive or a-priori, robust-weighted), m^2.
    pub var: T,
    /// `g^T P_j,pos g`: the neighbour's position variance along the line, m^2.
    pub a: T,
}

/// How [`ci_update`] chooses the CI weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Weights<T> {
    /// The own weight `w_0` given (in (0, 1)); the neighbours share `1 - w_0`.
    Own(T),
    /// `w_0` by this many golden-section steps on [0.001, 0.999],
    /// minimising the trace of the posterior position covariance.
    Search(u8),
}

/// The result of [`ci_update`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CiPosterior<T, const K: usize> {
    /// The own posterior state.
    pub x: SVector<T, 6>,
    /// The own posterior covariance.
    pub p: SMatrix<T, 6, 6>,
    /// The own weight `w_0`.
    pub w_own: T,
    /// The neighbour weights `w_r` by row (`w_0 + sum w_r = 1`).
    pub w: [T; K],
}

/// Covariance intersection in the update (Carrillo-Arce et al. 2013): the
/// joint of the own state and the neighbours' positions is bounded by
/// `blkdiag(P / w_0, P_1,pos / w_1, ...)` with `w_0 + sum w_r = 1`,
/// consistent for any cross-correlation; its marginal is a Kalman update
/// of the own state with prior `P / w_0` and row noise `var_r + a_r / w_r`
/// (Joseph form, the core's kernels). The neighbours share `1 - w_0` as
/// `w_r ~ sqrt(a_r)`, which minimises `sum_r a_r / w_r` for the given sum.
/// With [`Weights::Search`] a weight whose position trace is not below the
/// prior's is [`CoopSkip::NotInformative`]. At most `K` rows are used.
pub fn ci_update<T: Real, const K: usize>(
    x: &SVector<T, 6>,
    p: &SMatrix<T, 6, 6>,
    rows: &[CiRow<T>],
    weights: Weights<T>,
) -> Result<CiPosterior<T, K>, CoopSkip> {
    // Plain CI weights every neighbour: a zero (or NaN) variance is refused.
    if !rows.iter().all(|r| r.a > T::zero()) {
        return Err(CoopSkip::Update(SkipReason::NonFinite));
    }
    let zeros = [T::zero(); K];
    split_ci_update::<T, K>(
        x,
        p,
        &SMatrix::zeros(),
        rows,
        &zeros[..rows.len().min(K)],
        weights,
    )
    .map(|s| CiPosterior {
        x: s.x,
        p: s.p,
        w_own: s.w_own,
        w: s.w,
    })
}

/// The result of [`split_ci_update`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplitPosterior<T, const K: usize> {
    /// The own posterior state.
    pub x: SVector<T, 6>,
    /// The own posterior covariance (dependent + independent parts).
    pub p: SMatrix<T, 6, 6>,
    /// Its independent part.
    pub p_ind: SMatrix<T, 6, 6>,
    /// The own weight `w_0`.
    pub w_own: T,
    /// The neighbour weights `w_r` by row.
    pub w: [T; K],
}

/// Split covariance intersection in the update (Li and Nashashibi 2013;
/// docs/algorithm.md §13): the own covariance is `p_dep + p_ind`, each
/// row's neighbour variance `rows[r].a` (dependent part, >= 0) plus
/// `a_ind[r]` (independent part, >= 0). Only the dependent parts take the
/// CI weights: the prior is `p_dep / w_0 + p_ind`, the row noise `var_r +
/// a_r / w_r + a_ind_r`; this bounds the joint whenever the independent
/// parts are uncorrelated across UAVs. The posterior's independent part is
/// `(I - K H) p_ind (I - K H)^T + K diag(var) K^T` (the own range noise;
/// what came from the neighbour is dependent from now on). With `p_ind = 0`
/// and `a_ind = 0` this is [`ci_update`].
pub fn split_ci_update<T: Real, const K: usize>(
    x: &SVector<T, 6>,
    p_dep: &SMatrix<T, 6, 6>,
    p_ind: &SMatrix<T, 6, 6>,
    rows: &[CiRow<T>],
    a_ind: &[T],
    weights: Weights<T>,
) -> Result<SplitPosterior<T, K>, CoopSkip> {
    let m = rows.len().min(K).min(a_ind.len());
    if m == 0 {
        return Err(CoopSkip::NoRows);
    }
    let rows = &rows[..m];
    let a_ind = &a_ind[..m];
    let fin = |v: T| v.finite();
    if !rows.iter().zip(a_ind).all(|(r, &ai)| {
        r.g.iter().all(|&v| fin(v))
            && fin(r.z)
            && fin(r.var)
            && fin(r.a)
            && fin(ai)
            && r.var > T::zero()
            && r.a >= T::zero()
            && ai >= T::zero()
    }) || !crate::kernels::all_finite(p_ind.as_slice())
    {
        return Err(CoopSkip::Update(SkipReason::NonFinite));
    }
    let sym3 =
        |q: &SMatrix<T, 6, 6>| Matrix3::from_fn(|i, j| (q[(i, j)] + q[(j, i)]) * T::lit(0.5));
    let (a_dep, a_own_ind) = (sym3(p_dep), sym3(p_ind));
    let a_total = a_dep + a_own_ind;
    if nalgebra::Cholesky::new(a_total).is_none() {
        return Err(CoopSkip::Update(SkipReason::PriorNotPositiveDefinite));
    }
    let mut c = [T::zero(); K];
    let sum: T = rows.iter().fold(T::zero(), |s, r| s + r.a.sqrt());
    for (ci, r) in c.iter_mut().zip(rows) {
        *ci = if sum > T::zero() {
            r.a.sqrt() / sum
        } else {
            T::one() / T::lit(m as f64)
        };
    }
    // A dependent part of zero takes no weight (0 / w = 0 for any w > 0).
    let inflate = |a: T, w: T| if a > T::zero() { a / w } else { T::zero() };
    let worst = T::max_value().unwrap_or(T::one());
    let cost = |w0: T| -> T {
        let Some(prior) = nalgebra::Cholesky::new(a_dep / w0 + a_own_ind) else {
            return worst;
        };
        let mut info = prior.inverse();
        for ((r, &cr), &ai) in rows.iter().zip(c.iter()).zip(a_ind) {
            let noise = r.var + ai + inflate(r.a, (T::one() - w0) * cr);
            for i in 0..3 {
                for j in 0..3 {
                    info[(i, j)] += r.g[i] * r.g[j] / noise;
                }
            }
        }
        match nalgebra::Cholesky::new(info) {
            Some(ch) => {
                let t = ch.inverse().trace();
                if t.finite() { t } else { worst }
            }
            None => worst,
        }
    };
    let w0 = match weights {
        Weights::Own(w0) => {
            if !(w0 > T::zero() && w0 < T::one()) {
                return Err(CoopSkip::Update(SkipReason::NonFinite));
            }
            w0
        }
        Weights::Search(steps) => {
            let w0 = golden(cost, T::lit(W_LO), T::lit(W_HI), steps);
            // `cost` is finite (a failure costs `max_value`): `>=` is total here.
            if cost(w0) >= a_total.trace() {
                return Err(CoopSkip::NotInformative);
            }
            w0
        }
    };
    let mut w = [T::zero(); K];
    let mut built = Rows::<T, K>::empty(0);
    let mut r_mat = SMatrix::<T, K, K>::zeros();
    for (i, (r, &ai)) in rows.iter().zip(a_ind).enumerate() {
        w[i] = (T::one() - w0) * c[i];
        built.push_own_only(r.g, r.z, i as u8);
        r_mat[(i, i)] = r.var + ai + inflate(r.a, w[i]);
    }
    let p_prior = p_dep / w0 + p_ind;
    let proj = Projection::new(&p_prior, &built);
    let mut p_new = SMatrix::<T, 6, 6>::zeros();
    let post =
        update::kalman(&p_prior, &proj, &built, &r_mat, &mut p_new).map_err(CoopSkip::Update)?;
    // K = P+ H^T R^-1 (the gain of the update, R diagonal), I - K H, and
    // the independent part of the posterior.
    let mut ikh = SMatrix::<T, 6, 6>::identity();
    let mut p_ind_new = SMatrix::<T, 6, 6>::zeros();
    let mut gains = [SVector::<T, 6>::zeros(); K];
    for (i, r) in rows.iter().enumerate() {
        let mut k = SVector::<T, 6>::zeros();
        for a in 0..6 {
            k[a] = (p_new[(a, 0)] * r.g[0] + p_new[(a, 1)] * r.g[1] + p_new[(a, 2)] * r.g[2])
                / r_mat[(i, i)];
        }
        for a in 0..6 {
            for b in 0..3 {
                ikh[(a, b)] -= k[a] * r.g[b];
            }
        }
        gains[i] = k;
    }
    if p_ind.iter().any(|v| *v != T::zero()) {
        p_ind_new = ikh * p_ind * ikh.transpose();
    }
    for (k, r) in gains.iter().zip(rows) {
        p_ind_new += k * k.transpose() * r.var;
    }
    crate::kernels::symmetrize(&mut p_ind_new);
    Ok(SplitPosterior {
        x: x + post.dx,
        p: p_new,
        p_ind: p_ind_new,
        w_own: w0,
        w,
    })
}

/// The 3x3 position block of a message's covariance, if its information
/// matrix is finite, symmetric to rounding and positive definite.
fn position_cov<T: Real>(m: &LocalMessage<T>) -> Option<[[T; 3]; 3]> {
    let y = &m.info;
    if !crate::kernels::all_finite(y.as_slice()) {
        return None;
    }
    for a in 0..6 {
        for b in (a + 1)..6 {
            if (y[(a, b)] - y[(b, a)]).abs() > T::lit(ASYM) * (y[(a, a)].abs() + y[(b, b)].abs()) {
                return None;
            }
        }
    }
    let mut l = SMatrix::<T, 6, 6>::zeros();
    if !crate::kernels::cholesky_into(y, &mut l) {
        return None;
    }
    let mut p = SMatrix::<T, 6, 6>::zeros();
    crate::kernels::inverse_from_cholesky(&l, &mut p);
    let pos = Matrix3::from_fn(|a, b| (p[(a, b)] + p[(b, a)]) * T::lit(0.5));
    (crate::kernels::all_finite(pos.as_slice()) && nalgebra::Cholesky::new(pos).is_some())
        .then(|| core::array::from_fn(|a| core::array::from_fn(|b| pos[(a, b)])))
}

fn quad<T: Real>(g: &[T; 3], a: &[[T; 3]; 3]) -> T {
    let mut s = T::zero();
    for i in 0..3 {
        for j in 0..3 {
            s += g[i] * a[i][j] * g[j];
        }
    }
    s
}

fn quad_m<T: Real>(g: &[T; 3], a: &Matrix3<T>) -> T {
    let mut s = T::zero();
    for i in 0..3 {
        for j in 0..3 {
            s += g[i] * a[(i, j)] * g[j];
        }
    }
    s
}

/// Golden-section search for the minimum of `f` on `[lo, hi]` in `steps`
/// steps (bounded time; a local minimum if `f` is not unimodal, which costs
/// accuracy, never consistency: every weight gives a consistent bound).
/// Returns the best point evaluated.
pub(crate) fn golden<T: Real, F: Fn(T) -> T>(f: F, lo: T, hi: T, steps: u8) -> T {
    let inv_phi = T::lit(0.618_033_988_749_894_9);
    let (mut a, mut b) = (lo, hi);
    let mut c = b - (b - a) * inv_phi;
    let mut d = a + (b - a) * inv_phi;
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..steps {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - (b - a) * inv_phi;
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + (b - a) * inv_phi;
            fd = f(d);
        }
    }
    if fc < fd { c } else { d }
}
