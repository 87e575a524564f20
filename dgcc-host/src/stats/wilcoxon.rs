//! Wilcoxon signed-rank test, two-sided, exactly as `scipy.stats.wilcoxon(d)`
//! with its defaults in SciPy 1.17 (`zero_method='wilcox'`,
//! `correction=False`, `alternative='two-sided'`, `method='auto'`; source
//! `scipy/stats/_wilcoxon.py`).
//!
//! Given paired differences `d` (here `baseline - reference`, metres):
//!
//! * zero differences are dropped (`'wilcox'`); the `m` non-zero `|d|` get
//!   average ranks (ties share the mean rank); `r+` / `r-` are the rank sums
//!   of the positive / negative differences;
//! * `statistic = min(r+, r-)` (what SciPy reports for two-sided);
//! * the p-value, by SciPy's `'auto'` rule, where `n = d.len()` counts the
//!   zeros too:
//!   - `n > 50`: normal approximation ([`WilcoxonMethod::Asymptotic`]);
//!   - `n <= 50`, no ties and no zeros: exact null distribution of `r+`
//!     ([`WilcoxonMethod::Exact`]), `p = 2 min(P(R+ >= r+), P(R+ <= r+))`,
//!     capped at 1;
//!   - `n <= 13` with ties or zeros: SciPy runs `permutation_test` over all
//!     `2^n` sign flips, which is exact and deterministic; here the same
//!     null distribution (subset sums of the tied mid-ranks) is counted by
//!     dynamic programming ([`WilcoxonMethod::Permutation`]), same formula;
//!   - otherwise (`14 <= n <= 50` with ties or zeros): normal approximation.
//!
//!   The normal approximation is `z = (r+ - m(m+1)/4) / se`,
//!   `se = sqrt((m(m+1)(2m+1) - sum_j (t_j^3 - t_j)/2) / 24)` over the tie
//!   groups `t_j` of the non-zero `|d|`, no continuity correction,
//!   `p = 2 Phi(-|z|)`.
//!
//! The spec's paraphrase of these defaults (§9: "exact when n <= 50 with no
//! ties or zeros, otherwise the normal approximation") omits SciPy's
//! `n <= 13` permutation branch; this module follows SciPy, the rule the
//! spec names. With `N_MC = 100` runs only the asymptotic branch occurs.
//!
//! Null distributions are counted exactly in `u64` over doubled (integer)
//! mid-ranks; with `m <= 50` the total `2^m` fits, and `count / 2^m` is
//! exact in `f64`.

use super::error::{StatsError, check_nonempty_finite};
use super::normal::ndtr;

/// Largest `n` for which SciPy's `'auto'` uses the exact distribution.
pub const EXACT_MAX_N: usize = 50;
/// Largest `n` for which SciPy's `'auto'` runs an exhaustive permutation
/// test when there are ties or zeros (`2^13 <= 9999` resamples).
pub const PERMUTATION_MAX_N: usize = 13;

/// How the p-value was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WilcoxonMethod {
    /// Exact null distribution, no ties and no zeros, `n <= 50`.
    Exact,
    /// Exhaustive sign-flip distribution (ties or zeros, `n <= 13`).
    Permutation,
    /// Normal approximation with tie-corrected variance, no continuity
    /// correction.
    Asymptotic,
}

/// Result of [`wilcoxon`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WilcoxonResult {
    /// `min(r+, r-)`, SciPy's two-sided `statistic`.
    pub statistic: f64,
    /// Two-sided p-value in `[0, 1]`.
    pub p_value: f64,
    /// Rank sum of the positive differences.
    pub r_plus: f64,
    /// Rank sum of the negative differences.
    pub r_minus: f64,
    /// Number of non-zero differences `m` (those ranked).
    pub n_nonzero: usize,
    /// `z = (r+ - mean) / se` for the asymptotic method (signed; SciPy's
    /// `zstatistic` is `-|z|`), `None` otherwise.
    pub z: Option<f64>,
    /// The branch of SciPy's `'auto'` rule that was taken.
    pub method: WilcoxonMethod,
}

