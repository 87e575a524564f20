//! BCa (bias-corrected and accelerated) bootstrap confidence interval of the
//! mean (spec §9: the `ci95_lo_m`/`ci95_hi_m` columns of `summary.csv`, on
//! the per-run RMS, B = 2000).
//!
//! The interval mirrors `scipy.stats.bootstrap(data, np.mean, method='BCa')`
//! (SciPy 1.17, `_resampling._bca_interval`, Efron & Tibshirani 1993,
//! §14.3 and eq. 15.36), given a bootstrap distribution `theta_b` of `B`
//! resample means and the observed mean `theta_hat`:
//!
//! * bias correction `z0 = ndtri(P)` with
//!   `P = (#{theta_b < theta_hat} + #{theta_b <= theta_hat}) / (2 B)`
//!   (SciPy's `_percentile_of_score`, `percentileofscore` kind `"mean"`:
//!   ties count one half);
//! * acceleration from the jackknife, `U_i = (n - 1)(mean_j theta_(j) -
//!   theta_(i))`, `a = sum U_i^3 / (6 (sum U_i^2)^(3/2))`; for the mean
//!   `U_i = x_i - mean(x)` exactly, which is what is computed here (SciPy
//!   forms the leave-one-out means and differences them, which agrees to
//!   rounding);
//! * levels `alpha_1 = ndtr(z0 + (z0 + z_a) / (1 - a (z0 + z_a)))` and
//!   `alpha_2` likewise with `z_(1-a)`, `z_a = ndtri((1 - confidence) / 2)`;
//! * the interval is the `alpha_1` and `alpha_2` quantiles of `theta_b` with
//!   linear interpolation (`scipy.stats.quantile`, method `"linear"`, i.e.
//!   `np.percentile`'s default).
//!
//! Resampling uses xoshiro256** seeded through SplitMix64 (`rand_xoshiro`),
//! drawing each resample's `n` indices in order with Lemire's
//! unbiased bounded integers; it runs on one thread, so the interval is a
//! pure function of `(data, B, confidence, seed)`. It therefore differs
//! from SciPy's (NumPy-RNG) interval by Monte Carlo noise only; the
//! deterministic core, [`bca_from_distribution`], matches SciPy to rounding
//! on the same bootstrap distribution.
//!
//! Data with zero width (every value equal to `x`) give `[x, x]` (SciPy
//! gives NaN and a warning there).

use super::error::{StatsError, check_finite, check_nonempty_finite};
use super::metrics::{mean_unchecked, quantile_sorted};
use super::normal::{ndtr, ndtri};
use rand::{Rng as _, SeedableRng as _};
use rand_xoshiro::Xoshiro256StarStar;

/// Number of bootstrap resamples of spec §9.
pub const DEFAULT_RESAMPLES: usize = 2000;
/// Two-sided confidence level of spec §9.
pub const DEFAULT_CONFIDENCE: f64 = 0.95;
/// Seed used by [`BcaConfig::default`].
pub const DEFAULT_SEED: u64 = 0x5EED_0D6C_C0FF_EE00;

/// Parameters of [`bca_ci_mean`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BcaConfig {
    /// Number of bootstrap resamples `B` (`>= 1`).
    pub resamples: usize,
    /// Two-sided confidence level, in `(0, 1)`.
    pub confidence: f64,
    /// Seed of the resampling generator.
    pub seed: u64,
}

impl Default for BcaConfig {
    /// `B = 2000`, 95 %, [`DEFAULT_SEED`].
    fn default() -> Self {
        Self {
            resamples: DEFAULT_RESAMPLES,
            confidence: DEFAULT_CONFIDENCE,
            seed: DEFAULT_SEED,
        }
    }
}

/// A BCa interval and the quantities that produced it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BcaInterval {
    /// Lower bound (units of the data).
    pub lo: f64,
    /// Upper bound (units of the data).
    pub hi: f64,
    /// The observed mean `theta_hat` (units of the data).
    pub estimate: f64,
    /// Bias correction `z0` (dimensionless).
    pub z0: f64,
    /// Acceleration `a` (dimensionless).
    pub acceleration: f64,
    /// Adjusted lower level `alpha_1` in `(0, 1)`.
    pub level_lo: f64,
    /// Adjusted upper level `alpha_2` in `(0, 1)`.
    pub level_hi: f64,
}

