//! Consistency of the filters' own covariance (spec §11): the NEES of UAV
//! i's own position, `e^T P_pp^-1 e` (3 DoF, `P_pp` the 3x3 position block
//! of its fused covariance, `e` its position error, m), its mean over runs
//! and a period's epochs (ANEES), the 95 % band of the ANEES for N runs,
//! `[chi2_ppf(0.025, 3N), chi2_ppf(0.975, 3N)] / N`, and the fraction of
//! UAV-epochs with NEES <= [`CHI2_95_3DOF`]; `consistency.csv` (docs/formats.md)
//! and a Markdown table per scenario.
//!
//! An epoch whose covariance block is not symmetric positive definite (or
//! whose error is unknown) has an undefined NEES (NaN): it is counted, left
//! out of the ANEES, and counts as not within the 95 % point.

use std::fmt::Write as _;

use crate::dataset::PeriodName;
use crate::montecarlo::{Acc, Task};
use crate::stats::{CHI2_95_3DOF, StatsError, anees_band_3dof};

/// `consistency.csv` header (docs/formats.md).
pub const CONSISTENCY_HEADER: &str =
    "algo,uav,period,anees,anees_lo95,anees_hi95,frac_nees_le_chi2_95";

/// `e^T P^-1 e` for the error `e` (m) and the symmetric 3x3 covariance `P`
/// given as its upper triangle `[ee, en, eu, nn, nu, uu]` (m^2), by a
/// Cholesky factorisation; NaN when `P` is not positive definite or a value
/// is not finite.
pub fn nees3(e: [f64; 3], p: [f64; 6]) -> f64 {
    if e.iter().chain(&p).any(|v| !v.is_finite()) {
        return f64::NAN;
    }
    let [a00, a01, a02, a11, a12, a22] = p;
    // P = L L^T.
    if a00 <= 0.0 {
        return f64::NAN;
    }
    let l00 = a00.sqrt();
    let l10 = a01 / l00;
    let l20 = a02 / l00;
    let d1 = a11 - l10 * l10;
    if d1 <= 0.0 {
        return f64::NAN;
    }
    let l11 = d1.sqrt();
    let l21 = (a12 - l20 * l10) / l11;
    let d2 = a22 - l20 * l20 - l21 * l21;
    if d2 <= 0.0 {
        return f64::NAN;
    }
    let l22 = d2.sqrt();
    // e^T P^-1 e = |L^-1 e|^2 (forward substitution).
    let y0 = e[0] / l00;
    let y1 = (e[1] - l10 * y0) / l11;
    let y2 = (e[2] - l20 * y0 - l21 * y1) / l22;
    y0 * y0 + y1 * y1 + y2 * y2
}

/// The NEES account of one cell over all runs (bounded: four numbers).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NeesAcc {
    /// Sum of the defined NEES values.
    pub sum: f64,
    /// UAV-epochs with a defined NEES.
    pub defined: u64,
    /// UAV-epochs with NEES <= [`CHI2_95_3DOF`].
    pub within_95: u64,
    /// Every UAV-epoch folded in.
    pub total: u64,
}

impl NeesAcc {
    /// Folds one UAV-epoch's NEES (NaN: undefined) in.
    pub fn add(&mut self, nees: f64) {
        self.total += 1;
        if nees.is_finite() {
            self.sum += nees;
            self.defined += 1;
            self.within_95 += u64::from(nees <= CHI2_95_3DOF);
        }
    }

    /// ANEES, the mean of the defined NEES values.
    pub fn anees(&self) -> Option<f64> {
        (self.defined > 0).then(|| self.sum / self.defined as f64)
    }

    /// Share of every UAV-epoch with NEES <= [`CHI2_95_3DOF`].
    pub fn frac_within_95(&self) -> Option<f64> {
        (self.total > 0).then(|| self.within_95 as f64 / self.total as f64)
    }

    /// UAV-epochs with an undefined NEES.
    pub fn undefined(&self) -> u64 {
        self.total - self.defined
    }
}

/// Where an ANEES lies against its 95 % band.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Inside the band.
    Consistent,
    /// Above the upper edge: the filter claims more accuracy than it has.
    OverConfident,
    /// Below the lower edge: the covariance is larger than the errors.
    UnderConfident,
}

