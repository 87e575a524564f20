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
#[cfg(feature = "ici")]
use nalgebra::linalg::Cholesky;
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

#[cfg(feature = "ici")]
/// Sequential Inverse Covariance Intersection (Noack, Sijs, Reinhardt and
/// Hanebeck 2017), dgcc-robust's `ici` switch (docs/algorithm.md §11.1).
/// For two estimates `a` (the running fused one, starting from the own
/// local posterior `x_own = own.x`, `P_a = p_own`, `Y_a = own.info`) and
/// `b` (a neighbour's message, its information scaled by `scale(sender)`
/// in `[0, 1]`, as [`fast_ci_scaled`] scales its weight; 0 leaves it out),
/// with `G = (w P_a + (1 - w) P_b)^-1`:
/// `Y = Y_a + Y_b - G` and `x = x_a + Y^-1 (Y_b - (1 - w) G)(x_b - x_a)`;
/// `w` in `[0, 1]` minimises `tr Y^-1` by a golden-section search of
/// `steps` evaluations (the endpoints, which keep one of the two, are
/// candidates too). By the convexity of the matrix inverse,
/// `G <= w Y_a + (1 - w) Y_b`, so `Y >= (1 - w) Y_a + w Y_b`: the result is
/// at least as tight as a covariance intersection and SPD whenever the two
/// are. Messages are taken one at a time in the order given. A step whose
/// matrices do not factorise (rounding) leaves the running estimate as it
/// was and gives that message weight 0.
///
/// Reports through `weights` the own term's share (the product of the `w`
/// of the steps) and each fused message's `1 - w`; maps `carry` (a
/// cross-covariance with the state, e.g. the height offset's) through each
/// step's gain on the running estimate, `carry <- Y^-1 (Y_a - w G) carry`.
/// Writes the fused covariance into `p` and returns the fused state.
///
/// Its factorisations are nalgebra's, not the project's kernels: this mode
/// runs on the host only (off by default), and new call sites of the
/// kernels changed how the compiler inlined them into the flight path
/// (DGCC-AKF's epoch on the M4F +5.3k instructions).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn ici_scaled<'a, T: Real, const N: usize>(
    own: &Message<T, N>,
    p_own: &SMatrix<T, N, N>,
    others: impl Iterator<Item = &'a Message<T, N>>,
    scale: impl Fn(usize) -> T,
    steps: u8,
    mut weights: impl FnMut(usize, T),
    carry: &mut SVector<T, N>,
    p: &mut SMatrix<T, N, N>,
) -> Result<SVector<T, N>, FastCiFailure> {
    let mut x_a = own.x;
    let mut y_a = own.info;
    let mut p_a = *p_own;
    let mut w_own = T::one();
    // Work matrices: the message's (scaled) information, and G and Y of
    // the trial weight.
    let mut y_b = SMatrix::<T, N, N>::zeros();
    let mut g = SMatrix::<T, N, N>::zeros();
    let mut yf = SMatrix::<T, N, N>::zeros();
    for o in others {
        let c = scale(o.sender as usize);
        // A scale that is 0 or NaN leaves the message out.
        if c.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
            weights(o.sender as usize, T::zero());
            continue;
        }
        y_b.copy_from(&o.info);
        if c < T::one() {
            y_b *= c;
        }
        symmetrize(&mut y_b);
        // nalgebra's inverse is symmetric only to rounding: mirrored here
        // and below, so that every covariance handed on is exactly so.
        let mut p_b = match Cholesky::new(y_b) {
            Some(ch) => ch.inverse(),
            None => {
                weights(o.sender as usize, T::zero());
                continue;
            }
        };
        symmetrize(&mut p_b);
        // tr Y(w)^-1; +inf where a factorisation fails. Leaves G in `g`
        // and Y in `yf` for the last w evaluated.
        let eval = |w: T, g: &mut SMatrix<T, N, N>, yf: &mut SMatrix<T, N, N>| -> T {
            let inf = T::one() / T::zero();
            for ((gv, a), b) in g.iter_mut().zip(p_a.iter()).zip(p_b.iter()) {
                *gv = w * *a + (T::one() - w) * *b;
            }
            symmetrize(g);
            match Cholesky::new(*g) {
                Some(ch) => *g = ch.inverse(),
                None => return inf,
            }
            symmetrize(g);
            for (((f, a), b), gv) in yf.iter_mut().zip(y_a.iter()).zip(y_b.iter()).zip(g.iter()) {
                *f = *a + *b - *gv;
            }
            symmetrize(yf);
            let Some(ch) = Cholesky::new(*yf) else {
                return inf;
            };
            let tr = ch.inverse().trace();
            if tr.finite() { tr } else { inf }
        };
        // Golden-section search on [0, 1]; the endpoints are the two
        // estimates alone (tr P_b at w = 1, tr P_a at w = 0).
        let tr_a = p_a.trace();
        let tr_b = p_b.trace();
        let (mut best_w, mut best_f) = if tr_b < tr_a {
            (T::one(), tr_b)
        } else {
            (T::zero(), tr_a)
        };
        let r = T::lit(0.618_033_988_749_894_8);
        let (mut lo, mut hi) = (T::zero(), T::one());
        let mut x1 = hi - r * (hi - lo);
        let mut x2 = lo + r * (hi - lo);
        let mut f1 = eval(x1, &mut g, &mut yf);
        let mut f2 = eval(x2, &mut g, &mut yf);
        for (w, f) in [(x1, f1), (x2, f2)] {
            if f < best_f {
                best_w = w;
                best_f = f;
            }
        }
        for _ in 2..steps.max(2) {
            if f1 < f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - r * (hi - lo);
                f1 = eval(x1, &mut g, &mut yf);
                if f1 < best_f {
                    best_w = x1;
                    best_f = f1;
                }
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + r * (hi - lo);
                f2 = eval(x2, &mut g, &mut yf);
                if f2 < best_f {
                    best_w = x2;
                    best_f = f2;
                }
            }
        }
        let w = best_w;
        // The final factorisations at the chosen interior weight (the
        // search's last evaluation need not be at it).
        let ok = w > T::zero() && w < T::one() && eval(w, &mut g, &mut yf).finite();
        if w == T::zero() {
            // The message alone would not tighten the own estimate.
            weights(o.sender as usize, T::zero());
            continue;
        }
        if w == T::one() {
            // The message is tighter than the running estimate in trace:
            // keep the message (a consistent estimate in its own right).
            for j in 0..N {
                // carry <- 0: the message does not depend on the own estimate.
                carry[j] = T::zero();
            }
            x_a = o.x;
            y_a.copy_from(&y_b);
            p_a.copy_from(&p_b);
            w_own = T::zero();
            weights(o.sender as usize, T::one());
            continue;
        }
        if !ok {
            weights(o.sender as usize, T::zero());
            continue;
        }
        // g = G, yf = Y. The gains: K_b = Y_b - (1 - w) G on
        // (x_b - x_a), K_a = Y_a - w G on the carried cross-covariance.
        let Some(ch) = Cholesky::new(yf) else {
            weights(o.sender as usize, T::zero());
            continue;
        };
        let mut d = SVector::<T, N>::zeros();
        let mut ca = SVector::<T, N>::zeros();
        let one_w = T::one() - w;
        for j in 0..N {
            let dj = o.x[j] - x_a[j];
            let cj = carry[j];
            for i in 0..N {
                d[i] += (y_b[(i, j)] - one_w * g[(i, j)]) * dj;
                ca[i] += (y_a[(i, j)] - w * g[(i, j)]) * cj;
            }
        }
        x_a += ch.solve(&d);
        *carry = ch.solve(&ca);
        y_a.copy_from(&yf);
        p_a = ch.inverse();
        symmetrize(&mut p_a);
        w_own *= w;
        weights(o.sender as usize, one_w);
    }
    weights(own.sender as usize, w_own);
    if !(crate::kernels::all_finite(x_a.as_slice()) && crate::kernels::all_finite(p_a.as_slice())) {
        return Err(FastCiFailure::NonFinite);
    }
    p.copy_from(&p_a);
    Ok(x_a)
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

