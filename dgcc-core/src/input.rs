//! `input`: input estimation for dgcc-robust's prediction (docs/algorithm.md
//! §11.1, Chan, Hu and Plant 1979; Bogler 1987). The constant-velocity model
//! of spec §2 has no acceleration, so in a coordinated turn (about 5.7 m/s^2
//! at 90 m/s and 30 deg of bank, for tens of seconds) every epoch's update
//! and fusion must correct the predicted velocity by about `a gap`, and the
//! estimate lags the turn. The velocity correction of each epoch (the
//! epoch's final estimate minus its prediction, over the gap) is an
//! observation of the acceleration the prediction missed; its running sum,
//! scaled by `input_gain`, is an estimate of the unmodelled acceleration of
//! every UAV of the state, and the next prediction applies it as a known
//! input: `p += v gap + a gap^2 / 2`, `v += a gap`. `P` is propagated as in
//! §2 (the input is known, not random).
//!
//! Invariants: the estimate is finite and each UAV's acceleration has a norm
//! of at most `input_max` (m/s^2); a non-finite correction resets the UAV's
//! estimate to zero. It is not sent on the wire: every node estimates every
//! UAV's acceleration from its own state.

use crate::config::RobustParams;
use crate::real::Real;
use nalgebra::SVector;

/// The unmodelled acceleration of each UAV of the state (m/s^2, the same
/// layout as the state's velocity half: UAV `u`'s axes at `3 u..3 u + 3`
/// of the first half) and the last prediction it corrects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputEstimate<T, const N: usize> {
    /// Acceleration per UAV and axis, m/s^2 (first `N / 2` entries).
    acc: SVector<T, N>,
    /// The last prediction (state), whose velocity the next correction is
    /// measured against.
    prior: SVector<T, N>,
    /// The gap of the last prediction, s (`None` before the first).
    gap: Option<T>,
    /// The epoch after the last prediction had at least
    /// [`FIXING_SDS`] single differences: its own U-B rows fixed the
    /// position, so its velocity correction is evidence about the own
    /// motion.
    fixed: bool,
}

/// Single differences an epoch needs for its velocity correction to be
/// learnt from: three, the number that fixes the position. With fewer (a
/// station outage, a mask), the corrections come from the U-U rows and
/// fusion, which are relative and cannot tell the own acceleration from a
/// neighbour's; a spurious acceleration learnt there and then dead-reckoned
/// makes the position error grow quadratically (the replay's first 200 s).
pub const FIXING_SDS: usize = 3;

impl<T: Real, const N: usize> Default for InputEstimate<T, N> {
    fn default() -> Self {
        InputEstimate {
            acc: SVector::zeros(),
            prior: SVector::zeros(),
            gap: None,
            fixed: false,
        }
    }
}

impl<T: Real, const N: usize> InputEstimate<T, N> {
    /// The acceleration estimate of UAV `u`, m/s^2 (zero for `u` out of range).
    pub fn acceleration(&self, u: usize) -> [T; 3] {
        if 3 * u + 2 >= N / 2 {
            return [T::zero(); 3];
        }
        [self.acc[3 * u], self.acc[3 * u + 1], self.acc[3 * u + 2]]
    }

    /// Records how many single differences the epoch's update used.
    pub(crate) fn observed(&mut self, sds: usize) {
        self.fixed = sds >= FIXING_SDS;
    }

