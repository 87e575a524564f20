//! One UAV's filter, driven in the order of spec §6a:
//! [`Node::predict`] -> [`Node::update`] -> [`Node::message`] ->
//! [`Node::fuse`] -> [`Node::estimate`].
//!
//! The eight algorithms are configurations of this one type
//! ([`crate::Algorithm::variant`]).

use crate::adaptive::{Adaptive, GroupStep, Sums};
use crate::config::{Algorithm, LocalUpdate, NoiseModel, Params, Variant};
use crate::error::Error;
use crate::fmt::{alert, trace};
use crate::fusion::{
    Checked, Containment, FastCiFailure, Incoming, Message, Rejection, Rejections,
    containment_scale, fast_ci, fast_ci_scaled,
};
use crate::height::{HeightObs, HeightReport, Offset};
use crate::input::InputEstimate;
use crate::motion;
use crate::noise;
use crate::observation::{self, Guards, LinkReport, UbRange, UuRange};
use crate::real::Real;
use crate::robust::{self, LinkNoise, RobustReport};
use crate::site::Site;
use crate::update::{self, Iterations, Posterior, Projection, SkipReason, VbState};
use nalgebra::{SMatrix, SVector};

/// Position and velocity of one UAV, ENU: metres and metres per second.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Kinematic<T> {
    /// East, north, up, m.
    pub pos: [T; 3],
    /// East, north, up velocity, m/s.
    pub vel: [T; 3],
}

/// What a filter reports for its own UAV (spec §6a; docs/formats.md `estimates.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Estimate<T> {
    /// Position and velocity.
    pub state: Kinematic<T>,
    /// `sqrt(tr)` of the own 3x3 position block of P, m.
    pub pos_std_m: T,
    /// The own 3x3 position block of P, upper triangle row by row:
    /// `[ee, en, eu, nn, nu, uu]`, m^2 (docs/formats.md `cov_*_m2`).
    pub pos_cov_m2: [T; 6],
}

/// Report of [`Node::predict`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum PredictReport<T> {
    /// The first epoch: the initial state is its prior, nothing propagated.
    Initialised,
    /// Propagated over `gap_s` seconds.
    Propagated {
        /// `t_s(k) - t_s(k_prev)`, s.
        gap_s: T,
    },
}

/// Adaptive and noise account of one observation group at one epoch.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GroupReport<T> {
    /// Rows in the group.
    pub rows: u8,
    /// Per-link std implied by the R the update used (docs/formats.md), m.
    pub sigma_m: T,
    /// The compensation coefficient (DCC-AKF, DGCC-AKF only).
    pub lambda: Option<T>,
    /// The adaptive variance sat at its floor.
    pub floored: bool,
}

/// Whether the local update was applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum UpdateOutcome {
    /// Applied.
    Updated,
    /// Skipped; the prior is the posterior.
    Skipped(SkipReason),
}

/// Report of [`Node::update`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UpdateReport<T, const L: usize, const B: usize> {
    /// Every link: used, reference, dropped (with the reason) or absent.
    pub links: LinkReport<L, B>,
    /// U-U group.
    pub uu: Option<GroupReport<T>>,
    /// U-B single-difference group.
    pub ub: Option<GroupReport<T>>,
    /// Applied or skipped.
    pub outcome: UpdateOutcome,
    /// VBAKF / MCC-EKF: iterations run.
    pub iterations: Option<Iterations>,
    /// DGCC-Robust: weights, link sigmas and inflation per link.
    pub robust: Option<RobustReport<T, L, B>>,
    /// The height row, when one was given ([`Node::update_with_height`]).
    pub height: Option<HeightReport<T>>,
}

/// Whether fusion was applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FuseOutcome {
    /// Fused over the accepted messages (possibly just the own one).
    Fused,
    /// S-EKF does not fuse.
    NotCooperative,
    /// The fused information (or the own term) was not positive definite or
    /// not finite; the local posterior is kept.
    FusedNotPositiveDefinite,
}

/// Report of [`Node::fuse`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FuseReport<T, const L: usize> {
    /// Applied or not.
    pub outcome: FuseOutcome,
    /// CI weight per UAV (0 for a UAV whose message was not fused). With
    /// dgcc-robust's `ici`: each fused message's `1 - w` of its step and the
    /// own term's share, the product of the steps' `w`.
    pub weights: [T; L],
    /// Messages not fused, by reason.
    pub rejected: Rejections,
    /// DGCC-Robust with `containment`, when fusion was attempted: per UAV,
    /// the factor its message's CI weight was multiplied by before
    /// normalisation (1: consistent, or no message tested; 0: left out, its
    /// blocks or its information matrix not positive definite); `None`
    /// otherwise.
    pub containment: Option<[T; L]>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Fresh,
    Predicted,
    Updated,
    Fused,
}

