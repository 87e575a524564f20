//! Effect size of paired differences: Cohen's `d_z = mean(d) / sd(d)`
//! (spec §9), `sd` with `n - 1` degrees of freedom, and its label by
//! `|d_z|`.
//!
//! Zero spread: when every difference is the same value `c` (so `sd = 0`),
//! `d_z = 0` if `c = 0` (no effect) and `d_z = +inf` / `-inf` with the sign
//! of `c` otherwise (every run differs by the same amount: an unbounded
//! standardised effect, labelled `"large"`). This is detected exactly
//! (all values equal), not from a rounded `sd`.

use std::fmt;

use super::error::{StatsError, check_nonempty_finite};
use super::metrics::mean_unchecked;

/// Effect-size label of `summary.csv`'s `effect` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EffectLabel {
    /// `|d_z| < 0.2`, written `n.s.`.
    Negligible,
    /// `0.2 <= |d_z| < 0.5`, written `small`.
    Small,
    /// `0.5 <= |d_z| < 0.8`, written `medium`.
    Medium,
    /// `|d_z| >= 0.8` (including infinite), written `large`.
    Large,
}

impl EffectLabel {
    /// The label as written in the outputs: `n.s.`, `small`, `medium`,
    /// `large`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Negligible => "n.s.",
            Self::Small => "small",
            Self::Medium => "medium",
            Self::Large => "large",
        }
    }
}

impl fmt::Display for EffectLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Sample standard deviation with `n - 1` (`np.std(d, ddof=1)`), two-pass;
/// exactly 0 when all values are equal. Needs at least 2 finite values.
pub fn sample_sd(d: &[f64]) -> Result<f64, StatsError> {
    check_nonempty_finite("sample_sd", d)?;
    if d.len() < 2 {
        return Err(StatsError::TooFew {
            what: "sample_sd",
            min: 2,
            got: d.len(),
        });
    }
    Ok(sd_unchecked(d, mean_unchecked(d)))
}

fn sd_unchecked(d: &[f64], mean: f64) -> f64 {
    if d.iter().all(|&v| v == d[0]) {
        return 0.0;
    }
    let ss: f64 = d.iter().map(|v| (v - mean) * (v - mean)).sum();
    (ss / (d.len() - 1) as f64).sqrt()
}

/// Cohen's `d_z = mean(d) / sd(d)` (dimensionless) of paired differences
/// `d` (at least 2 finite values); see the module docs for `sd = 0`.
pub fn cohens_dz(d: &[f64]) -> Result<f64, StatsError> {
    let sd = sample_sd(d)?;
    if sd == 0.0 {
        let c = d[0];
        return Ok(if c == 0.0 {
            0.0
        } else {
            f64::INFINITY.copysign(c)
        });
    }
    Ok(mean_unchecked(d) / sd)
}

/// Label of an effect size by `|d_z|`: `n.s.` (< 0.2), `small` (< 0.5),
/// `medium` (< 0.8), `large` (>= 0.8, including infinite). NaN (which
/// [`cohens_dz`] never returns) is labelled `n.s.`.
pub fn effect_label(dz: f64) -> EffectLabel {
    let a = dz.abs();
    if a.is_nan() || a < 0.2 {
        EffectLabel::Negligible
    } else if a < 0.5 {
        EffectLabel::Small
    } else if a < 0.8 {
        EffectLabel::Medium
    } else {
        EffectLabel::Large
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_rel, data};
    use super::*;

    /// reference_values.py, "effect": np.mean(d) / np.std(d, ddof=1).
    #[test]
    fn dz_matches_numpy() {
        let cases = [
            (
                data(30, 10, 2001, 900, 100.0),
                0.3916150820013274,
                EffectLabel::Small,
            ),
            (
                data(31, 25, 2001, 1100, 100.0),
                -0.018326109250959288,
                EffectLabel::Negligible,
            ),
            (
                data(32, 100, 2001, 1000, 1000.0),
                0.010344039931267725,
                EffectLabel::Negligible,
            ),
        ];
        for (d, want, label) in cases {
            let dz = cohens_dz(&d).unwrap();
            assert_rel(dz, want, 1e-12);
            assert_eq!(effect_label(dz), label);
        }
        // np.std([1.0, 2.0, 4.0], ddof=1) = 1.5275252316519465
        assert_rel(
            sample_sd(&[1.0, 2.0, 4.0]).unwrap(),
            1.5275252316519465,
            1e-15,
        );
    }

    #[test]
    fn zero_spread() {
        assert_eq!(cohens_dz(&[0.0, 0.0, 0.0]).unwrap(), 0.0);
        assert_eq!(cohens_dz(&[0.1, 0.1, 0.1]).unwrap(), f64::INFINITY);
        assert_eq!(cohens_dz(&[-0.3, -0.3]).unwrap(), f64::NEG_INFINITY);
        assert_eq!(effect_label(f64::INFINITY), EffectLabel::Large);
        assert_eq!(effect_label(f64::NEG_INFINITY), EffectLabel::Large);
        assert_eq!(effect_label(0.0), EffectLabel::Negligible);
        assert_eq!(sample_sd(&[0.1, 0.1, 0.1]).unwrap(), 0.0);
    }

    #[test]
    fn label_thresholds() {
        let cases = [
            (0.0, "n.s."),
            (0.1999, "n.s."),
            (-0.1999, "n.s."),
            (0.2, "small"),
            (-0.4999, "small"),
            (0.5, "medium"),
            (-0.7999, "medium"),
            (0.8, "large"),
            (-3.0, "large"),
            (f64::NAN, "n.s."),
        ];
        for (dz, want) in cases {
            assert_eq!(effect_label(dz).as_str(), want, "d_z = {dz}");
            assert_eq!(effect_label(dz).to_string(), want);
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(matches!(cohens_dz(&[]), Err(StatsError::Empty { .. })));
        assert!(matches!(
            cohens_dz(&[1.0]),
            Err(StatsError::TooFew { min: 2, got: 1, .. })
        ));
        assert!(matches!(
            cohens_dz(&[1.0, f64::NAN]),
            Err(StatsError::NonFinite { index: 1, .. })
        ));
    }
}
