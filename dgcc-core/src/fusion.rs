//! Fast Covariance Intersection in information form (spec §6, Niehsen 2002).
//!
//! A [`Message`] carries a UAV's local posterior as its information matrix
//! `Y = P^-1` plus `tr P` for the weights (the spec's \[choice\]): the sender
//! needs `Y` for its own fusion anyway, so every receiver saves one
//! inversion per neighbour.

use crate::kernels::{
    axpy, cholesky, cholesky_into, cholesky_solve, col_of, inverse_block_from_factor,
    inverse_factor_cholesky, inverse_from_cholesky, invert_cholesky, symmetrize,
};
use crate::real::Real;
use nalgebra::{SMatrix, SVector};

/// The fusion message `M^i = (i, k, x^i+, P^i+)` of spec §6, with `P`
/// given as its inverse.
///
/// Invariant of a message built by [`crate::Node::message`]: `x` and `info`
/// finite, `info` symmetric positive definite, `trace_p > 0`. A received
/// message is checked against all of these before it is fused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Message<T, const N: usize> {
    /// The sending UAV's index.
    pub sender: u8,
    /// The epoch of the local posterior.
    pub epoch: u32,
    /// The sender's total-state estimate of the whole swarm (positions m, velocities m/s).
    pub x: SVector<T, N>,
    /// `Y = P^-1` of the sender's local posterior.
    pub info: SMatrix<T, N, N>,
    /// `tr P` of the same posterior (m^2 and (m/s)^2 together).
    pub trace_p: T,
}

/// Why a message was not fused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Rejection {
    /// The sender index is not below `L`.
    UnknownSender,
    /// From an earlier epoch (late).
    Stale,
    /// From a later epoch than the receiver's.
    Future,
    /// A second message from the same sender for this epoch.
    Duplicate,
    /// A non-finite value in the state, the information matrix or the trace.
    NonFinite,
    /// The information matrix is not positive definite or the trace not positive.
    NotPositiveDefinite,
}

/// Counts of rejected messages, by reason (saturating, `u32` like
/// [`crate::wire::WireDrops`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Rejections {
    /// [`Rejection::UnknownSender`].
    pub unknown_sender: u32,
    /// [`Rejection::Stale`].
    pub stale: u32,
    /// [`Rejection::Future`].
    pub future: u32,
    /// [`Rejection::Duplicate`].
    pub duplicate: u32,
    /// [`Rejection::NonFinite`].
    pub non_finite: u32,
    /// [`Rejection::NotPositiveDefinite`].
    pub not_positive_definite: u32,
}

impl Rejections {
    /// Counts one rejection.
    pub fn count(&mut self, r: Rejection) {
        let c = match r {
            Rejection::UnknownSender => &mut self.unknown_sender,
            Rejection::Stale => &mut self.stale,
            Rejection::Future => &mut self.future,
            Rejection::Duplicate => &mut self.duplicate,
            Rejection::NonFinite => &mut self.non_finite,
            Rejection::NotPositiveDefinite => &mut self.not_positive_definite,
        };
        *c = c.saturating_add(1);
    }

    /// All rejections.
    pub fn total(&self) -> u32 {
        self.unknown_sender
            .saturating_add(self.stale)
            .saturating_add(self.future)
            .saturating_add(self.duplicate)
            .saturating_add(self.non_finite)
            .saturating_add(self.not_positive_definite)
    }
}

impl<T: Real, const N: usize> Message<T, N> {
    /// The message of a posterior `(x, P)`: `None` if `P` is not symmetric
    /// positive definite (or anything is not finite).
    pub fn from_posterior(
        sender: u8,
        epoch: u32,
        x: &SVector<T, N>,
        p: &SMatrix<T, N, N>,
    ) -> Option<Self> {
        if !(crate::kernels::all_finite(x.as_slice()) && crate::kernels::all_finite(p.as_slice())) {
            return None;
        }
        let trace_p = p.trace();
        if trace_p <= T::zero() {
            return None;
        }
        let mut out = Some(Message {
            sender,
            epoch,
            x: *x,
            info: SMatrix::zeros(),
            trace_p,
        });
        if let Some(m) = &mut out {
            if !cholesky_into(p, &mut m.info) {
                return None;
            }
            invert_cholesky(&mut m.info);
            if !crate::kernels::all_finite(m.info.as_slice()) {
                return None;
            }
        }
        out
    }