/// One UAV's DGCC-AKF family filter over the whole swarm's state.
///
/// Const parameters: `L` UAVs, `N = 6 L` state dimension, `B` station
/// capacity, `M = (L - 1) + (B - 1)` row capacity. Sizes that do not fit
/// fail to build (the assertion in [`Node::new`]); the [`crate::node!`]
/// macro spells the type from `L` and `B`.
///
/// Invariants between calls: `x` finite, `P` symmetric with a positive
/// finite diagonal (positive definite unless a message check reports
/// otherwise, in which case the prior is used).
#[derive(Clone, Debug)]
pub struct Node<T, const L: usize, const N: usize, const B: usize, const M: usize> {
    id: usize,
    algorithm: Algorithm,
    variant: Variant,
    params: Params<T>,
    site: Site<T, B>,
    x: SVector<T, N>,
    p: SMatrix<T, N, N>,
    /// Lower Cholesky factor of `p` after [`Node::update`] (valid while
    /// `phase == Updated && factor_ok`): the SPD check of the posterior and
    /// the first half of the inversion the own message needs.
    factor: SMatrix<T, N, N>,
    factor_ok: bool,
    t_last: Option<T>,
    epoch: u32,
    phase: Phase,
    reference: Option<usize>,
    adaptive: Adaptive<T>,
    vb: VbState<T, M>,
    links: LinkNoise<T, L, B>,
    /// The height sensor's offset beside the state (unstarted until the
    /// first height observation).
    offset: Offset<T, N>,
    /// dgcc-robust's `input`: each UAV's unmodelled acceleration.
    input: InputEstimate<T, N>,
}

/// The type of a node for `L` UAVs and `B` stations:
/// `node!(f32, 3, 6)` is `Node<f32, 3, 18, 6, 7>`.
#[macro_export]
macro_rules! node {
    ($t:ty, $l:expr, $b:expr) => {
        $crate::Node<$t, { $l }, { 6 * $l }, { $b }, { $l + $b - 2 }>
    };
}

/// The fusion message type of a swarm of `L` UAVs: `message!(f32, 3)` is `Message<f32, 18>`.
#[macro_export]
macro_rules! message {
    ($t:ty, $l:expr) => {
        $crate::Message<$t, { 6 * $l }>
    };
}

impl<T: Real, const L: usize, const N: usize, const B: usize, const M: usize> Node<T, L, N, B, M> {
    const SIZES_FIT: () = assert!(
        L >= 1 && L <= 32 && B >= 1 && B <= 32 && N == 6 * L && M + 2 == L + B,
        "dgcc-core: Node<T, L, N, B, M> needs 1 <= L <= 32, 1 <= B <= 32, N = 6 L and M = (L - 1) + (B - 1)"
    );

    /// A filter for UAV `id` of the swarm, started at `initial` (one entry
    /// per UAV, the state at the first epoch) with `P0 = blkdiag(sigma_p0^2
    /// I, sigma_v0^2 I)` (spec §1).
    pub fn new(
        id: usize,
        algorithm: Algorithm,
        params: Params<T>,
        site: Site<T, B>,
        initial: &[Kinematic<T>],
    ) -> Result<Self, Error> {
        #[allow(clippy::let_unit_value)]
        let () = Self::SIZES_FIT;
        params.validate()?;
        if id >= L {
            return Err(Error::UavOutOfRange);
        }
        if algorithm == Algorithm::SEkf && L != 1 {
            return Err(Error::SEkfNeedsOneUav);
        }
        if initial.len() != L {
            return Err(Error::InitialStateLength);
        }
        let h = 3 * L;
        let mut x = SVector::<T, N>::zeros();
        for (u, k) in initial.iter().enumerate() {
            for a in 0..3 {
                x[3 * u + a] = k.pos[a];
                x[h + 3 * u + a] = k.vel[a];
            }
        }
        if !crate::kernels::all_finite(x.as_slice()) {
            return Err(Error::NonFiniteInput);
        }
        let mut p = SMatrix::<T, N, N>::zeros();
        for i in 0..h {
            p[(i, i)] = params.sigma_p0 * params.sigma_p0;
            p[(h + i, h + i)] = params.sigma_v0 * params.sigma_v0;
        }
        Ok(Node {
            id,
            algorithm,
            variant: algorithm.variant(),
            params,
            site,
            x,
            p,
            factor: SMatrix::zeros(),
            factor_ok: false,
            t_last: None,
            epoch: 0,
            phase: Phase::Fresh,
            reference: None,
            adaptive: Adaptive::default(),
            vb: VbState::default(),
            links: LinkNoise::new(params.s0_uu(), params.s0_ub()),
            offset: Offset::default(),
            input: InputEstimate::default(),
        })
    }

