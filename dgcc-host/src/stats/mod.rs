//! Statistics of the evaluation protocol (spec §9, "Metrics"), as pure
//! functions over `f64` slices.
//!
//! * [`metrics`]: `RMS3D(t) = sqrt(mean_k |p_hat_t(k) - p_t|^2)` over runs,
//!   its per-period mean and 95th percentile (linear interpolation, NumPy's
//!   default), and the per-run RMS over a period's epochs (the paired
//!   samples of `runs.csv`), also pooled over UAVs (Table 4, `uav = all`).
//!   Metres in, metres out (squared errors in m²).
//! * [`bootstrap`]: BCa bootstrap 95 % CI of the mean, B = 2000, seeded and
//!   deterministic, mirroring `scipy.stats.bootstrap(..., method='BCa')`.
//! * [`mod@wilcoxon`]: two-sided Wilcoxon signed-rank test exactly as
//!   `scipy.stats.wilcoxon(d)` with SciPy 1.17 defaults.
//! * [`mod@holm`]: Holm-Bonferroni adjustment as statsmodels'
//!   `multipletests(method='holm')`.
//! * [`effect`]: Cohen's `d_z` and its label (`n.s.`, `small`, `medium`,
//!   `large`).
//! * [`normal`]: `ndtr` / `ndtri`.
//! * [`chi2`]: the chi-square distribution function and quantile (the
//!   NEES band of spec §11).
//!
//! [`compare`] bundles, for one baseline against the reference (DGCC-AKF)
//! on the same runs, what one `summary.csv` row needs besides the CI;
//! [`holm_family`] then adjusts a family of comparisons (the baselines of
//! one UAV and period) and marks `p_Holm < 0.01` as significant.
//!
//! Every function validates its input and returns [`StatsError`] rather
//! than panicking (empty input, too few values, NaN or infinity, ...).

pub mod bootstrap;
pub mod chi2;
pub mod effect;
mod error;
pub mod holm;
pub mod metrics;
pub mod normal;
pub mod wilcoxon;

pub use bootstrap::{BcaConfig, BcaInterval, bca_ci_mean, bca_from_distribution};
pub use chi2::{CHI2_95_3DOF, anees_band_3dof, chi2_cdf, chi2_quantile, chi2_sf};
pub use effect::{EffectLabel, cohens_dz, effect_label};
pub use error::StatsError;
pub use holm::holm;
pub use metrics::{
    PeriodStats, mean, p95, per_run_rms, per_run_rms_pooled, percentile, period_stats,
    rms_from_norms, rms_from_squared, rms3d_series, rms3d_series_pooled,
};
pub use wilcoxon::{WilcoxonMethod, WilcoxonResult, wilcoxon};

use error::check_nonempty_finite;

/// Significance threshold on the Holm-adjusted p-value (spec §9: `*` when
/// `p_Holm < 0.01`).
pub const SIGNIFICANCE_LEVEL: f64 = 0.01;

/// One baseline against the reference on paired per-run samples,
/// `d_k = baseline_k - reference_k` (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Number of paired runs.
    pub n: usize,
    /// `mean(d)` (m); negative when the baseline has the smaller RMS.
    pub mean_diff: f64,
    /// Cohen's `d_z = mean(d) / sd(d)` ([`cohens_dz`]).
    pub d_z: f64,
    /// Label of `|d_z|` ([`effect_label`]).
    pub effect: EffectLabel,
    /// Raw two-sided Wilcoxon p-value; `1.0` when every difference is zero
    /// (no evidence of a difference; SciPy gives NaN there).
    pub p_value: f64,
    /// The full test result, `None` when every difference is zero.
    pub wilcoxon: Option<WilcoxonResult>,
    /// `mean(d) < 0`: the baseline beats the reference (the `+` mark,
    /// `better_than_dgcc` of `summary.csv`).
    pub better_than_reference: bool,
}

