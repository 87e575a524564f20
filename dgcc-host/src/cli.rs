//! The `dgcc` command: `simulate`, `run`, `reproduce`, `sweep`.
//!
//! Every failure is a one-line message (`dgcc: error: ...`, printed by the
//! binary) and a non-zero exit; nothing here panics on input.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Parser, Subcommand};
use dgcc_core::{Algorithm, Params};

use crate::consistency::{self, ConsistencyRow};
use crate::dataset::Period;
use crate::dataset::{Dataset, read_dataset, write_dataset};
use crate::engine::{Prepared, Start};
use crate::faultcost::{self, FaultCostRow, TwinRun};
use crate::montecarlo::{
    self, Acc, Grid, McOptions, SummaryRow, Task, Variant, cells, eval_periods,
};
use crate::report;
use crate::sim::observe::{Scenario, SimConfig, Twin, simulate_on_truth, simulate_with};
use crate::sim::replay::redraw_all;
use crate::sim::trajectory::{self, Route, RoutePlan};
use crate::sim::visibility::{self, Visibility};
use crate::{turns, verdict};

/// DGCC-AKF host harness: simulate the paper's scenarios, run the eight
/// filters on docs/formats.md datasets, reproduce the paper's Tables 4-5 and
/// Figures 6-9.
#[derive(Debug, Parser)]
#[command(name = "dgcc", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Write one Monte Carlo run of a scenario of spec §9 as a docs/formats.md dataset.
    Simulate(SimulateArgs),
    /// Run algorithms on a docs/formats.md dataset; estimates.csv, and with
    /// truth.csv runs.csv and summary.csv.
    Run(RunArgs),
    /// The paper's Tables 4 and 5 (and Figs. 6-8) by Monte Carlo.
    Reproduce(ReproduceArgs),
    /// Fig. 9 sensitivity of DGCC-AKF (alpha, gamma, lambda_min, eta) and the
    /// process-noise reading of spec §8 (sigma_qp), on exp1-faults.
    Sweep(SweepArgs),
    /// Run a dataset's swarm as independent nodes (threads) that see each
    /// other only through wire frames over a lossy link model.
    Swarm(crate::swarm::SwarmArgs),
    /// Regenerate (or --check) the committed fixtures bit for bit.
    Fixtures(crate::fixtures::FixturesArgs),
}

/// `dgcc simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// exp1, exp2, exp3, exp4, or a fault family: exp1-faults, faults-ref,
    /// faults-multi, faults-nlos.
    #[arg(long)]
    pub scenario: String,
    /// The fault-free twin of a fault scenario (spec §11): same trajectories
    /// and noise draws, no fault (its faults declared with status absent).
    #[arg(long, conflicts_with = "drop_faulty")]
    pub no_faults: bool,
    /// Clairvoyant exclusion (spec §11): the faulted data with exactly the
    /// faulty rows removed (its faults declared with status dropped).
    #[arg(long)]
    pub drop_faulty: bool,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Monte Carlo run index (common random numbers across scenarios).
    #[arg(long, default_value_t = 0)]
    pub run: u32,
    /// Epochs at 10 Hz.
    #[arg(long, default_value_t = trajectory::DEFAULT_EPOCHS)]
    pub epochs: u32,
    /// Route: paper (over the network, spec §9) or east (weak geometry).
    #[arg(long, default_value_t = Route::Paper)]
    pub route: Route,
    /// Output dataset directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// Every filter parameter of spec §8 (and §7's VBAKF / MCC tunings); the
/// rate comes from the dataset.
#[derive(Debug, Args, Clone)]
pub struct ParamArgs {
    /// Initial position std per axis, m.
    #[arg(long, default_value_t = Params::<f64>::default().sigma_p0)]
    pub sigma_p0: f64,
    /// Initial velocity std per axis, m/s.
    #[arg(long, default_value_t = Params::<f64>::default().sigma_v0)]
    pub sigma_v0: f64,
    /// Process noise, position, per epoch, m (Table 3 says 10; spec §8).
    #[arg(long, default_value_t = Params::<f64>::default().sigma_qp)]
    pub sigma_qp: f64,
    /// Process noise, velocity, per epoch, m/s.
    #[arg(long, default_value_t = Params::<f64>::default().sigma_qv)]
    pub sigma_qv: f64,
    /// A-priori U-B per-link noise std, m.
    #[arg(long, default_value_t = Params::<f64>::default().sigma0_ub)]
    pub sigma0_ub: f64,
    /// A-priori U-U per-link noise std, m.
    #[arg(long, default_value_t = Params::<f64>::default().sigma0_uu)]
    pub sigma0_uu: f64,
    /// EMA coefficient alpha, (0, 1].
    #[arg(long, default_value_t = Params::<f64>::default().alpha)]
    pub alpha: f64,
    /// Lambda smoothing gamma, [0, 1].
    #[arg(long, default_value_t = Params::<f64>::default().gamma)]
    pub gamma: f64,
    /// Lower bound of lambda.
    #[arg(long, default_value_t = Params::<f64>::default().lambda_min)]
    pub lambda_min: f64,
    /// Upper bound of lambda.
    #[arg(long, default_value_t = Params::<f64>::default().lambda_max)]
    pub lambda_max: f64,
    /// Variance floor factor eta.
    #[arg(long, default_value_t = Params::<f64>::default().eta)]
    pub eta: f64,
    /// VBAKF tuning tau.
    #[arg(long, default_value_t = Params::<f64>::default().vb_tau)]
    pub vb_tau: f64,
    /// VBAKF forgetting rho.
    #[arg(long, default_value_t = Params::<f64>::default().vb_rho)]
    pub vb_rho: f64,
    /// VBAKF fixed-point iterations.
    #[arg(long, default_value_t = Params::<f64>::default().vb_iterations)]
    pub vb_iterations: u8,
    /// MCC kernel bandwidth (whitened units).
    #[arg(long, default_value_t = Params::<f64>::default().mcc_sigma)]
    pub mcc_sigma: f64,
    /// MCC iteration bound.
    #[arg(long, default_value_t = Params::<f64>::default().mcc_max_iterations)]
    pub mcc_max_iterations: u8,
    /// MCC relative convergence threshold.
    #[arg(long, default_value_t = Params::<f64>::default().mcc_tolerance)]
    pub mcc_tolerance: f64,
    /// Ranges above this are dropped, m.
    #[arg(long, default_value_t = Params::<f64>::default().max_range_m)]
    pub max_range_m: f64,
    /// Predicted ranges below this are dropped, m.
    #[arg(long, default_value_t = Params::<f64>::default().min_predicted_range_m)]
    pub min_predicted_range_m: f64,
}

