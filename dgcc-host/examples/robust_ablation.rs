//! DGCC-Robust: ablation on every scenario of `dgcc reproduce`.
//!
//! `cargo run --release -p dgcc-host --example robust_ablation -- [runs] [case]`
//! with `case` one of `families` (the default: Exp. 1-4 and every fault
//! family with the nine algorithms and the ablation variants, each mechanism
//! switched from its default (`+links`, `+manoeuvre` on, the others off);
//! the ablation, verdict and turn tables as Markdown), `screen [SCENARIO]`
//! (D-EKF and dgcc-robust with its fault chain off, ungated, and with the
//! manoeuvre test; UAVs pooled and per UAV, for quick checks), `ablation`
//! (exp1-faults, each mechanism off with the others on, and all off),
//! `replay`, `steps` (exp1 plus +15 m steps on UAV 3's ranges to BS1 and
//! BS3 in [2000, 2500) and on BS0, the reference, in [3000, 3500)).
//! Monte Carlo over `runs` independent simulations (common random numbers),
//! printing the mean of RMS3D(t) per period for UAV 3 and for all UAVs.

use dgcc_core::{Algorithm, Params, RobustParams};
use dgcc_host::dataset::{Period, PeriodName};
use dgcc_host::engine::{Prepared, Start};
use dgcc_host::montecarlo::scenario_task;
use dgcc_host::montecarlo::{self, Candidate, Grid, McOptions, Task, cells, eval_periods};
use dgcc_host::sim::trajectory::{self, RoutePlan};
use dgcc_host::sim::{Scenario, SimConfig, simulate_on_truth};
use dgcc_host::{turns, verdict};

fn variant(name: &str, algo: Algorithm, robust: RobustParams<f64>) -> Candidate {
    Candidate {
        name: name.into(),
        algo,
        params: Params::<f64> {
            robust,
            ..Params::default()
        },
        mode: Default::default(),
    }
}

/// dgcc-robust with `markov_bias` switched from its value in `on`, named
/// for the direction of the switch.
fn markov_bias_flipped(on: RobustParams<f64>) -> Candidate {
    let name = if on.markov_bias {
        "-markov_bias"
    } else {
        "+markov_bias"
    };
    let robust = RobustParams {
        markov_bias: !on.markov_bias,
        ..on
    };
    variant(name, Algorithm::DgccRobust, robust)
}

fn variants(ablation: bool) -> Vec<Candidate> {
    let on = RobustParams::<f64>::default();
    let mut v = vec![
        variant("d-ekf", Algorithm::DEkf, on),
        variant("dgcc-akf", Algorithm::DgccAkf, on),
        variant("mcc-ekf", Algorithm::MccEkf, on),
        variant("dgcc-robust", Algorithm::DgccRobust, on),
    ];
    if ablation {
        let off = |f: fn(&mut RobustParams<f64>)| {
            let mut r = on;
            f(&mut r);
            r
        };
        // links and manoeuvre are off by default (docs/algorithm.md §11.1):
        // their rows turn them on.
        v.push(variant(
            "+links",
            Algorithm::DgccRobust,
            off(|r| r.links = true),
        ));
        v.push(variant(
            "-robust_weights",
            Algorithm::DgccRobust,
            off(|r| r.robust_weights = false),
        ));
        v.push(variant(
            "-joint_test",
            Algorithm::DgccRobust,
            off(|r| r.joint_test = false),
        ));
        v.push(variant(
            "-persistent",
            Algorithm::DgccRobust,
            off(|r| r.persistent = false),
        ));
        v.push(variant(
            "-markov",
            Algorithm::DgccRobust,
            off(|r| r.markov = false),
        ));
        v.push(variant(
            "-markov_gate",
            Algorithm::DgccRobust,
            off(|r| r.markov_gate = false),
        ));
        v.push(variant(
            "-fault_persists",
            Algorithm::DgccRobust,
            off(|r| r.fault_persists = false),
        ));
        v.push(variant(
            "-sticky_reference",
            Algorithm::DgccRobust,
            off(|r| r.sticky_reference = false),
        ));
        v.push(markov_bias_flipped(on));
        v.push(variant(
            "+manoeuvre",
            Algorithm::DgccRobust,
            off(|r| r.manoeuvre = true),
        ));
        v.push(variant(
            "-input",
            Algorithm::DgccRobust,
            off(|r| r.input = false),
        ));
        v.push(variant(
            "+ici",
            Algorithm::DgccRobust,
            off(|r| r.ici = true),
        ));
        v.push(variant(
            "-containment",
            Algorithm::DgccRobust,
            off(|r| r.containment = false),
        ));
        v.push(variant(
            "all-off",
            Algorithm::DgccRobust,
            RobustParams::all_off(),
        ));
    }
    v
}