    /// Prediction to epoch `epoch` at time `t_s` (spec §2, §6a). The first
    /// call only records the time: the initial state is epoch 0's prior.
    /// Refused (state untouched) if the epoch or time does not advance.
    pub fn predict(&mut self, epoch: u32, t_s: T) -> Result<PredictReport<T>, Error> {
        if !t_s.finite() {
            return Err(Error::TimeNotIncreasing);
        }
        let report = match self.t_last {
            None => PredictReport::Initialised,
            Some(t_prev) => {
                if epoch <= self.epoch || t_s <= t_prev || self.phase == Phase::Predicted {
                    return Err(Error::TimeNotIncreasing);
                }
                let gap = t_s - t_prev;
                let input = self.algorithm == Algorithm::DgccRobust && self.params.robust.input;
                if input {
                    self.input.learn(&self.x, &self.params.robust);
                }
                motion::predict(&mut self.x, &mut self.p, gap, &self.params);
                if input {
                    self.input.apply(&mut self.x, gap);
                }
                self.offset.predict(gap, &self.params.height);
                PredictReport::Propagated { gap_s: gap }
            }
        };
        self.t_last = Some(t_s);
        self.epoch = epoch;
        self.phase = Phase::Predicted;
        Ok(report)
    }

    /// Local update with this UAV's ranges of the epoch (spec §3-§5, App. A-B).
    /// Any input is accepted: bad links are dropped and reported, a failed
    /// update is skipped and reported. Must follow [`Node::predict`].
    pub fn update(
        &mut self,
        uu: &[UuRange<T>],
        ub: &[UbRange<T>],
    ) -> Result<UpdateReport<T, L, B>, Error> {
        self.update_with_height(uu, ub, None)
    }

    /// [`Node::update`] with this UAV's height observation of the epoch, if
    /// any (the height aid, [`crate::height`]): one more row, applied after
    /// the ranges, with the sensor's offset estimated beside the state. A
    /// height row alone (no usable range) still updates. Without a height
    /// observation this is [`Node::update`] exactly (a started offset
    /// follows the range update through its cross-covariance).
    pub fn update_with_height(
        &mut self,
        uu: &[UuRange<T>],
        ub: &[UbRange<T>],
        height: Option<HeightObs<T>>,
    ) -> Result<UpdateReport<T, L, B>, Error> {
        if self.phase != Phase::Predicted {
            return Err(Error::OutOfOrder);
        }
        self.phase = Phase::Updated;
        let guards = Guards {
            min_predicted: self.params.min_predicted_range_m,
            max_range: self.params.max_range_m,
            max_time_offset: self.params.max_time_offset_s,
        };
        let (mut rows, links) = observation::build::<T, L, N, B, M>(
            self.id,
            &self.x,
            &self.site,
            uu,
            ub,
            self.variant.cooperative,
            &guards,
            self.reference,
        );
        self.input.observed(rows.m - rows.m_uu);
        if links.reference.is_some() {
            if links.reference_changed {
                trace!("uav {}: reference station changed", self.id);
            }
            self.reference = links.reference;
        }
        let mut report = UpdateReport {
            links,
            uu: None,
            ub: None,
            outcome: UpdateOutcome::Skipped(SkipReason::NoObservations),
            iterations: None,
            robust: None,
            height: None,
        };
        if rows.is_empty() {
            if self.variant.local == LocalUpdate::VariationalBayes {
                self.vb.layout = None;
            }
            match height {
                None => self.refactor(),
                Some(obs) => {
                    let mut p_new = self.p;
                    self.commit(
                        Err(SkipReason::NoObservations),
                        &mut p_new,
                        &mut report,
                        Some(&obs),
                    );
                }
            }
            return Ok(report);
        }
        if self.variant.local == LocalUpdate::Robust {
            return Ok(self.update_robust(&mut rows, report, height.as_ref()));
        }
        let p = &self.params;
        let proj = Projection::new(&self.p, &rows);
        let r0 = noise::structured(&rows, p.s0_uu(), p.s0_ub());
        let mut steps: (Option<GroupStep<T>>, Option<GroupStep<T>>) = (None, None);
        // The posterior covariance (the prior stays in `self.p` until the
        // posterior passes its SPD check).
        let mut p_new = SMatrix::<T, N, N>::zeros();
        let result: Result<(Posterior<T, N, M>, Option<Iterations>), SkipReason> =
            match self.variant.local {
                LocalUpdate::Kalman => {
                    let r = match self.variant.noise {
                        NoiseModel::Fixed => Some(r0),
                        NoiseModel::Unified { compensate } => {
                            let sums = Self::sums(&rows, &proj);
                            self.adaptive
                                .step_unified(&sums, compensate, p)
                                .map(|step| {
                                    steps = (Some(step), Some(step));
                                    noise::uniform(rows.len(), step.var)
                                })
                        }
                        NoiseModel::Grouped { compensate } => {
                            let sums = Self::sums(&rows, &proj);
                            self.adaptive
                                .step_grouped(&sums, compensate, p)
                                .map(|(uu, ub)| {
                                    steps = (uu, ub);
                                    let var_uu = uu.map_or(p.s0_uu(), |s| s.var);
                                    let var_ub = ub.map_or(p.s0_ub(), |s| s.var);
                                    noise::structured(&rows, var_uu, var_ub)
                                })
                        }
                    };
                    match r {
                        Some(r) => update::kalman(&self.p, &proj, &rows, &r, &mut p_new)
                            .map(|post| (post, None)),
                        None => Err(SkipReason::NonFinite),
                    }
                }
                LocalUpdate::VariationalBayes => update::variational_bayes(
                    &self.p,
                    &rows,
                    &r0,
                    &mut self.vb,
                    &self.params,
                    &mut p_new,
                )
                .map(|(post, it)| (post, Some(it))),
                LocalUpdate::Correntropy => {
                    update::correntropy(&self.p, &proj, &rows, &r0, &self.params, &mut p_new)
                        .map(|(post, it)| (post, Some(it)))
                }
                LocalUpdate::Robust => Err(SkipReason::NoObservations), // handled above
            };
        let compensated = matches!(
            self.variant.noise,
            NoiseModel::Unified { compensate: true } | NoiseModel::Grouped { compensate: true }
        );
        let r_used = match &result {
            Ok((post, _)) => post.r,
            Err(_) => r0,
        };
        let (sig_uu, sig_ub) = noise::implied_sigmas(&rows, &r_used);
        let group = |rows_n: usize, sigma: Option<T>, step: Option<GroupStep<T>>| {
            sigma.map(|sigma_m| GroupReport {
                rows: rows_n as u8,
                sigma_m,
                lambda: if compensated {
                    step.map(|s| s.lambda)
                } else {
                    None
                },
                floored: step.is_some_and(|s| s.floored),
            })
        };
        report.uu = group(rows.uu_len(), sig_uu, steps.0);
        report.ub = group(rows.ub_len(), sig_ub, steps.1);
        self.commit(result, &mut p_new, &mut report, height.as_ref());
        Ok(report)
    }