/// BCa bootstrap confidence interval of the mean of `data` (finite, at
/// least 2 values), with `config.resamples` seeded resamples.
pub fn bca_ci_mean(data: &[f64], config: &BcaConfig) -> Result<BcaInterval, StatsError> {
    check_data(data)?;
    check_confidence(config.confidence)?;
    if let Some(iv) = zero_width(data, config.confidence) {
        return Ok(iv);
    }
    let theta_b = bootstrap_means(data, config.resamples, config.seed)?;
    bca_from_distribution(data, &theta_b, config.confidence)
}

/// The bootstrap distribution of the mean: `resamples` means of `n` values
/// drawn from `data` with replacement (`n = data.len()`), using
/// [`resample_indices`] order: resample `b` uses draws `b n .. (b + 1) n`.
pub fn bootstrap_means(data: &[f64], resamples: usize, seed: u64) -> Result<Vec<f64>, StatsError> {
    check_nonempty_finite("bootstrap data", data)?;
    if resamples == 0 {
        return Err(StatsError::InvalidParameter {
            what: "resamples",
            value: 0.0,
            expected: ">= 1",
        });
    }
    let n = data.len();
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed);
    let mut out = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        let mut s = 0.0;
        for _ in 0..n {
            s += data[below(&mut rng, n as u64) as usize];
        }
        out.push(s / n as f64);
    }
    Ok(out)
}

/// The resample indices [`bootstrap_means`] uses: `resamples * n` indices
/// in `0..n`, row-major (resample by resample). For reproducing the
/// bootstrap distribution elsewhere (e.g. to feed SciPy the same
/// resamples).
pub fn resample_indices(n: usize, resamples: usize, seed: u64) -> Vec<usize> {
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed);
    (0..n * resamples)
        .map(|_| below(&mut rng, n as u64) as usize)
        .collect()
}

/// BCa interval of the mean of `data` from a given bootstrap distribution
/// `theta_b` (the resample means, any order), as SciPy's `_bca_interval`
/// followed by `scipy.stats.quantile(theta_b, [alpha_1, alpha_2])`.
///
/// Errors: `data` with fewer than 2 values or non-finite values, an empty
/// or non-finite `theta_b`, `confidence` outside `(0, 1)`, or a
/// distribution entirely above or below the observed mean
/// ([`StatsError::DegenerateBootstrap`]).
pub fn bca_from_distribution(
    data: &[f64],
    theta_b: &[f64],
    confidence: f64,
) -> Result<BcaInterval, StatsError> {
    check_data(data)?;
    check_confidence(confidence)?;
    check_nonempty_finite("bootstrap distribution", theta_b)?;
    if let Some(iv) = zero_width(data, confidence) {
        return Ok(iv);
    }
    let theta_hat = mean_unchecked(data);
    let z0 = bias_correction(theta_b, theta_hat)?;
    let a = jackknife_acceleration(data)?;
    let (level_lo, level_hi) = bca_levels(z0, a, confidence)?;
    let mut sorted = theta_b.to_vec();
    sorted.sort_by(f64::total_cmp);
    Ok(BcaInterval {
        lo: quantile_sorted(&sorted, level_lo),
        hi: quantile_sorted(&sorted, level_hi),
        estimate: theta_hat,
        z0,
        acceleration: a,
        level_lo,
        level_hi,
    })
}

/// Bias correction `z0 = ndtri((#{theta_b < theta_hat} + #{theta_b <=
/// theta_hat}) / (2 B))` (SciPy's definition: ties with `theta_hat` count
/// one half). Errors if `theta_b` is empty or non-finite, or if the
/// proportion is 0 or 1 (infinite `z0`).
pub fn bias_correction(theta_b: &[f64], theta_hat: f64) -> Result<f64, StatsError> {
    check_nonempty_finite("bootstrap distribution", theta_b)?;
    check_finite("theta_hat", &[theta_hat])?;
    let below = theta_b.iter().filter(|&&t| t < theta_hat).count();
    let below_eq = theta_b.iter().filter(|&&t| t <= theta_hat).count();
    let prop = (below + below_eq) as f64 / (2 * theta_b.len()) as f64;
    let z0 = ndtri(prop);
    if z0.is_finite() {
        Ok(z0)
    } else {
        Err(StatsError::DegenerateBootstrap)
    }
}

