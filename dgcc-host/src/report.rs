//! Output files: `runs.csv`, `summary.csv` (docs/formats.md, exact columns), the
//! `RMS3D(t)` series, and the Markdown tables of the paper's layout (Table 4
//! and Table 5) with the paper's own numbers beside ours.

use std::fmt::Write as _;

use dgcc_core::Algorithm;

use crate::dataset::PeriodName;
use crate::montecarlo::{Acc, SummaryRow, Task};

/// `runs.csv` header (docs/formats.md).
pub const RUNS_HEADER: &str = "algo,run,uav,period,rms3d_m";
/// `summary.csv` header (docs/formats.md).
pub const SUMMARY_HEADER: &str = "algo,uav,period,mean_m,p95_m,ci95_lo_m,ci95_hi_m,dz,effect,p_holm,significant,better_than_dgcc";

fn uav_name(u: Option<usize>) -> String {
    u.map_or("all".into(), |u| u.to_string())
}

/// `runs.csv` of one task: per variant, run, cell.
pub fn runs_csv(task: &Task<'_>, accs: &[Acc]) -> String {
    let mut s = String::from(RUNS_HEADER);
    s.push('\n');
    for (v, acc) in accs.iter().enumerate() {
        for run in 0..acc.runs {
            for (c, cell) in task.cells.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "{},{run},{},{},{:.6}",
                    task.variants[v].name,
                    uav_name(cell.uav),
                    task.periods[cell.period].name,
                    acc.per_run[c][run]
                );
            }
        }
    }
    s
}

/// `summary.csv` from summary rows. Empty fields: no CI with fewer than 2
/// runs; no comparison for the reference itself or without it.
pub fn summary_csv(rows: &[SummaryRow]) -> String {
    let mut s = String::from(SUMMARY_HEADER);
    s.push('\n');
    for r in rows {
        let (lo, hi) = r
            .ci95
            .map(|(a, b)| (format!("{a:.6}"), format!("{b:.6}")))
            .unwrap_or_default();
        let cmp = r
            .cmp
            .map(|c| {
                format!(
                    "{:.6},{},{:.6e},{},{}",
                    c.dz,
                    c.effect.as_str(),
                    c.p_holm,
                    u8::from(c.significant),
                    u8::from(c.better)
                )
            })
            .unwrap_or_else(|| ",,,,".into());
        let _ = writeln!(
            s,
            "{},{},{},{:.6},{:.6},{lo},{hi},{cmp}",
            r.algo,
            uav_name(r.uav),
            r.period,
            r.mean,
            r.p95
        );
    }
    s
}

/// `rms3d.csv`: `algo,uav,epoch,rms3d_m` per variant, UAV (and `all`) and epoch.
pub fn rms3d_csv(task: &Task<'_>, accs: &[Acc]) -> String {
    let mut s = String::from("algo,uav,epoch,rms3d_m\n");
    let uavs: Vec<Option<usize>> = (0..task.grid.uavs).map(Some).chain([None]).collect();
    for (v, acc) in accs.iter().enumerate() {
        for &u in &uavs {
            for (t, r) in acc.rms3d(&task.grid, u).iter().enumerate() {
                let _ = writeln!(
                    s,
                    "{},{},{},{r:.6}",
                    task.variants[v].name,
                    uav_name(u),
                    task.grid.epochs[t]
                );
            }
        }
    }
    s
}

/// The paper's numbers of one table cell (metres; `None`: not reported).
#[derive(Clone, Copy, Debug)]
pub struct PaperCell {
    /// Mean 3D RMS (spec §10, from the text).
    pub mean: Option<f64>,
    /// P95.
    pub p95: f64,
    /// CI95.
    pub ci: (f64, f64),
    /// d_z mark (`+` for the paper's dagger), `None` for DGCC-AKF.
    pub dz: Option<&'static str>,
}

const fn pc(mean: Option<f64>, p95: f64, lo: f64, hi: f64, dz: Option<&'static str>) -> PaperCell {
    PaperCell {
        mean,
        p95,
        ci: (lo, hi),
        dz,
    }
}

const L: Option<&str> = Some("large *");