    /// Applies a local posterior if it is SPD (spec §6 checks it before
    /// fusion; S-EKF never fuses). A posterior that fails is discarded: the
    /// prior takes its place, which is the spec's fallback, reported as a skip.
    ///
    /// A height observation is applied here, on the posterior of the range
    /// rows (or on the prior when there were none); without one, a started
    /// offset is still mapped through the range update. If the posterior
    /// then fails its check, the offset returns to its prior too.
    fn commit(
        &mut self,
        result: Result<(Posterior<T, N, M>, Option<Iterations>), SkipReason>,
        p_new: &mut SMatrix<T, N, N>,
        report: &mut UpdateReport<T, L, B>,
        height: Option<&HeightObs<T>>,
    ) {
        let offset_prior = self.offset;
        let result = match height {
            None => {
                // No height row this epoch, but the range rows still move
                // the state: the started offset's cross-covariance (and,
                // through it, `b` and `s`) must follow the update, or `c`
                // would be left against a covariance it no longer fits
                // (`s - c^T P^-1 c` goes negative). Nothing to do while the
                // offset is unstarted (the height aid off).
                if let Ok((post, _)) = &result {
                    self.offset.through_update(&self.p, p_new, &post.dx);
                }
                result
            }
            Some(obs) => self.height_row(result, p_new, report, obs),
        };
        let result = result.and_then(|(post, it)| {
            if crate::kernels::cholesky_into(p_new, &mut self.factor) {
                Ok((post, it))
            } else {
                Err(SkipReason::PosteriorNotPositiveDefinite)
            }
        });
        match result {
            Ok((post, iterations)) => {
                self.x += post.dx;
                self.p = *p_new;
                self.factor_ok = true;
                report.outcome = UpdateOutcome::Updated;
                report.iterations = iterations;
            }
            Err(reason) => {
                alert!("uav {}: update skipped", self.id);
                report.outcome = UpdateOutcome::Skipped(reason);
                self.offset = offset_prior;
                self.refactor();
            }
        }
    }