/// Compares a baseline's per-run samples with the reference's on the same
/// runs (same length, same order, at least 2 finite values each).
pub fn compare(baseline_runs: &[f64], reference_runs: &[f64]) -> Result<Comparison, StatsError> {
    check_nonempty_finite("baseline runs", baseline_runs)?;
    check_nonempty_finite("reference runs", reference_runs)?;
    if baseline_runs.len() != reference_runs.len() {
        return Err(StatsError::LengthMismatch {
            left: baseline_runs.len(),
            right: reference_runs.len(),
        });
    }
    let d: Vec<f64> = baseline_runs
        .iter()
        .zip(reference_runs)
        .map(|(b, r)| b - r)
        .collect();
    // Differences of finite values can overflow to infinity.
    check_nonempty_finite("differences", &d)?;
    let d_z = cohens_dz(&d)?;
    let mean_diff = metrics::mean_unchecked(&d);
    let (p_value, test) = match wilcoxon(&d) {
        Ok(w) => (w.p_value, Some(w)),
        Err(StatsError::AllZeroDifferences) => (1.0, None),
        Err(e) => return Err(e),
    };
    Ok(Comparison {
        n: d.len(),
        mean_diff,
        d_z,
        effect: effect_label(d_z),
        p_value,
        wilcoxon: test,
        better_than_reference: mean_diff < 0.0,
    })
}

/// Holm-adjusted p-value of one member of a family and its mark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HolmMark {
    /// Holm-adjusted p-value ([`fn@holm`]).
    pub p_holm: f64,
    /// `p_holm < SIGNIFICANCE_LEVEL` (the `*` mark).
    pub significant: bool,
}

/// Holm adjustment over a family of comparisons (the baselines of one
/// table, UAV and period), in the input order, with significance at
/// `p_Holm <` [`SIGNIFICANCE_LEVEL`].
pub fn holm_family(comparisons: &[Comparison]) -> Result<Vec<HolmMark>, StatsError> {
    let p: Vec<f64> = comparisons.iter().map(|c| c.p_value).collect();
    Ok(holm(&p)?
        .into_iter()
        .map(|p_holm| HolmMark {
            p_holm,
            significant: p_holm < SIGNIFICANCE_LEVEL,
        })
        .collect())
}