    /// Checks a message's content (not its sender or epoch): finite values,
    /// positive trace, positive definite information matrix.
    pub fn check_content(&self) -> Result<(), Rejection> {
        self.check_values()?;
        // Symmetric by construction on the sender; a received matrix is
        // judged on its upper triangle, as the factorisation reads it.
        let mut l = SMatrix::<T, N, N>::zeros();
        if !cholesky_into(&self.info, &mut l) {
            return Err(Rejection::NotPositiveDefinite);
        }
        Ok(())
    }

    /// [`Message::check_content`] of a message whose information matrix is
    /// exactly the mirror of its upper triangle (the wire decoder writes it
    /// so): the same verdict, without the finiteness pass over `info` when
    /// the factorisation succeeds (a successful factorisation implies a
    /// finite upper triangle, hence a finite mirror); on a failure that
    /// pass tells a non-finite matrix from one not positive definite.
    pub(crate) fn check_content_mirrored(&self) -> Result<(), Rejection> {
        if !(crate::kernels::all_finite(self.x.as_slice()) && self.trace_p.finite()) {
            return Err(Rejection::NonFinite);
        }
        let not_pd = |info: &SMatrix<T, N, N>| {
            if crate::kernels::all_finite(info.as_slice()) {
                Rejection::NotPositiveDefinite
            } else {
                Rejection::NonFinite
            }
        };
        if self.trace_p <= T::zero() {
            return Err(not_pd(&self.info));
        }
        let mut l = SMatrix::<T, N, N>::zeros();
        if !cholesky_into(&self.info, &mut l) {
            return Err(not_pd(&self.info));
        }
        Ok(())
    }

    /// The part of [`Message::check_content`] before the factorisation:
    /// finite values and a positive trace. Fusion that factorises every
    /// information matrix anyway (dgcc-robust's containment test) runs
    /// this and lets its own factorisation be the positive-definiteness test.
    pub(crate) fn check_values(&self) -> Result<(), Rejection> {
        if !(crate::kernels::all_finite(self.x.as_slice())
            && crate::kernels::all_finite(self.info.as_slice())
            && self.trace_p.finite())
        {
            return Err(Rejection::NonFinite);
        }
        if self.trace_p <= T::zero() {
            return Err(Rejection::NotPositiveDefinite);
        }
        Ok(())
    }
}

/// A message whose content passed [`Message::check_content`] (finite
/// values, positive trace, positive definite information matrix), or an
/// empty slot whose sender (255) no swarm has, which fusion refuses. Only
/// [`Checked::new`], the wire receiver and the node's own
/// [`crate::Node::checked_message`] make one, so
/// [`crate::Node::fuse_checked`] does not factorise it again.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checked<T, const N: usize>(Message<T, N>);

impl<T: Real, const N: usize> Checked<T, N> {
    /// Checks the content of `m`.
    pub fn new(m: Message<T, N>) -> Result<Self, Rejection> {
        m.check_content()?;
        Ok(Checked(m))
    }

    /// For messages this crate has just checked or formed from a successful factorisation.
    pub(crate) fn trusted(m: Message<T, N>) -> Self {
        Checked(m)
    }

    /// A slot to decode into (the wire receiver), invalid until filled:
    /// its sender (255) is refused by fusion.
    pub fn empty() -> Self {
        Checked(Message {
            sender: u8::MAX,
            epoch: 0,
            x: SVector::zeros(),
            info: SMatrix::zeros(),
            trace_p: T::zero(),
        })
    }

    /// Empties the slot (sender 255: fusion refuses it).
    pub fn clear(&mut self) {
        self.0.sender = u8::MAX;
    }

    /// The message to decode into; the caller restores the invariant
    /// (content checked, or sender 255).
    pub(crate) fn slot(&mut self) -> &mut Message<T, N> {
        &mut self.0
    }

    /// The message.
    pub fn message(&self) -> &Message<T, N> {
        &self.0
    }

    /// The message, by value.
    pub fn into_message(self) -> Message<T, N> {
        self.0
    }
}