/// Table 4's algorithms, in the paper's column order.
pub const TABLE4_ALGOS: [Algorithm; 5] = [
    Algorithm::SEkf,
    Algorithm::DEkf,
    Algorithm::Vbakf,
    Algorithm::MccEkf,
    Algorithm::DgccAkf,
];

/// Table 5's algorithms, in the paper's column order.
pub const TABLE5_ALGOS: [Algorithm; 8] = [
    Algorithm::SEkf,
    Algorithm::DEkf,
    Algorithm::DAkf,
    Algorithm::DccAkf,
    Algorithm::DgAkf,
    Algorithm::Vbakf,
    Algorithm::MccEkf,
    Algorithm::DgccAkf,
];

/// Paper Table 4 (post-convergence, three UAVs pooled), rows Exp. 1-4,
/// columns [`TABLE4_ALGOS`].
pub const PAPER_TABLE4: [(&str, [PaperCell; 5]); 4] = [
    (
        "exp1",
        [
            pc(None, 2.95, 2.26, 2.30, L),
            pc(None, 2.52, 1.95, 2.01, L),
            pc(None, 2.94, 2.20, 2.26, L),
            pc(None, 2.88, 2.47, 3.04, L),
            pc(None, 2.45, 1.89, 1.95, None),
        ],
    ),
    (
        "exp2",
        [
            pc(None, 5.91, 3.92, 4.06, L),
            pc(None, 4.81, 3.27, 3.41, L),
            pc(None, 5.56, 3.67, 3.82, L),
            pc(None, 8.67, 4.08, 4.92, L),
            pc(None, 4.74, 3.23, 3.36, None),
        ],
    ),
    (
        "exp3",
        [
            pc(None, 4.84, 3.51, 3.62, L),
            pc(None, 3.93, 2.92, 3.00, L),
            pc(None, 3.84, 2.97, 3.09, L),
            pc(None, 9.06, 4.09, 5.38, L),
            pc(None, 3.76, 2.84, 2.93, None),
        ],
    ),
    (
        "exp4",
        [
            pc(None, 40.11, 12.41, 17.07, L),
            pc(None, 7.87, 3.96, 4.45, Some("n.s.")),
            pc(None, 7.53, 4.24, 4.64, L),
            pc(None, 15.45, 5.80, 7.08, L),
            pc(None, 8.34, 3.96, 4.44, None),
        ],
    ),
];

/// Paper Table 5 (UAV3, exp1-faults), rows normal / uu-fault / ub-fault /
/// concurrent, columns [`TABLE5_ALGOS`]; means from spec §10.
pub const PAPER_TABLE5: [(PeriodName, [PaperCell; 8]); 4] = [
    (
        PeriodName::Normal,
        [
            pc(Some(3.17), 4.33, 3.26, 3.35, L),
            pc(None, 3.62, 2.75, 2.84, Some("large *+")),
            pc(None, 3.98, 2.92, 3.01, L),
            pc(None, 3.89, 2.82, 2.92, L),
            pc(None, 3.87, 2.88, 2.97, L),
            pc(Some(3.43), 5.30, 3.60, 3.69, L),
            pc(Some(3.23), 12.44, 4.25, 5.22, L),
            pc(Some(2.63), 3.84, 2.80, 2.89, None),
        ],
    ),
    (
        PeriodName::UuFault,
        [
            pc(Some(2.50), 2.90, 2.48, 2.57, Some("medium *+")),
            pc(Some(4.71), 5.58, 4.66, 4.87, L),
            pc(Some(4.66), 5.66, 4.59, 4.86, L),
            pc(Some(4.52), 5.46, 4.45, 4.72, L),
            pc(None, 2.95, 2.55, 2.65, L),
            pc(Some(2.93), 3.55, 2.94, 3.04, L),
            pc(Some(2.30), 2.77, 2.21, 2.41, Some("large *+")),
            pc(Some(2.60), 3.03, 2.59, 2.70, None),
        ],
    ),
    (
        PeriodName::UbFault,
        [
            pc(Some(5.23), 6.27, 5.20, 5.39, L),
            pc(Some(3.31), 4.02, 3.28, 3.38, L),
            pc(None, 3.03, 2.54, 2.65, L),
            pc(None, 2.96, 2.45, 2.56, Some("n.s.")),
            pc(None, 3.01, 2.52, 2.65, L),
            pc(Some(4.39), 5.19, 4.35, 4.46, L),
            pc(None, 3.26, 2.59, 2.89, Some("n.s.")),
            pc(Some(2.49), 2.92, 2.43, 2.55, None),
        ],
    ),
    (
        PeriodName::Concurrent,
        [
            pc(Some(6.63), 7.55, 6.44, 6.71, L),
            pc(Some(6.51), 7.94, 6.34, 6.72, L),
            pc(Some(7.46), 11.06, 7.30, 7.91, L),
            pc(Some(7.11), 10.56, 6.95, 7.55, L),
            pc(None, 7.95, 5.39, 5.87, L),
            pc(None, 7.58, 6.44, 6.74, L),
            pc(None, 8.51, 5.46, 6.22, Some("n.s.")),
            pc(Some(5.60), 8.02, 5.40, 5.87, None),
        ],
    ),
];

