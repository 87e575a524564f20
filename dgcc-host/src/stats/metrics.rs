//! Accuracy metrics of spec §9 ("Metrics"): `RMS3D(t)` over Monte Carlo
//! runs, its per-period mean and 95th percentile, and the per-run RMS over a
//! period (the paired samples of `runs.csv`).
//!
//! Units: inputs are 3-D position errors in metres (`|p_hat - p|`) or their
//! squares in m²; every RMS, mean and percentile returned is in metres.
//!
//! The matrix functions take, for one algorithm and one UAV, the squared
//! 3-D errors `sq_errors[run][epoch]` (m²; any `&[R]` with `R: AsRef<[f64]>`,
//! e.g. `Vec<Vec<f64>>` or `&[&[f64]]`), every run with the same number of
//! epochs, and a period as a list of epoch indices into that matrix.

use super::error::{StatsError, check_nonempty_finite};

/// Mean and 95th percentile of `RMS3D(t)` over the epochs of one period
/// (the `mean_m` and `p95_m` columns of `summary.csv`), in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodStats {
    /// Arithmetic mean of `RMS3D(t)` over the period's epochs (m).
    pub mean: f64,
    /// 95th percentile (linear interpolation) of `RMS3D(t)` over the
    /// period's epochs (m).
    pub p95: f64,
}

/// Arithmetic mean `sum(xs) / n` of a non-empty, finite series.
pub fn mean(xs: &[f64]) -> Result<f64, StatsError> {
    check_nonempty_finite("mean", xs)?;
    Ok(mean_unchecked(xs))
}

/// Mean without validation (callers have checked `xs` is non-empty).
pub(crate) fn mean_unchecked(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// The `q`-th percentile (`q` in percent, `0 <= q <= 100`) of a non-empty,
/// finite series, with linear interpolation between order statistics:
/// exactly NumPy's default `np.percentile(xs, q)` (method `"linear"`,
/// Hyndman-Fan type 7): with the sorted values `x_(0..n)`, the virtual index
/// `h = (n - 1) q / 100` and `g = h - floor(h)`, the result is
/// `x_(floor h) + g (x_(floor h + 1) - x_(floor h))`.
pub fn percentile(xs: &[f64], q: f64) -> Result<f64, StatsError> {
    if !(0.0..=100.0).contains(&q) {
        return Err(StatsError::InvalidParameter {
            what: "percentile q",
            value: q,
            expected: "0 <= q <= 100 (percent)",
        });
    }
    check_nonempty_finite("percentile", xs)?;
    let mut sorted = xs.to_vec();
    sorted.sort_by(f64::total_cmp);
    Ok(quantile_sorted(&sorted, q / 100.0))
}

/// 95th percentile with linear interpolation, `np.percentile(xs, 95)`.
pub fn p95(xs: &[f64]) -> Result<f64, StatsError> {
    percentile(xs, 95.0)
}

/// Quantile at probability `p` in `[0, 1]` of an ascending, non-empty
/// slice, NumPy's `"linear"` method including its interpolation formula
/// (`_lerp`: `a + (b - a) g`, or `b - (b - a)(1 - g)` when `g >= 0.5`).
pub(crate) fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    let h = (n - 1) as f64 * p;
    if h <= 0.0 {
        return sorted[0];
    }
    if h >= (n - 1) as f64 {
        return sorted[n - 1];
    }
    let lo = h.floor();
    let g = h - lo;
    let i = lo as usize;
    let (a, b) = (sorted[i], sorted[i + 1]);
    if a == b {
        return a;
    }
    let diff = b - a;
    if g >= 0.5 {
        b - diff * (1.0 - g)
    } else {
        a + diff * g
    }
}

/// RMS `sqrt(mean_k e_k^2)` from squared errors `e_k^2` (m²), result in m.
///
/// With the squared 3-D errors of all runs at one epoch this is
/// `RMS3D(t)`; with one run's squared errors over a period's epochs it is
/// that run's RMS over the period.
pub fn rms_from_squared(sq: &[f64]) -> Result<f64, StatsError> {
    check_squared("rms_from_squared", sq, 0)?;
    Ok(mean_unchecked(sq).sqrt())
}

/// RMS `sqrt(mean_k |e_k|^2)` from error norms `|e_k|` (m, sign ignored),
/// result in m. Same as [`rms_from_squared`] on the squares.
pub fn rms_from_norms(norms: &[f64]) -> Result<f64, StatsError> {
    check_nonempty_finite("rms_from_norms", norms)?;
    let ms = norms.iter().map(|e| e * e).sum::<f64>() / norms.len() as f64;
    Ok(ms.sqrt())
}