impl ParamArgs {
    /// The parameters at `rate_hz`, validated.
    pub fn params(&self, rate_hz: f64) -> Result<Params<f64>, String> {
        let p = Params {
            rate_hz,
            sigma_p0: self.sigma_p0,
            sigma_v0: self.sigma_v0,
            sigma_qp: self.sigma_qp,
            sigma_qv: self.sigma_qv,
            sigma0_ub: self.sigma0_ub,
            sigma0_uu: self.sigma0_uu,
            alpha: self.alpha,
            gamma: self.gamma,
            lambda_min: self.lambda_min,
            lambda_max: self.lambda_max,
            eta: self.eta,
            vb_tau: self.vb_tau,
            vb_rho: self.vb_rho,
            vb_iterations: self.vb_iterations,
            mcc_sigma: self.mcc_sigma,
            mcc_max_iterations: self.mcc_max_iterations,
            mcc_tolerance: self.mcc_tolerance,
            max_range_m: self.max_range_m,
            min_predicted_range_m: self.min_predicted_range_m,
            robust: Default::default(),
        };
        p.validate().map_err(|e| {
            format!("invalid filter parameters: {e:?} (see dgcc run --help for the ranges)")
        })?;
        Ok(p)
    }
}

/// `dgcc run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Dataset directory (docs/formats.md).
    pub dataset: PathBuf,
    /// Algorithm name (s-ekf, d-ekf, d-akf, dcc-akf, dg-akf, dgcc-akf,
    /// vbakf, mcc-ekf, dgcc-robust), a comma-separated list, or `all` (the
    /// paper's eight; `all,dgcc-robust` adds the robust filter).
    #[arg(long, default_value = "all")]
    pub algo: String,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Replay Monte Carlo runs (spec §9): run 0 is the dataset as recorded,
    /// run k >= 1 redraws every U-U row from truth.csv. Needs truth.csv.
    #[arg(long, default_value_t = 1)]
    pub mc: u32,
    /// Seed of the U-U redraws and of the bootstrap.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// The dataset's fault-free twin (same truth, epochs and noise, no
    /// fault; spec §11): D-EKF runs on it with the same --mc and seed, and
    /// fault_cost.csv / fault_cost.md are written. Needs truth.csv in both.
    #[arg(long)]
    pub twin: Option<PathBuf>,
    /// The dataset with exactly its faulty rows removed (clairvoyant
    /// exclusion, spec §11): D-EKF runs on it too, for the clairvoyant cost.
    #[arg(long, requires = "twin")]
    pub clairvoyant: Option<PathBuf>,
    #[command(flatten)]
    pub params: ParamArgs,
}

/// `dgcc reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Monte Carlo runs per scenario.
    #[arg(long, default_value_t = 100)]
    pub mc: u32,
    /// Epochs per run (10 Hz; the fault windows need >= 3500).
    #[arg(long, default_value_t = 4000)]
    pub epochs: u32,
    /// Seed of the simulation and of the bootstrap.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Route: paper (over the network, spec §9) or east (weak geometry).
    #[arg(long, default_value_t = Route::Paper)]
    pub route: Route,
    #[command(flatten)]
    pub params: ParamArgs,
}

/// `dgcc sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Monte Carlo runs per swept value.
    #[arg(long, default_value_t = 50)]
    pub mc: u32,
    /// Epochs per run.
    #[arg(long, default_value_t = 4000)]
    pub epochs: u32,
    /// Seed of the simulation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "report/sweep")]
    pub out: PathBuf,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Skip the figure.
    #[arg(long)]
    pub no_plots: bool,
    /// Route: paper (over the network, spec §9) or east (weak geometry).
    #[arg(long, default_value_t = Route::Paper)]
    pub route: Route,
}