    /// Learns from the correction of the last prediction: `x_post` is that
    /// epoch's final estimate (after update and fusion). Call before the
    /// constant-velocity prediction. An epoch that did not fix the position
    /// ([`FIXING_SDS`]) teaches nothing: the estimate then decays as
    /// Singer's (1970) acceleration model predicts, by `1 - gap / input_tau_s`
    /// per prediction (a manoeuvre's acceleration is correlated over about
    /// `input_tau_s`, not for ever).
    pub(crate) fn learn(&mut self, x_post: &SVector<T, N>, rp: &RobustParams<T>) {
        let h = N / 2;
        let Some(g) = self.gap else { return };
        if !core::mem::replace(&mut self.fixed, false) {
            let f = T::one() - g / rp.input_tau_s;
            let f = if f > T::zero() { f } else { T::zero() };
            for a in self.acc.iter_mut().take(h) {
                *a *= f;
            }
            return;
        }
        for u in 0..h / 3 {
            let mut a = [T::zero(); 3];
            let mut n2 = T::zero();
            // East and north only: a coordinated turn's acceleration is
            // horizontal (and the vertical is the weak axis of the ranges).
            for (k, ak) in a.iter_mut().enumerate().take(2) {
                let i = 3 * u + k;
                let dv = x_post[h + i] - self.prior[h + i];
                *ak = self.acc[i] + rp.input_gain * dv / g;
                n2 += *ak * *ak;
            }
            let n = n2.sqrt();
            let s = if n > rp.input_max {
                rp.input_max / n
            } else {
                T::one()
            };
            for (k, ak) in a.iter().enumerate() {
                self.acc[3 * u + k] = if n.finite() { *ak * s } else { T::zero() };
            }
        }
    }

    /// Adds the input over `gap` seconds to `x` (already propagated by the
    /// constant-velocity model) and keeps the result as the prediction the
    /// next [`InputEstimate::learn`] compares with.
    pub(crate) fn apply(&mut self, x: &mut SVector<T, N>, gap: T) {
        let h = N / 2;
        let half = T::lit(0.5) * gap * gap;
        for i in 0..h {
            x[i] += half * self.acc[i];
            x[h + i] += gap * self.acc[i];
        }
        self.prior = *x;
        self.gap = Some(gap);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant acceleration observed through full corrections: the
    /// estimate is the running sum `a_k = a_{k-1} + gain (dv / gap)`, by hand.
    #[test]
    fn the_estimate_is_the_scaled_sum_of_corrections() {
        let rp = RobustParams::<f64> {
            input_gain: 0.5,
            input_max: 20.0,
            ..Default::default()
        };
        let mut ie = InputEstimate::<f64, 6>::default();
        let mut x = SVector::<f64, 6>::zeros();
        x[3] = 90.0;
        // First prediction: nothing learnt yet, no input.
        let post = x;
        ie.learn(&post, &rp);
        ie.apply(&mut x, 0.1);
        assert_eq!(ie.acceleration(0), [0.0; 3]);
        // The epoch's estimate corrects the predicted east velocity by
        // +0.4 m/s: 4 m/s^2 missed, half of it learnt.
        let mut post = x;
        post[3] += 0.4;
        ie.observed(5);
        let mut y = post;
        ie.learn(&post, &rp);
        ie.apply(&mut y, 0.1);
        assert!((ie.acceleration(0)[0] - 2.0).abs() < 1e-12);
        assert!((y[3] - (post[3] + 0.2)).abs() < 1e-12);
        assert!((y[0] - (post[0] + 0.5 * 0.01 * 2.0)).abs() < 1e-12);
        // A huge correction is bounded to input_max; a NaN resets.
        let mut post = y;
        post[4] = 1e6;
        ie.observed(3);
        let mut z = post;
        ie.learn(&post, &rp);
        ie.apply(&mut z, 0.1);
        let a = ie.acceleration(0);
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        assert!((n - 20.0).abs() < 1e-9, "{a:?}");
        // An epoch without a fix: no learning, Singer's decay 1 - 0.1 / 20.
        let before = ie.acceleration(0);
        let mut post = z;
        post[3] += 5.0;
        ie.observed(2);
        let mut z2 = post;
        ie.learn(&post, &rp);
        ie.apply(&mut z2, 0.1);
        let after = ie.acceleration(0);
        for k in 0..3 {
            assert!(
                (after[k] - before[k] * (1.0 - 0.1 / 20.0)).abs() < 1e-12,
                "{after:?}"
            );
        }
        let z = z2;
        let mut post = z;
        post[3] = f64::NAN;
        ie.observed(4);
        let mut w = post;
        ie.learn(&post, &rp);
        ie.apply(&mut w, 0.1);
        assert_eq!(ie.acceleration(0), [0.0; 3]);
        assert_eq!(ie.acceleration(7), [0.0; 3]);
    }
}