/// Input generators shared by the tests, bit-identical to `lcg_ints` and
/// `data` of `reference_values.py` (which produced every reference value).
#[cfg(test)]
pub(crate) mod test_support {
    /// Knuth MMIX LCG; value = `(state >> 33) % modulus` after each step.
    pub fn lcg_ints(seed: u64, n: usize, modulus: u64) -> Vec<u64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (s >> 33) % modulus
            })
            .collect()
    }

    /// `(v - offset) / scale` for each LCG value (`data` in the script).
    pub fn data(seed: u64, n: usize, modulus: u64, offset: i64, scale: f64) -> Vec<f64> {
        lcg_ints(seed, n, modulus)
            .into_iter()
            .map(|v| (v as i64 - offset) as f64 / scale)
            .collect()
    }

    /// Asserts `|got - want| <= tol * |want|` (or exact equality).
    #[track_caller]
    pub fn assert_rel(got: f64, want: f64, tol: f64) {
        let ok = got == want || (got - want).abs() <= tol * want.abs();
        assert!(ok, "got {got:e}, want {want:e} (rel tol {tol:e})");
    }

    #[track_caller]
    pub fn assert_all_rel(got: &[f64], want: &[f64], tol: f64) {
        assert_eq!(got.len(), want.len(), "length");
        for (g, w) in got.iter().zip(want) {
            assert_rel(*g, *w, tol);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::{assert_rel, data};
    use super::*;

    /// python3 reference_values.py, "compare" section:
    ///   base = data(40, 100, 3001, 0, 1000) + 2.5
    ///   ref = data(41, 100, 3001, 0, 1000) + 2.2
    ///   np.mean(base - ref), np.mean(d)/np.std(d, ddof=1),
    ///   scipy.stats.wilcoxon(base, ref).pvalue
    #[test]
    fn compare_matches_scipy() {
        let base: Vec<f64> = data(40, 100, 3001, 0, 1000.0)
            .iter()
            .map(|v| v + 2.5)
            .collect();
        let reference: Vec<f64> = data(41, 100, 3001, 0, 1000.0)
            .iter()
            .map(|v| v + 2.2)
            .collect();
        let c = compare(&base, &reference).unwrap();
        assert_eq!(c.n, 100);
        assert_rel(c.mean_diff, 0.2900199999999997, 1e-12);
        assert_rel(c.d_z, 0.23843290053853175, 1e-12);
        assert_eq!(c.effect, EffectLabel::Small);
        assert_rel(c.p_value, 0.030299768253199206, 1e-12);
        assert!(!c.better_than_reference);
        assert_eq!(
            c.wilcoxon.map(|w| w.method),
            Some(WilcoxonMethod::Asymptotic)
        );

        // Swapping the roles flips the sign and the mark, not the p-value.
        let s = compare(&reference, &base).unwrap();
        assert_rel(s.mean_diff, -0.2900199999999997, 1e-12);
        assert_rel(s.d_z, -0.23843290053853175, 1e-12);
        assert!(s.better_than_reference);
        assert_rel(s.p_value, c.p_value, 1e-12);
    }

    #[test]
    fn compare_identical_runs_is_no_difference() {
        let x = [2.0, 2.5, 3.0, 2.25];
        let c = compare(&x, &x).unwrap();
        assert_eq!(c.mean_diff, 0.0);
        assert_eq!(c.d_z, 0.0);
        assert_eq!(c.effect, EffectLabel::Negligible);
        assert_eq!(c.p_value, 1.0);
        assert!(c.wilcoxon.is_none());
        assert!(!c.better_than_reference);
    }

    #[test]
    fn compare_rejects_bad_input() {
        assert_eq!(
            compare(&[1.0, 2.0], &[1.0]),
            Err(StatsError::LengthMismatch { left: 2, right: 1 })
        );
        assert!(matches!(compare(&[], &[]), Err(StatsError::Empty { .. })));
        assert!(matches!(
            compare(&[1.0, f64::NAN], &[1.0, 2.0]),
            Err(StatsError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            compare(&[1.0], &[2.0]),
            Err(StatsError::TooFew { min: 2, got: 1, .. })
        ));
        assert!(matches!(
            compare(&[f64::MAX, 0.0], &[-f64::MAX, 0.0]),
            Err(StatsError::NonFinite { .. })
        ));
    }

    /// Family of three baselines (statsmodels 0.15.0):
    ///   multipletests([0.004, 0.003, 0.2], method='holm')[1]
    ///     = [0.009000000000000001, 0.009000000000000001, 0.2]  (both < 0.01)
    ///   multipletests([0.004, 0.0034, 0.2], method='holm')[1]
    ///     = [0.010199999999999999, 0.010199999999999999, 0.2]  (neither)
    #[test]
    fn holm_family_marks_significance() {
        let mk = |p: f64| Comparison {
            n: 100,
            mean_diff: 0.1,
            d_z: 0.3,
            effect: EffectLabel::Small,
            p_value: p,
            wilcoxon: None,
            better_than_reference: false,
        };
        let fam = [mk(0.004), mk(0.003), mk(0.2)];
        let marks = holm_family(&fam).unwrap();
        assert_rel(marks[0].p_holm, 0.009000000000000001, 1e-12);
        assert_rel(marks[1].p_holm, 0.009000000000000001, 1e-12);
        assert_rel(marks[2].p_holm, 0.2, 1e-12);
        assert_eq!(
            marks.iter().map(|m| m.significant).collect::<Vec<_>>(),
            [true, true, false]
        );
        let fam = [mk(0.004), mk(0.0034), mk(0.2)];
        let marks = holm_family(&fam).unwrap();
        assert_rel(marks[0].p_holm, 0.010199999999999999, 1e-12);
        assert_rel(marks[1].p_holm, 0.010199999999999999, 1e-12);
        assert!(!marks[0].significant && !marks[1].significant);
        assert!(holm_family(&[]).is_err());
    }
}