/// Runs the parsed command.
pub fn execute(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Simulate(a) => cmd_simulate(&a),
        Command::Run(a) => cmd_run(&a),
        Command::Reproduce(a) => cmd_reproduce(&a),
        Command::Sweep(a) => cmd_sweep(&a),
        Command::Swarm(a) => crate::swarm::run_cli(&a).map_err(|e| e.to_string()),
        Command::Fixtures(a) => crate::fixtures::run_cli(&a).map_err(|e| e.to_string()),
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), String> {
    fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

fn make_dir(path: &Path) -> Result<(), String> {
    fs::create_dir_all(path).map_err(|e| format!("{}: {e}", path.display()))
}

fn scenario(name: &str) -> Result<Scenario, String> {
    Scenario::from_name(name).map_err(|e| e.to_string())
}

fn cmd_simulate(a: &SimulateArgs) -> Result<(), String> {
    let sc = scenario(&a.scenario)?;
    let (twin, flag) = match (a.no_faults, a.drop_faulty) {
        (true, _) => (Twin::NoFaults, "--no-faults"),
        (_, true) => (Twin::DropFaulty, "--drop-faulty"),
        _ => (Twin::Faulted, ""),
    };
    if twin != Twin::Faulted && !sc.is_fault_family() {
        return Err(format!(
            "{flag} needs a scenario with faults ({}); {} has none",
            Scenario::FAULT_FAMILIES.map(Scenario::name).join(", "),
            sc.name()
        ));
    }
    let cfg = SimConfig {
        twin,
        route: a.route,
        ..SimConfig::default()
    };
    let ds = simulate_with(&cfg, sc, a.seed, a.run, a.epochs).map_err(|e| e.to_string())?;
    write_dataset(&ds, &a.out).map_err(|e| e.to_string())?;
    println!(
        "dgcc: wrote {}{} (route {}, seed {}, run {}, {} epochs, {} U-B and {} U-U rows, {} periods, {} faults) to {}",
        sc.name(),
        match twin {
            Twin::Faulted => "",
            Twin::NoFaults => ", fault-free twin",
            Twin::DropFaulty => ", clairvoyant twin",
        },
        a.route,
        a.seed,
        a.run,
        a.epochs,
        ds.ub.len(),
        ds.uu.len(),
        ds.meta.periods.len(),
        ds.meta.faults.len(),
        a.out.display()
    );
    match Visibility::post_convergence(&ds) {
        Ok(v) => print!("{v}"),
        Err(e) => println!("dgcc: no visibility histogram: {e}"),
    }
    Ok(())
}

/// Parses `--algo`: names separated by commas, where `all` stands for the
/// paper's eight (`all,dgcc-robust` adds the robust filter).
pub fn parse_algos(s: &str) -> Result<Vec<Algorithm>, String> {
    let mut out = Vec::new();
    for name in s.split(',').map(str::trim) {
        let found: Vec<Algorithm> = if name.eq_ignore_ascii_case("all") {
            Algorithm::ALL.to_vec()
        } else {
            vec![Algorithm::from_name(name).ok_or_else(|| {
                format!(
                    "unknown algorithm {name:?} (expected all or one of {})",
                    Algorithm::EXTENDED.map(|a| a.name()).join(", ")
                )
            })?]
        };
        for a in found {
            if !out.contains(&a) {
                out.push(a);
            }
        }
    }
    Ok(out)
}

/// The periods a dataset is evaluated over. A replay (a dataset with a
/// `first-200s` period, spec §9) is evaluated like the paper's Table 7: its
/// fault windows for every UAV, not only the faulted one (the dataset's
/// `[[fault]]` entries, not its periods, say whose rows the U-U redraw faults).
fn replay_evaluation_periods(periods: &[Period]) -> Vec<Period> {
    if !periods.iter().any(|p| p.name == "first-200s") {
        return periods.to_vec();
    }
    periods
        .iter()
        .map(|p| match p.name.as_str() {
            "ub-anomaly" | "uu-fault" => Period {
                uav: None,
                ..p.clone()
            },
            _ => p.clone(),
        })
        .collect()
}

/// Writes `consistency.csv` and `consistency.md` of one task into `dir`.
fn write_consistency(
    dir: &Path,
    name: &str,
    rows: &[ConsistencyRow],
    runs: usize,
) -> Result<String, String> {
    write_file(
        &dir.join("consistency.csv"),
        &consistency::consistency_csv(rows),
    )?;
    let md = consistency::consistency_md(&[(name, rows)], runs);
    write_file(&dir.join("consistency.md"), &md)?;
    Ok(md)
}

/// Writes `fault_cost.csv` and `fault_cost.md` of one fault family into `dir`.
fn write_fault_cost(
    dir: &Path,
    family: &str,
    rows: &[FaultCostRow],
    runs: usize,
) -> Result<String, String> {
    write_file(
        &dir.join("fault_cost.csv"),
        &faultcost::fault_cost_csv(rows),
    )?;
    let md = faultcost::fault_cost_md(family, rows, runs);
    write_file(&dir.join("fault_cost.md"), &md)?;
    Ok(md)
}

/// Largest truth difference accepted between a dataset and its twin, m
/// (both are written with 6 decimals).
const TWIN_TRUTH_TOLERANCE_M: f64 = 1e-6;

/// The Monte Carlo task of a dataset's twin (`what`: `twin` or
/// `clairvoyant`, read from `path`) for `dgcc run --twin`: the faulted
/// task's grid, periods and cells, after checking that the twin has the
/// same UAVs, truth epochs and truth; run 0 as recorded, run k >= 1 with
/// every U-U row redrawn fault-free from the truth with the same seed (the
/// twin has no fault; the clairvoyant twin has no faulty row left).
fn dataset_twin_task<'a>(
    what: &str,
    path: &Path,
    ds: &'a Dataset,
    faulted: &Task<'_>,
    seed: u64,
    variants: Vec<Variant>,
) -> Result<Task<'a>, String> {
    let bad = |why: String| format!("--{what} {}: {why}", path.display());
    if ds.truth.is_none() {
        return Err(bad("has no truth.csv".into()));
    }
    let g = &faulted.grid;
    let (first, last) = (g.epochs[0], g.epochs[g.epochs.len() - 1]);
    let grid = Grid::from_dataset(ds, first, last)
        .ok_or_else(|| bad(format!("has no truth epoch in [{first}, {last}]")))?;
    if grid.uavs != g.uavs {
        return Err(bad(format!(
            "has {} UAVs, the dataset {}",
            grid.uavs, g.uavs
        )));
    }
    if grid.epochs != g.epochs {
        let k = grid
            .epochs
            .iter()
            .zip(&g.epochs)
            .position(|(a, b)| a != b)
            .unwrap_or(grid.epochs.len().min(g.epochs.len()));
        return Err(bad(format!(
            "its truth epochs differ from the dataset's ({} vs {} evaluation epochs in [{first}, {last}], first difference at index {k})",
            grid.epochs.len(),
            g.epochs.len()
        )));
    }
    if let Some(i) = (0..g.truth.len()).find(|&i| {
        (0..3).any(|a| (grid.truth[i][a] - g.truth[i][a]).abs() > TWIN_TRUTH_TOLERANCE_M)
    }) {
        return Err(bad(format!(
            "its truth differs from the dataset's at epoch {} uav {}",
            g.epochs[i / g.uavs],
            i % g.uavs
        )));
    }
    let prep = Prepared::new(ds, None).map_err(|e| bad(e.to_string()))?;
    let start = Start::from_dataset(ds, &prep).map_err(|e| bad(e.to_string()))?;
    if start.epoch > first {
        return Err(bad(format!(
            "its filters start at epoch {}, after the dataset's first evaluated epoch {first}",
            start.epoch
        )));
    }
    let name = format!("{} ({what})", ds.meta.name);
    Ok(Task {
        name,
        grid: g.clone(),
        periods: faulted.periods.clone(),
        cells: faulted.cells.clone(),
        variants,
        make: Box::new(move |k| {
            if k == 0 {
                Ok((prep.clone(), start.clone()))
            } else {
                let uu = redraw_all(ds, seed, k).map_err(|e| e.to_string())?;
                let p = Prepared::new(ds, Some(&uu)).map_err(|e| e.to_string())?;
                Ok((p, start.clone()))
            }
        }),
    })
}

