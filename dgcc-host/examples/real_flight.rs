//! The height aid and time-tagged ranges, measured (docs/results/height.md,
//! docs/results/time-tags.md).
//!
//! `cargo run --release -p dgcc-host --example real_flight -- [runs] [case]`
//! with `case`:
//!
//! * `height` (the default): Exp. 1, Exp. 4, lowalt and the four fault
//!   families simulated with `--baro` (alt.csv: an offset from N(0, 3^2) m
//!   walking at 0.05 m/sqrt(s), 1 m white noise), the nine algorithms
//!   without and with the height aid on the same runs (common random
//!   numbers); per scenario, algorithm and period the mean over epochs of
//!   the RMS over runs of the vertical, horizontal and 3-D errors of every
//!   UAV, and the ratios with / without.
//! * `tags`: Exp. 1 with ranges taken at `t_s + U(-50, 50)` ms
//!   (`--jitter-ms 50`, t_meas_s written), run with the tags and ignoring
//!   them, against the aligned ranges of the same runs.
//!
//! Markdown on stdout.

use std::fmt::Write as _;

use dgcc_core::{Algorithm, Params};
use dgcc_host::dataset::TruthRow;
use dgcc_host::engine::{Prepared, Start, TimeTags};
use dgcc_host::montecarlo::{self, Acc, Candidate, McOptions, Task, scenario_task};
use dgcc_host::sim::trajectory::{self, RoutePlan};
use dgcc_host::sim::{BaroModel, Scenario, SimConfig, simulate_on_truth};

fn candidates() -> Vec<Candidate> {
    Algorithm::EXTENDED
        .iter()
        .map(|&algo| Candidate {
            name: algo.name().into(),
            algo,
            params: Params::default(),
            mode: Default::default(),
        })
        .collect()
}

/// Per variant and period: mean over the period's epochs (every UAV) of
/// the RMS over runs of the vertical, horizontal and 3-D errors, m.
fn errors(task: &Task<'_>, accs: &[Acc]) -> Vec<Vec<[f64; 3]>> {
    let u = task.grid.uavs;
    accs.iter()
        .map(|acc| {
            let runs = acc.runs as f64;
            task.periods
                .iter()
                .map(|p| {
                    let (mut v, mut h, mut d, mut n) = (0.0, 0.0, 0.0, 0.0);
                    for &t in &p.idx {
                        for uav in 0..u {
                            if p.uav.is_some_and(|q| q != uav) {
                                continue;
                            }
                            let s = t * u + uav;
                            let (sq, sqh) = (acc.sum_sq[s] / runs, acc.sum_sq_h[s] / runs);
                            v += (sq - sqh).max(0.0).sqrt();
                            h += sqh.sqrt();
                            d += sq.sqrt();
                            n += 1.0;
                        }
                    }
                    [v / n, h / n, d / n]
                })
                .collect()
        })
        .collect()
}

/// The task with the height aid switched on in every run.
fn with_height(mut task: Task<'_>) -> Task<'_> {
    let inner = task.make;
    task.make = Box::new(move |k| {
        let (mut prep, start) = inner(k)?;
        prep.set_height(true)?;
        Ok((prep, start))
    });
    task.name.push_str(" +height");
    task
}

/// The task with the time tags ignored in every run (the same simulated
/// datasets as `task`'s, seed 1).
fn ignoring_tags<'a>(
    mut task: Task<'a>,
    sc: Scenario,
    truth: &'a [TruthRow],
    cfg: SimConfig,
) -> Task<'a> {
    task.make = Box::new(move |k| {
        let ds = simulate_on_truth(&cfg, sc, truth.to_vec(), 1, k)?;
        let prep = Prepared::with_time_tags(&ds, None, TimeTags::Ignore)?;
        let start = Start::from_dataset(&ds, &prep)?;
        Ok((prep, start))
    });
    task
}

