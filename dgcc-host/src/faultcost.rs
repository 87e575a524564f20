//! Fault cost (spec §11): an algorithm's mean 3D error in a fault window
//! divided by the fault-free twin's D-EKF mean 3D error in the same window
//! and UAV (1.0: the fault cost nothing), and the clairvoyant bound, D-EKF on
//! the faulted data with exactly the faulty rows removed, over the same
//! twin D-EKF. "Mean 3D error" is `mean_m` of `summary.csv`: the mean over
//! the period's epochs of `RMS3D(t)` (spec §9). `fault_cost.csv`
//! (docs/formats.md), a Markdown table per fault family, and the combined
//! `faults.md` of `dgcc reproduce`.

use std::fmt::Write as _;

use dgcc_core::Algorithm;

use crate::consistency::cell_label;
use crate::dataset::PeriodName;
use crate::montecarlo::{Acc, Task};
use crate::report::{PAPER_TABLE5, TABLE5_ALGOS};
use crate::stats::{self, StatsError};

/// `fault_cost.csv` header (docs/formats.md).
pub const FAULT_COST_HEADER: &str =
    "algo,uav,period,mean_m,twin_dekf_mean_m,fault_cost,clairvoyant_dekf_mean_m,clairvoyant_cost";

/// Period names that are not fault windows (including the turn and
/// straight sets of [`crate::turns`]); every other period is one.
pub const NON_FAULT_PERIODS: [PeriodName; 6] = [
    PeriodName::Normal,
    PeriodName::All,
    PeriodName::PostConvergence,
    PeriodName::First200s,
    crate::turns::TURN,
    crate::turns::STRAIGHT,
];

/// Whether `period` names a fault window.
pub fn is_fault_period(period: &PeriodName) -> bool {
    !NON_FAULT_PERIODS.contains(period)
}

