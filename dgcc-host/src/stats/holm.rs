//! Holm-Bonferroni step-down adjustment of a family of p-values, as
//! `statsmodels.stats.multitest.multipletests(p, method='holm')[1]`.
//!
//! With the `m` p-values sorted ascending, `p_(1) <= ... <= p_(m)`, the
//! adjusted values are `p~_(i) = min(1, max_{j <= i} (m - j + 1) p_(j))`
//! (1-based `i`), returned in the input order. Equal p-values get equal
//! adjusted values whatever their order.

use super::error::StatsError;

/// Holm-adjusted p-values of `p` (each in `[0, 1]`), in the input order.
///
/// Errors: empty input, or a value that is NaN or outside `[0, 1]`.
pub fn holm(p: &[f64]) -> Result<Vec<f64>, StatsError> {
    if p.is_empty() {
        return Err(StatsError::Empty {
            what: "holm p-values",
        });
    }
    if let Some(&bad) = p.iter().find(|v| !(0.0..=1.0).contains(*v)) {
        return Err(StatsError::InvalidParameter {
            what: "holm p-value",
            value: bad,
            expected: "0 <= p <= 1",
        });
    }
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut out = vec![0.0; m];
    let mut running = 0.0f64;
    for (i, &k) in order.iter().enumerate() {
        running = running.max((m - i) as f64 * p[k]);
        out[k] = running.min(1.0);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::test_support::assert_all_rel;
    use super::*;

    /// statsmodels 0.15.0, `multipletests(p, method='holm')[1]`
    /// (reference_values.py, "holm").
    #[test]
    fn matches_statsmodels() {
        let cases: [(&[f64], &[f64]); 4] = [
            (&[0.01, 0.04, 0.03, 0.005], &[0.03, 0.06, 0.06, 0.02]),
            (&[0.02, 0.02, 0.5, 1e-9, 0.3], &[0.08, 0.08, 0.6, 5e-9, 0.6]),
            (&[0.4, 0.6, 0.9], &[1.0, 1.0, 1.0]),
            (&[0.07], &[0.07]),
        ];
        for (p, want) in cases {
            assert_all_rel(&holm(p).unwrap(), want, 1e-12);
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(matches!(holm(&[]), Err(StatsError::Empty { .. })));
        assert!(matches!(
            holm(&[0.1, 1.5]),
            Err(StatsError::InvalidParameter { .. })
        ));
        assert!(matches!(
            holm(&[f64::NAN]),
            Err(StatsError::InvalidParameter { .. })
        ));
    }
}
