//! "Within 2 % of the best" (the robust filter's target of spec §11).
//!
//! A *cell* is (scenario, UAV, period). In a cell, the best algorithm is the
//! one with the lowest mean 3D error (`mean_m` of `summary.csv`: the mean of
//! `RMS3D(t)` over the period's epochs). An algorithm is **within 2 % of the
//! best** when its mean is at most 1.02 times the best's, or when the paired
//! 95 % BCa interval of the per-run difference (its per-run RMS minus the
//! best's, over the same Monte Carlo runs) includes 0. With one run there is
//! no interval and only the ratio decides.

use std::fmt::Write as _;

use crate::consistency::cell_label;
use crate::dataset::PeriodName;
use crate::montecarlo::{Acc, SummaryRow, Task};
use crate::stats::{self, BcaConfig};
use crate::turns;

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

/// The judgement of one algorithm in one cell of a task.
#[derive(Clone, Debug, PartialEq)]
pub struct CellVerdict {
    /// The judged algorithm.
    pub algo: String,
    /// `None`: pooled over the UAVs.
    pub uav: Option<usize>,
    /// Period name.
    pub period: PeriodName,
    /// Its mean 3D error, m.
    pub mean_m: f64,
    /// The judgement.
    pub judgement: Judgement,
}

/// Judges each of `algos` in every cell of `task` except the turn and
/// straight sets (which have their own table); `summary` is the task's
/// [`crate::montecarlo::summarise`] output. Each judged algorithm competes
/// with the variants named in `pool` (`None`: every variant of the task),
/// itself added. Cells with a non-finite mean are left out.
pub fn cell_verdicts(
    task: &Task<'_>,
    accs: &[Acc],
    summary: &[SummaryRow],
    algos: &[&str],
    pool: Option<&[&str]>,
    seed: u64,
) -> Vec<CellVerdict> {
    let mut out = Vec::new();
    for (c, cell) in task.cells.iter().enumerate() {
        let period = &task.periods[cell.period].name;
        if *period == turns::TURN || *period == turns::STRAIGHT {
            continue;
        }
        let entries: Vec<Entry<'_>> = task
            .variants
            .iter()
            .zip(accs)
            .filter_map(|(v, acc)| {
                let row = summary
                    .iter()
                    .find(|r| r.algo == v.name && r.uav == cell.uav && &r.period == period)?;
                Some(Entry {
                    algo: &v.name,
                    mean_m: row.mean,
                    runs: &acc.per_run[c],
                })
            })
            .collect();
        for &a in algos {
            let field: Vec<Entry<'_>> = entries
                .iter()
                .filter(|e| e.algo == a || pool.is_none_or(|p| p.contains(&e.algo)))
                .cloned()
                .collect();
            let Some(j) = judge(&field, a, seed ^ c as u64) else {
                continue;
            };
            let mean_m = entries
                .iter()
                .find(|e| e.algo == a)
                .map_or(f64::NAN, |e| e.mean_m);
            out.push(CellVerdict {
                algo: a.to_string(),
                uav: cell.uav,
                period: period.clone(),
                mean_m,
                judgement: j,
            });
        }
    }
    out
}

