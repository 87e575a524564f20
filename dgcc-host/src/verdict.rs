//! "Within 2 % of the best" (the robust filter's target of spec §11).
//!
//! A *cell* is (scenario, UAV, period). In a cell, the best algorithm is the
//! one with the lowest mean 3D error (`mean_m` of `summary.csv`: the mean of
//! `RMS3D(t)` over the period's epochs). An algorithm is **within 2 % of the
//! best** when its mean is at most 1.02 times the best's, or when the paired
//! 95 % BCa interval of the per-run difference (its per-run RMS minus the
//! best's, over the same Monte Carlo runs) includes 0. With one run there is
//! no interval and only the ratio decides.

use crate::stats::{self, BcaConfig};

/// Ratio to the best below which an algorithm counts as within reach.
pub const RATIO: f64 = 1.02;

/// One algorithm's numbers in one cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry<'a> {
    /// Algorithm (variant) name.
    pub algo: &'a str,
    /// Mean 3D error, m.
    pub mean_m: f64,
    /// Per-run RMS over the cell, m (paired across algorithms by run index).
    pub runs: &'a [f64],
}

/// The judgement of one algorithm in one cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Judgement {
    /// The best algorithm of the cell.
    pub best: String,
    /// Its mean, m.
    pub best_mean_m: f64,
    /// The judged algorithm's mean over the best's.
    pub ratio: f64,
    /// Paired 95 % interval of (judged - best) per-run RMS, m (None with
    /// fewer than 2 runs or when the judged is the best).
    pub diff_ci_m: Option<(f64, f64)>,
    /// Within 2 % of the best (module docs).
    pub within: bool,
}

/// Judges `algo` among `entries` (which must contain it). `None` when
/// `algo` is missing or a mean is not finite.
pub fn judge(entries: &[Entry<'_>], algo: &str, seed: u64) -> Option<Judgement> {
    if entries.iter().any(|e| !e.mean_m.is_finite()) {
        return None;
    }
    let me = entries.iter().find(|e| e.algo == algo)?;
    let best = entries
        .iter()
        .min_by(|a, b| a.mean_m.total_cmp(&b.mean_m))?;
    let ratio = me.mean_m / best.mean_m;
    let diff_ci_m =
        if best.algo != me.algo && me.runs.len() >= 2 && me.runs.len() == best.runs.len() {
            let d: Vec<f64> = me.runs.iter().zip(best.runs).map(|(a, b)| a - b).collect();
            let cfg = BcaConfig {
                seed,
                ..BcaConfig::default()
            };
            stats::bca_ci_mean(&d, &cfg).ok().map(|iv| (iv.lo, iv.hi))
        } else {
            None
        };
    let within = ratio <= RATIO || diff_ci_m.is_some_and(|(lo, hi)| lo <= 0.0 && 0.0 <= hi);
    Some(Judgement {
        best: best.algo.to_string(),
        best_mean_m: best.mean_m,
        ratio,
        diff_ci_m,
        within,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratio_and_paired_interval_decide() {
        let a = [1.0, 1.1, 0.9, 1.0, 1.05, 0.95];
        // b is 10 % worse on every run: clearly not within reach.
        let b: Vec<f64> = a.iter().map(|x| x * 1.1).collect();
        // c is 1 % worse: within by the ratio.
        let c: Vec<f64> = a.iter().map(|x| x * 1.01).collect();
        // d is 5 % worse on average but noisy around a: the interval holds 0.
        let d = [1.5, 0.7, 1.3, 0.6, 1.4, 0.8];
        fn e<'a>(algo: &'a str, runs: &'a [f64]) -> Entry<'a> {
            Entry {
                algo,
                mean_m: runs.iter().sum::<f64>() / runs.len() as f64,
                runs,
            }
        }
        let entries = [e("a", &a), e("b", &b), e("c", &c), e("d", &d)];
        let jb = judge(&entries, "b", 1).unwrap();
        assert_eq!(jb.best, "a");
        assert!((jb.ratio - 1.1).abs() < 1e-12);
        let (lo, hi) = jb.diff_ci_m.unwrap();
        assert!(lo > 0.0 && hi > lo, "({lo}, {hi})");
        assert!(!jb.within);
        assert!(judge(&entries, "c", 1).unwrap().within);
        let jd = judge(&entries, "d", 1).unwrap();
        assert!(jd.ratio > RATIO);
        let (lo, hi) = jd.diff_ci_m.unwrap();
        assert!(lo < 0.0 && hi > 0.0, "({lo}, {hi})");
        assert!(jd.within);
        let ja = judge(&entries, "a", 1).unwrap();
        assert!(ja.within && ja.ratio == 1.0 && ja.diff_ci_m.is_none());
        assert!(judge(&entries, "zz", 1).is_none());
    }
}