impl Verdict {
    /// `anees` against `[lo, hi]`.
    pub fn of(anees: f64, band: (f64, f64)) -> Verdict {
        if anees > band.1 {
            Verdict::OverConfident
        } else if anees < band.0 {
            Verdict::UnderConfident
        } else {
            Verdict::Consistent
        }
    }

    /// Short label for tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Consistent => "consistent",
            Verdict::OverConfident => "over-confident",
            Verdict::UnderConfident => "under-confident",
        }
    }
}

/// One `consistency.csv` row.
#[derive(Clone, Debug, PartialEq)]
pub struct ConsistencyRow {
    /// Variant name.
    pub algo: String,
    /// `None`: pooled over every UAV (`all`).
    pub uav: Option<usize>,
    /// Period name.
    pub period: PeriodName,
    /// ANEES (`None`: no defined NEES).
    pub anees: Option<f64>,
    /// The 95 % band for the number of runs.
    pub band: (f64, f64),
    /// Fraction of UAV-epochs with NEES <= 7.815.
    pub frac_within_95: Option<f64>,
    /// UAV-epochs with an undefined NEES (non-SPD covariance).
    pub undefined: u64,
}

impl ConsistencyRow {
    /// The verdict, when the ANEES is defined.
    pub fn verdict(&self) -> Option<Verdict> {
        self.anees.map(|a| Verdict::of(a, self.band))
    }
}

/// The consistency rows of one task: per cell, per variant (the order of
/// `summary.csv`).
pub fn consistency_rows(task: &Task<'_>, accs: &[Acc]) -> Result<Vec<ConsistencyRow>, StatsError> {
    let mut rows = Vec::new();
    for (c, cell) in task.cells.iter().enumerate() {
        for (v, acc) in accs.iter().enumerate() {
            let n = &acc.nees[c];
            rows.push(ConsistencyRow {
                algo: task.variants[v].name.clone(),
                uav: cell.uav,
                period: task.periods[cell.period].name.clone(),
                anees: n.anees(),
                band: anees_band_3dof(acc.runs)?,
                frac_within_95: n.frac_within_95(),
                undefined: n.undefined(),
            });
        }
    }
    Ok(rows)
}

fn uav_name(u: Option<usize>) -> String {
    u.map_or("all".into(), |u| u.to_string())
}

/// `consistency.csv` from its rows (an undefined value is an empty field).
pub fn consistency_csv(rows: &[ConsistencyRow]) -> String {
    let mut s = String::from(CONSISTENCY_HEADER);
    s.push('\n');
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.6}")).unwrap_or_default();
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.6},{:.6},{}",
            r.algo,
            uav_name(r.uav),
            r.period,
            opt(r.anees),
            r.band.0,
            r.band.1,
            opt(r.frac_within_95),
        );
    }
    s
}

/// The columns of a scenario's Markdown table: the per-UAV cells of
/// per-UAV periods and the pooled cells of every-UAV periods, in row order.
fn md_columns(
    rows: &[ConsistencyRow],
    per_uav_period: &dyn Fn(&PeriodName) -> bool,
) -> Vec<(Option<usize>, PeriodName)> {
    let mut cols: Vec<(Option<usize>, PeriodName)> = Vec::new();
    for r in rows {
        let keep = match r.uav {
            None => true,
            Some(_) => per_uav_period(&r.period),
        };
        let key = (r.uav, r.period.clone());
        if keep && !cols.contains(&key) {
            cols.push(key);
        }
    }
    cols
}

/// The column label of a cell: `uu-fault, UAV3` or `all, 3 UAVs pooled`.
pub fn cell_label(uav: Option<usize>, period: &PeriodName) -> String {
    match uav {
        Some(u) => format!("{period}, UAV{}", u + 1),
        None => format!("{period}, UAVs pooled"),
    }
}