/// The paper's overall (all epochs) DGCC-AKF mean for UAV3 (spec §10).
pub const PAPER_TABLE5_ALL_DGCC: f64 = 2.94;

fn find<'a>(
    rows: &'a [SummaryRow],
    algo: &str,
    uav: Option<usize>,
    period: &PeriodName,
) -> Option<&'a SummaryRow> {
    rows.iter()
        .find(|r| r.algo == algo && r.uav == uav && r.period == *period)
}

fn f2(x: f64) -> String {
    format!("{x:.2}")
}

/// One block of a paper-style table: four metric rows for one scenario or
/// period; each cell "ours (paper)".
fn block(
    out: &mut String,
    label: &str,
    algos: &[Algorithm],
    rows: &[SummaryRow],
    uav: Option<usize>,
    period: &PeriodName,
    paper: Option<&[PaperCell]>,
) {
    let mut cells: [Vec<String>; 4] = Default::default();
    for (a, algo) in algos.iter().enumerate() {
        let ours = find(rows, algo.name(), uav, period);
        let pap = paper.map(|p| p[a]);
        let pm = |s: String| format!(" ({s})");
        let dash = || "-".to_string();
        cells[0].push(format!(
            "{}{}",
            ours.map_or_else(dash, |r| f2(r.mean)),
            pap.map_or(String::new(), |p| pm(p.mean.map_or_else(dash, f2)))
        ));
        cells[1].push(format!(
            "{}{}",
            ours.map_or_else(dash, |r| f2(r.p95)),
            pap.map_or(String::new(), |p| pm(f2(p.p95)))
        ));
        cells[2].push(format!(
            "{}{}",
            ours.and_then(|r| r.ci95)
                .map_or_else(dash, |(l, h)| format!("[{}, {}]", f2(l), f2(h))),
            pap.map_or(String::new(), |p| pm(format!(
                "[{}, {}]",
                f2(p.ci.0),
                f2(p.ci.1)
            )))
        ));
        let ours_dz = ours.and_then(|r| r.cmp).map_or_else(
            || {
                if *algo == Algorithm::DgccAkf {
                    "ref".into()
                } else {
                    dash()
                }
            },
            |c| c.label(),
        );
        cells[3].push(format!(
            "{ours_dz}{}",
            pap.map_or(String::new(), |p| match p.dz {
                Some("") => String::new(),
                d => pm(d.unwrap_or("ref").to_string()),
            })
        ));
    }
    let names = ["Mean (m)", "P95 (m)", "CI95 (m)", "Cohen's d_z"];
    for (i, name) in names.iter().enumerate() {
        let first = if i == 0 { label } else { "" };
        let _ = writeln!(out, "| {first} | {name} | {} |", cells[i].join(" | "));
    }
}

fn header(out: &mut String, first: &str, algos: &[Algorithm]) {
    let names: Vec<&str> = algos.iter().map(|a| a.label()).collect();
    let _ = writeln!(out, "| {first} | Metric | {} |", names.join(" | "));
    let _ = writeln!(
        out,
        "|---|---|{}",
        algos.iter().map(|_| "---|").collect::<String>()
    );
}