fn height(runs: u32, out: &mut String) -> Result<(), dgcc_host::Error> {
    let opts = McOptions {
        runs,
        jobs: 0,
        progress: true,
    };
    let truth = trajectory::generate(&RoutePlan::paper(), 4000)?;
    let cfg = SimConfig {
        baro: Some(BaroModel::default()),
        ..SimConfig::default()
    };
    let mut scenarios = vec![Scenario::Exp1, Scenario::Exp4, Scenario::Lowalt];
    scenarios.extend(Scenario::FAULT_FAMILIES);
    let _ = writeln!(
        out,
        "Vertical / horizontal / 3-D error, m: mean over the period's epochs of the RMS over {runs} runs, every UAV; \
         `ratio` is with / without the height aid (target: vertical <= 0.5, horizontal <= 1.02).\n"
    );
    let mut worst_v: f64 = 0.0;
    let mut worst_h: f64 = 0.0;
    for sc in scenarios {
        let tasks = [
            scenario_task(sc, &truth, 1, cfg, candidates())?,
            with_height(scenario_task(sc, &truth, 1, cfg, candidates())?),
        ];
        let accs = montecarlo::monte_carlo(&tasks, &opts, None)?;
        let task = &tasks[0];
        let (e_off, e_on) = (errors(task, &accs[0]), errors(task, &accs[1]));
        let _ = writeln!(out, "### {}\n", sc.name());
        let _ = writeln!(
            out,
            "| algorithm | period | vertical without | vertical with | ratio | horizontal without | horizontal with | ratio | 3-D without | 3-D with |"
        );
        let _ = writeln!(out, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
        for (v, cand) in task.variants.iter().enumerate() {
            for (p, def) in task.periods.iter().enumerate() {
                if def.name.as_str().starts_with("turn")
                    || def.name.as_str().starts_with("straight")
                {
                    continue;
                }
                let (a, b) = (e_off[v][p], e_on[v][p]);
                let (rv, rh) = (b[0] / a[0], b[1] / a[1]);
                worst_v = worst_v.max(rv);
                worst_h = worst_h.max(rh);
                let _ = writeln!(
                    out,
                    "| {} | {} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
                    cand.name,
                    def.name.as_str(),
                    a[0],
                    b[0],
                    rv,
                    a[1],
                    b[1],
                    rh,
                    a[2],
                    b[2]
                );
            }
        }
        let _ = writeln!(out);
    }
    let _ = writeln!(
        out,
        "Largest ratio over every scenario, algorithm and period: vertical {worst_v:.3}, horizontal {worst_h:.3}.\n"
    );
    Ok(())
}

fn tags(runs: u32, out: &mut String) -> Result<(), dgcc_host::Error> {
    let opts = McOptions {
        runs,
        jobs: 0,
        progress: true,
    };
    let truth = trajectory::generate(&RoutePlan::paper(), 4000)?;
    let aligned = SimConfig::default();
    let jittered = SimConfig {
        jitter_ms: 50.0,
        ..SimConfig::default()
    };
    let sc = Scenario::Exp1;
    let tasks = [
        scenario_task(sc, &truth, 1, aligned, candidates())?,
        scenario_task(sc, &truth, 1, jittered, candidates())?,
        ignoring_tags(
            scenario_task(sc, &truth, 1, jittered, candidates())?,
            sc,
            &truth,
            jittered,
        ),
    ];
    let accs = montecarlo::monte_carlo(&tasks, &opts, None)?;
    let e: Vec<_> = (0..3).map(|i| errors(&tasks[0], &accs[i])).collect();
    let _ = writeln!(
        out,
        "Exp. 1, ranges taken at t_s + U(-50, +50) ms (`dgcc simulate --jitter-ms 50`), {runs} runs; 3-D error, m \
         (mean over the period's epochs of the RMS over runs, every UAV). Target: with the tags within 5 % of aligned ranges.\n"
    );
    let _ = writeln!(
        out,
        "| algorithm | period | aligned | tagged | ratio | tags ignored | ratio |"
    );
    let _ = writeln!(out, "|---|---|---:|---:|---:|---:|---:|");
    let (mut worst_t, mut best_i): (f64, f64) = (0.0, f64::INFINITY);
    for (v, cand) in tasks[0].variants.iter().enumerate() {
        for (p, def) in tasks[0].periods.iter().enumerate() {
            if def.name.as_str() != "all" && def.name.as_str() != "convergence" {
                continue;
            }
            let (a, t, i) = (e[0][v][p][2], e[1][v][p][2], e[2][v][p][2]);
            worst_t = worst_t.max(t / a);
            best_i = best_i.min(i / a);
            let _ = writeln!(
                out,
                "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
                cand.name,
                def.name.as_str(),
                a,
                t,
                t / a,
                i,
                i / a
            );
        }
    }
    let _ = writeln!(
        out,
        "\nLargest tagged / aligned ratio: {worst_t:.3}; smallest ignored / aligned ratio: {best_i:.3}.\n"
    );
    Ok(())
}

fn main() -> Result<(), dgcc_host::Error> {
    let args: Vec<String> = std::env::args().collect();
    let runs: u32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let case = args.get(2).map_or("height", String::as_str);
    let mut out = String::new();
    match case {
        "tags" => tags(runs, &mut out)?,
        _ => height(runs, &mut out)?,
    }
    print!("{out}");
    Ok(())
}
