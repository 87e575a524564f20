//! Simulated barometric height rows (`alt.csv`, `dgcc simulate --baro`).
//!
//! UAV `i` at epoch `k` observes `u_m = u_true + b_i(k) + w`, with white
//! noise `w ~ N(0, noise_std_m^2)` per row and a bias that starts at
//! `b_i(0) ~ N(0, bias0_std_m^2)` and random-walks,
//! `b_i(k) = b_i(k-1) + N(0, walk^2 (t_k - t_{k-1}))`,
//! `walk = bias_walk_m_per_sqrt_s`. The row's `std_m` is `noise_std_m`: the
//! bias is deliberately not in it (a filter that uses the rows must
//! estimate it).
//!
//! The draws have their own streams ([`Stream::BaroBias`],
//! [`Stream::BaroNoise`]) keyed by the Monte Carlo `(seed, run)` and
//! addressed by `(epoch, uav)`, so switching the barometer on changes no
//! other row of a dataset, and run `k` of every scenario shares its draws.

use crate::dataset::{AltRow, TruthRow};

use super::SimError;
use super::rng::{Domain, Draws, MAX_ID, Stream};

/// The barometer of [`SimConfig::baro`](super::SimConfig::baro);
/// `Default` is the simulator's: 3 m initial bias, 0.05 m/sqrt(s) walk, 1 m
/// noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaroModel {
    /// Std of each UAV's initial bias, metres (3.0; finite, >= 0).
    pub bias0_std_m: f64,
    /// Random-walk intensity of the bias, metres per sqrt(second) (0.05; finite,
    /// >= 0): the bias changes by N(0, walk^2 dt) over dt seconds.
    pub bias_walk_m_per_sqrt_s: f64,
    /// Std of the white noise of each row, metres (1.0; finite, > 0): the
    /// rows' `std_m`.
    pub noise_std_m: f64,
}

impl Default for BaroModel {
    fn default() -> Self {
        Self {
            bias0_std_m: 3.0,
            bias_walk_m_per_sqrt_s: 0.05,
            noise_std_m: 1.0,
        }
    }
}

impl BaroModel {
    /// Checks every value's domain.
    pub fn check(&self) -> Result<(), SimError> {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if ok(self.bias0_std_m)
            && ok(self.bias_walk_m_per_sqrt_s)
            && ok(self.noise_std_m)
            && self.noise_std_m > 0.0
        {
            Ok(())
        } else {
            Err(SimError::BadParameter(
                "barometer: bias0_std_m and bias_walk_m_per_sqrt_s must be finite and >= 0, noise_std_m finite and > 0".into(),
            ))
        }
    }
}

/// The height rows of `model` for `truth` (sorted by (epoch, uav), every
/// UAV at every epoch from its first; e.g. [`super::trajectory::generate`]'s
/// layout): one row per truth row, sorted by (epoch, uav), from the draws of
/// `(seed, run)`.
///
/// Errors: a model out of its domain, a UAV id of [`MAX_ID`] or more, or
/// a truth whose time does not increase for a UAV.
pub fn alt_rows(
    model: &BaroModel,
    truth: &[TruthRow],
    seed: u64,
    run: u32,
) -> Result<Vec<AltRow>, SimError> {
    model.check()?;
    let mut bias_draws = Draws::new(Domain::MonteCarlo, seed, run, Stream::BaroBias);
    let mut noise = Draws::new(Domain::MonteCarlo, seed, run, Stream::BaroNoise);
    // Per UAV: (time of its last row, its bias then).
    let mut state: Vec<Option<(f64, f64)>> = Vec::new();
    let mut rows = Vec::with_capacity(truth.len());
    for r in truth {
        let (k, i) = (r.epoch, r.uav);
        if i >= MAX_ID {
            return Err(SimError::BadParameter(format!(
                "barometer: uav id {i} too large"
            )));
        }
        if state.len() <= i {
            state.resize(i + 1, None);
        }
        let bias = match state[i] {
            None => model.bias0_std_m * bias_draws.normal(0, i, 0),
            Some((t0, b)) => {
                let dt = r.t_s - t0;
                if dt.is_nan() || dt <= 0.0 {
                    return Err(SimError::BadParameter(format!(
                        "barometer: truth time of uav {i} does not increase at epoch {k}"
                    )));
                }
                b + model.bias_walk_m_per_sqrt_s * dt.sqrt() * bias_draws.normal(k, i, 1)
            }
        };
        state[i] = Some((r.t_s, bias));
        rows.push(AltRow {
            epoch: k,
            t_s: r.t_s,
            uav: i,
            u_m: r.state.pos[2] + bias + model.noise_std_m * noise.normal(k, i, 0),
            std_m: model.noise_std_m,
        });
    }
    Ok(rows)
}