/// Table 4 in Markdown: per scenario, post-convergence, UAVs pooled.
/// `per_scenario` holds each scenario's summary rows.
pub fn table4_md(per_scenario: &[(&str, &[SummaryRow])], runs: usize, epochs: u32) -> String {
    let mut s = format!(
        "### Table 4: 3D accuracy of the three UAVs, epochs >= 300 pooled over UAVs ({runs} MC runs, {epochs} epochs)\n\n\
         Each cell: ours (paper). Mean and P95 of RMS3D(t) over the period; CI95: BCa of the mean per-run RMS; \
         d_z of baseline - DGCC-AKF on the per-run RMS, `*` p_Holm < 0.01, `+` baseline better. \
         The paper gives no means for Table 4 (its Fig. 6 legend does).\n\n"
    );
    header(&mut s, "Scenario", &TABLE4_ALGOS);
    for (name, paper) in PAPER_TABLE4.iter() {
        if let Some((_, rows)) = per_scenario.iter().find(|(n, _)| n == name) {
            let label = format!("Exp. {}", &name[3..]);
            block(
                &mut s,
                &label,
                &TABLE4_ALGOS,
                rows,
                None,
                &PeriodName::PostConvergence,
                Some(paper),
            );
        }
    }
    s
}

/// The paper's Tables 6 and 7 (semi-physical replay), P95 and CI95 per UAV
/// and period (its d_z marks are not transcribed), columns [`TABLE5_ALGOS`].
/// Table 7 gives every UAV in both fault windows (`dgcc run` evaluates a
/// replay's fault windows for every UAV, as the paper does).
pub const PAPER_REPLAY: [(usize, PeriodName, [PaperCell; 8]); 12] = [
    (
        0,
        PeriodName::All,
        [
            pc(None, 20.01, 11.44, 11.48, Some("")),
            pc(None, 13.39, 7.31, 7.33, Some("")),
            pc(None, 12.68, 6.96, 6.98, Some("")),
            pc(None, 12.86, 6.97, 7.00, Some("")),
            pc(None, 12.63, 6.93, 6.96, Some("")),
            pc(None, 13.28, 6.86, 6.88, Some("")),
            pc(None, 12.19, 6.61, 6.63, Some("")),
            pc(None, 12.34, 6.87, 6.90, None),
        ],
    ),
    (
        0,
        PeriodName::First200s,
        [
            pc(None, 23.21, 13.95, 14.02, Some("")),
            pc(None, 10.44, 8.04, 8.08, Some("")),
            pc(None, 10.05, 7.27, 7.31, Some("")),
            pc(None, 10.12, 7.31, 7.35, Some("")),
            pc(None, 10.07, 7.21, 7.25, Some("")),
            pc(None, 9.44, 6.60, 6.63, Some("")),
            pc(None, 9.71, 6.54, 6.56, Some("")),
            pc(None, 10.01, 7.12, 7.16, None),
        ],
    ),
    (
        1,
        PeriodName::All,
        [
            pc(None, 71.43, 28.45, 28.67, Some("")),
            pc(None, 62.97, 21.12, 21.48, Some("")),
            pc(None, 58.56, 20.43, 20.75, Some("")),
            pc(None, 58.44, 20.49, 20.82, Some("")),
            pc(None, 58.65, 20.36, 20.69, Some("")),
            pc(None, 73.60, 24.43, 24.67, Some("")),
            pc(None, 88.12, 29.98, 30.34, Some("")),
            pc(None, 57.60, 20.21, 20.61, None),
        ],
    ),
    (
        1,
        PeriodName::First200s,
        [
            pc(None, 103.25, 41.23, 41.53, Some("")),
            pc(None, 69.75, 30.62, 31.13, Some("")),
            pc(None, 67.68, 29.58, 30.05, Some("")),
            pc(None, 67.71, 29.70, 30.19, Some("")),
            pc(None, 67.64, 29.50, 30.00, Some("")),
            pc(None, 83.45, 35.34, 35.67, Some("")),
            pc(None, 111.33, 43.45, 43.95, Some("")),
            pc(None, 67.57, 29.54, 30.02, None),
        ],
    ),
    (
        2,
        PeriodName::All,
        [
            pc(None, 11.92, 5.97, 5.98, Some("")),
            pc(None, 11.33, 5.10, 5.14, Some("")),
            pc(None, 11.32, 5.17, 5.21, Some("")),
            pc(None, 11.31, 5.13, 5.17, Some("")),
            pc(None, 11.20, 4.96, 4.99, Some("")),
            pc(None, 12.41, 6.21, 6.24, Some("")),
            pc(None, 12.24, 5.65, 5.69, Some("")),
            pc(None, 11.15, 4.89, 4.93, None),
        ],
    ),
    (
        2,
        PeriodName::First200s,
        [
            pc(None, 17.46, 8.51, 8.54, Some("")),
            pc(None, 13.44, 6.85, 6.90, Some("")),
            pc(None, 13.72, 6.83, 6.88, Some("")),
            pc(None, 13.65, 6.82, 6.87, Some("")),
            pc(None, 13.52, 6.81, 6.86, Some("")),
            pc(None, 13.71, 7.19, 7.23, Some("")),
            pc(None, 16.18, 7.35, 7.39, Some("")),
            pc(None, 13.44, 6.76, 6.81, None),
        ],
    ),
    (
        0,
        PeriodName::UbAnomaly,
        [
            pc(None, 47.26, 22.89, 22.89, Some("")),
            pc(None, 30.88, 16.84, 17.08, Some("")),
            pc(None, 13.59, 8.68, 9.06, Some("")),
            pc(None, 13.95, 9.25, 9.64, Some("")),
            pc(None, 13.05, 8.34, 8.70, Some("")),
            pc(None, 9.39, 7.73, 7.94, Some("")),
            pc(None, 6.77, 5.52, 5.66, Some("")),
            pc(None, 12.90, 8.31, 8.61, None),
        ],
    ),
    (
        2,
        PeriodName::UuFault,
        [
            pc(None, 3.53, 2.15, 2.15, Some("")),
            pc(None, 4.81, 3.98, 4.11, Some("")),
            pc(None, 5.41, 4.52, 4.72, Some("")),
            pc(None, 5.11, 4.25, 4.44, Some("")),
            pc(None, 3.23, 2.22, 2.27, Some("")),
            pc(None, 3.20, 2.22, 2.26, Some("")),
            pc(None, 3.70, 2.26, 2.38, Some("")),
            pc(None, 3.18, 2.16, 2.21, None),
        ],
    ),
    (
        1,
        PeriodName::UbAnomaly,
        [
            pc(None, 24.59, 22.08, 22.08, Some("")),
            pc(None, 16.90, 9.05, 9.53, Some("")),
            pc(None, 10.94, 6.26, 6.58, Some("")),
            pc(None, 11.29, 6.53, 6.86, Some("")),
            pc(None, 10.30, 6.16, 6.47, Some("")),
            pc(None, 22.56, 19.64, 20.31, Some("")),
            pc(None, 10.84, 9.34, 9.83, Some("")),
            pc(None, 10.17, 6.03, 6.35, None),
        ],
    ),
    (
        2,
        PeriodName::UbAnomaly,
        [
            pc(None, 5.16, 4.27, 4.27, Some("")),
            pc(None, 9.42, 6.00, 6.07, Some("")),
            pc(None, 5.74, 4.66, 4.73, Some("")),
            pc(None, 5.82, 4.74, 4.81, Some("")),
            pc(None, 5.74, 4.65, 4.71, Some("")),
            pc(None, 6.78, 5.53, 5.55, Some("")),
            pc(None, 6.48, 5.30, 5.32, Some("")),
            pc(None, 5.70, 4.61, 4.67, None),
        ],
    ),
    (
        0,
        PeriodName::UuFault,
        [
            pc(None, 4.88, 3.94, 3.94, Some("")),
            pc(None, 4.73, 4.03, 4.10, Some("")),
            pc(None, 4.42, 3.61, 3.65, Some("")),
            pc(None, 4.38, 3.60, 3.64, Some("")),
            pc(None, 4.26, 3.62, 3.65, Some("")),
            pc(None, 4.28, 3.44, 3.45, Some("")),
            pc(None, 4.00, 3.34, 3.37, Some("")),
            pc(None, 4.23, 3.57, 3.60, None),
        ],
    ),
    (
        1,
        PeriodName::UuFault,
        [
            pc(None, 3.85, 2.54, 2.54, Some("")),
            pc(None, 4.09, 3.01, 3.09, Some("")),
            pc(None, 3.76, 2.63, 2.68, Some("")),
            pc(None, 3.68, 2.59, 2.64, Some("")),
            pc(None, 3.81, 2.48, 2.52, Some("")),
            pc(None, 3.79, 2.37, 2.41, Some("")),
            pc(None, 3.21, 2.16, 2.18, Some("")),
            pc(None, 3.75, 2.43, 2.46, None),
        ],
    ),
];