/// exp1 with +15 m steps: UAV 3 (index 2) to BS1 and BS3 in [2000, 2500),
/// to BS0 (the reference) in [3000, 3500).
fn steps_task<'a>(
    truth: &'a [dgcc_host::dataset::TruthRow],
    seed: u64,
) -> Result<Task<'a>, dgcc_host::Error> {
    let epochs = (truth.len() / trajectory::UAVS) as u32;
    let make = move |k: u32| {
        let mut ds = simulate_on_truth(
            &SimConfig::default(),
            Scenario::Exp1,
            truth.to_vec(),
            seed,
            k,
        )?;
        for r in ds.ub.iter_mut() {
            let two = (2000..2500).contains(&r.epoch) && (r.station == 1 || r.station == 3);
            let refe = (3000..3500).contains(&r.epoch) && r.station == 0;
            if r.uav == 2 && (two || refe) {
                r.range_m += 15.0;
            }
        }
        ds.meta.periods = vec![
            Period {
                name: "two-steps".into(),
                uav: Some(2),
                epochs: vec![[2000, 2500]],
            },
            Period {
                name: "ref-step".into(),
                uav: Some(2),
                epochs: vec![[3000, 3500]],
            },
            Period {
                name: "normal".into(),
                uav: None,
                epochs: vec![[300, 2000], [2500, 3000], [3500, epochs]],
            },
        ];
        Ok::<_, dgcc_host::Error>(ds)
    };
    let ds0 = make(0)?;
    let grid = Grid::from_dataset(&ds0, 0, epochs.saturating_sub(1)).ok_or("no truth")?;
    let periods = eval_periods(&ds0.meta.periods, &grid);
    let cells = cells(&periods, grid.uavs);
    Ok(Task {
        name: "exp1-steps".into(),
        grid,
        periods,
        cells,
        variants: variants(false),
        make: Box::new(move |k| {
            let ds = make(k)?;
            let prep = Prepared::new(&ds, None)?;
            let start = Start::from_dataset(&ds, &prep)?;
            Ok((prep, start))
        }),
    })
}

/// The replay fixture as recorded (run 0 only).
fn replay_task(dir: &str) -> Result<Task<'static>, dgcc_host::Error> {
    let ds = dgcc_host::dataset::read_dataset(std::path::Path::new(dir))?;
    let prep = Prepared::new(&ds, None)?;
    let start = Start::from_dataset(&ds, &prep)?;
    let last = prep.epochs.last().map_or(0, |e| e.epoch);
    let grid = Grid::from_dataset(&ds, start.epoch, last).ok_or("no truth")?;
    let periods = eval_periods(&ds.meta.periods, &grid);
    let cells = cells(&periods, grid.uavs);
    Ok(Task {
        name: "replay".into(),
        grid,
        periods,
        cells,
        variants: variants(true),
        make: Box::new(move |_| Ok((prep.clone(), start.clone()))),
    })
}

/// The nine algorithms and the ablation variants of dgcc-robust.
fn family_variants() -> Vec<Candidate> {
    let mut v: Vec<Candidate> = Algorithm::EXTENDED
        .iter()
        .map(|&a| variant(a.name(), a, RobustParams::default()))
        .collect();
    v.extend(variants(true).into_iter().skip(4));
    v
}