    /// The height row on the range rows' posterior (`result`, `p_new`), or
    /// on the prior when the epoch had no rows: maps the offset's
    /// cross-covariance through the range update, then applies the row.
    fn height_row(
        &mut self,
        result: Result<(Posterior<T, N, M>, Option<Iterations>), SkipReason>,
        p_new: &mut SMatrix<T, N, N>,
        report: &mut UpdateReport<T, L, B>,
        obs: &HeightObs<T>,
    ) -> Result<(Posterior<T, N, M>, Option<Iterations>), SkipReason> {
        let (mut post, it, from_prior) = match result {
            Ok((post, it)) => {
                // The prior as the update used it (dgcc-robust inflates it in place).
                self.offset.through_update(&self.p, p_new, &post.dx);
                (post, it, false)
            }
            Err(SkipReason::NoObservations) => {
                *p_new = self.p;
                let post = Posterior {
                    dx: SVector::zeros(),
                    r: SMatrix::zeros(),
                };
                (post, None, true)
            }
            Err(reason) => {
                report.height = Some(HeightReport {
                    dropped: Some(crate::height::HeightDrop::UpdateSkipped),
                    sigma_m: obs.std_m,
                    innovation_m: T::zero(),
                    weight: T::one(),
                    bias_m: self.offset.b,
                    bias_std_m: self.offset.s.sqrt(),
                });
                return Err(reason);
            }
        };
        let rep = self.offset.update(
            self.id,
            obs,
            &self.x,
            &mut post.dx,
            p_new,
            &self.variant,
            &self.params,
        );
        let dropped = rep.dropped.is_some();
        report.height = Some(rep);
        if from_prior && dropped {
            // Neither a range nor the height: nothing was observed.
            return Err(SkipReason::NoObservations);
        }
        Ok((post, it))
    }

    /// The local update of DGCC-Robust ([`crate::robust`]): per-link noise,
    /// robust weights, manoeuvre inflation; the link report names the
    /// reference actually used. Never inlined, so that its temporaries and
    /// those of the paper's updates do not add up in one stack frame of
    /// [`Node::update_with_height`] (the firmware's epoch stack).
    #[inline(never)]
    fn update_robust(
        &mut self,
        rows: &mut observation::Rows<T, M>,
        mut report: UpdateReport<T, L, B>,
        height: Option<&HeightObs<T>>,
    ) -> UpdateReport<T, L, B> {
        let mut p_new = SMatrix::<T, N, N>::zeros();
        let mut rr = RobustReport::default();
        let ctx = robust::Context {
            own: self.id,
            site: &self.site,
            params: &self.params,
        };
        // On a skip the links are left as they were (a copy advances).
        let mut links = self.links;
        let result = robust::update(
            &ctx,
            &self.x,
            &mut self.p,
            rows,
            &mut links,
            &mut p_new,
            &mut rr,
        );
        if result.is_ok() {
            self.links = links;
        }
        if rr.rebased {
            if let Some(s) = report
                .links
                .reference
                .and_then(|old| report.links.stations.get_mut(old))
            {
                *s = observation::LinkStatus::Used;
            }
            let new = rows.reference.map(usize::from);
            if let Some(s) = new.and_then(|b| report.links.stations.get_mut(b)) {
                *s = observation::LinkStatus::Reference;
            }
            report.links.reference = new;
        }
        let r_used = match &result {
            Ok(post) => post.r,
            Err(_) => noise::structured(rows, self.params.s0_uu(), self.params.s0_ub()),
        };
        let (sig_uu, sig_ub) = noise::implied_sigmas(rows, &r_used);
        let group = |n: usize, sigma: Option<T>| {
            sigma.map(|sigma_m| GroupReport {
                rows: n as u8,
                sigma_m,
                lambda: None,
                floored: false,
            })
        };
        report.uu = group(rows.uu_len(), sig_uu);
        report.ub = group(rows.ub_len(), sig_ub);
        report.robust = Some(rr);
        self.commit(
            result.map(|post| (post, None)),
            &mut p_new,
            &mut report,
            height,
        );
        report
    }

    /// Between [`Node::update`] and the next predict (before any fusion).
    pub(crate) fn is_updated(&self) -> bool {
        self.phase == Phase::Updated
    }

    /// The local-state mode's step after the update ([`crate::local`]):
    /// replaces the epoch's posterior by `(x, p)` when `x` is finite and `p`
    /// factorises (the factor becomes the message's, as after
    /// [`Node::update`]). `false`, nothing changed, otherwise or out of
    /// order (only between [`Node::update`] and the next predict).
    pub(crate) fn replace_posterior(&mut self, x: &SVector<T, N>, p: &SMatrix<T, N, N>) -> bool {
        if self.phase != Phase::Updated || !crate::kernels::all_finite(x.as_slice()) {
            return false;
        }
        let mut factor = SMatrix::<T, N, N>::zeros();
        if !crate::kernels::cholesky_into(p, &mut factor) {
            return false;
        }
        self.x = *x;
        self.p = *p;
        self.factor = factor;
        self.factor_ok = true;
        true
    }

