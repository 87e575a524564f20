//! The height aid (docs/algorithm.md §12): a barometric or radar/laser
//! height of the own UAV, one scalar row per epoch, with the sensor's
//! offset estimated beside the swarm state.
//!
//! The row is `z = u + b + e`: `u` the own UAV's height in the site frame,
//! `b` the sensor's offset (a barometer's drifting bias; 0 for an
//! altimeter without one), `e ~ N(0, R)`. The offset is a state of this
//! node only: it never travels (the fusion message and the state size are
//! unchanged), and it is kept as a Schmidt-style augmentation, its variance
//! `s` and its cross-covariance `c = Cov(x, b)` with the swarm state, so
//! that the ranges, the height rows and the fusion all treat it
//! consistently:
//!
//! * prediction: `c <- Phi c`, `s <- s + q_b gap` (the offset random-walks);
//! * a range update that does not observe `b` maps `c` by `(I - K H) =
//!   P+ (P-)^-1` ([`Offset::through_update`]);
//! * the height row is a scalar Joseph update of the augmented `[x; b]`
//!   ([`Offset::update`]), applied after the range rows of the epoch
//!   (sequential processing: with independent noise the same posterior as
//!   one joint update);
//! * fusion keeps only the own term's share of `c`: `c <- w_own P_f P^-1 c`
//!   ([`Offset::through_fusion`]), which keeps the augmented covariance
//!   positive semi-definite whatever the neighbours sent.
//!
//! Which `R` the row gets follows the algorithm: the a-priori `std_m^2` for
//! the fixed-noise, unified, VBAKF and MCC-EKF variants; its own adaptive
//! group (spec §5.1's recursion on the one row, with lambda for DGCC-AKF)
//! for DG-AKF and DGCC-AKF; and for dgcc-robust the adaptive group and an
//! IGG-III weight on the standardised innovation (an outlier neither enters
//! the state nor the variance estimate).

use crate::adaptive::{Group, GroupInput};
use crate::config::{LocalUpdate, NoiseModel, Params, Variant};
use crate::real::Real;
use nalgebra::{SMatrix, SVector};

/// A height observation of the own UAV at one epoch (docs/formats.md
/// `alt.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct HeightObs<T> {
    /// Observed height `u` in the site frame, m.
    pub u_m: T,
    /// A-priori standard deviation of its white noise, m (finite, > 0). The
    /// sensor's offset is not part of it: see [`HeightParams`].
    pub std_m: T,
}

/// How the node models the height sensor's offset (`Params::height`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct HeightParams<T> {
    /// Standard deviation of the offset at the first height observation, m
    /// (>= 0; 0 with `bias_rw = 0`: a sensor without offset). Default 5 m:
    /// a MEMS barometer's absolute accuracy of about +-0.5 hPa is +-4 m of
    /// height, before any QNH error.
    pub bias_std0_m: T,
    /// Random walk of the offset, m per sqrt(s) (>= 0). Default 0.1: weather
    /// and temperature move a barometer's height by metres per hour
    /// (0.1 m/sqrt(s) is 6 m in an hour at one sigma).
    pub bias_rw: T,
}

impl<T: Real> Default for HeightParams<T> {
    fn default() -> Self {
        HeightParams {
            bias_std0_m: T::lit(5.0),
            bias_rw: T::lit(0.1),
        }
    }
}

impl<T: Real> HeightParams<T> {
    pub(crate) fn valid(&self) -> bool {
        let nonneg = |v: T| v.finite() && v >= T::zero();
        nonneg(self.bias_std0_m) && nonneg(self.bias_rw)
    }

    pub(crate) fn cast<U: Real>(&self) -> HeightParams<U> {
        HeightParams {
            bias_std0_m: U::lit(self.bias_std0_m.to_f64()),
            bias_rw: U::lit(self.bias_rw.to_f64()),
        }
    }
}

/// Why a height observation was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum HeightDrop {
    /// `u_m` or `std_m` is not finite.
    NonFinite,
    /// `|u_m|` exceeds `Params::max_range_m`, or `std_m` is not positive or
    /// exceeds it.
    Implausible,
    /// The range update of the epoch was skipped (the prior is kept, and
    /// so is the offset).
    UpdateSkipped,
    /// The row's innovation variance was not positive and finite.
    NotPositive,
}