/// Jackknife acceleration of the mean,
/// `a = sum_i U_i^3 / (6 (sum_i U_i^2)^(3/2))` with `U_i = x_i - mean(x)`
/// (equal to SciPy's `(n - 1)(theta_dot - theta_(i))` for the mean).
/// Zero-width data give `a = 0`. Needs at least 2 finite values.
pub fn jackknife_acceleration(data: &[f64]) -> Result<f64, StatsError> {
    check_data(data)?;
    let m = mean_unchecked(data);
    let (mut s2, mut s3) = (0.0, 0.0);
    for x in data {
        let u = x - m;
        s2 += u * u;
        s3 += u * u * u;
    }
    if s2 == 0.0 {
        return Ok(0.0);
    }
    Ok(s3 / (6.0 * s2.powf(1.5)))
}

/// Adjusted BCa levels `(alpha_1, alpha_2)` for bias correction `z0`,
/// acceleration `a` and two-sided `confidence`.
pub fn bca_levels(z0: f64, a: f64, confidence: f64) -> Result<(f64, f64), StatsError> {
    check_confidence(confidence)?;
    check_finite("z0/acceleration", &[z0, a])?;
    let z_alpha = ndtri((1.0 - confidence) / 2.0);
    let num1 = z0 + z_alpha;
    let num2 = z0 - z_alpha;
    let l1 = ndtr(z0 + num1 / (1.0 - a * num1));
    let l2 = ndtr(z0 + num2 / (1.0 - a * num2));
    if l1.is_finite() && l2.is_finite() {
        Ok((l1, l2))
    } else {
        Err(StatsError::DegenerateBootstrap)
    }
}

fn check_data(data: &[f64]) -> Result<(), StatsError> {
    check_nonempty_finite("bootstrap data", data)?;
    if data.len() < 2 {
        return Err(StatsError::TooFew {
            what: "bootstrap data",
            min: 2,
            got: data.len(),
        });
    }
    Ok(())
}

fn check_confidence(c: f64) -> Result<(), StatsError> {
    if c > 0.0 && c < 1.0 {
        Ok(())
    } else {
        Err(StatsError::InvalidParameter {
            what: "confidence",
            value: c,
            expected: "0 < confidence < 1",
        })
    }
}

/// `[x, x]` when every value equals `x` (every resample mean is `x`).
fn zero_width(data: &[f64], confidence: f64) -> Option<BcaInterval> {
    let x = data[0];
    if data.iter().all(|&v| v == x) {
        let alpha = (1.0 - confidence) / 2.0;
        Some(BcaInterval {
            lo: x,
            hi: x,
            estimate: x,
            z0: 0.0,
            acceleration: 0.0,
            level_lo: alpha,
            level_hi: 1.0 - alpha,
        })
    } else {
        None
    }
}