/// Why the fault cost cannot be computed.
#[derive(Debug, thiserror::Error)]
pub enum FaultCostError {
    /// The twin was evaluated on other epochs or another truth.
    #[error("the {what} is evaluated on other epochs or another truth than the faulted run")]
    GridMismatch {
        /// `twin` or `clairvoyant`.
        what: &'static str,
    },
    /// The twin lacks a cell of the faulted task, or has other epochs in it.
    #[error("the {what} has no {period} period for uav {uav} with the same epochs")]
    MissingCell {
        /// `twin` or `clairvoyant`.
        what: &'static str,
        /// The cell's UAV (`all` when pooled).
        uav: String,
        /// The cell's period.
        period: PeriodName,
    },
    /// The twin task has no D-EKF variant.
    #[error("the {what} has no d-ekf run")]
    NoDekf {
        /// `twin` or `clairvoyant`.
        what: &'static str,
    },
    /// A period mean could not be computed.
    #[error("{0}")]
    Stats(#[from] StatsError),
}

/// Mean of `RMS3D(t)` over the period of every cell of `task`, for one
/// variant's accumulator (`summary.csv`'s `mean_m`), m.
pub fn cell_means(task: &Task<'_>, acc: &Acc) -> Result<Vec<f64>, StatsError> {
    task.cells
        .iter()
        .map(|cell| {
            let series = acc.rms3d(&task.grid, cell.uav);
            stats::period_stats(&series, &task.periods[cell.period].idx).map(|p| p.mean)
        })
        .collect()
}

/// One `fault_cost.csv` row.
#[derive(Clone, Debug, PartialEq)]
pub struct FaultCostRow {
    /// Candidate name.
    pub algo: String,
    /// `None`: pooled over every UAV (`all`).
    pub uav: Option<usize>,
    /// Fault period name.
    pub period: PeriodName,
    /// The variant's mean 3D error in the cell, m.
    pub mean: f64,
    /// The fault-free twin's D-EKF mean 3D error in the cell, m.
    pub twin_dekf: f64,
    /// `mean / twin_dekf`.
    pub cost: f64,
    /// The clairvoyant D-EKF's mean 3D error in the cell, m.
    pub clairvoyant_dekf: Option<f64>,
    /// `clairvoyant_dekf / twin_dekf`.
    pub clairvoyant_cost: Option<f64>,
}

/// A twin (fault-free or clairvoyant) as evaluated by the Monte Carlo:
/// its task and accumulators, one of them D-EKF's.
#[derive(Clone, Copy, Debug)]
pub struct TwinRun<'t, 'a> {
    /// The twin's task (same grid and periods as the faulted task).
    pub task: &'t Task<'a>,
    /// Its accumulators, in its variant order.
    pub accs: &'t [Acc],
}

/// D-EKF's mean per cell of `faulted`'s cells, read from the twin after
/// checking that it was evaluated on the same epochs, truth and periods.
fn twin_means(
    faulted: &Task<'_>,
    twin: &TwinRun<'_, '_>,
    what: &'static str,
) -> Result<Vec<f64>, FaultCostError> {
    let (a, b) = (&faulted.grid, &twin.task.grid);
    if a.uavs != b.uavs || a.epochs != b.epochs || a.truth != b.truth {
        return Err(FaultCostError::GridMismatch { what });
    }
    let v = twin
        .task
        .variants
        .iter()
        .position(|v| v.name == Algorithm::DEkf.name())
        .ok_or(FaultCostError::NoDekf { what })?;
    let means = cell_means(twin.task, &twin.accs[v])?;
    faulted
        .cells
        .iter()
        .map(|cell| {
            let p = &faulted.periods[cell.period];
            twin.task
                .cells
                .iter()
                .position(|c| {
                    let q = &twin.task.periods[c.period];
                    c.uav == cell.uav && q.name == p.name && q.idx == p.idx
                })
                .map(|c| means[c])
                .ok_or_else(|| FaultCostError::MissingCell {
                    what,
                    uav: cell.uav.map_or("all".into(), |u| u.to_string()),
                    period: p.name.clone(),
                })
        })
        .collect()
}

/// The fault cost rows of one faulted task: per fault cell (the cells of
/// every period [`is_fault_period`] says is a fault window, in cell order),
/// per variant, against the twin's D-EKF and, when given, the clairvoyant
/// D-EKF.
pub fn fault_cost_rows(
    faulted: &Task<'_>,
    accs: &[Acc],
    twin: &TwinRun<'_, '_>,
    clairvoyant: Option<&TwinRun<'_, '_>>,
) -> Result<Vec<FaultCostRow>, FaultCostError> {
    let twin_m = twin_means(faulted, twin, "twin")?;
    let clair_m = clairvoyant
        .map(|c| twin_means(faulted, c, "clairvoyant run"))
        .transpose()?;
    let means: Vec<Vec<f64>> = accs
        .iter()
        .map(|acc| cell_means(faulted, acc))
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::new();
    for (c, cell) in faulted.cells.iter().enumerate() {
        let period = &faulted.periods[cell.period].name;
        if !is_fault_period(period) {
            continue;
        }
        let clair = clair_m.as_ref().map(|m| m[c]);
        for (v, var) in faulted.variants.iter().enumerate() {
            rows.push(FaultCostRow {
                algo: var.name.clone(),
                uav: cell.uav,
                period: period.clone(),
                mean: means[v][c],
                twin_dekf: twin_m[c],
                cost: means[v][c] / twin_m[c],
                clairvoyant_dekf: clair,
                clairvoyant_cost: clair.map(|m| m / twin_m[c]),
            });
        }
    }
    Ok(rows)
}

fn uav_name(u: Option<usize>) -> String {
    u.map_or("all".into(), |u| u.to_string())
}

/// `fault_cost.csv` from its rows (no clairvoyant run: empty fields).
pub fn fault_cost_csv(rows: &[FaultCostRow]) -> String {
    let mut s = String::from(FAULT_COST_HEADER);
    s.push('\n');
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.6}")).unwrap_or_default();
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{:.6},{:.6},{:.6},{},{}",
            r.algo,
            uav_name(r.uav),
            r.period,
            r.mean,
            r.twin_dekf,
            r.cost,
            opt(r.clairvoyant_dekf),
            opt(r.clairvoyant_cost),
        );
    }
    s
}

/// The distinct (UAV, period) cells of `rows`, in row order.
fn row_cells(rows: &[FaultCostRow]) -> Vec<(Option<usize>, PeriodName)> {
    let mut cols: Vec<(Option<usize>, PeriodName)> = Vec::new();
    for r in rows {
        let key = (r.uav, r.period.clone());
        if !cols.contains(&key) {
            cols.push(key);
        }
    }
    cols
}