/// Two-sided Wilcoxon signed-rank test of the paired differences `d`, as
/// `scipy.stats.wilcoxon(d)` (see the module docs for the exact rule).
///
/// Errors: empty or non-finite `d`; [`StatsError::AllZeroDifferences`] when
/// every difference is zero (SciPy returns NaN for `n > 13` and `p = 1` for
/// smaller `n` there).
pub fn wilcoxon(d: &[f64]) -> Result<WilcoxonResult, StatsError> {
    check_nonempty_finite("wilcoxon differences", d)?;
    let n = d.len();
    let mut nz: Vec<f64> = d.iter().copied().filter(|&v| v != 0.0).collect();
    let n_zero = n - nz.len();
    let m = nz.len();
    if m == 0 {
        return Err(StatsError::AllZeroDifferences);
    }
    nz.sort_by(|a, b| a.abs().total_cmp(&b.abs()));

    // Doubled mid-ranks (integers) in the order of increasing |d|.
    let mut rank2 = vec![0u64; m];
    let mut has_ties = false;
    let mut tie_term = 0.0; // sum t^3 - t
    let mut i = 0;
    while i < m {
        let mut j = i + 1;
        while j < m && nz[j].abs() == nz[i].abs() {
            j += 1;
        }
        let t = j - i;
        if t > 1 {
            has_ties = true;
            let tf = t as f64;
            tie_term += tf * tf * tf - tf;
        }
        // Ranks i+1 ..= j, mean (i + 1 + j) / 2, doubled: i + 1 + j.
        let r2 = (i + 1 + j) as u64;
        for r in &mut rank2[i..j] {
            *r = r2;
        }
        i = j;
    }
    let plus2: u64 = nz
        .iter()
        .zip(&rank2)
        .filter(|(v, _)| **v > 0.0)
        .map(|(_, r)| *r)
        .sum();
    let total2: u64 = rank2.iter().sum();
    let r_plus = plus2 as f64 / 2.0;
    let r_minus = (total2 - plus2) as f64 / 2.0;
    let statistic = r_plus.min(r_minus);

    let method = if n > EXACT_MAX_N {
        WilcoxonMethod::Asymptotic
    } else if !has_ties && n_zero == 0 {
        WilcoxonMethod::Exact
    } else if n <= PERMUTATION_MAX_N {
        WilcoxonMethod::Permutation
    } else {
        WilcoxonMethod::Asymptotic
    };

    let (p_value, z) = match method {
        WilcoxonMethod::Exact | WilcoxonMethod::Permutation => {
            (exact_two_sided(&rank2, plus2), None)
        }
        WilcoxonMethod::Asymptotic => {
            let mf = m as f64;
            let mean = mf * (mf + 1.0) * 0.25;
            let se = ((mf * (mf + 1.0) * (2.0 * mf + 1.0) - tie_term / 2.0) / 24.0).sqrt();
            let z = (r_plus - mean) / se;
            (2.0 * ndtr(-z.abs()), Some(z))
        }
    };
    Ok(WilcoxonResult {
        statistic,
        p_value,
        r_plus,
        r_minus,
        n_nonzero: m,
        z,
        method,
    })
}

/// `2 min(P(S <= s_obs), P(S >= s_obs))`, capped at 1, where `S` is the
/// sum of a uniformly random subset of the (doubled) ranks `rank2`: the
/// sign-flip null distribution of `2 r+`. Needs `rank2.len() <= 63`.
fn exact_two_sided(rank2: &[u64], s_obs: u64) -> f64 {
    let counts = subset_sum_counts(rank2);
    let s = s_obs as usize;
    let le: u64 = counts[..=s].iter().sum();
    let ge: u64 = counts[s..].iter().sum();
    let total = 2f64.powi(rank2.len() as i32);
    (2.0 * le.min(ge) as f64 / total).min(1.0)
}