/// One Markdown table per scenario: algorithm x (period, UAV) ANEES, with
/// the fraction of UAV-epochs within the 95 % point, flagged `over` above
/// the band and `under` below it. Per-UAV periods show their UAV; periods
/// of every UAV show the pooled cell (`consistency.csv` has every UAV).
pub fn consistency_md(per_scenario: &[(&str, &[ConsistencyRow])], runs: usize) -> String {
    let mut s = format!(
        "### Consistency: ANEES of the own position (3 DoF, spec section 11), {runs} MC runs\n\n\
         Each cell: ANEES over the runs and the period's epochs (UAVs pooled where stated), then the share of \
         UAV-epochs with NEES <= 7.815 (chi-square 95 % point). A consistent filter has ANEES near 3; \
         **over**: above the 95 % band (the filter claims more accuracy than it has), \
         _under_: below it (allowed: covariance intersection is conservative by design).\n"
    );
    for (name, rows) in per_scenario {
        let Some(first) = rows.first() else { continue };
        let per_uav: Vec<&PeriodName> = rows
            .iter()
            .filter(|r| r.uav.is_some())
            .map(|r| &r.period)
            .collect();
        let pooled: Vec<&PeriodName> = rows
            .iter()
            .filter(|r| r.uav.is_none())
            .map(|r| &r.period)
            .collect();
        // A period with a pooled cell is an every-UAV period.
        let per_uav_period = |p: &PeriodName| per_uav.contains(&p) && !pooled.contains(&p);
        let cols = md_columns(rows, &per_uav_period);
        let _ = write!(
            s,
            "\n#### {name}\n\n95 % band for {runs} runs: [{:.2}, {:.2}].\n\n| algorithm |",
            first.band.0, first.band.1
        );
        for (u, p) in &cols {
            let _ = write!(s, " {} |", cell_label(*u, p));
        }
        let _ = writeln!(
            s,
            "\n|---|{}",
            cols.iter().map(|_| "---|").collect::<String>()
        );
        let mut algos: Vec<&str> = Vec::new();
        for r in rows.iter() {
            if !algos.contains(&r.algo.as_str()) {
                algos.push(&r.algo);
            }
        }
        for algo in algos {
            let _ = write!(s, "| {algo} |");
            for (u, p) in &cols {
                let cell = rows
                    .iter()
                    .find(|r| r.algo == algo && r.uav == *u && &r.period == p);
                let _ = write!(s, " {} |", cell.map_or("-".into(), md_cell));
            }
            s.push('\n');
        }
        let undefined: u64 = rows.iter().map(|r| r.undefined).sum();
        if undefined > 0 {
            let _ = writeln!(
                s,
                "\n{undefined} UAV-epochs (summed over the cells) had a covariance that is not positive definite: left out of the ANEES."
            );
        }
    }
    s
}