/// What became of the epoch's height observation.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct HeightReport<T> {
    /// `None`: used (possibly down-weighted); `Some`: dropped, why.
    pub dropped: Option<HeightDrop>,
    /// The std implied by the R the row used, `sqrt(var / weight)`, m
    /// (docs/formats.md `sigma_alt_m`).
    pub sigma_m: T,
    /// Innovation `z - (u + b)` against the state after the range rows, m.
    pub innovation_m: T,
    /// dgcc-robust's IGG-III weight (1 for the other algorithms).
    pub weight: T,
    /// The offset estimate after the row, m.
    pub bias_m: T,
    /// Its standard deviation, m.
    pub bias_std_m: T,
}

/// The sensor offset kept beside the swarm state (module doc): estimate,
/// variance, cross-covariance with the state, and the row's adaptive group.
///
/// Invariant: `s >= 0` finite, `c` finite; unstarted (all zero) until the
/// first height observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Offset<T, const N: usize> {
    pub b: T,
    pub s: T,
    pub c: SVector<T, N>,
    pub group: Group<T>,
    pub started: bool,
}

impl<T: Real, const N: usize> Default for Offset<T, N> {
    fn default() -> Self {
        Offset {
            b: T::zero(),
            s: T::zero(),
            c: SVector::zeros(),
            group: Group::default(),
            started: false,
        }
    }
}

/// Which noise the height row gets, from the algorithm's variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowNoise {
    Fixed,
    Adaptive { compensate: bool },
    Robust,
}

fn row_noise(v: &Variant) -> RowNoise {
    match (v.local, v.noise) {
        (LocalUpdate::Robust, _) => RowNoise::Robust,
        (LocalUpdate::Kalman, NoiseModel::Grouped { compensate }) => {
            RowNoise::Adaptive { compensate }
        }
        _ => RowNoise::Fixed,
    }
}

impl<T: Real, const N: usize> Offset<T, N> {
    /// Propagation over `gap` seconds with `Phi = [[I, gap I], [0, I]]`.
    pub fn predict(&mut self, gap: T, hp: &HeightParams<T>) {
        if !self.started {
            return;
        }
        let h = N / 2;
        for i in 0..h {
            let v = self.c[h + i];
            self.c[i] += gap * v;
        }
        self.s += hp.bias_rw * hp.bias_rw * gap;
    }

    /// Maps the offset through a state update that does not observe it,
    /// from prior `p_prior` to posterior `p_post` with increment `dx`:
    /// with `d = p_prior^-1 c`, the augmented update gives `b <- b + d^T dx`,
    /// `c <- p_post d` (which is `(I - K H) c`) and
    /// `s <- s - d^T (p_prior - p_post) d`, for the gain of any Kalman-form
    /// update. `false` (and `c` set to 0, which drops the correlation but
    /// keeps the augmented covariance valid) if the prior does not
    /// factorise.
    pub fn through_update(
        &mut self,
        p_prior: &SMatrix<T, N, N>,
        p_post: &SMatrix<T, N, N>,
        dx: &SVector<T, N>,
    ) -> bool {
        if !self.started || self.c.iter().all(|v| *v == T::zero()) {
            return true;
        }
        let mut l = SMatrix::<T, N, N>::zeros();
        if !crate::kernels::cholesky_into(p_prior, &mut l) {
            self.c = SVector::zeros();
            return false;
        }
        let d = crate::kernels::cholesky_solve(&l, &self.c);
        let c_new = p_post * d;
        let b = self.b + d.dot(dx);
        let s = self.s - (self.c - c_new).dot(&d);
        if b.finite() && s.finite() && crate::kernels::all_finite(c_new.as_slice()) {
            self.b = b;
            self.s = if s > T::zero() { s } else { T::zero() };
            self.c = c_new;
        } else {
            self.c = SVector::zeros();
        }
        true
    }

    /// After fusion: `c <- w_own p_fused p_own^-1 c`, with `factor_own` the
    /// Cholesky factor of the own (local) posterior.
    pub fn through_fusion(
        &mut self,
        factor_own: &SMatrix<T, N, N>,
        p_fused: &SMatrix<T, N, N>,
        w_own: T,
    ) {
        if !self.started || self.c.iter().all(|v| *v == T::zero()) {
            return;
        }
        let d = crate::kernels::cholesky_solve(factor_own, &self.c);
        self.c = p_fused * d * w_own;
        self.sanitise();
    }

    /// After a fusion that mapped the cross-covariance itself (dgcc-robust's
    /// `ici`): `c <- c_new` once started.
    pub fn set_cross(&mut self, c_new: SVector<T, N>) {
        if !self.started {
            return;
        }
        self.c = c_new;
        self.sanitise();
    }

    /// A non-finite cross-covariance (overflow) is dropped rather than kept.
    fn sanitise(&mut self) {
        if !crate::kernels::all_finite(self.c.as_slice()) {
            self.c = SVector::zeros();
        }
    }