/// `counts[s]` = number of subsets of `values` with sum `s`, for
/// `s = 0 ..= sum(values)` (dynamic programming, one value at a time).
pub(crate) fn subset_sum_counts(values: &[u64]) -> Vec<u64> {
    let total: u64 = values.iter().sum();
    let mut c = vec![0u64; total as usize + 1];
    c[0] = 1;
    let mut reach = 0usize;
    for &v in values {
        let v = v as usize;
        for s in (0..=reach).rev() {
            if c[s] != 0 {
                c[s + v] += c[s];
            }
        }
        reach += v;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_rel, data};
    use super::*;

    struct Case {
        name: &'static str,
        d: Vec<f64>,
        statistic: f64,
        p_value: f64,
        r_plus: f64,
        method: WilcoxonMethod,
    }

    /// Every value from `python3 reference_values.py` (scipy 1.17.1),
    /// "wilcoxon" section: `r = scipy.stats.wilcoxon(d)` ->
    /// `r.statistic`, `r.pvalue`, and `r+` = sum of
    /// `scipy.stats.rankdata(|d[d != 0]|)` over the positive `d`.
    fn cases() -> Vec<Case> {
        use WilcoxonMethod::{Asymptotic, Exact, Permutation};
        let c = |name, d, statistic, p_value, r_plus, method| Case {
            name,
            d,
            statistic,
            p_value,
            r_plus,
            method,
        };
        let mut w13 = data(12, 12, 2001, 900, 100.0);
        w13.push(0.0);
        vec![
            // n = 10, no ties, no zeros: exact.
            c(
                "w10_exact",
                data(10, 10, 2001, 700, 100.0),
                15.0,
                0.232421875,
                40.0,
                Exact,
            ),
            // n = 10, ties and 2 zeros: SciPy's exhaustive permutation test.
            c(
                "w10_ties_zero",
                data(11, 10, 9, 4, 2.0),
                10.0,
                0.328125,
                26.0,
                Permutation,
            ),
            // n = 13 with one zero (no ties): permutation.
            c("w13_zero", w13, 31.0, 0.5693359375, 47.0, Permutation),
            // n = 14 with ties and zeros: normal approximation.
            c(
                "w14_ties",
                data(13, 14, 9, 3, 2.0),
                23.0,
                0.20501628288423657,
                55.0,
                Asymptotic,
            ),
            c(
                "w25_exact",
                data(14, 25, 20001, 9000, 1000.0),
                87.0,
                0.04215019941329956,
                238.0,
                Exact,
            ),
            c(
                "w25_ties",
                data(15, 25, 11, 4, 4.0),
                73.0,
                0.04593518183677671,
                203.0,
                Asymptotic,
            ),
            // All 50 positive: p = 2 / 2^50.
            c(
                "w50_exact_all_pos",
                data(16, 50, 1_000_003, -1, 1000.0),
                0.0,
                1.7763568394002505e-15,
                1275.0,
                Exact,
            ),
            c(
                "w50_exact",
                data(17, 50, 1_000_003, 450_000, 1000.0),
                584.0,
                0.6118509675549912,
                691.0,
                Exact,
            ),
            // n = 51 without ties: already asymptotic.
            c(
                "w51_no_ties",
                data(18, 51, 1_000_003, 450_000, 1000.0),
                533.0,
                0.22301477323184593,
                793.0,
                Asymptotic,
            ),
            c(
                "w60",
                data(19, 60, 1_000_003, 400_000, 1000.0),
                600.0,
                0.02040019092313837,
                1230.0,
                Asymptotic,
            ),
            c(
                "w60_all_pos",
                data(20, 60, 1_000_003, -1, 1000.0),
                0.0,
                1.6295557943119345e-11,
                1830.0,
                Asymptotic,
            ),
            c(
                "w100_ties_zeros",
                data(21, 100, 41, 18, 10.0),
                2171.5,
                0.36788370285519334,
                2679.5,
                Asymptotic,
            ),
            c(
                "w100_tiny",
                data(22, 100, 1_000_003, 20_000, 1000.0),
                10.0,
                5.269204481546392e-18,
                5040.0,
                Asymptotic,
            ),
            // r+ exactly at its null mean (18 = 36/2): p = 1 (capped).
            c(
                "sym",
                vec![1.0, -2.0, -3.0, 4.0, 5.0, -6.0, -7.0, 8.0],
                18.0,
                1.0,
                18.0,
                Exact,
            ),
        ]
    }

    #[test]
    fn matches_scipy_wilcoxon() {
        for case in cases() {
            let r = wilcoxon(&case.d).unwrap_or_else(|e| panic!("{}: {e}", case.name));
            assert_eq!(r.method, case.method, "{}: method", case.name);
            assert_eq!(r.statistic, case.statistic, "{}: statistic", case.name);
            assert_eq!(r.r_plus, case.r_plus, "{}: r+", case.name);
            let tol = 1e-12;
            let ok =
                r.p_value == case.p_value || (r.p_value - case.p_value).abs() <= tol * case.p_value;
            assert!(
                ok,
                "{}: p = {:e}, scipy {:e}",
                case.name, r.p_value, case.p_value
            );
            assert_eq!(r.z.is_some(), case.method == WilcoxonMethod::Asymptotic);
        }
    }

    #[test]
    fn counts_zeros_and_sign_symmetry() {
        let d = data(21, 100, 41, 18, 10.0);
        let r = wilcoxon(&d).unwrap();
        assert_eq!(r.n_nonzero, 98);
        assert_eq!(r.r_plus + r.r_minus, 98.0 * 99.0 / 2.0);
        let neg: Vec<f64> = d.iter().map(|v| -v).collect();
        let s = wilcoxon(&neg).unwrap();
        assert_eq!(s.statistic, r.statistic);
        assert_rel(s.p_value, r.p_value, 1e-15);
        assert_rel(s.z.unwrap(), -r.z.unwrap(), 1e-15);
    }

    #[test]
    fn subset_sum_counts_are_the_exact_null() {
        // Ranks 1, 2, 3: sums 0..=6 with counts 1 1 1 2 1 1 1.
        assert_eq!(subset_sum_counts(&[1, 2, 3]), [1, 1, 1, 2, 1, 1, 1]);
        // n = 50: total 2^50, symmetric, mode at 1275/2.
        let ranks: Vec<u64> = (1..=50).collect();
        let c = subset_sum_counts(&ranks);
        assert_eq!(c.len(), 1276);
        assert_eq!(c.iter().sum::<u64>(), 1u64 << 50);
        assert!(c.iter().zip(c.iter().rev()).all(|(a, b)| a == b));
        assert_eq!(c[0], 1);
        assert_eq!(c[5], 3); // {5}, {1,4}, {2,3}
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(matches!(wilcoxon(&[]), Err(StatsError::Empty { .. })));
        assert_eq!(wilcoxon(&[0.0, 0.0]), Err(StatsError::AllZeroDifferences));
        assert!(matches!(
            wilcoxon(&[1.0, f64::NAN]),
            Err(StatsError::NonFinite { index: 1, .. })
        ));
    }
}