/// Exp. 1 and every fault family: per scenario the ablation table (mean
/// 3D error per period, UAVs pooled and per UAV), the verdict of dgcc-robust
/// and of each ablation variant against the paper's eight, and the turn
/// table; Markdown on stdout.
fn families(runs: u32) -> Result<(), dgcc_host::Error> {
    let truth = trajectory::generate(&RoutePlan::paper(), 4000)?;
    let scenarios = Scenario::ALL;
    let paper: Vec<&str> = Algorithm::ALL.iter().map(|a| a.name()).collect();
    let opts = McOptions {
        runs,
        jobs: 0,
        progress: true,
    };
    for sc in scenarios {
        let task = scenario_task(sc, &truth, 1, SimConfig::default(), family_variants())?;
        let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, None)?;
        let rows = montecarlo::summarise(&task, &accs[0], "dgcc-akf", 1)?;
        let mut periods: Vec<PeriodName> = Vec::new();
        for r in &rows {
            if !periods.contains(&r.period)
                && r.period != turns::TURN
                && r.period != turns::STRAIGHT
            {
                periods.push(r.period.clone());
            }
        }
        println!("\n### {} ({runs} runs)\n", task.name);
        for uav in [None, Some(0), Some(1), Some(2)] {
            println!(
                "\nMean RMS3D(t), m, {}:\n",
                uav.map_or("UAVs pooled".into(), |u| format!("UAV{}", u + 1))
            );
            print_table(&task.variants, &periods, |v, p| {
                rows.iter()
                    .find(|r| r.algo == v && r.uav == uav && &r.period == p)
                    .map(|r| r.mean)
            });
        }
        // Consistency per variant: ANEES of the own position, UAVs pooled.
        let cons = dgcc_host::consistency::consistency_rows(&task, &accs[0])?;
        let band = cons.first().map_or((0.0, 0.0), |r| r.band);
        println!(
            "\nANEES (3 DoF), UAVs pooled; 95 % band for {runs} runs [{:.2}, {:.2}]:\n",
            band.0, band.1
        );
        print_table(&task.variants, &periods, |v, p| {
            cons.iter()
                .find(|r| r.algo == v && r.uav.is_none() && &r.period == p)
                .and_then(|r| r.anees)
        });
        let judged: Vec<&str> = task.variants[8..].iter().map(|v| v.name.as_str()).collect();
        let verdicts = verdict::cell_verdicts(&task, &accs[0], &rows, &judged, Some(&paper), 1);
        println!(
            "\n{}",
            verdict::verdict_md(&task.name, &verdicts, runs as usize)
        );
        let tr = turns::turn_rows(&task, &accs[0])?;
        println!("{}", turns::turns_md(&task.name, &tr, runs as usize));
    }
    Ok(())
}

/// Screening of the fault chain on every scenario of `dgcc reproduce`
/// (weak geometries included): D-EKF, dgcc-robust at its defaults, without
/// `markov`, with `manoeuvre`, and with `markov` but without its gate; the
/// mean 3D error per period, UAVs pooled and per UAV. `only` restricts it
/// to one scenario by name.
fn screen(runs: u32, only: Option<&str>) -> Result<(), dgcc_host::Error> {
    let truth = trajectory::generate(&RoutePlan::paper(), 4000)?;
    let on = RobustParams::<f64>::default();
    let with = |f: fn(&mut RobustParams<f64>)| {
        let mut r = on;
        f(&mut r);
        r
    };
    let cands = || {
        vec![
            variant("d-ekf", Algorithm::DEkf, on),
            variant("dgcc-robust", Algorithm::DgccRobust, on),
            variant("-markov", Algorithm::DgccRobust, with(|r| r.markov = false)),
            variant("-input", Algorithm::DgccRobust, with(|r| r.input = false)),
            variant(
                "-fault_persists",
                Algorithm::DgccRobust,
                with(|r| r.fault_persists = false),
            ),
            variant(
                "-sticky_reference",
                Algorithm::DgccRobust,
                with(|r| r.sticky_reference = false),
            ),
            markov_bias_flipped(on),
            variant(
                "+manoeuvre",
                Algorithm::DgccRobust,
                with(|r| r.manoeuvre = true),
            ),
            variant(
                "-markov_gate",
                Algorithm::DgccRobust,
                with(|r| r.markov_gate = false),
            ),
        ]
    };
    let opts = McOptions {
        runs,
        jobs: 0,
        progress: false,
    };
    for sc in Scenario::ALL {
        if only.is_some_and(|o| o != sc.name()) {
            continue;
        }
        let task = scenario_task(sc, &truth, 1, SimConfig::default(), cands())?;
        let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, None)?;
        let rows = montecarlo::summarise(&task, &accs[0], "dgcc-robust", 1)?;
        let mut periods: Vec<PeriodName> = Vec::new();
        for r in &rows {
            if !periods.contains(&r.period)
                && r.period != turns::TURN
                && r.period != turns::STRAIGHT
            {
                periods.push(r.period.clone());
            }
        }
        for uav in [None, Some(0), Some(1), Some(2)] {
            println!(
                "\n{} ({runs} runs), mean RMS3D(t) in m, {}",
                task.name,
                uav.map_or("UAVs pooled".into(), |u| format!("UAV{}", u + 1))
            );
            print_table(&task.variants, &periods, |v, p| {
                rows.iter()
                    .find(|r| r.algo == v && r.uav == uav && &r.period == p)
                    .map(|r| r.mean)
            });
        }
    }
    Ok(())
}