/// Tables 6 and 7 in Markdown: the replay per UAV and period, all eight
/// algorithms, each cell "ours (paper)".
pub fn replay_md(rows: &[SummaryRow], runs: usize) -> String {
    let mut s = format!(
        "### Replay (paper Tables 6 and 7): 3D accuracy per UAV and period ({runs} MC runs; U-U rows redrawn, U-B rows as recorded)\n\n\
         Each cell: ours (paper). Mean and P95 of RMS3D(t); CI95: BCa of the mean per-run RMS; d_z of baseline - DGCC-AKF, \
         `*` p_Holm < 0.01, `+` baseline better. The paper's d_z marks are not transcribed.\n\n"
    );
    header(&mut s, "UAV, period", &TABLE5_ALGOS);
    // Table 6 (all epochs, first 200 s), then Table 7 (the two fault
    // windows), each by UAV.
    let mut entries: Vec<&(usize, PeriodName, [PaperCell; 8])> = PAPER_REPLAY.iter().collect();
    entries.sort_by_key(|e| {
        (
            matches!(e.1, PeriodName::UbAnomaly | PeriodName::UuFault),
            e.0,
            e.1 == PeriodName::UuFault,
        )
    });
    for (uav, period, paper) in entries {
        let label = format!("UAV{} {period}", uav + 1);
        block(
            &mut s,
            &label,
            &TABLE5_ALGOS,
            rows,
            Some(*uav),
            period,
            Some(paper),
        );
    }
    s
}