    /// The adaptive recursion's input from the epoch's rows and prior projection.
    fn sums(rows: &observation::Rows<T, M>, proj: &Projection<T, N, M>) -> Sums<T> {
        let (muu, m) = (rows.uu_len(), rows.len());
        let z = rows.residuals();
        Sums {
            m_uu: muu,
            m_ub: m - muu,
            vtv_uu: sum_sq(&z[..muu]),
            vtv_ub: sum_sq(&z[muu..]),
            tr_uu: trace_range(&proj.hph, 0, muu),
            tr_ub: trace_range(&proj.hph, muu, m),
        }
    }

    /// Factorises the (unchanged) prior after a skipped update.
    fn refactor(&mut self) {
        self.factor_ok = crate::kernels::cholesky_into(&self.p, &mut self.factor);
    }

    /// The own term of the fusion: `Y = P^-1` from the update's factor.
    fn own_message(&self) -> Option<Message<T, N>> {
        let mut out = Message {
            sender: 0,
            epoch: 0,
            x: SVector::zeros(),
            info: SMatrix::zeros(),
            trace_p: T::zero(),
        };
        self.own_message_into(&mut out).then_some(out)
    }

    /// [`Node::own_message`] written into `out` (no 18x18 copy); `false`
    /// (and `out` unspecified) when there is none.
    fn own_message_into(&self, out: &mut Message<T, N>) -> bool {
        if !self.factor_ok {
            return false;
        }
        let trace_p = self.p.trace();
        if !trace_p.finite() {
            return false;
        }
        out.sender = self.id as u8;
        out.epoch = self.epoch;
        out.x = self.x;
        out.trace_p = trace_p;
        crate::kernels::inverse_from_cholesky(&self.factor, &mut out.info);
        crate::kernels::all_finite(out.info.as_slice())
    }

    /// The node's own message of this epoch, recognised by sender, epoch,
    /// state and trace (bit for bit): it is not factorised again.
    fn is_own(&self, msg: &Message<T, N>) -> bool {
        msg.sender as usize == self.id
            && msg.epoch == self.epoch
            && msg.x == self.x
            && msg.trace_p == self.p.trace()
            && crate::kernels::all_finite(msg.info.as_slice())
    }

    /// This UAV's fusion message from its local posterior (spec §6), `Y =
    /// P^-1` from the factor the update's SPD check left. `None` before
    /// [`Node::update`] of the epoch, or if the inverse is not finite. After
    /// [`Node::fuse`] it describes the fused state instead.
    pub fn message(&self) -> Option<Message<T, N>> {
        match self.phase {
            Phase::Updated => self.own_message(),
            Phase::Fused => Message::from_posterior(self.id as u8, self.epoch, &self.x, &self.p),
            _ => None,
        }
    }

    /// Sender and epoch of a received message (its content is checked after).
    /// [`Node::message`] as a [`Checked`] message: the node formed it from
    /// its own successful factorisation, so its content needs no check.
    pub fn checked_message(&self) -> Option<Checked<T, N>> {
        match self.phase {
            Phase::Updated => self.own_message().map(Checked::trusted),
            _ => None,
        }
    }

    /// [`Node::checked_message`] written into `slot` in place, for callers
    /// that keep their messages in fixed slots (the firmware: no copy of the
    /// message). `false` when there is none (before the update, or the
    /// update's factor failed); `slot` is then left empty (sender 255,
    /// which fusion refuses), so it never holds an unchecked message.
    pub fn message_into(&self, slot: &mut Checked<T, N>) -> bool {
        let ok = self.phase == Phase::Updated && self.own_message_into(slot.slot());
        if !ok {
            slot.clear();
        }
        ok
    }

    fn check_header(&self, msg: &Message<T, N>) -> Result<(), Rejection> {
        if msg.sender as usize >= L {
            return Err(Rejection::UnknownSender);
        }
        if msg.epoch < self.epoch {
            return Err(Rejection::Stale);
        }
        if msg.epoch > self.epoch {
            return Err(Rejection::Future);
        }
        if msg.sender as usize == self.id {
            // The node holds its own posterior: a message with its id that
            // is not that posterior is a second copy of its own term.
            return Err(Rejection::Duplicate);
        }
        Ok(())
    }

    /// Fast CI over the messages of this epoch that arrived (spec §6), in
    /// any order. The own term is the node's own posterior: passing its own
    /// message (from [`Node::message`]) among them saves one inversion.
    /// Late, future, duplicate, unknown, non-finite and non-positive-definite
    /// messages are counted and not fused; the content of every message
    /// (finite, positive definite) is checked here, once (dgcc-robust's
    /// containment test factorises each neighbour's information matrix:
    /// that factorisation is the positive-definiteness check). Must follow
    /// [`Node::update`].
    pub fn fuse(&mut self, messages: &[Message<T, N>]) -> Result<FuseReport<T, L>, Error> {
        self.fuse_incoming(messages)
    }