/// The verdict table of one scenario as Markdown: per cell, the best
/// algorithm and, per judged algorithm, its ratio to the best and whether it
/// is within 2 % of it; then the count of cells within.
pub fn verdict_md(scenario: &str, rows: &[CellVerdict], runs: usize) -> String {
    let mut algos: Vec<&str> = Vec::new();
    for r in rows {
        if !algos.contains(&r.algo.as_str()) {
            algos.push(&r.algo);
        }
    }
    let mut s = format!(
        "#### {scenario}: within 2 % of the best ({runs} MC runs)\n\n\
         A cell is within when its mean 3D error is at most {RATIO} x the best's, or the paired \
         95 % BCa interval of its per-run difference to the best includes 0 (`~`).\n\n\
         | cell | best | best mean (m) |"
    );
    for a in &algos {
        let _ = write!(s, " {a} / best |");
    }
    s.push_str("\n|---|---|---|");
    for _ in &algos {
        s.push_str("---|");
    }
    s.push('\n');
    let mut cells: Vec<(Option<usize>, &PeriodName)> = Vec::new();
    for r in rows {
        if !cells.contains(&(r.uav, &r.period)) {
            cells.push((r.uav, &r.period));
        }
    }
    for &(uav, period) in &cells {
        let first = rows
            .iter()
            .find(|r| r.uav == uav && r.period == *period)
            .map(|r| &r.judgement);
        let Some(j0) = first else { continue };
        let _ = write!(
            s,
            "| {} | {} | {:.3} |",
            cell_label(uav, period),
            j0.best,
            j0.best_mean_m
        );
        for a in &algos {
            match rows
                .iter()
                .find(|r| r.uav == uav && r.period == *period && r.algo == *a)
            {
                Some(r) => {
                    let j = &r.judgement;
                    let mark = if j.ratio <= RATIO {
                        " ok"
                    } else if j.within {
                        " ~"
                    } else {
                        " **no**"
                    };
                    let _ = write!(s, " {:.3}{mark} |", j.ratio);
                }
                None => s.push_str(" - |"),
            }
        }
        s.push('\n');
    }
    s.push('\n');
    for a in &algos {
        let mine: Vec<&CellVerdict> = rows.iter().filter(|r| r.algo == *a).collect();
        let within = mine.iter().filter(|r| r.judgement.within).count();
        let _ = writeln!(
            s,
            "{a}: {within} of {} cells within 2 % of the best.",
            mine.len()
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three variants in one pooled cell: the judged one is 1 % above the
    /// best (within), the other 10 % (not); a turn cell is left out; with a
    /// pool the best is sought among the pool and the judged only.
    #[test]
    fn cell_verdicts_judge_every_cell_but_the_turn_sets() {
        use crate::montecarlo::{Acc, Candidate, Grid, PeriodDef, SummaryRow, Task};
        let grid = Grid {
            uavs: 1,
            epochs: vec![0, 1],
            truth: vec![[0.0; 3]; 2],
        };
        let periods = vec![
            PeriodDef {
                name: "normal".into(),
                uav: Some(0),
                idx: vec![0, 1],
            },
            PeriodDef {
                name: turns::TURN,
                uav: Some(0),
                idx: vec![0],
            },
        ];
        let cells = crate::montecarlo::cells(&periods, 1);
        let v = |n: &str| Candidate {
            name: n.into(),
            algo: dgcc_core::Algorithm::DEkf,
            params: dgcc_core::Params::default(),
            mode: Default::default(),
        };
        let task = Task {
            name: "t".into(),
            grid: grid.clone(),
            periods,
            cells: cells.clone(),
            variants: vec![v("best"), v("near"), v("far")],
            make: Box::new(
                |_: u32| -> Result<(crate::engine::Prepared, crate::engine::Start), crate::Error> {
                    Err("unused".into())
                },
            ),
        };
        let runs = [1.0, 1.2, 0.8, 1.1];
        let accs: Vec<Acc> = [1.0, 1.01, 1.1]
            .iter()
            .map(|f| {
                let mut a = Acc::new(&grid, &cells);
                a.per_run = vec![runs.iter().map(|r| r * f).collect(); cells.len()];
                a
            })
            .collect();
        let summary: Vec<SummaryRow> = [("best", 2.0), ("near", 2.02), ("far", 2.2)]
            .iter()
            .flat_map(|&(algo, mean)| {
                [PeriodName::Normal, turns::TURN].map(|period| SummaryRow {
                    algo: algo.into(),
                    uav: Some(0),
                    period,
                    mean,
                    p95: mean,
                    ci95: None,
                    cmp: None,
                })
            })
            .collect();
        let out = cell_verdicts(&task, &accs, &summary, &["near", "far"], None, 1);
        assert_eq!(out.len(), 2);
        assert!(
            out.iter()
                .all(|r| r.period == PeriodName::Normal && r.judgement.best == "best")
        );
        assert!(out[0].judgement.within && (out[0].judgement.ratio - 1.01).abs() < 1e-12);
        assert!(!out[1].judgement.within);
        let md = verdict_md("t", &out, 4);
        assert!(
            md.contains("| normal, UAV1 | best | 2.000 | 1.010 ok | 1.100 **no** |"),
            "{md}"
        );
        assert!(
            md.contains("near: 1 of 1 cells") && md.contains("far: 0 of 1 cells"),
            "{md}"
        );
        // Pooled against "far" only, "near" is the best of its field.
        let out = cell_verdicts(&task, &accs, &summary, &["near"], Some(&["far"]), 1);
        assert_eq!(out[0].judgement.best, "near");
    }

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