/// `RMS3D(t) = sqrt(mean_k |p_hat_t(k) - p_t|^2)` over runs `k`, for every
/// epoch `t` of `sq_errors[run][epoch]` (m²). Returns one value per epoch
/// (m), in epoch order.
pub fn rms3d_series<R: AsRef<[f64]>>(sq_errors: &[R]) -> Result<Vec<f64>, StatsError> {
    let epochs = check_matrix("rms3d_series", sq_errors)?;
    let mut acc = vec![0.0; epochs];
    for row in sq_errors {
        for (a, v) in acc.iter_mut().zip(row.as_ref()) {
            *a += v;
        }
    }
    let runs = sq_errors.len() as f64;
    Ok(acc.into_iter().map(|s| (s / runs).sqrt()).collect())
}

/// Mean and 95th percentile ([`p95`]) of a `RMS3D(t)` series (m) over the
/// epochs listed in `period` (indices into `series`; order irrelevant, a
/// repeated index counts twice).
pub fn period_stats(series: &[f64], period: &[usize]) -> Result<PeriodStats, StatsError> {
    let values = select(series, period)?;
    Ok(PeriodStats {
        mean: mean(&values)?,
        p95: p95(&values)?,
    })
}

/// Per-run RMS over a period: for each run `k`,
/// `sqrt(mean_{t in period} sq_errors[k][t])` (m): the paired samples
/// (`rms3d_m` of `runs.csv`) behind the CI, the Wilcoxon test and `d_z`.
pub fn per_run_rms<R: AsRef<[f64]>>(
    sq_errors: &[R],
    period: &[usize],
) -> Result<Vec<f64>, StatsError> {
    let epochs = check_matrix("per_run_rms", sq_errors)?;
    check_period(period, epochs)?;
    let m = period.len() as f64;
    Ok(sq_errors
        .iter()
        .map(|row| {
            let row = row.as_ref();
            (period.iter().map(|&t| row[t]).sum::<f64>() / m).sqrt()
        })
        .collect())
}

/// `RMS3D(t)` pooled over runs and UAVs (spec §9, Table 4, `uav = all`):
/// `groups[uav][run][epoch]` squared errors (m²), every UAV with the same
/// runs and epochs; for each epoch `sqrt` of the mean over all runs of all
/// UAVs (m).
pub fn rms3d_series_pooled<G, R>(groups: &[G]) -> Result<Vec<f64>, StatsError>
where
    G: AsRef<[R]>,
    R: AsRef<[f64]>,
{
    let (runs, epochs) = check_groups("rms3d_series_pooled", groups)?;
    let mut acc = vec![0.0; epochs];
    for g in groups {
        for row in g.as_ref() {
            for (a, v) in acc.iter_mut().zip(row.as_ref()) {
                *a += v;
            }
        }
    }
    let count = (runs * groups.len()) as f64;
    Ok(acc.into_iter().map(|s| (s / count).sqrt()).collect())
}

/// Per-run RMS pooled over UAVs (spec §9, Table 4, `uav = all`): for each
/// run `k`, `sqrt` of the mean of `groups[uav][k][t]` over all UAVs and the
/// period's epochs `t` (m).
pub fn per_run_rms_pooled<G, R>(groups: &[G], period: &[usize]) -> Result<Vec<f64>, StatsError>
where
    G: AsRef<[R]>,
    R: AsRef<[f64]>,
{
    let (runs, epochs) = check_groups("per_run_rms_pooled", groups)?;
    check_period(period, epochs)?;
    let count = (period.len() * groups.len()) as f64;
    Ok((0..runs)
        .map(|k| {
            let s: f64 = groups
                .iter()
                .map(|g| {
                    let row = g.as_ref()[k].as_ref();
                    period.iter().map(|&t| row[t]).sum::<f64>()
                })
                .sum();
            (s / count).sqrt()
        })
        .collect())
}

/// Validates squared errors: non-empty, finite, `>= 0`. `offset` is added to
/// reported indices (for matrix rows).
fn check_squared(what: &'static str, sq: &[f64], offset: usize) -> Result<(), StatsError> {
    check_nonempty_finite(what, sq).map_err(|e| match e {
        StatsError::NonFinite { what, index, value } => StatsError::NonFinite {
            what,
            index: index + offset,
            value,
        },
        other => other,
    })?;
    match sq.iter().position(|v| *v < 0.0) {
        Some(i) => Err(StatsError::Negative {
            what,
            index: i + offset,
            value: sq[i],
        }),
        None => Ok(()),
    }
}