fn cmd_run(a: &RunArgs) -> Result<(), String> {
    let ds = read_dataset(&a.dataset).map_err(|e| e.to_string())?;
    let algos = parse_algos(&a.algo)?;
    let params = a.params.params(ds.meta.rate_hz)?;
    if a.mc == 0 {
        return Err("--mc must be at least 1".into());
    }
    if a.mc > 1 && ds.truth.is_none() {
        return Err(
            "--mc > 1 needs truth.csv in the dataset (the U-U rows are redrawn from it)".into(),
        );
    }
    if a.twin.is_some() && ds.truth.is_none() {
        return Err(
            "--twin needs truth.csv in the dataset (the fault cost is an error ratio)".into(),
        );
    }
    if a.mc > 1
        && ds.meta.faults.is_empty()
        && ds
            .meta
            .periods
            .iter()
            .any(|p| p.name == "uu-fault" || p.name == "concurrent")
    {
        eprintln!(
            "dgcc: warning: {} has fault periods but declares no [[fault]]: the U-U redraw injects no fault \
             (faults are read from [[fault]] entries, format_version 2, not from period names)",
            a.dataset.display()
        );
    }
    let prep = Prepared::new(&ds, None).map_err(|e| e.to_string())?;
    let start = Start::from_dataset(&ds, &prep).map_err(|e| e.to_string())?;
    make_dir(&a.out)?;
    println!("dgcc: {}: {}", ds.meta.name, start.describe());
    let variants: Vec<Variant> = algos
        .iter()
        .map(|&algo| Variant {
            name: algo.name().into(),
            algo,
            params,
        })
        .collect();
    let est_path = a.out.join("estimates.csv");
    let file = fs::File::create(&est_path).map_err(|e| format!("{}: {e}", est_path.display()))?;
    let mut est = std::io::BufWriter::new(file);
    writeln!(est, "{}", montecarlo::ESTIMATES_HEADER).map_err(|e| e.to_string())?;
    let last = prep.epochs.last().map_or(0, |e| e.epoch);
    let Some(grid) = Grid::from_dataset(&ds, start.epoch, last) else {
        for v in &variants {
            let r = montecarlo::run_job(&prep, &start, None, v.algo, &v.name, &v.params, 0, true)
                .map_err(|e| e.to_string())?;
            est.write_all(r.csv.unwrap_or_default().as_bytes())
                .map_err(|e| e.to_string())?;
        }
        est.flush().map_err(|e| e.to_string())?;
        println!("dgcc: no truth.csv: wrote {} only", est_path.display());
        return Ok(());
    };
    let periods = eval_periods(&replay_evaluation_periods(&ds.meta.periods), &grid);
    let cells = cells(&periods, grid.uavs);
    let (prep0, start0) = (prep.clone(), start.clone());
    let seed = a.seed;
    let dsr = &ds;
    let task = Task {
        name: ds.meta.name.clone(),
        grid,
        periods,
        cells,
        variants,
        make: Box::new(move |k| {
            if k == 0 {
                Ok((prep0.clone(), start0.clone()))
            } else {
                let uu = redraw_all(dsr, seed, k).map_err(|e| e.to_string())?;
                let p = Prepared::new(dsr, Some(&uu)).map_err(|e| e.to_string())?;
                Ok((p, start0.clone()))
            }
        }),
    };
    let opts = McOptions {
        runs: a.mc,
        jobs: a.jobs,
        progress: true,
    };
    // The twins are read and checked before anything runs.
    let read = |p: &Path| read_dataset(p).map_err(|e| format!("{}: {e}", p.display()));
    let twin_ds = a.twin.as_deref().map(read).transpose()?;
    let clair_ds = a.clairvoyant.as_deref().map(read).transpose()?;
    let dekf = variants_of(&[Algorithm::DEkf], params);
    let mut twins = Vec::new();
    for (what, path, ds) in [
        ("twin", &a.twin, &twin_ds),
        ("clairvoyant", &a.clairvoyant, &clair_ds),
    ] {
        if let (Some(path), Some(ds)) = (path, ds) {
            twins.push(dataset_twin_task(
                what,
                path,
                ds,
                &task,
                a.seed,
                dekf.clone(),
            )?);
        }
    }
    let mut sink = |s: &str| est.write_all(s.as_bytes());
    let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, Some(&mut sink))?;
    est.flush().map_err(|e| e.to_string())?;
    let rows = montecarlo::summarise(&task, &accs[0], Algorithm::DgccAkf.name(), a.seed)?;
    write_file(&a.out.join("runs.csv"), &report::runs_csv(&task, &accs[0]))?;
    write_file(&a.out.join("summary.csv"), &report::summary_csv(&rows))?;
    write_file(
        &a.out.join("rms3d.csv"),
        &report::rms3d_csv(&task, &accs[0]),
    )?;
    let mut written = vec!["estimates.csv", "runs.csv", "summary.csv", "rms3d.csv"];
    let cons = consistency::consistency_rows(&task, &accs[0]).map_err(|e| e.to_string())?;
    write_consistency(&a.out, &task.name, &cons, a.mc as usize)?;
    written.extend(["consistency.csv", "consistency.md"]);
    if !twins.is_empty() {
        let twin_accs = montecarlo::monte_carlo(&twins, &opts, None)?;
        let run_of = |i: usize| TwinRun {
            task: &twins[i],
            accs: &twin_accs[i],
        };
        let clair = (twins.len() > 1).then(|| run_of(1));
        let cost = faultcost::fault_cost_rows(&task, &accs[0], &run_of(0), clair.as_ref())
            .map_err(|e| e.to_string())?;
        let md = write_fault_cost(&a.out, &task.name, &cost, a.mc as usize)?;
        println!("{md}");
        written.extend(["fault_cost.csv", "fault_cost.md"]);
    }
    if task.periods.iter().any(|p| p.name == "first-200s") {
        // A replay in the paper's sense: its Tables 6 and 7 beside ours.
        let md = report::replay_md(&rows, a.mc as usize);
        write_file(&a.out.join("tables.md"), &md)?;
        println!("{md}");
    }
    println!(
        "dgcc: wrote {} to {} ({} runs, periods: {})",
        written.join(", "),
        a.out.display(),
        a.mc,
        task.periods
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// The name of a scenario's task: the scenario's name, with `-twin`
/// (fault-free twin) or `-clairvoyant` (faulty rows removed) appended.
pub fn task_name(sc: Scenario, twin: Twin) -> String {
    match twin {
        Twin::Faulted => sc.name().into(),
        Twin::NoFaults => format!("{}-twin", sc.name()),
        Twin::DropFaulty => format!("{}-clairvoyant", sc.name()),
    }
}

/// A simulated scenario as a Monte Carlo task (common random numbers: run
/// k is `simulate_on_truth(cfg, scenario, truth, seed, k)` for every
/// variant), named by [`task_name`]. A twin (`cfg.twin`) has the same
/// truth, noise and evaluation periods as its faulted scenario.
pub fn scenario_task<'a>(
    sc: Scenario,
    truth: &'a [crate::dataset::TruthRow],
    seed: u64,
    cfg: SimConfig,
    variants: Vec<Variant>,
) -> Result<Task<'a>, String> {
    let epochs = (truth.len() / trajectory::UAVS) as u32;
    let ds0 = simulate_on_truth(&cfg, sc, truth.to_vec(), seed, 0).map_err(|e| e.to_string())?;
    let grid = Grid::from_dataset(&ds0, 0, epochs.saturating_sub(1)).ok_or("no truth")?;
    // The turn and straight sets of each UAV after convergence (§11), beside
    // the scenario's periods; the truth is common to every run.
    let mut defs = ds0.meta.periods.clone();
    defs.extend(turns::turn_periods(
        truth,
        trajectory::UAVS,
        TURN_FROM_EPOCH,
    ));
    let periods = eval_periods(&defs, &grid);
    let cells = cells(&periods, grid.uavs);
    Ok(Task {
        name: task_name(sc, cfg.twin),
        grid,
        periods,
        cells,
        variants,
        make: Box::new(move |k| {
            let ds =
                simulate_on_truth(&cfg, sc, truth.to_vec(), seed, k).map_err(|e| e.to_string())?;
            let prep = Prepared::new(&ds, None).map_err(|e| e.to_string())?;
            let start = Start::from_dataset(&ds, &prep).map_err(|e| e.to_string())?;
            Ok((prep, start))
        }),
    })
}