    /// [`Node::fuse`] over references to messages, for callers that keep
    /// them in fixed slots (`&[&own, &decoded[0], ...]`: no message is
    /// copied), e.g. decoded by [`crate::wire::Receiver::receive_raw_into`].
    pub fn fuse_refs(&mut self, messages: &[&Message<T, N>]) -> Result<FuseReport<T, L>, Error> {
        self.fuse_incoming(messages)
    }

    /// [`Node::fuse`] over [`Checked`] messages (from the wire receiver,
    /// which checked their content on decoding, or from
    /// [`Node::checked_message`], [`Node::message_into`]): their content is
    /// not factorised again. Takes the messages or references to them
    /// (`&[&Checked]`, for callers that keep messages in fixed slots).
    pub fn fuse_checked<C: crate::fusion::CheckedRef<T, N>>(
        &mut self,
        messages: &[C],
    ) -> Result<FuseReport<T, L>, Error> {
        self.fuse_incoming(messages)
    }

    fn fuse_incoming<I: Incoming<T, N>>(
        &mut self,
        messages: &[I],
    ) -> Result<FuseReport<T, L>, Error> {
        if self.phase != Phase::Updated {
            return Err(Error::OutOfOrder);
        }
        let mut report = FuseReport {
            outcome: FuseOutcome::NotCooperative,
            weights: [T::zero(); L],
            rejected: Rejections::default(),
            containment: None,
        };
        self.phase = Phase::Fused;
        if !self.variant.cooperative {
            return Ok(report);
        }
        let rp = &self.params.robust;
        // dgcc-robust's containment test factorises every neighbour's
        // information matrix: that factorisation is the content check's
        // positive-definiteness test, so it is not run twice.
        let contain = self.variant.local == LocalUpdate::Robust && rp.containment;
        let mut own_idx = None;
        let mut by_sender: [Option<usize>; L] = [None; L];
        // Containment (spec §11 [design]): each neighbour's UAV blocks
        // against the own posterior scale its CI weight (1: consistent or
        // not tested; 0: left out or refused).
        let mut scale = [T::one(); L];
        for (idx, incoming) in messages.iter().enumerate() {
            let msg = incoming.incoming();
            if own_idx.is_none() && self.is_own(msg) {
                own_idx = Some(idx);
                continue;
            }
            // Cheap checks first: a late or duplicate message is not factorised.
            let verdict = self.check_header(msg).and_then(|()| {
                let s = msg.sender as usize % L;
                if by_sender[s].is_some() {
                    Err(Rejection::Duplicate)
                } else if contain {
                    if !incoming.content_checked() {
                        msg.check_values()?;
                    }
                    // The test's factorisation of Y is the message's
                    // positive-definiteness check (a refused message does
                    // not take its sender's place: a later copy may).
                    match containment_scale(&self.x, &self.p, msg, rp.containment_chi2) {
                        Ok(c) => scale[s] = c,
                        Err(Containment::Untestable) => scale[s] = T::zero(),
                        Err(Containment::NotPositiveDefinite) => {
                            scale[s] = T::zero();
                            return Err(Rejection::NotPositiveDefinite);
                        }
                    }
                    Ok(())
                } else if incoming.content_checked() {
                    Ok(())
                } else {
                    msg.check_content()
                }
            });
            match verdict {
                Err(r) => report.rejected.count(r),
                Ok(()) => by_sender[msg.sender as usize] = Some(idx),
            }
        }
        let computed;
        let own: &Message<T, N> = match own_idx {
            Some(i) => messages[i].incoming(),
            None => match self.own_message() {
                Some(m) => {
                    computed = m;
                    &computed
                }
                None => {
                    report.outcome = FuseOutcome::FusedNotPositiveDefinite;
                    return Ok(report);
                }
            },
        };
        let others = by_sender
            .iter()
            .filter_map(|i| i.map(|i| messages[i].incoming()));
        let set_weight = |j: usize, w: T| {
            if let Some(slot) = report.weights.get_mut(j) {
                *slot = w;
            }
        };
        if !self.factor_ok {
            // No factor of the local posterior: no own term can be formed
            // (a message that claims to be it is not), and the fused
            // covariance below could not be restored on failure.
            report.outcome = FuseOutcome::FusedNotPositiveDefinite;
            return Ok(report);
        }
        // The fused covariance is written straight into `self.p`.
        #[cfg(feature = "ici")]
        let ici = self.variant.local == LocalUpdate::Robust && rp.ici;
        #[cfg(not(feature = "ici"))]
        let ici = false;
        let mut carry = SVector::<T, N>::zeros();
        if ici && self.offset.started {
            carry = self.offset.c;
        }
        let fused = match () {
            #[cfg(feature = "ici")]
            () if ici => {
                if contain {
                    report.containment = Some(scale);
                }
                let p_own = self.p;
                crate::fusion::ici_scaled(
                    own,
                    &p_own,
                    others,
                    |j| scale[j % L],
                    rp.ici_steps,
                    set_weight,
                    &mut carry,
                    &mut self.p,
                )
            }
            () if contain => {
                report.containment = Some(scale);
                fast_ci_scaled(own, others, |j| scale[j % L], set_weight, &mut self.p)
            }
            () => fast_ci(own, others, set_weight, &mut self.p),
        };
        match fused {
            Ok(x) => {
                self.x = x;
                report.outcome = FuseOutcome::Fused;
                if ici {
                    self.offset.set_cross(carry);
                } else {
                    let w_own = report.weights.get(self.id).copied().unwrap_or(T::zero());
                    self.offset.through_fusion(&self.factor, &self.p, w_own);
                }
            }
            Err(failure) => {
                if failure == FastCiFailure::NonFinite {
                    // `self.p` was overwritten: the local posterior again,
                    // from its factor (P = L L^T: SPD, equal to it up to
                    // rounding).
                    crate::kernels::product_llt(&self.factor, &mut self.p);
                }
                report.weights = [T::zero(); L];
                report.outcome = FuseOutcome::FusedNotPositiveDefinite;
            }
        }
        Ok(report)
    }