/// What fusion takes: a plain [`Message`] (its content is checked on
/// arrival, [`crate::Node::fuse`]) or a [`Checked`] one
/// ([`crate::Node::fuse_checked`]).
pub trait Incoming<T, const N: usize> {
    /// The message.
    fn incoming(&self) -> &Message<T, N>;
    /// Its content was already checked.
    fn content_checked(&self) -> bool;
}

impl<T: Real, const N: usize> Incoming<T, N> for Message<T, N> {
    fn incoming(&self) -> &Message<T, N> {
        self
    }
    fn content_checked(&self) -> bool {
        false
    }
}

impl<T: Real, const N: usize> Incoming<T, N> for Checked<T, N> {
    fn incoming(&self) -> &Message<T, N> {
        &self.0
    }
    fn content_checked(&self) -> bool {
        true
    }
}

/// A reference to a message whose content fusion checks.
impl<T: Real, const N: usize> Incoming<T, N> for &Message<T, N> {
    fn incoming(&self) -> &Message<T, N> {
        self
    }
    fn content_checked(&self) -> bool {
        false
    }
}

/// A [`Checked`] message or a reference to one: what
/// [`crate::Node::fuse_checked`] takes (sealed: only these two).
pub trait CheckedRef<T, const N: usize>: Incoming<T, N> + sealed::Sealed {}

impl<T: Real, const N: usize> CheckedRef<T, N> for Checked<T, N> {}
impl<T: Real, const N: usize> CheckedRef<T, N> for &Checked<T, N> {}

/// A reference to a checked message (a caller that keeps its messages in
/// fixed slots passes `&[&own, &decoded[0], ...]`: no message is copied).
impl<T: Real, const N: usize> Incoming<T, N> for &Checked<T, N> {
    fn incoming(&self) -> &Message<T, N> {
        &self.0
    }
    fn content_checked(&self) -> bool {
        true
    }
}

mod sealed {
    pub trait Sealed {}
    impl<T, const N: usize> Sealed for super::Checked<T, N> {}
    impl<T, const N: usize> Sealed for &super::Checked<T, N> {}
}

/// Why [`fast_ci`] did not fuse.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FastCiFailure {
    /// The fused information is not positive definite: `p` is untouched.
    NotPositiveDefinite,
    /// The fused state or covariance is not finite: `p` is garbage and the
    /// caller restores it.
    NonFinite,
}

/// Fast CI over `own` and `others` (already checked), spec §6:
/// `w_j = (1/tr P^j) / sum_r (1/tr P^r)`, `P_CI^-1 = sum_j w_j Y_j`,
/// `x_CI = x_own + P_CI sum_j w_j Y_j (x_j - x_own)`, sums over `own` first
/// then `others` in the order given (ascending sender). Writes the weights
/// into `weights` in the same order and the fused covariance `P_CI` into
/// `p` (in place: no copy of the 18x18 result); returns the fused state.
pub(crate) fn fast_ci<'a, T: Real, const N: usize>(
    own: &Message<T, N>,
    others: impl Iterator<Item = &'a Message<T, N>> + Clone,
    weights: impl FnMut(usize, T),
    p: &mut SMatrix<T, N, N>,
) -> Result<SVector<T, N>, FastCiFailure> {
    // A scale of exactly 1 leaves every product bit-identical.
    fast_ci_scaled(own, others, |_| T::one(), weights, p)
}