/// First epoch of the turn evaluation: the end of Table 4's convergence (30 s).
pub const TURN_FROM_EPOCH: u32 = 300;

fn variants_of(algos: &[Algorithm], params: Params<f64>) -> Vec<Variant> {
    algos
        .iter()
        .map(|&algo| Variant {
            name: algo.name().into(),
            algo,
            params,
        })
        .collect()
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

fn threads_of(jobs: usize) -> usize {
    if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    }
}

/// The fault scenarios `dgcc reproduce` runs with their fault-free twin
/// and clairvoyant twin (§11): every fault family.
pub const FAULT_FAMILIES: &[Scenario] = &Scenario::FAULT_FAMILIES;

fn cmd_reproduce(a: &ReproduceArgs) -> Result<(), String> {
    if a.mc < 1 {
        return Err("--mc must be at least 1".into());
    }
    if a.epochs < 3500 {
        eprintln!(
            "dgcc: warning: --epochs {} ends before the concurrent-fault window [3000, 3500); periods are clipped",
            a.epochs
        );
    }
    let params = a.params.params(trajectory::RATE_HZ)?;
    make_dir(&a.out)?;
    let t0 = Instant::now();
    let truth =
        trajectory::generate(&RoutePlan::of(a.route), a.epochs).map_err(|e| e.to_string())?;
    let vis = visibility::scenarios(&truth, a.seed)
        .map(|v| visibility::report_md(&v, a.route.name()))
        .map_err(|e| e.to_string())?;
    write_file(&a.out.join("visibility.md"), &vis)?;
    let cfg = SimConfig {
        route: a.route,
        ..SimConfig::default()
    };
    // The scenarios first (Table 4's, then every fault family), then the
    // twins of each family: D-EKF on the fault-free and the clairvoyant data.
    // Exp. 1 runs every algorithm (the turn table compares dgcc-robust with
    // all eight), Exp. 2-4 Table 4's and dgcc-robust, the families all nine.
    let mut table4 = report::TABLE4_ALGOS.to_vec();
    table4.push(Algorithm::DgccRobust);
    let mut tasks = Vec::new();
    for sc in [
        Scenario::Exp1,
        Scenario::Exp2,
        Scenario::Exp3,
        Scenario::Exp4,
    ] {
        let algos: &[Algorithm] = if sc == Scenario::Exp1 {
            &Algorithm::EXTENDED
        } else {
            &table4
        };
        tasks.push(scenario_task(
            sc,
            &truth,
            a.seed,
            cfg,
            variants_of(algos, params),
        )?);
    }
    for &sc in FAULT_FAMILIES {
        tasks.push(scenario_task(
            sc,
            &truth,
            a.seed,
            cfg,
            variants_of(&Algorithm::EXTENDED, params),
        )?);
    }
    let scenarios = tasks.len();
    for &sc in FAULT_FAMILIES {
        for twin in [Twin::NoFaults, Twin::DropFaulty] {
            tasks.push(scenario_task(
                sc,
                &truth,
                a.seed,
                SimConfig { twin, ..cfg },
                variants_of(&[Algorithm::DEkf], params),
            )?);
        }
    }
    let opts = McOptions {
        runs: a.mc,
        jobs: a.jobs,
        progress: true,
    };
    let accs = montecarlo::monte_carlo(&tasks, &opts, None)?;
    let mc_s = t0.elapsed().as_secs_f64();
    let runs = a.mc as usize;
    let mut summaries: Vec<Vec<SummaryRow>> = Vec::new();
    let mut cons: Vec<Vec<ConsistencyRow>> = Vec::new();
    let (mut verdicts, mut turn_md) = (String::new(), String::new());
    let judged = [Algorithm::DgccAkf.name(), Algorithm::DgccRobust.name()];
    for (t, task) in tasks[..scenarios].iter().enumerate() {
        let rows = montecarlo::summarise(task, &accs[t], Algorithm::DgccAkf.name(), a.seed)?;
        let c = consistency::consistency_rows(task, &accs[t]).map_err(|e| e.to_string())?;
        let dir = a.out.join(&task.name);
        make_dir(&dir)?;
        write_file(&dir.join("runs.csv"), &report::runs_csv(task, &accs[t]))?;
        write_file(&dir.join("summary.csv"), &report::summary_csv(&rows))?;
        write_file(&dir.join("rms3d.csv"), &report::rms3d_csv(task, &accs[t]))?;
        write_consistency(&dir, &task.name, &c, runs)?;
        if t == 0 || t >= scenarios - FAULT_FAMILIES.len() {
            let v = verdict::cell_verdicts(task, &accs[t], &rows, &judged, None, a.seed);
            verdicts.push_str(&verdict::verdict_md(&task.name, &v, runs));
            verdicts.push('\n');
            let tr = turns::turn_rows(task, &accs[t]).map_err(|e| e.to_string())?;
            turn_md.push_str(&turns::turns_md(&task.name, &tr, runs));
            turn_md.push('\n');
        }
        summaries.push(rows);
        cons.push(c);
    }
    let mut costs: Vec<Vec<FaultCostRow>> = Vec::new();
    for (f, &sc) in FAULT_FAMILIES.iter().enumerate() {
        let t = scenarios - FAULT_FAMILIES.len() + f;
        let twin = |i: usize| TwinRun {
            task: &tasks[scenarios + 2 * f + i],
            accs: &accs[scenarios + 2 * f + i],
        };
        let rows = faultcost::fault_cost_rows(&tasks[t], &accs[t], &twin(0), Some(&twin(1)))
            .map_err(|e| format!("{}: {e}", sc.name()))?;
        write_fault_cost(&a.out.join(sc.name()), sc.name(), &rows, runs)?;
        costs.push(rows);
    }
    let per: Vec<(&str, &[SummaryRow])> = tasks
        .iter()
        .zip(&summaries)
        .map(|(t, r)| (t.name.as_str(), r.as_slice()))
        .collect();
    let t4 = report::table4_md(&per[..4], runs, a.epochs);
    let exp1f = per
        .iter()
        .find(|p| p.0 == Scenario::Exp1Faults.name())
        .ok_or("exp1-faults is not among the fault families")?;
    let t5 = report::table5_md(exp1f.1, runs, a.epochs);
    let families: Vec<faultcost::FamilyTable<'_>> = FAULT_FAMILIES
        .iter()
        .enumerate()
        .map(|(f, sc)| faultcost::FamilyTable {
            name: sc.name(),
            summary: &summaries[scenarios - FAULT_FAMILIES.len() + f],
            cost: &costs[f],
        })
        .collect();
    let faults = faultcost::faults_md(&families, runs, a.epochs);
    let cons_per: Vec<(&str, &[ConsistencyRow])> = tasks
        .iter()
        .zip(&cons)
        .map(|(t, r)| (t.name.as_str(), r.as_slice()))
        .collect();
    let cons_md = consistency::consistency_md(&cons_per, runs);
    let timing = timing_md(&tasks, &accs, mc_s, threads_of(a.jobs));
    write_file(&a.out.join("table4.md"), &t4)?;
    write_file(&a.out.join("table5.md"), &t5)?;
    write_file(&a.out.join("faults.md"), &faults)?;
    write_file(&a.out.join("consistency.md"), &cons_md)?;
    let verdicts = format!(
        "### Within 2 % of the best (§11)\n\nExp. 1 and every fault family; every cell but the turn sets.\n\n{verdicts}"
    );
    let turn_md = format!("### Turns and straight legs (§11)\n\n{turn_md}");
    write_file(&a.out.join("verdict.md"), &verdicts)?;
    write_file(&a.out.join("turns.md"), &turn_md)?;
    if !a.no_plots {
        crate::plots::reproduce_figures(
            &a.out,
            &tasks[..scenarios],
            &accs[..scenarios],
            &summaries,
        )?;
    }
    let wall = t0.elapsed().as_secs_f64();
    let timing = format!("{timing}\nTotal with statistics, files and figures: {wall:.1} s.\n");
    write_file(&a.out.join("timing.md"), &timing)?;
    println!("{t4}\n{t5}\n{faults}\n{cons_md}\n{verdicts}\n{turn_md}\n{vis}\n{timing}");
    println!("dgcc: wrote {}", a.out.display());
    Ok(())
}