    /// The height sensor's offset estimate and its variance (m, m^2), once
    /// a height observation has started it ([`Node::update_with_height`]).
    pub fn height_offset(&self) -> Option<(T, T)> {
        self.offset
            .started
            .then_some((self.offset.b, self.offset.s))
    }

    /// The offset's cross-covariance with the state, `Cov(x, b)` (m^2 and
    /// m^2/s), once started.
    pub fn height_cross_covariance(&self) -> Option<&SVector<T, N>> {
        self.offset.started.then_some(&self.offset.c)
    }

    /// This UAV's estimate of itself (spec §6a): after fusion for a
    /// cooperative filter, after the update for S-EKF.
    pub fn estimate(&self) -> Estimate<T> {
        // `id < L` is the constructor's invariant.
        self.block_estimate(self.id.min(L - 1))
    }

    /// This filter's estimate of UAV `u`; `None` if `u` is not below `L`.
    pub fn estimate_of(&self, u: usize) -> Option<Estimate<T>> {
        (u < L).then(|| self.block_estimate(u))
    }

    /// The estimate held in UAV block `u < L`.
    fn block_estimate(&self, u: usize) -> Estimate<T> {
        let h = 3 * L;
        let mut state = Kinematic::default();
        let mut tr = T::zero();
        for a in 0..3 {
            state.pos[a] = self.x[3 * u + a];
            state.vel[a] = self.x[h + 3 * u + a];
            tr += self.p[(3 * u + a, 3 * u + a)];
        }
        let c = |a: usize, b: usize| self.p[(3 * u + a, 3 * u + b)];
        Estimate {
            state,
            pos_std_m: tr.sqrt(),
            pos_cov_m2: [c(0, 0), c(0, 1), c(0, 2), c(1, 1), c(1, 2), c(2, 2)],
        }
    }

    /// The UAV this filter runs on.
    pub fn id(&self) -> usize {
        self.id
    }

    /// The algorithm.
    pub fn algorithm(&self) -> Algorithm {
        self.algorithm
    }

    /// The parameters.
    pub fn params(&self) -> &Params<T> {
        &self.params
    }

    /// The whole state `x = [p^1..p^L, v^1..v^L]`.
    pub fn state(&self) -> &SVector<T, N> {
        &self.x
    }

    /// The whole covariance P.
    pub fn covariance(&self) -> &SMatrix<T, N, N> {
        &self.p
    }

    /// The adaptive recursion's state.
    pub fn adaptive(&self) -> &Adaptive<T> {
        &self.adaptive
    }

    /// VBAKF's statistics.
    pub fn vb_state(&self) -> &VbState<T, M> {
        &self.vb
    }

    /// dgcc-robust's `input` estimate of each UAV's unmodelled acceleration.
    pub fn input_estimate(&self) -> &InputEstimate<T, N> {
        &self.input
    }

    /// DGCC-Robust's per-link noise state.
    pub fn link_noise(&self) -> &LinkNoise<T, L, B> {
        &self.links
    }

    /// The epoch of the last [`Node::predict`].
    pub fn epoch(&self) -> u32 {
        self.epoch
    }

    /// The reference station of the last epoch with a U-B group.
    pub fn reference(&self) -> Option<usize> {
        self.reference
    }
}

fn sum_sq<T: Real>(v: &[T]) -> T {
    v.iter().fold(T::zero(), |s, &x| s + x * x)
}

fn trace_range<T: Real, const M: usize>(a: &SMatrix<T, M, M>, lo: usize, hi: usize) -> T {
    (lo..hi).fold(T::zero(), |s, i| s + a[(i, i)])
}
