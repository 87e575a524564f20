//! The `dgcc` command: `simulate`, `run`, `reproduce`, `sweep` and `import`, one
//! module each with its arguments (`swarm` and `fixtures` live in
//! [`crate::swarm`] and [`crate::fixtures`]); here the command line, the
//! shared parameter flags and the helpers every command uses.
//!
//! Every failure is a one-line message (`dgcc: error: ...`, printed by the
//! binary) and a non-zero exit; nothing here panics on input.

mod import;
mod reproduce;
mod run;
mod simulate;
mod sweep;
#[cfg(test)]
mod tests;

pub use import::ImportArgs;
pub use reproduce::{FAULT_FAMILIES, ReproduceArgs};
pub use run::RunArgs;
pub use simulate::SimulateArgs;
pub use sweep::{SIGMA_QP_VALUES, SWEEP_PARAMS, SWEEP_VALUES, SweepArgs, sweep_variants};

use import::cmd_import;
use reproduce::cmd_reproduce;
use run::cmd_run;
use simulate::cmd_simulate;
use sweep::cmd_sweep;

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Parser, Subcommand};
use dgcc_core::{Algorithm, Params};

use crate::Error;
use crate::consistency::{self, ConsistencyRow};
use crate::dataset::{Dataset, read_dataset, write_dataset};
use crate::dataset::{Meta, Period, PeriodName};
use crate::engine::{Mode, Prepared, Start, TimeTags};
use crate::faultcost::{self, FaultCostRow, TwinRun};
use crate::montecarlo::{
    self, Candidate, Grid, McOptions, SummaryRow, Task, cells, eval_periods, scenario_task,
};
use crate::report::{self, sweep_md, timing_md};
use crate::sim::replay::redraw_all;
use crate::sim::trajectory::{self, Route, RoutePlan};
use crate::sim::visibility::{self, Visibility};
use crate::sim::{Scenario, SimConfig, Twin, simulate_with};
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
    /// A recorded, asynchronous range log (tag ids, one range per line) to
    /// a dataset: one row per epoch and link (docs/import.md).
    Import(ImportArgs),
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
    /// Height aid (`--height`): std of the height sensor's offset at its
    /// first observation, m (0 with `--height-bias-rw 0`: no offset, e.g. a
    /// laser altimeter).
    #[arg(long, default_value_t = Params::<f64>::default().height.bias_std0_m)]
    pub height_bias_std0: f64,
    /// Height aid: random walk of the sensor's offset, m per sqrt(s).
    #[arg(long, default_value_t = Params::<f64>::default().height.bias_rw)]
    pub height_bias_rw: f64,
    /// Ranges taken more than this from their epoch (|t_meas_s - t_s|) are dropped, s.
    #[arg(long, default_value_t = Params::<f64>::default().max_time_offset_s)]
    pub max_time_offset_s: f64,
}

impl ParamArgs {
    /// The parameters at `rate_hz`, validated.
    pub fn params(&self, rate_hz: f64) -> Result<Params<f64>, Error> {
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
            max_time_offset_s: self.max_time_offset_s,
            robust: Default::default(),
            height: dgcc_core::HeightParams {
                bias_std0_m: self.height_bias_std0,
                bias_rw: self.height_bias_rw,
            },
            local: Default::default(),
        };
        p.validate().map_err(|e| {
            format!("invalid filter parameters: {e:?} (see dgcc run --help for the ranges)")
        })?;
        Ok(p)
    }
}

/// Runs the parsed command.
pub fn execute(cli: Cli) -> Result<(), Error> {
    match cli.command {
        Command::Simulate(a) => cmd_simulate(&a),
        Command::Run(a) => cmd_run(&a),
        Command::Reproduce(a) => cmd_reproduce(&a),
        Command::Sweep(a) => cmd_sweep(&a),
        Command::Swarm(a) => Ok(crate::swarm::run_cli(&a)?),
        Command::Fixtures(a) => Ok(crate::fixtures::run_cli(&a)?),
        Command::Import(a) => cmd_import(&a),
    }
}

pub(super) fn write_file(path: &Path, text: &str) -> Result<(), Error> {
    fs::write(path, text).map_err(|e| Error::io(path, e))
}

pub(super) fn make_dir(path: &Path) -> Result<(), Error> {
    fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}

pub(super) fn scenario(name: &str) -> Result<Scenario, Error> {
    Ok(Scenario::from_name(name)?)
}

/// Parses `--algo`: names separated by commas, where `all` stands for the
/// paper's eight (`all,dgcc-robust` adds the robust filter).
pub fn parse_algos(s: &str) -> Result<Vec<Algorithm>, Error> {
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

pub(super) fn variants_of(algos: &[Algorithm], params: Params<f64>) -> Vec<Candidate> {
    variants_in(algos, params, Mode::Global)
}

/// [`variants_of`] in the given mode (`dgcc run --mode`).
pub(super) fn variants_in(algos: &[Algorithm], params: Params<f64>, mode: Mode) -> Vec<Candidate> {
    algos
        .iter()
        .map(|&algo| Candidate {
            name: algo.name().into(),
            algo,
            params,
            mode,
        })
        .collect()
}

pub(super) fn threads_of(jobs: usize) -> usize {
    if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    }
}

/// Writes `consistency.csv` and `consistency.md` of one task into `dir`.
fn write_consistency(
    dir: &Path,
    name: &str,
    rows: &[ConsistencyRow],
    runs: usize,
) -> Result<String, Error> {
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
) -> Result<String, Error> {
    write_file(
        &dir.join("fault_cost.csv"),
        &faultcost::fault_cost_csv(rows),
    )?;
    let md = faultcost::fault_cost_md(family, rows, runs);
    write_file(&dir.join("fault_cost.md"), &md)?;
    Ok(md)
}