/// The swept values of Fig. 9 (five values over 0.1-0.7).
pub const SWEEP_VALUES: [f64; 5] = [0.1, 0.25, 0.4, 0.55, 0.7];
/// The process-noise reading of spec §8: sigma_qp per epoch, m.
pub const SIGMA_QP_VALUES: [f64; 4] = [10.0, 3.0, 1.0, 0.3];
/// Swept parameter names.
pub const SWEEP_PARAMS: [&str; 5] = ["alpha", "gamma", "lambda_min", "eta", "sigma_qp"];

/// Sets the swept parameter `name` (one of [`SWEEP_PARAMS`]) to `v`; any
/// other name is an error, not a silent write to another field.
fn set_param(p: &mut Params<f64>, name: &str, v: f64) -> Result<(), String> {
    match name {
        "alpha" => p.alpha = v,
        "gamma" => p.gamma = v,
        "lambda_min" => p.lambda_min = v,
        "eta" => p.eta = v,
        "sigma_qp" => p.sigma_qp = v,
        _ => {
            return Err(format!(
                "unknown sweep parameter {name:?} (one of {})",
                SWEEP_PARAMS.join(", ")
            ));
        }
    }
    Ok(())
}

/// The sweep's variants: (parameter, value, variant).
pub fn sweep_variants() -> Vec<(&'static str, f64, Variant)> {
    let mut out = Vec::new();
    for name in SWEEP_PARAMS {
        let values: &[f64] = if name == "sigma_qp" {
            &SIGMA_QP_VALUES
        } else {
            &SWEEP_VALUES
        };
        for &v in values {
            let mut p = Params::<f64>::default();
            // SWEEP_PARAMS are exactly the names set_param knows.
            if set_param(&mut p, name, v).is_err() {
                continue;
            }
            out.push((
                name,
                v,
                Variant {
                    name: format!("dgcc-akf@{name}={v}"),
                    algo: Algorithm::DgccAkf,
                    params: p,
                },
            ));
        }
    }
    out
}