    /// The height row of UAV `own` on the posterior of the range rows:
    /// state `x + dx` (the increment `dx` is updated), covariance `p`
    /// (updated in place, Joseph form), and the offset. Returns the report;
    /// on a drop nothing changes but the start of the offset.
    pub fn update(
        &mut self,
        own: usize,
        obs: &HeightObs<T>,
        x: &SVector<T, N>,
        dx: &mut SVector<T, N>,
        p: &mut SMatrix<T, N, N>,
        variant: &Variant,
        params: &Params<T>,
    ) -> HeightReport<T> {
        let mut rep = HeightReport {
            dropped: None,
            sigma_m: obs.std_m,
            innovation_m: T::zero(),
            weight: T::one(),
            bias_m: self.b,
            bias_std_m: self.s.sqrt(),
        };
        if !(obs.u_m.finite() && obs.std_m.finite()) {
            rep.dropped = Some(HeightDrop::NonFinite);
            return rep;
        }
        if obs.u_m.abs() > params.max_range_m
            || obs.std_m <= T::zero()
            || obs.std_m > params.max_range_m
        {
            rep.dropped = Some(HeightDrop::Implausible);
            return rep;
        }
        if !self.started {
            let s0 = params.height.bias_std0_m;
            *self = Offset {
                s: s0 * s0,
                started: true,
                ..Offset::default()
            };
        }
        let k = 3 * own + 2;
        // g = P_aug H^T: the state part and the offset part.
        let mut g = SVector::<T, N>::zeros();
        for i in 0..N {
            g[i] = p[(i, k)] + self.c[i];
        }
        let g_b = self.c[k] + self.s;
        let hph = g[k] + g_b;
        let nu = obs.u_m - (x[k] + dx[k] + self.b);
        rep.innovation_m = nu;
        let prior_var = obs.std_m * obs.std_m;
        let floor = params.eta * prior_var;
        let var = match row_noise(variant) {
            RowNoise::Fixed => Some(prior_var),
            RowNoise::Adaptive { compensate } => {
                self.advance(nu, hph, prior_var, floor, compensate, params)
            }
            RowNoise::Robust => {
                let rp = &params.robust;
                let prev = if self.group.started {
                    let r = self.group.r;
                    if r >= floor { r } else { floor }
                } else {
                    prior_var
                };
                let t = nu / (hph + prev).sqrt();
                let w = crate::robust::igg3(t, rp.k0, rp.k1, rp.weight_floor);
                rep.weight = w;
                // Only an inlier moves the variance estimate.
                let v = if w >= T::one() {
                    self.advance(nu, hph, prior_var, floor, false, params)
                } else {
                    Some(prev)
                };
                v.map(|v| v / w)
            }
        };
        let Some(r) = var else {
            rep.dropped = Some(HeightDrop::NonFinite);
            return rep;
        };
        let s_in = hph + r;
        if !(s_in.finite() && s_in > T::zero() && hph >= T::zero()) {
            rep.dropped = Some(HeightDrop::NotPositive);
            return rep;
        }
        rep.sigma_m = r.sqrt();
        let inv = T::one() / s_in;
        let mut kx = g;
        kx.iter_mut().for_each(|v| *v *= inv);
        let kb = g_b * inv;
        // Joseph form of the augmented scalar update, written out:
        // (I - K H) P (I - K H)^T + K R K^T = P - K g^T - g K^T + S K K^T.
        for j in 0..N {
            for i in 0..=j {
                let v = p[(i, j)] - kx[i] * g[j] - g[i] * kx[j] + s_in * kx[i] * kx[j];
                p[(i, j)] = v;
                p[(j, i)] = v;
            }
        }
        for i in 0..N {
            self.c[i] = self.c[i] - kx[i] * g_b - g[i] * kb + s_in * kx[i] * kb;
            dx[i] += kx[i] * nu;
        }
        let s_new = self.s - T::lit(2.0) * kb * g_b + s_in * kb * kb;
        self.s = if s_new > T::zero() { s_new } else { T::zero() };
        self.b += kb * nu;
        self.sanitise();
        rep.bias_m = self.b;
        rep.bias_std_m = self.s.sqrt();
        rep
    }

    fn advance(
        &mut self,
        nu: T,
        hph: T,
        prior: T,
        floor: T,
        compensate: bool,
        params: &Params<T>,
    ) -> Option<T> {
        let inp = GroupInput {
            m: 1,
            vtv: nu * nu,
            tr_hph: hph,
            prior,
            c: T::one(),
            floor,
            compensate,
        };
        self.group.advance(&inp, params).map(|s| s.var)
    }
}