/// Validates an `errors[run][epoch]` matrix; returns the number of epochs.
fn check_matrix<R: AsRef<[f64]>>(what: &'static str, m: &[R]) -> Result<usize, StatsError> {
    let Some(first) = m.first() else {
        return Err(StatsError::Empty { what });
    };
    let epochs = first.as_ref().len();
    for (k, row) in m.iter().enumerate() {
        let row = row.as_ref();
        if row.len() != epochs {
            return Err(StatsError::Ragged {
                row: k,
                got: row.len(),
                expected: epochs,
            });
        }
        check_squared(what, row, k * epochs)?;
    }
    Ok(epochs)
}

/// Validates `groups[uav][run][epoch]`; returns `(runs, epochs)`.
fn check_groups<G, R>(what: &'static str, groups: &[G]) -> Result<(usize, usize), StatsError>
where
    G: AsRef<[R]>,
    R: AsRef<[f64]>,
{
    let Some(first) = groups.first() else {
        return Err(StatsError::Empty { what });
    };
    let runs = first.as_ref().len();
    let epochs = check_matrix(what, first.as_ref())?;
    for g in groups {
        let g = g.as_ref();
        if g.len() != runs {
            return Err(StatsError::LengthMismatch {
                left: runs,
                right: g.len(),
            });
        }
        let e = check_matrix(what, g)?;
        if e != epochs {
            return Err(StatsError::Ragged {
                row: 0,
                got: e,
                expected: epochs,
            });
        }
    }
    Ok((runs, epochs))
}

fn check_period(period: &[usize], epochs: usize) -> Result<(), StatsError> {
    if period.is_empty() {
        return Err(StatsError::Empty { what: "period" });
    }
    match period.iter().find(|&&t| t >= epochs) {
        Some(&index) => Err(StatsError::EpochOutOfRange { index, len: epochs }),
        None => Ok(()),
    }
}

fn select(series: &[f64], period: &[usize]) -> Result<Vec<f64>, StatsError> {
    check_period(period, series.len())?;
    Ok(period.iter().map(|&t| series[t]).collect())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_all_rel, assert_rel, data};
    use super::*;

    /// `sq_errors[run][epoch]`: 4 runs x 7 epochs, row-major from
    /// `data(seed, 28, 1000, 0, 100)` (m²), as `reference_values.py`.
    fn matrix(seed: u64) -> Vec<Vec<f64>> {
        data(seed, 28, 1000, 0, 100.0)
            .chunks(7)
            .map(<[f64]>::to_vec)
            .collect()
    }

    const PERIOD: [usize; 4] = [1, 2, 4, 6];

    /// reference_values.py, "metrics": series = np.sqrt(np.mean(sq, axis=0)),
    /// np.mean(series[period]), np.percentile(series[period], 95),
    /// np.sqrt(np.mean(sq[:, period], axis=1)).
    #[test]
    fn series_period_and_per_run_match_numpy() {
        let sq = matrix(1);
        let series = rms3d_series(&sq).unwrap();
        assert_all_rel(
            &series,
            &[
                2.273213584333861,
                2.2248595461286986,
                2.367488120350343,
                2.322175703946624,
                1.9339079605813716,
                2.009975124224178,
                2.2522211259110416,
            ],
            1e-12,
        );
        let ps = period_stats(&series, &PERIOD).unwrap();
        assert_rel(ps.mean, 2.1946191882428634, 1e-12);
        assert_rel(ps.p95, 2.3501980711844475, 1e-12);
        let runs = per_run_rms(&sq, &PERIOD).unwrap();
        assert_all_rel(
            &runs,
            &[
                1.1324751652906124,
                2.2566568192793515,
                2.579244075305786,
                2.5179356624028344,
            ],
            1e-12,
        );
        // Slices of slices work as well as Vec<Vec<f64>>.
        let rows: Vec<&[f64]> = sq.iter().map(Vec::as_slice).collect();
        assert_eq!(rms3d_series(&rows).unwrap(), series);
        // One epoch's RMS3D equals rms_from_squared over the runs.
        let col: Vec<f64> = sq.iter().map(|r| r[3]).collect();
        assert_rel(rms_from_squared(&col).unwrap(), series[3], 1e-15);
    }

    /// reference_values.py: pooled over two UAVs (matrices of seeds 1, 2):
    /// np.sqrt(np.mean(np.concatenate([sq, sq2]), axis=0)) and
    /// np.sqrt(np.mean(np.concatenate([sq[:, p], sq2[:, p]], axis=1), axis=1)).
    #[test]
    fn pooled_over_uavs_matches_numpy() {
        let groups = [matrix(1), matrix(2)];
        assert_all_rel(
            &rms3d_series_pooled(&groups).unwrap(),
            &[
                2.504745496053441,
                2.3035298999578884,
                1.8601075237738274,
                2.2754120505965507,
                1.6298006013006623,
                2.3986975632621967,
                1.976423537605237,
            ],
            1e-12,
        );
        assert_all_rel(
            &per_run_rms_pooled(&groups, &PERIOD).unwrap(),
            &[
                1.7937391114652097,
                1.7958284996067968,
                2.2931964590937253,
                1.9045996954740911,
            ],
            1e-12,
        );
        // One group pooled = not pooled.
        let one = [matrix(1)];
        assert_eq!(
            per_run_rms_pooled(&one, &PERIOD).unwrap(),
            per_run_rms(&one[0], &PERIOD).unwrap()
        );
    }

    /// reference_values.py: xs = data(3, 10, 7, 0, 4) (ties),
    /// np.percentile(xs, q) for q in [0, 5, 25, 50, 62.5, 95, 99, 100];
    /// np.percentile([2.5], 95); np.percentile([1.0, 3.0], 95);
    /// np.percentile(data(4, 60, 100000, 0, 1000), 95).
    #[test]
    fn percentile_matches_numpy_linear() {
        let xs = data(3, 10, 7, 0, 4.0);
        let cases = [
            (0.0, 0.0),
            (5.0, 0.0),
            (25.0, 0.25),
            (50.0, 0.625),
            (62.5, 0.75),
            (95.0, 1.5),
            (99.0, 1.5),
            (100.0, 1.5),
        ];
        for (q, want) in cases {
            assert_rel(percentile(&xs, q).unwrap(), want, 1e-12);
        }
        assert_eq!(p95(&[2.5]).unwrap(), 2.5);
        assert_rel(p95(&[3.0, 1.0]).unwrap(), 2.9, 1e-12);
        assert_rel(
            p95(&data(4, 60, 100_000, 0, 1000.0)).unwrap(),
            92.1961,
            1e-12,
        );
        assert_rel(mean(&[1.0, 2.0, 4.5]).unwrap(), 2.5, 1e-15);
    }

    /// np.sqrt(np.mean(np.array([3.0, -4.0, 1.5]) ** 2)) = 3.013856886670854
    #[test]
    fn rms_from_norms_and_squares_agree() {
        assert_rel(
            rms_from_norms(&[3.0, -4.0, 1.5]).unwrap(),
            3.013856886670854,
            1e-15,
        );
        assert_rel(
            rms_from_squared(&[9.0, 16.0, 2.25]).unwrap(),
            3.013856886670854,
            1e-15,
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(mean(&[]), Err(StatsError::Empty { what: "mean" }));
        assert!(matches!(
            p95(&[1.0, f64::NAN]),
            Err(StatsError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            percentile(&[1.0], 101.0),
            Err(StatsError::InvalidParameter { .. })
        ));
        assert!(matches!(
            percentile(&[1.0], f64::NAN),
            Err(StatsError::InvalidParameter { .. })
        ));
        assert!(matches!(
            rms_from_squared(&[1.0, -0.5]),
            Err(StatsError::Negative { index: 1, .. })
        ));
        let ragged = vec![vec![1.0, 2.0], vec![1.0]];
        assert_eq!(
            rms3d_series(&ragged),
            Err(StatsError::Ragged {
                row: 1,
                got: 1,
                expected: 2
            })
        );
        let with_nan = vec![vec![1.0, 2.0], vec![1.0, f64::INFINITY]];
        assert!(matches!(
            per_run_rms(&with_nan, &[0]),
            Err(StatsError::NonFinite { index: 3, .. })
        ));
        let ok = vec![vec![1.0, 2.0], vec![1.0, 4.0]];
        assert_eq!(
            per_run_rms(&ok, &[0, 2]),
            Err(StatsError::EpochOutOfRange { index: 2, len: 2 })
        );
        assert_eq!(
            per_run_rms(&ok, &[]),
            Err(StatsError::Empty { what: "period" })
        );
        assert_eq!(
            period_stats(&[1.0], &[1]),
            Err(StatsError::EpochOutOfRange { index: 1, len: 1 })
        );
        let empty: Vec<Vec<f64>> = Vec::new();
        assert!(matches!(
            rms3d_series(&empty),
            Err(StatsError::Empty { .. })
        ));
        let uneven = [ok.clone(), vec![vec![1.0, 2.0]]];
        assert_eq!(
            rms3d_series_pooled(&uneven),
            Err(StatsError::LengthMismatch { left: 2, right: 1 })
        );
    }
}