/// The turn table of one scenario (default Exp. 1) for S-EKF, D-EKF,
/// dgcc-robust and dgcc-robust with input estimation at gains 0.02-0.5,
/// with the mean 3D error per period (UAVs pooled).
fn turn_screen(runs: u32, name: &str) -> Result<(), dgcc_host::Error> {
    let truth = trajectory::generate(&RoutePlan::paper(), 4000)?;
    let sc = Scenario::from_name(name)?;
    let on = RobustParams::<f64>::default();
    let mut cands = vec![
        variant("s-ekf", Algorithm::SEkf, on),
        variant("d-ekf", Algorithm::DEkf, on),
        variant("dgcc-robust", Algorithm::DgccRobust, on),
    ];
    for g in [0.01, 0.02, 0.03, 0.05, 0.1, 0.2] {
        let mut r = on;
        r.input = true;
        r.input_gain = g;
        cands.push(variant(&format!("+input {g}"), Algorithm::DgccRobust, r));
    }
    let task = scenario_task(sc, &truth, 1, SimConfig::default(), cands)?;
    let opts = McOptions {
        runs,
        jobs: 0,
        progress: false,
    };
    let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, None)?;
    let rows = montecarlo::summarise(&task, &accs[0], "dgcc-robust", 1)?;
    let tr = turns::turn_rows(&task, &accs[0])?;
    println!("{}", turns::turns_md(&task.name, &tr, runs as usize));
    let mut periods: Vec<PeriodName> = Vec::new();
    for r in &rows {
        if !periods.contains(&r.period) {
            periods.push(r.period.clone());
        }
    }
    print_table(&task.variants, &periods, |v, p| {
        rows.iter()
            .find(|r| r.algo == v && r.uav.is_none() && &r.period == p)
            .map(|r| r.mean)
    });
    Ok(())
}

/// A Markdown table: one row per variant, one column per period, each
/// cell `cell(variant, period)` to two decimals (`-` where it has none).
fn print_table(
    variants: &[Candidate],
    periods: &[PeriodName],
    cell: impl Fn(&str, &PeriodName) -> Option<f64>,
) {
    let names: Vec<&str> = periods.iter().map(PeriodName::as_str).collect();
    println!("| variant | {} |", names.join(" | "));
    println!("|---|{}", "---|".repeat(periods.len()));
    for v in variants {
        let cells: Vec<String> = periods
            .iter()
            .map(|p| cell(&v.name, p).map_or("-".into(), |x| format!("{x:.2}")))
            .collect();
        println!("| {} | {} |", v.name, cells.join(" | "));
    }
}

fn main() -> Result<(), dgcc_host::Error> {
    let args: Vec<String> = std::env::args().collect();
    let runs: u32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let case = args.get(2).map_or("families", String::as_str);
    if case == "families" {
        return families(runs);
    }
    if case == "turns" {
        return turn_screen(runs, args.get(3).map_or("exp1", String::as_str));
    }
    if case == "screen" {
        return screen(runs, args.get(3).map(String::as_str));
    }
    let truth = trajectory::generate(&RoutePlan::paper(), 4500)?;
    let task = match case {
        "steps" => steps_task(&truth, 1)?,
        "replay" => replay_task("fixtures/replay")?,
        _ => scenario_task(
            Scenario::Exp1Faults,
            &truth,
            1,
            SimConfig::default(),
            variants(true),
        )?,
    };
    let opts = McOptions {
        runs,
        jobs: 0,
        progress: false,
    };
    let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, None)?;
    let rows = montecarlo::summarise(&task, &accs[0], "dgcc-akf", 1)?;
    let mut periods: Vec<PeriodName> = Vec::new();
    for r in &rows {
        if !periods.contains(&r.period) {
            periods.push(r.period.clone());
        }
    }
    let uavs: Vec<Option<usize>> = if case == "replay" {
        vec![Some(0), Some(1), Some(2), None]
    } else {
        vec![Some(2), None]
    };
    for uav in uavs {
        println!(
            "\n{} ({runs} runs), mean RMS3D(t) in m, uav {}",
            task.name,
            uav.map_or("all".into(), |u| u.to_string())
        );
        print_table(&task.variants, &periods, |v, p| {
            rows.iter()
                .find(|r| r.algo == v && r.uav == uav && &r.period == p)
                .map(|r| r.mean)
        });
    }
    Ok(())
}