#[cfg(all(test, feature = "ici"))]
mod tests {
    extern crate std;
    use super::*;
    use proptest::prelude::*;

    fn msg<const N: usize>(
        sender: u8,
        x: SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
    ) -> Message<f64, N> {
        Message {
            sender,
            epoch: 0,
            x,
            info: p.try_inverse().unwrap(),
            trace_p: p.trace(),
        }
    }

    /// A random SPD matrix `A A^T + 0.1 I` from entries in [-1, 1].
    fn spd<const N: usize>(v: &[f64]) -> SMatrix<f64, N, N> {
        let a = SMatrix::<f64, N, N>::from_fn(|i, j| v[(i * N + j) % v.len()]);
        a * a.transpose() + SMatrix::identity() * 0.1
    }

    /// Hand case (three copies of one 2-D case, the kernels work in blocks
    /// of 6): a = 0 with P_a = diag(1, 4, ...), b = 1 with
    /// P_b = diag(4, 1, ...). By symmetry w = 1/2: Gamma = 2.5 I,
    /// G = 0.4 I, Y = diag(1 + 0.25 - 0.4, 0.25 + 1 - 0.4) = 0.85 I, and
    /// x = Y^-1 (Y_b - G / 2) 1 = (0.05, 0.8, ...) / 0.85. CI at w = 1/2
    /// would give P = 1.6 I.
    #[test]
    fn hand_case_two_estimates() {
        let pa =
            SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from([1.0, 4.0, 1.0, 4.0, 1.0, 4.0]));
        let pb =
            SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from([4.0, 1.0, 4.0, 1.0, 4.0, 1.0]));
        let own = msg(0, SVector::zeros(), &pa);
        let other = msg(1, SVector::repeat(1.0), &pb);
        let mut p = SMatrix::zeros();
        let mut w = [0.0; 2];
        let mut carry = SVector::<f64, 6>::zeros();
        carry[0] = 1.0;
        let x = ici_scaled(
            &own,
            &pa,
            [&other].into_iter(),
            |_| 1.0,
            32,
            |j, v| w[j] = v,
            &mut carry,
            &mut p,
        )
        .unwrap();
        // The search finds w to about 0.618^30 = 5e-7; x and each entry of
        // P move to first order in w (only the trace is stationary).
        for i in 0..6 {
            let want = if i % 2 == 0 { 0.05 / 0.85 } else { 0.8 / 0.85 };
            assert!((x[i] - want).abs() < 1e-6, "{x}");
            for j in 0..6 {
                let want = if i == j { 1.0 / 0.85 } else { 0.0 };
                assert!((p[(i, j)] - want).abs() < 1e-6, "{p}");
            }
        }
        assert!((p.trace() - 6.0 / 0.85).abs() < 1e-9);
        assert!(
            (w[0] - 0.5).abs() < 1e-6 && (w[1] - 0.5).abs() < 1e-6,
            "{w:?}"
        );
        // The own gain Y^-1 (Y_a - G / 2) = diag(1 - 0.2, 0.25 - 0.2) / 0.85.
        assert!((carry[0] - 0.8 / 0.85).abs() < 1e-6);
        assert!(carry.rows(1, 5).norm() < 1e-12, "{carry}");
    }

    /// A message that carries nothing new (the same estimate) is not used,
    /// and a scale of 0 leaves a message out.
    #[test]
    fn nothing_new_and_left_out() {
        let pa = spd::<6>(&[0.3, -0.2, 0.5, 0.1, 0.7, -0.4, 0.2, 0.9, -0.6, 0.3, 0.8]);
        let own = msg(0, SVector::from([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), &pa);
        let twin = msg(1, own.x, &pa);
        let far = msg(2, SVector::repeat(9.0), &(pa * 0.01));
        let mut p = SMatrix::zeros();
        let mut w = [9.0; 3];
        let mut carry = SVector::zeros();
        let x = ici_scaled(
            &own,
            &pa,
            [&twin, &far].into_iter(),
            |j| if j == 2 { 0.0 } else { 1.0 },
            12,
            |j, v| w[j] = v,
            &mut carry,
            &mut p,
        )
        .unwrap();
        assert!((x - own.x).norm() < 1e-9, "{x}");
        assert!((p - pa).norm() < 1e-9 * pa.norm(), "{p}");
        assert_eq!(w[2], 0.0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// Consistency under common information (the case ICI is built
        /// for): a = Y_a^-1 (Y_c c + Y_1 s_1), b = Y_b^-1 (Y_c c + Y_2 s_2)
        /// with Y_a = Y_c + Y_1, Y_b = Y_c + Y_2 and independent errors, so
        /// Cov(e_a, e_b) = P_a Y_c P_b. The fused estimate's true error
        /// covariance K_a P_a K_a^T + K_b P_b K_b^T + K_a P_ab K_b^T +
        /// (...)^T never exceeds the P that ICI claims; and ICI's P is at
        /// most as large in trace as the best CI found by the same search.
        #[test]
        fn consistent_under_common_information(v in proptest::collection::vec(-1.0f64..1.0, 3 * 36), sc in 0.01f64..10.0) {
            let yc = spd::<6>(&v[0..36]) * sc;
            let y1 = spd::<6>(&v[36..72]);
            let y2 = spd::<6>(&v[72..108]) * (1.0 / sc);
            let ya = yc + y1;
            let yb = yc + y2;
            let pa = ya.try_inverse().unwrap();
            let pb = yb.try_inverse().unwrap();
            let own = msg(0, SVector::zeros(), &pa);
            let other = msg(1, SVector::from_fn(|i, _| v[i] * 3.0), &pb);
            let mut p = SMatrix::zeros();
            let mut w = [0.0; 2];
            let mut carry = SVector::zeros();
            let x = ici_scaled(&own, &pa, [&other].into_iter(), |_| 1.0, 24, |j, x| w[j] = x, &mut carry, &mut p).unwrap();
            // The gains at the weight used (w[1] = 1 - w).
            let om = w[1];
            let wa = 1.0 - om;
            let (ka, kb) = if om == 0.0 {
                (SMatrix::<f64, 6, 6>::identity(), SMatrix::zeros())
            } else if om == 1.0 {
                (SMatrix::zeros(), SMatrix::identity())
            } else {
                let g = (pa * wa + pb * om).try_inverse().unwrap();
                (p * (ya - g * wa), p * (yb - g * om))
            };
            // The state is the same linear combination (x_a = 0 here).
            let x_want = kb * other.x;
            prop_assert!((x - x_want).norm() <= 1e-8 * (1.0 + x_want.norm()), "x {x} want {x_want}");
            let pab = pa * yc * pb;
            let truth = ka * pa * ka.transpose() + kb * pb * kb.transpose()
                + ka * pab * kb.transpose() + kb * pab.transpose() * ka.transpose();
            let d = p - truth;
            let d = (d + d.transpose()) * 0.5;
            let min = d.symmetric_eigenvalues().min();
            prop_assert!(min > -1e-9 * p.norm(), "ICI under-states: min eig {min}");
            // The best CI over a fine grid of weights.
            let mut best_ci = f64::INFINITY;
            for k in 0..=200 {
                let a = k as f64 / 200.0;
                let pci = (ya * a + yb * (1.0 - a)).try_inverse().unwrap();
                best_ci = best_ci.min(pci.trace());
            }
            prop_assert!(p.trace() <= best_ci * (1.0 + 1e-3), "ICI {} > CI {best_ci}", p.trace());
        }
    }
}