/// Uniform integer in `0..n` (`n >= 1`) from the resampling stream,
/// xoshiro256** 1.0 (Blackman & Vigna 2018) seeded through SplitMix64
/// (`rand_xoshiro`'s `seed_from_u64`): Lemire's multiply-and-reject
/// (`rand`'s own ranges use another method, which would change every index).
fn below(rng: &mut Xoshiro256StarStar, n: u64) -> u64 {
    let mut m = u128::from(rng.next_u64()) * u128::from(n);
    if (m as u64) < n {
        let threshold = n.wrapping_neg() % n;
        while (m as u64) < threshold {
            m = u128::from(rng.next_u64()) * u128::from(n);
        }
    }
    (m >> 64) as u64
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_rel, data};
    use super::*;

    struct Case {
        name: &'static str,
        x: Vec<f64>,
        resamples: usize,
        seed: u64,
        first_idx: [usize; 5],
        theta_b_sum: f64,
        z0: f64,
        a: f64,
        a_exact: f64,
        a1: f64,
        a2: f64,
        lo: f64,
        hi: f64,
    }

    fn shift(v: Vec<f64>, c: f64) -> Vec<f64> {
        v.into_iter().map(|x| x + c).collect()
    }

    /// reference_values.py, "bootstrap": the script re-implements this
    /// module's generator (`Xoshiro`, `indices`), forms
    /// `theta_b = np.mean(x[idx], axis=-1)` from the same resamples, and
    /// runs SciPy 1.17.1's own BCa code on it:
    /// `a1, a2, a = scipy.stats._resampling._bca_interval((x,), np.mean,
    /// -1, 0.025, theta_b, None, np)`,
    /// `z0 = ndtri(_percentile_of_score(theta_b, np.mean(x), -1, np))`,
    /// `lo, hi = scipy.stats.quantile(theta_b, [a1, a2])`; `a_exact` is the
    /// acceleration in rational arithmetic (`exact_a` in the script).
    fn cases() -> Vec<Case> {
        let cube = |v: Vec<f64>| v.into_iter().map(|x| x * x * x).collect::<Vec<_>>();
        vec![
            Case {
                name: "dyadic_n10",
                x: shift(data(50, 10, 64, 0, 16.0), 2.0),
                resamples: 2000,
                seed: 7,
                first_idx: [7, 2, 8, 9, 9],
                theta_b_sum: 8427.44375,
                z0: -0.033218933129431805,
                a: -0.022413644472958887,
                a_exact: -0.02241364447295938,
                a1: 0.01701946033585247,
                a2: 0.9651429266536963,
                lo: 3.412636882571057,
                hi: 4.8375,
            },
            Case {
                name: "dyadic_n60",
                x: shift(data(51, 60, 256, 0, 32.0), 1.0),
                resamples: 2000,
                seed: 8,
                first_idx: [49, 36, 35, 56, 23],
                theta_b_sum: 9816.767708333333,
                z0: 0.049526147590374825,
                a: 0.0006945182818181917,
                a_exact: 0.0006945182818174229,
                a1: 0.031557519990034116,
                a2: 0.9803877856685062,
                lo: 4.357380491646892,
                hi: 5.5199924742989745,
            },
            Case {
                name: "dec_n25",
                x: shift(data(52, 25, 5001, 0, 1000.0), 2.0),
                resamples: 2000,
                seed: 9,
                first_idx: [0, 6, 3, 18, 23],
                theta_b_sum: 9610.198,
                z0: -0.0012533144654325557,
                a: -0.013878444111275074,
                a_exact: -0.013878444111275638,
                a1: 0.021829713242151914,
                a2: 0.9716503122000568,
                lo: 4.21518201548337,
                hi: 5.346025271708133,
            },
            Case {
                name: "skew_n25",
                x: cube(data(53, 25, 3001, 0, 1000.0)),
                resamples: 500,
                seed: 10,
                first_idx: [23, 10, 3, 1, 10],
                theta_b_sum: 4456.69497917444,
                z0: -0.0401168101849681,
                a: 0.022433383982863937,
                a_exact: 0.022433383982863833,
                a1: 0.02533225667843288,
                a2: 0.9753586090163456,
                lo: 6.139132602555766,
                hi: 11.865002238369515,
            },
        ]
    }

    /// The stream is the reference one: SplitMix64 from 0 gives
    /// 0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, ... (Vigna's reference code),
    /// and xoshiro256**'s first output is `rotl(s1 * 5, 7) * 9` of the
    /// second, 0x99EC5F36CB75F2B4 (by hand, wrapping arithmetic).
    #[test]
    fn the_stream_is_xoshiro256starstar_seeded_by_splitmix64() {
        use rand::{Rng, SeedableRng};
        let mut sm = rand_xoshiro::SplitMix64::seed_from_u64(0);
        assert_eq!(sm.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(sm.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        let mut x = Xoshiro256StarStar::seed_from_u64(0);
        assert_eq!(x.next_u64(), 0x99EC_5F36_CB75_F2B4);
    }

    #[test]
    fn bca_matches_scipy_on_the_same_resamples() {
        for c in cases() {
            let n = c.x.len();
            let idx = resample_indices(n, c.resamples, c.seed);
            assert_eq!(idx[..5], c.first_idx, "{}: indices", c.name);
            let theta_b = bootstrap_means(&c.x, c.resamples, c.seed).unwrap();
            // The resample means are those of the indices.
            let m0 = idx[..n].iter().map(|&i| c.x[i]).sum::<f64>() / n as f64;
            assert_eq!(theta_b[0], m0);
            assert_rel(theta_b.iter().sum(), c.theta_b_sum, 1e-12);

            let iv = bca_from_distribution(&c.x, &theta_b, 0.95).unwrap();
            let name = c.name;
            let tol = 1e-12;
            // SciPy forms `a` from differences of leave-one-out means, which
            // cancel: it is off the exact value by up to ~1e-12 relative here,
            // while this module's direct `x_i - mean` form is within 1e-13 (the
            // sum of cubes itself cancels: a = 7e-4 for dyadic_n60).
            assert_rel(iv.acceleration, c.a_exact, 1e-13);
            assert_rel(iv.acceleration, c.a, 1e-10);
            for (got, want, what) in [
                (iv.z0, c.z0, "z0"),
                (iv.level_lo, c.a1, "alpha_1"),
                (iv.level_hi, c.a2, "alpha_2"),
                (iv.lo, c.lo, "lo"),
                (iv.hi, c.hi, "hi"),
            ] {
                let ok = got == want || (got - want).abs() <= tol * want.abs();
                assert!(ok, "{name}: {what} = {got:e}, scipy {want:e}");
            }
            // The seeded convenience function is the same computation.
            let cfg = BcaConfig {
                resamples: c.resamples,
                confidence: 0.95,
                seed: c.seed,
            };
            assert_eq!(bca_ci_mean(&c.x, &cfg).unwrap(), iv);
        }
    }

    /// SciPy's own resampling with many resamples as the target:
    /// `scipy.stats.bootstrap((x,), np.mean, method='BCa',
    /// n_resamples=200000, rng=np.random.default_rng(12345))`
    /// (reference_values.py, "bca.mc_*"). Our B = 2000 interval differs by
    /// Monte Carlo noise only: the standard error of a 2.5 % quantile from
    /// B = 2000 is about 1.5 % of the 95 % width, so 5 % of the width is a
    /// > 3-sigma bound; with B = 200000 it is 0.15 %, bounded by 1 %.
    #[test]
    fn bca_agrees_with_scipy_up_to_monte_carlo_noise() {
        let cases = [
            (
                shift(data(55, 10, 5001, 0, 1000.0), 2.0),
                3.618,
                5.411165625510528,
            ),
            (
                shift(data(52, 25, 5001, 0, 1000.0), 2.0),
                4.18272,
                5.360600000000001,
            ),
            (
                shift(data(54, 60, 5001, 0, 1000.0), 2.0),
                4.200523597291637,
                4.953800334231081,
            ),
        ];
        for (x, lo, hi) in cases {
            let width = hi - lo;
            let iv = bca_ci_mean(&x, &BcaConfig::default()).unwrap();
            assert!((iv.lo - lo).abs() < 0.05 * width, "lo {} vs {lo}", iv.lo);
            assert!((iv.hi - hi).abs() < 0.05 * width, "hi {} vs {hi}", iv.hi);
            let big = BcaConfig {
                resamples: 200_000,
                ..BcaConfig::default()
            };
            let iv = bca_ci_mean(&x, &big).unwrap();
            assert!((iv.lo - lo).abs() < 0.01 * width, "lo {} vs {lo}", iv.lo);
            assert!((iv.hi - hi).abs() < 0.01 * width, "hi {} vs {hi}", iv.hi);
        }
    }

    #[test]
    fn interval_contains_the_mean_and_shrinks_with_n() {
        let x10 = shift(data(55, 10, 5001, 0, 1000.0), 2.0);
        let x60 = shift(data(54, 60, 5001, 0, 1000.0), 2.0);
        let cfg = BcaConfig::default();
        let a = bca_ci_mean(&x10, &cfg).unwrap();
        let b = bca_ci_mean(&x60, &cfg).unwrap();
        for (iv, x) in [(a, &x10), (b, &x60)] {
            assert_eq!(iv.estimate, x.iter().sum::<f64>() / x.len() as f64);
            assert!(iv.lo < iv.estimate && iv.estimate < iv.hi, "{iv:?}");
        }
        assert!(b.hi - b.lo < 0.75 * (a.hi - a.lo), "{a:?} {b:?}");
        // Deterministic for a seed; another seed moves it a little.
        assert_eq!(bca_ci_mean(&x60, &cfg).unwrap(), b);
        let other = bca_ci_mean(&x60, &BcaConfig { seed: 1, ..cfg }).unwrap();
        assert_ne!(other, b);
        assert!((other.lo - b.lo).abs() < 0.1 * (b.hi - b.lo));
    }

    #[test]
    fn zero_width_data_give_a_point_interval() {
        let x = [0.1; 7];
        let iv = bca_ci_mean(&x, &BcaConfig::default()).unwrap();
        assert_eq!((iv.lo, iv.hi, iv.estimate), (0.1, 0.1, 0.1));
        assert_eq!((iv.z0, iv.acceleration), (0.0, 0.0));
        let iv = bca_from_distribution(&x, &[0.1, 0.1], 0.95).unwrap();
        assert_eq!((iv.lo, iv.hi), (0.1, 0.1));
        assert_eq!(jackknife_acceleration(&[2.0, 2.0]).unwrap(), 0.0);
    }

    #[test]
    fn hand_computed_core() {
        // z0: 3 of 10 values below 2.0 and 2 equal -> (3 + 5) / 20 = 0.4,
        // ndtri(0.4) = -0.2533471031357997 (scipy.special.ndtri(0.4)).
        let tb = [1.0, 1.5, 1.9, 2.0, 2.0, 2.1, 2.2, 2.5, 3.0, 3.5];
        assert_rel(
            bias_correction(&tb, 2.0).unwrap(),
            -0.2533471031357997,
            1e-12,
        );
        // Symmetric data: a = 0; z0 = 0 -> the plain percentile levels.
        assert_eq!(jackknife_acceleration(&[1.0, 2.0, 3.0]).unwrap(), 0.0);
        let (l1, l2) = bca_levels(0.0, 0.0, 0.95).unwrap();
        assert_rel(l1, 0.025, 1e-14);
        assert_rel(l2, 0.975, 1e-14);
        // x = [0, 0, 3]: U = [-1, -1, 2], sum U^3 = 6, sum U^2 = 6,
        // a = 6 / (6 * 6^1.5) = 6^-1.5 = 0.06804138174397717.
        assert_rel(
            jackknife_acceleration(&[0.0, 0.0, 3.0]).unwrap(),
            0.06804138174397717,
            1e-14,
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let cfg = BcaConfig::default();
        assert!(matches!(
            bca_ci_mean(&[], &cfg),
            Err(StatsError::Empty { .. })
        ));
        assert!(matches!(
            bca_ci_mean(&[1.0], &cfg),
            Err(StatsError::TooFew { min: 2, got: 1, .. })
        ));
        assert!(matches!(
            bca_ci_mean(&[1.0, f64::NAN], &cfg),
            Err(StatsError::NonFinite { .. })
        ));
        let bad = BcaConfig {
            confidence: 1.0,
            ..cfg
        };
        assert!(matches!(
            bca_ci_mean(&[1.0, 2.0], &bad),
            Err(StatsError::InvalidParameter { .. })
        ));
        let zero = BcaConfig {
            resamples: 0,
            ..cfg
        };
        assert!(matches!(
            bca_ci_mean(&[1.0, 2.0], &zero),
            Err(StatsError::InvalidParameter { .. })
        ));
        // Whole distribution above the observed mean 1.5: z0 infinite.
        assert_eq!(
            bca_from_distribution(&[1.0, 2.0], &[1.6, 1.7], 0.95),
            Err(StatsError::DegenerateBootstrap)
        );
        assert!(matches!(
            bca_from_distribution(&[1.0, 2.0], &[], 0.95),
            Err(StatsError::Empty { .. })
        ));
    }
}