fn algos_of(rows: &[FaultCostRow]) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for r in rows {
        if !out.contains(&r.algo.as_str()) {
            out.push(&r.algo);
        }
    }
    out
}

/// One fault family's Markdown table: algorithm x (period, UAV) fault cost,
/// then the twin D-EKF's mean and the clairvoyant cost rows.
pub fn fault_cost_md(family: &str, rows: &[FaultCostRow], runs: usize) -> String {
    let cols = row_cells(rows);
    let mut s = format!(
        "### Fault cost: {family} ({runs} MC runs, spec section 11)\n\n\
         Each cell: the algorithm's mean RMS3D(t) in the fault window divided by the fault-free twin's \
         D-EKF mean in the same window and UAV (1.00: the fault cost nothing). Clairvoyant: D-EKF on the faulted \
         data with exactly the faulty rows removed, the bound that exclusion can reach.\n\n| algorithm |"
    );
    for (u, p) in &cols {
        let _ = write!(s, " {} |", cell_label(*u, p));
    }
    let _ = writeln!(
        s,
        "\n|---|{}",
        cols.iter().map(|_| "---|").collect::<String>()
    );
    let get = |algo: Option<&str>, key: &(Option<usize>, PeriodName)| {
        rows.iter()
            .find(|r| algo.is_none_or(|a| r.algo == a) && r.uav == key.0 && r.period == key.1)
    };
    for algo in algos_of(rows) {
        let _ = write!(s, "| {algo} |");
        for key in &cols {
            let cell = get(Some(algo), key).map_or("-".into(), |r| format!("{:.2}", r.cost));
            let _ = write!(s, " {cell} |");
        }
        s.push('\n');
    }
    let _ = write!(s, "| clairvoyant d-ekf |");
    for key in &cols {
        let cell = get(None, key)
            .and_then(|r| r.clairvoyant_cost)
            .map_or("-".into(), |c| format!("{c:.2}"));
        let _ = write!(s, " {cell} |");
    }
    let _ = write!(s, "\n| twin d-ekf mean (m) |");
    for key in &cols {
        let cell = get(None, key).map_or("-".into(), |r| format!("{:.2}", r.twin_dekf));
        let _ = write!(s, " {cell} |");
    }
    s.push('\n');
    s
}

/// What `faults.md` shows of one fault family.
#[derive(Clone, Copy, Debug)]
pub struct FamilyTable<'r> {
    /// The scenario name.
    pub name: &'r str,
    /// Its summary rows (every algorithm, UAV, period).
    pub summary: &'r [crate::montecarlo::SummaryRow],
    /// Its fault cost rows.
    pub cost: &'r [FaultCostRow],
}

/// The paper's Table 5 mean of `algo` in `period` (UAV3 of exp1-faults,
/// spec §10), when the text gives one.
fn paper_table5_mean(algo: &str, period: &PeriodName) -> Option<f64> {
    let a = TABLE5_ALGOS.iter().position(|x| x.name() == algo)?;
    PAPER_TABLE5
        .iter()
        .find(|(p, _)| p == period)
        .and_then(|(_, cells)| cells[a].mean)
}