/// Table 5 in Markdown: UAV3 (uav 2) of exp1-faults, per period.
pub fn table5_md(rows: &[SummaryRow], runs: usize, epochs: u32) -> String {
    let mut s = format!(
        "### Table 5: 3D accuracy of UAV3 (uav 2) in exp1-faults per period ({runs} MC runs, {epochs} epochs)\n\n\
         Each cell: ours (paper). Paper means from spec section 10 (`-` where the text gives none).\n\n"
    );
    header(&mut s, "Period", &TABLE5_ALGOS);
    let labels = [
        (PeriodName::Normal, "Normal"),
        (PeriodName::UuFault, "U-U fault"),
        (PeriodName::UbFault, "U-B fault"),
        (PeriodName::Concurrent, "Concurrent"),
    ];
    for (key, label) in labels {
        let paper = PAPER_TABLE5
            .iter()
            .find(|(n, _)| *n == key)
            .map(|p| &p.1[..]);
        block(&mut s, label, &TABLE5_ALGOS, rows, Some(2), &key, paper);
    }
    block(
        &mut s,
        "All",
        &TABLE5_ALGOS,
        rows,
        Some(2),
        &PeriodName::All,
        None,
    );
    let _ = writeln!(
        s,
        "\nPaper, all epochs: DGCC-AKF mean {PAPER_TABLE5_ALL_DGCC:.2} m (spec section 10)."
    );
    s
}