fn cmd_sweep(a: &SweepArgs) -> Result<(), String> {
    if a.mc < 1 {
        return Err("--mc must be at least 1".into());
    }
    make_dir(&a.out)?;
    let t0 = Instant::now();
    let truth =
        trajectory::generate(&RoutePlan::of(a.route), a.epochs).map_err(|e| e.to_string())?;
    let sv = sweep_variants();
    let task = scenario_task(
        Scenario::Exp1Faults,
        &truth,
        a.seed,
        SimConfig::default(),
        sv.iter().map(|s| s.2.clone()).collect(),
    )?;
    let opts = McOptions {
        runs: a.mc,
        jobs: a.jobs,
        progress: true,
    };
    let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, None)?;
    let accs = &accs[0];
    let periods = ["normal", "uu-fault", "ub-fault", "concurrent", "all"];
    let mut csv = String::from(
        "parameter,value,period,mean_m,p95_m,floor_share_uu,floor_share_ub,mean_lambda_uu,mean_lambda_ub\n",
    );
    let mut points: Vec<crate::plots::SweepPoint> = Vec::new();
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.6}")).unwrap_or_default();
    for (v, (pname, value, _)) in sv.iter().enumerate() {
        let series = accs[v].rms3d(&task.grid, Some(2));
        for period in periods {
            let Some(c) = task
                .cells
                .iter()
                .position(|c| c.uav == Some(2) && task.periods[c.period].name == period)
            else {
                continue;
            };
            let ps = crate::stats::period_stats(&series, &task.periods[task.cells[c].period].idx)
                .map_err(|e| e.to_string())?;
            let d = &accs[v].diag[c];
            csv.push_str(&format!(
                "{pname},{value},{period},{:.6},{:.6},{},{},{},{}\n",
                ps.mean,
                ps.p95,
                opt(d.floor_share(0)),
                opt(d.floor_share(1)),
                opt(d.mean_lambda(0)),
                opt(d.mean_lambda(1))
            ));
            points.push(crate::plots::SweepPoint {
                param: pname,
                value: *value,
                period,
                mean: ps.mean,
                floor_uu: d.floor_share(0),
                floor_ub: d.floor_share(1),
                lambda_uu: d.mean_lambda(0),
                lambda_ub: d.mean_lambda(1),
            });
        }
    }
    write_file(&a.out.join("sweep.csv"), &csv)?;
    let md = sweep_md(&points, a.mc, a.epochs);
    write_file(&a.out.join("sweep.md"), &md)?;
    if !a.no_plots {
        crate::plots::sweep_figure(&a.out, &points)?;
    }
    println!("{md}");
    println!(
        "dgcc: wrote {} in {:.1} s",
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn sweep_md(points: &[crate::plots::SweepPoint], mc: u32, epochs: u32) -> String {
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
        let m = |name: &str| {
            ps.iter()
                .find(|p| p.period == name)
                .map_or("-".into(), |p| format!("{:.2}", p.mean))
        };
        let all = ps.iter().find(|p| p.period == "all");
        s.push_str(&format!(
            "| {param} | {value} | {} | {} | {} | {} | {} | {} / {} | {} / {} |\n",
            m("normal"),
            m("uu-fault"),
            m("ub-fault"),
            m("concurrent"),
            m("all"),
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

    #[test]
    fn set_param_knows_the_swept_names_and_refuses_others() {
        for (i, name) in SWEEP_PARAMS.iter().enumerate() {
            let mut p = Params::<f64>::default();
            let v = 0.123 + i as f64;
            set_param(&mut p, name, v).unwrap();
            let got = [p.alpha, p.gamma, p.lambda_min, p.eta, p.sigma_qp];
            assert_eq!(got[i], v, "{name}");
            assert_eq!(got.iter().filter(|&&g| g == v).count(), 1, "{name}");
        }
        let mut p = Params::<f64>::default();
        let e = set_param(&mut p, "sigma_qpp", 2.0).unwrap_err();
        assert!(e.contains("unknown sweep parameter"), "{e}");
        assert_eq!(p, Params::default());
        assert_eq!(
            sweep_variants().len(),
            4 * SWEEP_VALUES.len() + SIGMA_QP_VALUES.len()
        );
    }

    #[test]
    fn algo_lists() {
        assert_eq!(parse_algos("all").unwrap().len(), 8);
        let ext = parse_algos("all,dgcc-robust").unwrap();
        assert_eq!(ext.len(), 9);
        assert_eq!(ext[8], Algorithm::DgccRobust);
        assert_eq!(
            parse_algos("dgcc-robust").unwrap(),
            vec![Algorithm::DgccRobust]
        );
        assert_eq!(
            parse_algos("dgcc-akf,S-EKF").unwrap(),
            vec![Algorithm::DgccAkf, Algorithm::SEkf]
        );
        assert!(parse_algos("kf").unwrap_err().contains("unknown algorithm"));
    }

    /// Monte Carlo is bit-identical with 1 and 2 threads.
    #[test]
    fn monte_carlo_is_deterministic_across_thread_counts() {
        let truth = trajectory::generate(&RoutePlan::paper(), 120).unwrap();
        let run = |jobs| {
            let task = scenario_task(
                Scenario::Exp3,
                &truth,
                9,
                SimConfig::default(),
                variants_of(
                    &[Algorithm::SEkf, Algorithm::DEkf, Algorithm::DgccAkf],
                    Params::default(),
                ),
            )
            .unwrap();
            let opts = McOptions {
                runs: 5,
                jobs,
                progress: false,
            };
            let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, None).unwrap();
            let rows = montecarlo::summarise(&task, &accs[0], "dgcc-akf", 9).unwrap();
            (
                report::summary_csv(&rows),
                report::runs_csv(&task, &accs[0]),
            )
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(a, b);
        assert!(a.0.lines().count() > 3);
    }
}