/// `faults.md`: per fault family, the mean 3D error per algorithm and period
/// for the UAVs the faults hit (the pooled cell when a fault period covers
/// every UAV), each fault window with its fault cost; for exp1-faults the
/// paper's Table 5 means beside ours.
pub fn faults_md(families: &[FamilyTable<'_>], runs: usize, epochs: u32) -> String {
    let mut s = format!(
        "### Fault families: mean RMS3D(t) per period and fault cost ({runs} MC runs, {epochs} epochs)\n\n\
         Each cell: mean RMS3D(t) in metres; in a fault window also `/` the fault cost (the mean over the \
         fault-free twin's D-EKF mean, spec section 11); in parentheses the paper's Table 5 mean where it gives \
         one (exp1-faults, UAV3). Rows `twin d-ekf` and `clairvoyant d-ekf` are D-EKF on the fault-free twin \
         and on the faulted data with the faulty rows removed.\n"
    );
    for f in families {
        // The UAVs of interest: those of the fault cells.
        let mut uavs: Vec<Option<usize>> = Vec::new();
        for r in f.cost {
            if !uavs.contains(&r.uav) {
                uavs.push(r.uav);
            }
        }
        let mut cols: Vec<(Option<usize>, PeriodName)> = Vec::new();
        for r in f.summary {
            let key = (r.uav, r.period.clone());
            let shown =
                r.period != PeriodName::PostConvergence && r.period != PeriodName::First200s;
            if shown && uavs.contains(&r.uav) && !cols.contains(&key) {
                cols.push(key);
            }
        }
        let _ = write!(s, "\n#### {}\n\n| algorithm |", f.name);
        for (u, p) in &cols {
            let _ = write!(s, " {} |", cell_label(*u, p));
        }
        let _ = writeln!(
            s,
            "\n|---|{}",
            cols.iter().map(|_| "---|").collect::<String>()
        );
        let mut algos: Vec<&str> = Vec::new();
        for r in f.summary {
            if !algos.contains(&r.algo.as_str()) {
                algos.push(&r.algo);
            }
        }
        let paper_here =
            |u: Option<usize>| f.name == "exp1-faults" && u == Some(crate::sim::FAULT_UAV);
        for algo in algos {
            let _ = write!(s, "| {algo} |");
            for (u, p) in &cols {
                let mean = f
                    .summary
                    .iter()
                    .find(|r| r.algo == algo && r.uav == *u && &r.period == p)
                    .map(|r| r.mean);
                let cost = f
                    .cost
                    .iter()
                    .find(|r| r.algo == algo && r.uav == *u && &r.period == p)
                    .map(|r| r.cost);
                let paper = paper_here(*u).then(|| paper_table5_mean(algo, p)).flatten();
                let mut cell = mean.map_or("-".into(), |m| format!("{m:.2}"));
                if let Some(c) = cost {
                    let _ = write!(cell, " / {c:.2}");
                }
                if let Some(pm) = paper {
                    let _ = write!(cell, " ({pm:.2})");
                }
                let _ = write!(s, " {cell} |");
            }
            s.push('\n');
        }
        for (label, pick) in [("twin d-ekf", 0usize), ("clairvoyant d-ekf", 1usize)] {
            let _ = write!(s, "| {label} |");
            for (u, p) in &cols {
                let r = f.cost.iter().find(|r| r.uav == *u && &r.period == p);
                let cell = match (pick, r) {
                    (0, Some(r)) => format!("{:.2}", r.twin_dekf),
                    (_, Some(r)) => match (r.clairvoyant_dekf, r.clairvoyant_cost) {
                        (Some(m), Some(c)) => format!("{m:.2} / {c:.2}"),
                        _ => "-".into(),
                    },
                    _ => "-".into(),
                };
                let _ = write!(s, " {cell} |");
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::{Candidate, Grid, PeriodDef, cells};
    use dgcc_core::Params;

    /// One UAV, three epochs; periods `uu-fault` (epochs 0-1) and `all`.
    fn task(variants: &[Algorithm]) -> Task<'static> {
        let grid = Grid {
            uavs: 1,
            epochs: vec![10, 11, 12],
            truth: vec![[0.0; 3]; 3],
        };
        let periods = vec![
            PeriodDef {
                name: "uu-fault".into(),
                uav: Some(0),
                idx: vec![0, 1],
            },
            PeriodDef {
                name: "all".into(),
                uav: None,
                idx: vec![0, 1, 2],
            },
        ];
        let cells = cells(&periods, 1);
        Task {
            name: "hand".into(),
            grid,
            periods,
            cells,
            variants: variants
                .iter()
                .map(|&algo| Candidate {
                    name: algo.name().into(),
                    algo,
                    params: Params::default(),
                    mode: Default::default(),
                })
                .collect(),
            make: Box::new(|_| Err("not run".into())),
        }
    }

    /// An accumulator of `runs` runs whose summed squared errors are `sum_sq`.
    fn acc(t: &Task<'_>, runs: usize, sum_sq: [f64; 3]) -> Acc {
        let mut a = Acc::new(&t.grid, &t.cells);
        a.runs = runs;
        a.sum_sq = sum_sq.to_vec();
        a
    }

    /// RMS3D(t) = sqrt(sum_sq / runs). Faulted D-EKF: [2, 4, 3] m, mean
    /// over uu-fault 3; DGCC-AKF: [1, 2, 5], mean 1.5; twin D-EKF: [1, 1, 2],
    /// mean 1; clairvoyant: [1, 2, 9], mean 1.5. Costs 3, 1.5; clairvoyant 1.5.
    #[test]
    fn fault_cost_of_a_hand_made_task() {
        let f = task(&[Algorithm::DEkf, Algorithm::DgccAkf]);
        let accs = [acc(&f, 2, [8.0, 32.0, 18.0]), acc(&f, 1, [1.0, 4.0, 25.0])];
        let tw = task(&[Algorithm::DEkf]);
        let tw_acc = [acc(&tw, 3, [3.0, 3.0, 12.0])];
        let cl = task(&[Algorithm::DEkf]);
        let cl_acc = [acc(&cl, 1, [1.0, 4.0, 81.0])];
        let twin = TwinRun {
            task: &tw,
            accs: &tw_acc,
        };
        let clair = TwinRun {
            task: &cl,
            accs: &cl_acc,
        };
        let rows = fault_cost_rows(&f, &accs, &twin, Some(&clair)).unwrap();
        // Only the fault period; `all` is not one.
        assert_eq!(rows.len(), 2);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        let d = &rows[0];
        assert_eq!(
            (d.algo.as_str(), d.uav, d.period.as_str()),
            ("d-ekf", Some(0), "uu-fault")
        );
        assert!(
            close(d.mean, 3.0) && close(d.twin_dekf, 1.0) && close(d.cost, 3.0),
            "{d:?}"
        );
        assert!(close(d.clairvoyant_dekf.unwrap(), 1.5) && close(d.clairvoyant_cost.unwrap(), 1.5));
        let g = &rows[1];
        assert_eq!(g.algo, "dgcc-akf");
        assert!(close(g.mean, 1.5) && close(g.cost, 1.5), "{g:?}");
        let csv = fault_cost_csv(&rows);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], FAULT_COST_HEADER);
        assert_eq!(
            lines[1],
            "d-ekf,0,uu-fault,3.000000,1.000000,3.000000,1.500000,1.500000"
        );
        // Without the clairvoyant run its fields are empty.
        let rows = fault_cost_rows(&f, &accs, &twin, None).unwrap();
        assert!(
            fault_cost_csv(&rows)
                .lines()
                .nth(2)
                .unwrap()
                .ends_with(",1.500000,,")
        );
        let md = fault_cost_md("hand", &rows, 2);
        assert!(md.contains("| algorithm | uu-fault, UAV1 |"), "{md}");
        assert!(
            md.contains("| d-ekf | 3.00 |") && md.contains("| dgcc-akf | 1.50 |"),
            "{md}"
        );
        assert!(md.contains("| twin d-ekf mean (m) | 1.00 |"), "{md}");
    }

    #[test]
    fn a_twin_on_other_epochs_or_without_dekf_is_refused() {
        let f = task(&[Algorithm::DEkf]);
        let accs = [acc(&f, 1, [1.0; 3])];
        let mut tw = task(&[Algorithm::DEkf]);
        tw.grid.truth[1][2] = 0.5;
        let tw_acc = [acc(&tw, 1, [1.0; 3])];
        let twin = TwinRun {
            task: &tw,
            accs: &tw_acc,
        };
        assert!(matches!(
            fault_cost_rows(&f, &accs, &twin, None),
            Err(FaultCostError::GridMismatch { .. })
        ));
        let tw = task(&[Algorithm::DgccAkf]);
        let twin = TwinRun {
            task: &tw,
            accs: &tw_acc,
        };
        assert!(matches!(
            fault_cost_rows(&f, &accs, &twin, None),
            Err(FaultCostError::NoDekf { .. })
        ));
        let mut tw = task(&[Algorithm::DEkf]);
        tw.periods[0].idx = vec![0];
        let twin = TwinRun {
            task: &tw,
            accs: &tw_acc,
        };
        assert!(matches!(
            fault_cost_rows(&f, &accs, &twin, None),
            Err(FaultCostError::MissingCell { .. })
        ));
    }

    #[test]
    fn fault_periods() {
        for p in [
            "uu-fault",
            "ub-fault",
            "concurrent",
            "ub-anomaly",
            "ref-fault",
        ] {
            assert!(is_fault_period(&p.into()), "{p}");
        }
        for p in NON_FAULT_PERIODS {
            assert!(!is_fault_period(&p), "{p}");
        }
    }
}