/// [`fast_ci`] with the Fast CI weight of every source multiplied by
/// `scale(sender)` in `[0, 1]` before normalisation (the own term's scale
/// is 1): `w_j = c_j (1/tr P^j) / sum_r c_r (1/tr P^r)`. Still a convex
/// combination of information matrices, hence a covariance intersection.
pub(crate) fn fast_ci_scaled<'a, T: Real, const N: usize>(
    own: &Message<T, N>,
    others: impl Iterator<Item = &'a Message<T, N>> + Clone,
    scale: impl Fn(usize) -> T,
    mut weights: impl FnMut(usize, T),
    p: &mut SMatrix<T, N, N>,
) -> Result<SVector<T, N>, FastCiFailure> {
    let mut inv_sum = T::one() / own.trace_p;
    for o in others.clone() {
        inv_sum += (T::one() / o.trace_p) * scale(o.sender as usize);
    }
    let w_own = (T::one() / own.trace_p) / inv_sum;
    weights(own.sender as usize, w_own);
    // `map` writes the scaled copy in place (`info * w` would clone, scale,
    // then move: two 18x18 copies on the target).
    let mut y = own.info.map(|v| v * w_own);
    let mut b = SVector::<T, N>::zeros();
    for o in others {
        let w = ((T::one() / o.trace_p) * scale(o.sender as usize)) / inv_sum;
        weights(o.sender as usize, w);
        // y += w Y_j;  b += w Y_j (x_j - x_own), by contiguous columns.
        axpy(y.as_mut_slice(), w, o.info.as_slice());
        for j in 0..N {
            let f = w * (o.x[j] - own.x[j]);
            axpy(b.as_mut_slice(), f, col_of(&o.info, j));
        }
    }
    symmetrize(&mut y);
    if !cholesky(&mut y) {
        return Err(FastCiFailure::NotPositiveDefinite);
    }
    let dx = cholesky_solve(&y, &b);
    inverse_from_cholesky(&y, p);
    let x = own.x + dx;
    if !(crate::kernels::all_finite(x.as_slice()) && crate::kernels::all_finite(p.as_slice())) {
        return Err(FastCiFailure::NonFinite);
    }
    Ok(x)
}

/// Containment test of a neighbour's message against the own estimate
/// (spec §11 \[design\]): for every UAV block u (its 3 positions and 3
/// velocities) `d2_u = dx_u^T (P_own,u + P_msg,u)^-1 dx_u` with
/// `dx = x_msg - x_own`, `P_msg = Y^-1`; the scale is `min(1, chi2 / max_u d2_u)` (1 for
/// a consistent message, continuous above the level). The factorisation of `Y` is the content check's
/// ([`Message::check_content`]): a message whose `Y` is not positive
/// definite gives [`Containment::NotPositiveDefinite`] (fusion rejects it,
/// as the content check would have); a block covariance that is not
/// positive definite or a value that is not finite gives
/// [`Containment::Untestable`] (the message is left out: scale 0).
pub(crate) fn containment_scale<T: Real, const N: usize>(
    x_own: &SVector<T, N>,
    p_own: &SMatrix<T, N, N>,
    msg: &Message<T, N>,
    chi2: T,
) -> Result<T, Containment> {
    // Only the 6 x 6 UAV blocks of P_msg = Y^-1 are needed: from
    // V = L^-T (Y = L L^T), P_msg[i, j] = sum_{k >= max(i, j)} V[i, k] V[j, k],
    // which is half the work of the whole inverse.
    let mut v = SMatrix::<T, N, N>::zeros();
    if !cholesky_into(&msg.info, &mut v) {
        return Err(Containment::NotPositiveDefinite);
    }
    inverse_factor_cholesky(&mut v);
    let h = N / 2;
    let mut worst = T::zero();
    for u in 0..h / 3 {
        let idx: [usize; 6] =
            core::array::from_fn(|a| if a < 3 { 3 * u + a } else { h + 3 * u + a - 3 });
        let p_msg = inverse_block_from_factor(&v, &idx);
        let mut c = SMatrix::<T, 6, 6>::zeros();
        let mut d = SVector::<T, 6>::zeros();
        for a in 0..6 {
            d[a] = msg.x[idx[a]] - x_own[idx[a]];
            for b in 0..=a {
                let e = p_own[(idx[a], idx[b])] + p_msg[(a, b)];
                c[(a, b)] = e;
                c[(b, a)] = e;
            }
        }
        if !cholesky(&mut c) {
            return Err(Containment::Untestable);
        }
        let s = cholesky_solve(&c, &d);
        let d2 = d.dot(&s);
        if !d2.finite() {
            return Err(Containment::Untestable);
        }
        if d2 > worst {
            worst = d2;
        }
    }
    Ok(if worst > chi2 { chi2 / worst } else { T::one() })
}

/// Why [`containment_scale`] gave no scale.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Containment {
    /// The message's information matrix is not positive definite.
    NotPositiveDefinite,
    /// A block covariance is not positive definite or the statistic is not finite.
    Untestable,
}