/// Cost account of a Monte Carlo: per algorithm, UAV-epochs, CPU seconds, us per UAV-epoch.
pub fn timing_md(tasks: &[Task<'_>], accs: &[Vec<Acc>], wall_s: f64, threads: usize) -> String {
    let mut per: Vec<(String, usize, f64)> = Vec::new();
    for (t, task) in tasks.iter().enumerate() {
        for (v, var) in task.variants.iter().enumerate() {
            let a = &accs[t][v];
            match per.iter_mut().find(|p| p.0 == var.name) {
                Some(p) => {
                    p.1 += a.uav_epochs;
                    p.2 += a.elapsed.as_secs_f64();
                }
                None => per.push((var.name.clone(), a.uav_epochs, a.elapsed.as_secs_f64())),
            }
        }
    }
    let cpu: f64 = per.iter().map(|p| p.2).sum();
    let ue: usize = per.iter().map(|p| p.1).sum();
    let mut s = format!(
        "### Cost\n\nWall time {wall_s:.1} s on {threads} threads; {ue} UAV-epochs, {cpu:.1} s of job time \
         (one job = one algorithm over one run, including the error bookkeeping).\n\n\
         | algorithm | UAV-epochs | job time (s) | share | us per UAV-epoch |\n|---|---|---|---|---|\n"
    );
    for (name, n, secs) in &per {
        s.push_str(&format!(
            "| {name} | {n} | {secs:.1} | {:.0} % | {:.1} |\n",
            100.0 * secs / cpu.max(1e-12),
            1e6 * secs / (*n).max(1) as f64
        ));
    }
    s
}

pub fn sweep_md(points: &[crate::plots::SweepPoint], mc: u32, epochs: u32) -> String {
    let mut s = format!(
        "### Sensitivity of DGCC-AKF, UAV3 of exp1-faults ({mc} MC runs, {epochs} epochs; other parameters at the defaults)\n\n\
         Mean RMS3D(t) per period (m); floor: share of UAV3's epochs whose adaptive variance sat at its floor (U-U / U-B); \
         lambda: mean compensation coefficient (U-U / U-B), over all epochs.\n\n\
         | parameter | value | normal | uu-fault | ub-fault | concurrent | all | floor uu / ub | lambda uu / ub |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    let mut keys: Vec<(&str, f64)> = points.iter().map(|p| (p.param, p.value)).collect();
    keys.dedup();
    let pct = |x: Option<f64>| x.map_or("-".into(), |v| format!("{:.0} %", 100.0 * v));
    let l3 = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.3}"));
    for (param, value) in keys {
        let ps: Vec<&crate::plots::SweepPoint> = points
            .iter()
            .filter(|p| p.param == param && p.value == value)
            .collect();
        let m = |name: PeriodName| {
            ps.iter()
                .find(|p| p.period == name)
                .map_or("-".into(), |p| format!("{:.2}", p.mean))
        };
        let all = ps.iter().find(|p| p.period == PeriodName::All);
        s.push_str(&format!(
            "| {param} | {value} | {} | {} | {} | {} | {} | {} / {} | {} / {} |\n",
            m(PeriodName::Normal),
            m(PeriodName::UuFault),
            m(PeriodName::UbFault),
            m(PeriodName::Concurrent),
            m(PeriodName::All),
            pct(all.and_then(|p| p.floor_uu)),
            pct(all.and_then(|p| p.floor_ub)),
            l3(all.and_then(|p| p.lambda_uu)),
            l3(all.and_then(|p| p.lambda_ub)),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The column lists of docs/formats.md ("Outputs"), copied verbatim.
    #[test]
    fn headers_are_formats_md() {
        assert_eq!(
            crate::montecarlo::ESTIMATES_HEADER,
            "algo,run,epoch,t_s,uav,e_m,n_m,u_m,ve_mps,vn_mps,vu_mps,pos_std_m,sigma_ub_m,sigma_uu_m,lambda_ub,lambda_uu,cov_ee_m2,cov_en_m2,cov_eu_m2,cov_nn_m2,cov_nu_m2,cov_uu_m2"
        );
        assert_eq!(RUNS_HEADER, "algo,run,uav,period,rms3d_m");
        assert_eq!(
            crate::consistency::CONSISTENCY_HEADER,
            "algo,uav,period,anees,anees_lo95,anees_hi95,frac_nees_le_chi2_95"
        );
        assert_eq!(
            crate::faultcost::FAULT_COST_HEADER,
            "algo,uav,period,mean_m,twin_dekf_mean_m,fault_cost,clairvoyant_dekf_mean_m,clairvoyant_cost"
        );
        assert_eq!(
            SUMMARY_HEADER,
            "algo,uav,period,mean_m,p95_m,ci95_lo_m,ci95_hi_m,dz,effect,p_holm,significant,better_than_dgcc"
        );
    }
}