fn md_cell(r: &ConsistencyRow) -> String {
    let frac = r
        .frac_within_95
        .map_or(String::new(), |f| format!(" ({:.0} %)", 100.0 * f));
    match (r.anees, r.verdict()) {
        (Some(a), Some(Verdict::OverConfident)) => format!("**{a:.2} over**{frac}"),
        (Some(a), Some(Verdict::UnderConfident)) => format!("_{a:.2} under_{frac}"),
        (Some(a), _) => format!("{a:.2}{frac}"),
        _ => "-".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Diagonal P: NEES = sum e_i^2 / P_ii.
    #[test]
    fn nees_of_a_diagonal_covariance() {
        let n = nees3([1.0, 2.0, -3.0], [1.0, 0.0, 0.0, 4.0, 0.0, 9.0]);
        assert!((n - 3.0).abs() < 1e-15, "{n}");
        assert_eq!(nees3([0.0; 3], [2.0, 0.0, 0.0, 2.0, 0.0, 2.0]), 0.0);
    }

    /// A full P by hand: P = [[4, 2, 0], [2, 5, 1], [0, 1, 2]] has
    /// det = 4 (10 - 1) - 2 (4 - 0) = 28 and adjugate row 0 = [9, -4, 2],
    /// so with e = [1, 0, 0] NEES = (P^-1)_00 = 9 / 28; with e = [1, 1, 1],
    /// e^T adj(P) e = 9 - 4 + 2 - 4 + 8 - 4 + 2 - 4 + 16 = 21, NEES = 21 / 28.
    #[test]
    fn nees_of_a_full_covariance() {
        let p = [4.0, 2.0, 0.0, 5.0, 1.0, 2.0];
        assert!((nees3([1.0, 0.0, 0.0], p) - 9.0 / 28.0).abs() < 1e-15);
        assert!((nees3([1.0, 1.0, 1.0], p) - 0.75).abs() < 1e-15);
        // Scaling P by 4 divides the NEES by 4.
        let p4 = p.map(|v| 4.0 * v);
        assert!((nees3([1.0, 1.0, 1.0], p4) - 0.1875).abs() < 1e-15);
    }

    #[test]
    fn a_covariance_that_is_not_positive_definite_gives_nan() {
        // Singular: rank 1.
        assert!(nees3([1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]).is_nan());
        // Indefinite.
        assert!(nees3([1.0, 0.0, 0.0], [1.0, 2.0, 0.0, 1.0, 0.0, 1.0]).is_nan());
        assert!(nees3([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 1.0, 0.0, 1.0]).is_nan());
        assert!(nees3([1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0, 0.0, 0.0]).is_nan());
        assert!(nees3([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]).is_nan());
        assert!(nees3([0.0; 3], [f64::INFINITY, 0.0, 0.0, 1.0, 0.0, 1.0]).is_nan());
    }

    #[test]
    fn the_accumulator_means_the_defined_values_and_counts_the_rest() {
        let mut a = NeesAcc::default();
        assert_eq!(a.anees(), None);
        assert_eq!(a.frac_within_95(), None);
        for v in [1.0, 2.0, 9.0, f64::NAN, CHI2_95_3DOF] {
            a.add(v);
        }
        assert_eq!(a.total, 5);
        assert_eq!(a.defined, 4);
        assert_eq!(a.undefined(), 1);
        assert_eq!(a.within_95, 3);
        assert!((a.anees().unwrap() - (12.0 + CHI2_95_3DOF) / 4.0).abs() < 1e-15);
        assert!((a.frac_within_95().unwrap() - 0.6).abs() < 1e-15);
    }

    #[test]
    fn verdicts_against_the_band() {
        let band = (2.5, 3.5);
        assert_eq!(Verdict::of(3.0, band), Verdict::Consistent);
        assert_eq!(Verdict::of(3.5, band), Verdict::Consistent);
        assert_eq!(Verdict::of(3.6, band), Verdict::OverConfident);
        assert_eq!(Verdict::of(1.0, band), Verdict::UnderConfident);
    }

    #[test]
    fn csv_and_markdown_rows() {
        let row = |algo: &str, uav, period: &str, anees| ConsistencyRow {
            algo: algo.into(),
            uav,
            period: period.into(),
            anees: Some(anees),
            band: (2.5, 3.5),
            frac_within_95: Some(0.5),
            undefined: 0,
        };
        let rows = vec![
            row("d-ekf", Some(2), "uu-fault", 12.0),
            row("dgcc-akf", Some(2), "uu-fault", 1.0),
            row("d-ekf", Some(0), "all", 3.0),
            row("dgcc-akf", Some(0), "all", 3.0),
            row("d-ekf", None, "all", 3.0),
            row("dgcc-akf", None, "all", 3.2),
        ];
        let csv = consistency_csv(&rows);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], CONSISTENCY_HEADER);
        assert_eq!(
            lines[1],
            "d-ekf,2,uu-fault,12.000000,2.500000,3.500000,0.500000"
        );
        assert_eq!(
            lines[5],
            "d-ekf,all,all,3.000000,2.500000,3.500000,0.500000"
        );
        let md = consistency_md(&[("exp1-faults", &rows)], 100);
        assert!(
            md.contains("| algorithm | uu-fault, UAV3 | all, UAVs pooled |"),
            "{md}"
        );
        assert!(
            md.contains("| d-ekf | **12.00 over** (50 %) | 3.00 (50 %) |"),
            "{md}"
        );
        assert!(
            md.contains("| dgcc-akf | _1.00 under_ (50 %) | 3.20 (50 %) |"),
            "{md}"
        );
    }
}
