//! Monte Carlo evaluation (spec §9): runs (task, run, variant) jobs in
//! parallel, folds each job's squared errors into bounded accumulators
//! (per (variant, UAV, epoch) sums for `RMS3D(t)`, per run and cell the
//! period RMS), in a fixed order, so the result does not depend on the
//! thread count; then the summary statistics of `summary.csv`. Every job
//! also leaves the NEES of each UAV's own position at every evaluation epoch
//! (spec §11), folded per cell into a [`NeesAcc`].
//!
//! A *cell* is a (UAV or pooled `all`, period) pair: every period that
//! applies to one UAV gives one cell; a period for every UAV gives one cell
//! per UAV plus the pooled cell (spec §9, Table 4's `uav = all`).

use std::fmt::Write as _;
use std::io::IsTerminal as _;
use std::time::{Duration, Instant};

use dgcc_core::{Algorithm, Params};
use rayon::prelude::*;

use crate::consistency::{NeesAcc, nees3};
use crate::dataset::{Dataset, Period, PeriodName};
use crate::engine::{self, Output, Prepared, Start};
use crate::sim::trajectory;
use crate::sim::{Scenario, SimConfig, Twin, simulate_on_truth};
use crate::stats::{self, BcaConfig, EffectLabel};
use crate::turns;

/// The epochs and truth the errors are evaluated on.
#[derive(Clone, Debug)]
pub struct Grid {
    /// UAV count.
    pub uavs: usize,
    /// Evaluation epochs, ascending.
    pub epochs: Vec<u32>,
    /// True positions, `[t * uavs + uav]`.
    pub truth: Vec<[f64; 3]>,
}

impl Grid {
    /// The truth epochs (with every UAV) in `[from, to]`; `None` without truth.
    pub fn from_dataset(ds: &Dataset, from: u32, to: u32) -> Option<Grid> {
        let truth = ds.truth.as_ref()?;
        let uavs = ds.meta.uavs;
        let mut epochs = Vec::new();
        let mut pos = Vec::new();
        let mut i = 0;
        while i < truth.len() {
            let e = truth[i].epoch;
            let mut j = i;
            let mut row = vec![None; uavs];
            while j < truth.len() && truth[j].epoch == e {
                if let Some(slot) = row.get_mut(truth[j].uav) {
                    *slot = Some(truth[j].state.pos);
                }
                j += 1;
            }
            if e >= from && e <= to && row.iter().all(Option::is_some) {
                epochs.push(e);
                pos.extend(row.into_iter().flatten());
            }
            i = j;
        }
        (!epochs.is_empty()).then_some(Grid {
            uavs,
            epochs,
            truth: pos,
        })
    }
}

/// An evaluation period on a [`Grid`].
#[derive(Clone, Debug, PartialEq)]
pub struct PeriodDef {
    /// Output name.
    pub name: PeriodName,
    /// `None`: every UAV.
    pub uav: Option<usize>,
    /// Indices into [`Grid::epochs`].
    pub idx: Vec<usize>,
}

/// The dataset's periods on `grid`, plus `all` (every epoch, every UAV)
/// and, for a dataset with fault windows ([`PeriodName::is_fault_window`]),
/// `normal` (their complement for the
/// faulted UAV) when the dataset does not name them. Empty periods are left out.
pub fn eval_periods(periods: &[Period], grid: &Grid) -> Vec<PeriodDef> {
    let inside = |p: &Period, e: u32| p.epochs.iter().any(|w| e >= w[0] && e < w[1]);
    let mut out: Vec<PeriodDef> = periods
        .iter()
        .map(|p| PeriodDef {
            name: p.name.clone(),
            uav: p.uav,
            idx: (0..grid.epochs.len())
                .filter(|&t| inside(p, grid.epochs[t]))
                .collect(),
        })
        .filter(|p| !p.idx.is_empty() && p.uav.is_none_or(|u| u < grid.uavs))
        .collect();
    if !periods.iter().any(|p| p.name == PeriodName::Normal) {
        let faults: Vec<&Period> = periods
            .iter()
            .filter(|p| p.name.is_fault_window())
            .collect();
        let mut uavs: Vec<Option<usize>> = faults.iter().map(|p| p.uav).collect();
        uavs.dedup();
        for uav in uavs {
            let idx: Vec<usize> = (0..grid.epochs.len())
                .filter(|&t| {
                    !faults
                        .iter()
                        .any(|p| p.uav == uav && inside(p, grid.epochs[t]))
                })
                .collect();
            if !idx.is_empty() {
                out.push(PeriodDef {
                    name: PeriodName::Normal,
                    uav,
                    idx,
                });
            }
        }
    }
    if !out.iter().any(|p| p.name == PeriodName::All) {
        out.push(PeriodDef {
            name: PeriodName::All,
            uav: None,
            idx: (0..grid.epochs.len()).collect(),
        });
    }
    out
}

/// A (UAV or pooled, period) pair of the summary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cell {
    /// `None`: pooled over every UAV (`uav = all`).
    pub uav: Option<usize>,
    /// Index into the periods.
    pub period: usize,
}

/// The cells of `periods` in output order: per period, the UAVs ascending,
/// then the pooled cell of an all-UAV period.
pub fn cells(periods: &[PeriodDef], uavs: usize) -> Vec<Cell> {
    let mut out = Vec::new();
    for (p, def) in periods.iter().enumerate() {
        match def.uav {
            Some(u) => out.push(Cell {
                uav: Some(u),
                period: p,
            }),
            None => {
                out.extend((0..uavs).map(|u| Cell {
                    uav: Some(u),
                    period: p,
                }));
                out.push(Cell {
                    uav: None,
                    period: p,
                });
            }
        }
    }
    out
}

/// One group's adaptive account at one (epoch, UAV).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct GroupDiag {
    present: bool,
    floored: bool,
    lambda: Option<f64>,
}

/// What one (run, variant) job leaves.
#[derive(Debug)]
pub struct RunResult {
    /// Squared 3-D position errors, `[t * uavs + uav]`, m^2.
    pub sq: Vec<f64>,
    /// Squared horizontal (east, north) position errors, same layout, m^2.
    pub sq_h: Vec<f64>,
    /// NEES of the own position (NaN: undefined), `[t * uavs + uav]`.
    pub nees: Vec<f64>,
    diag: Vec<[GroupDiag; 2]>,
    /// UAV-epochs processed.
    pub uav_epochs: usize,
    /// Wall time of the job (one thread).
    pub elapsed: Duration,
    /// `estimates.csv` rows, when asked for.
    pub csv: Option<String>,
    /// Engine counts.
    pub counts: engine::RunCounts,
}

/// Writes `x` with 9 significant digits (docs/formats.md's lambda format).
pub fn sig9(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor() as i32;
    let decimals = 8 - mag;
    if (0..=20).contains(&decimals) {
        format!("{x:.*}", decimals as usize)
    } else {
        format!("{x:.8e}")
    }
}

/// The header of `estimates.csv` (docs/formats.md).
pub const ESTIMATES_HEADER: &str = "algo,run,epoch,t_s,uav,e_m,n_m,u_m,ve_mps,vn_mps,vu_mps,pos_std_m,sigma_ub_m,sigma_uu_m,lambda_ub,lambda_uu,cov_ee_m2,cov_en_m2,cov_eu_m2,cov_nn_m2,cov_nu_m2,cov_uu_m2";

/// The six `cov_*_m2` fields of `estimates.csv` (with their leading
/// commas), 9 significant digits each, so that small variances keep their
/// precision and the NEES can be recomputed from the file.
pub fn cov_fields(cov: &[f64; 6]) -> String {
    let mut s = String::with_capacity(6 * 16);
    for v in cov {
        s.push(',');
        s.push_str(&sig9(*v));
    }
    s
}

/// The `estimates.csv` header: [`ESTIMATES_HEADER`], plus `sigma_alt_m`
/// when the height aid is on.
pub fn estimates_header(height: bool) -> String {
    let mut h = String::from(ESTIMATES_HEADER);
    if height {
        h.push_str(",sigma_alt_m");
    }
    h
}

fn estimate_line(s: &mut String, name: &str, run: u32, prep: &Prepared, o: &Output) {
    let ep = &prep.epochs[o.index];
    let k = &o.estimate.state;
    let opt6 = |g: Option<f64>| g.map(|v| format!("{v:.6}")).unwrap_or_default();
    let lam = |g: Option<f64>| g.map(sig9).unwrap_or_default();
    let _ = writeln!(
        s,
        "{name},{run},{},{:.6},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{}{}",
        ep.epoch,
        ep.t_s,
        o.uav,
        k.pos[0],
        k.pos[1],
        k.pos[2],
        k.vel[0],
        k.vel[1],
        k.vel[2],
        o.estimate.pos_std_m,
        opt6(o.ub.map(|g| g.sigma_m)),
        opt6(o.uu.map(|g| g.sigma_m)),
        lam(o.ub.and_then(|g| g.lambda)),
        lam(o.uu.and_then(|g| g.lambda)),
        cov_fields(&o.estimate.pos_cov_m2),
    );
    if prep.height_on() {
        // The std the height row used; empty when it had none or dropped it.
        let sigma = o.height.filter(|h| h.dropped.is_none()).map(|h| h.sigma_m);
        s.pop();
        let _ = writeln!(s, ",{}", opt6(sigma));
    }
}

/// Runs one job: `algo` with `params` over `prep` from `start`; squared
/// errors and NEES on `grid` when given (an evaluation epoch without a
/// processed epoch of its own holds the last estimate and covariance before
/// it), `estimates.csv` rows when `csv` is set.
pub fn run_job(
    prep: &Prepared,
    start: &Start,
    grid: Option<&Grid>,
    algo: Algorithm,
    mode: engine::Mode,
    name: &str,
    params: &Params<f64>,
    run: u32,
    csv: bool,
) -> Result<RunResult, engine::EngineError> {
    let t0 = Instant::now();
    let u = prep.uavs;
    type Held = Option<([f64; 3], [f64; 6])>;
    let mut pos: Vec<Held> = vec![None; prep.epochs.len() * u];
    let mut dg: Vec<[GroupDiag; 2]> = vec![Default::default(); prep.epochs.len() * u];
    let mut text = csv.then(String::new);
    let counts = engine::run_mode(prep, algo, mode, params, start, &mut |o| {
        let s = o.index * u + o.uav;
        pos[s] = Some((o.estimate.state.pos, o.estimate.pos_cov_m2));
        let g = |r: Option<dgcc_core::GroupReport<f64>>| GroupDiag {
            present: r.is_some(),
            floored: r.is_some_and(|r| r.floored),
            lambda: r.and_then(|r| r.lambda),
        };
        dg[s] = [g(o.uu), g(o.ub)];
        if let Some(t) = text.as_mut() {
            estimate_line(t, name, run, prep, o);
        }
    })?;
    let (mut sq, mut sq_h, mut nees, mut diag) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    if let Some(grid) = grid {
        sq.reserve(grid.epochs.len() * u);
        sq_h.reserve(grid.epochs.len() * u);
        nees.reserve(grid.epochs.len() * u);
        diag.reserve(grid.epochs.len() * u);
        let mut e = 0usize;
        let mut held: Vec<Held> = vec![None; u];
        for (t, &epoch) in grid.epochs.iter().enumerate() {
            let mut exact = false;
            while e < prep.epochs.len() && prep.epochs[e].epoch <= epoch {
                for i in 0..u {
                    if let Some(p) = pos[e * u + i] {
                        held[i] = Some(p);
                    }
                }
                exact = prep.epochs[e].epoch == epoch;
                e += 1;
            }
            for i in 0..u {
                let truth = grid.truth[t * u + i];
                let err = held[i].map(|(p, _)| [0, 1, 2].map(|a| p[a] - truth[a]));
                sq.push(err.map_or(f64::NAN, |d| d.iter().map(|x| x * x).sum()));
                sq_h.push(err.map_or(f64::NAN, |d| d[0] * d[0] + d[1] * d[1]));
                nees.push(match (err, held[i]) {
                    (Some(d), Some((_, cov))) => nees3(d, cov),
                    _ => f64::NAN,
                });
                diag.push(if exact {
                    dg[(e - 1) * u + i]
                } else {
                    Default::default()
                });
            }
        }
    }
    Ok(RunResult {
        sq,
        sq_h,
        nees,
        diag,
        uav_epochs: counts.epochs * u,
        elapsed: t0.elapsed(),
        csv: text,
        counts,
    })
}

/// Adaptive account of one cell over all runs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CellDiag {
    /// UAV-epochs with a U-U / U-B group.
    pub groups: [u64; 2],
    /// ... of them with the variance at its floor.
    pub floored: [u64; 2],
    /// Sum and count of lambda.
    pub lambda_sum: [f64; 2],
    /// Count of lambda values.
    pub lambda_n: [u64; 2],
}

impl CellDiag {
    /// Share of the group's UAV-epochs at the floor (`g` 0: U-U, 1: U-B).
    pub fn floor_share(&self, g: usize) -> Option<f64> {
        (self.groups[g] > 0).then(|| self.floored[g] as f64 / self.groups[g] as f64)
    }
    /// Mean lambda of the group.
    pub fn mean_lambda(&self, g: usize) -> Option<f64> {
        (self.lambda_n[g] > 0).then(|| self.lambda_sum[g] / self.lambda_n[g] as f64)
    }
}

/// Everything kept of one variant over all runs (bounded: no estimates).
#[derive(Clone, Debug)]
pub struct Acc {
    /// Runs folded in.
    pub runs: usize,
    /// Sum over runs of the squared errors, `[t * uavs + uav]`.
    pub sum_sq: Vec<f64>,
    /// Sum over runs of the squared horizontal errors, same layout.
    pub sum_sq_h: Vec<f64>,
    /// Per cell, per run, the period RMS (m).
    pub per_run: Vec<Vec<f64>>,
    /// Per cell, the adaptive account.
    pub diag: Vec<CellDiag>,
    /// Per cell, the NEES account (spec §11).
    pub nees: Vec<NeesAcc>,
    /// Total job time.
    pub elapsed: Duration,
    /// Total UAV-epochs.
    pub uav_epochs: usize,
    /// Skipped updates and failed fusions over all runs.
    pub counts: engine::RunCounts,
}

impl Acc {
    /// Empty accumulator for `grid` and `cells`.
    pub fn new(grid: &Grid, cells: &[Cell]) -> Acc {
        Acc {
            runs: 0,
            sum_sq: vec![0.0; grid.epochs.len() * grid.uavs],
            sum_sq_h: vec![0.0; grid.epochs.len() * grid.uavs],
            per_run: vec![Vec::new(); cells.len()],
            diag: vec![CellDiag::default(); cells.len()],
            nees: vec![NeesAcc::default(); cells.len()],
            elapsed: Duration::ZERO,
            uav_epochs: 0,
            counts: Default::default(),
        }
    }

    /// Folds one run in.
    pub fn add(&mut self, r: &RunResult, grid: &Grid, periods: &[PeriodDef], cells: &[Cell]) {
        let u = grid.uavs;
        for (a, v) in self.sum_sq.iter_mut().zip(&r.sq) {
            *a += v;
        }
        for (a, v) in self.sum_sq_h.iter_mut().zip(&r.sq_h) {
            *a += v;
        }
        for (c, cell) in cells.iter().enumerate() {
            let idx = &periods[cell.period].idx;
            let uavs: Vec<usize> = match cell.uav {
                Some(i) => vec![i],
                None => (0..u).collect(),
            };
            let mut s = 0.0;
            let d = &mut self.diag[c];
            let n = &mut self.nees[c];
            for &t in idx {
                for &i in &uavs {
                    s += r.sq[t * u + i];
                    n.add(r.nees[t * u + i]);
                    for (g, gd) in r.diag[t * u + i].iter().enumerate() {
                        if gd.present {
                            d.groups[g] += 1;
                            d.floored[g] += u64::from(gd.floored);
                        }
                        if let Some(l) = gd.lambda {
                            d.lambda_sum[g] += l;
                            d.lambda_n[g] += 1;
                        }
                    }
                }
            }
            self.per_run[c].push((s / (idx.len() * uavs.len()) as f64).sqrt());
        }
        self.runs += 1;
        self.elapsed += r.elapsed;
        self.uav_epochs += r.uav_epochs;
        self.counts.epochs += r.counts.epochs;
        self.counts.skipped_updates += r.counts.skipped_updates;
        self.counts.failed_fusions += r.counts.failed_fusions;
    }

    /// `RMS3D(t)` of one UAV (or pooled over all with `None`), m.
    pub fn rms3d(&self, grid: &Grid, uav: Option<usize>) -> Vec<f64> {
        let u = grid.uavs;
        (0..grid.epochs.len())
            .map(|t| {
                let (s, n) = match uav {
                    Some(i) => (self.sum_sq[t * u + i], 1),
                    None => (self.sum_sq[t * u..(t + 1) * u].iter().sum(), u),
                };
                (s / (self.runs * n) as f64).sqrt()
            })
            .collect()
    }
}

/// One candidate of a task (a "variant" in the reports): an algorithm with
/// its parameters, under a name. (Not `dgcc_core::Variant`, the ablation
/// row of the paper's §7.)
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Output name (`dgcc-akf`, or e.g. `dgcc-akf@alpha=0.1` in a sweep).
    pub name: String,
    /// The algorithm.
    pub algo: Algorithm,
    /// Its parameters.
    pub params: Params<f64>,
    /// Global- or local-state mode.
    pub mode: engine::Mode,
}

/// A dataset source of a Monte Carlo (one scenario).
pub type MakeRun<'a> = dyn Fn(u32) -> Result<(Prepared, Start), crate::Error> + Sync + 'a;

/// One scenario of a Monte Carlo: how to build run k, where to evaluate it,
/// and which variants to run.
pub struct Task<'a> {
    /// Name (the scenario).
    pub name: String,
    /// Evaluation grid.
    pub grid: Grid,
    /// Evaluation periods.
    pub periods: Vec<PeriodDef>,
    /// Summary cells.
    pub cells: Vec<Cell>,
    /// Variants to run on every run.
    pub variants: Vec<Candidate>,
    /// Builds run k (run 0 first).
    pub make: Box<MakeRun<'a>>,
}

impl std::fmt::Debug for Task<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Task").field("name", &self.name).finish()
    }
}

/// Where [`monte_carlo`] hands each job's `estimates.csv` rows.
pub type CsvSink<'a> = dyn FnMut(&str) -> std::io::Result<()> + 'a;

/// Options of [`monte_carlo`].
#[derive(Clone, Copy, Debug)]
pub struct McOptions {
    /// Runs per task.
    pub runs: u32,
    /// Worker threads (0: rayon's default).
    pub jobs: usize,
    /// Report progress on stderr: an indicatif bar when stderr is a
    /// terminal, else one [`progress_line`] per finished task.
    pub progress: bool,
}

/// The line printed to stderr (when it is not a terminal) as task
/// `index` of `of` (1-based) finishes: what ran and how long it took.
pub fn progress_line(
    index: usize,
    of: usize,
    task: &str,
    variants: usize,
    runs: u32,
    elapsed: Duration,
) -> String {
    format!(
        "dgcc: [{index}/{of}] {task}: {variants} variant{} x {runs} run{} done in {:.1} s",
        if variants == 1 { "" } else { "s" },
        if runs == 1 { "" } else { "s" },
        elapsed.as_secs_f64()
    )
}

/// Runs every (task, run, variant) job, `jobs` in parallel, task after task
/// (so that each finishes before the next begins), and folds them in
/// (task, run, variant) order: bit-identical whatever `jobs`. `csv_sink`
/// receives each job's `estimates.csv` rows in that order when given.
pub fn monte_carlo(
    tasks: &[Task<'_>],
    opts: &McOptions,
    mut csv_sink: Option<&mut CsvSink<'_>>,
) -> Result<Vec<Vec<Acc>>, crate::Error> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .build()
        .map_err(|e| crate::Error::Invalid(format!("thread pool: {e}")))?;
    let mut accs: Vec<Vec<Acc>> = tasks
        .iter()
        .map(|t| {
            t.variants
                .iter()
                .map(|_| Acc::new(&t.grid, &t.cells))
                .collect()
        })
        .collect();
    let total: u64 = tasks
        .iter()
        .map(|t| t.variants.len() as u64 * u64::from(opts.runs))
        .sum();
    let terminal = std::io::stderr().is_terminal();
    let bar = if opts.progress && terminal {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} jobs, eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let lines = opts.progress && !terminal;
    let threads = pool.current_num_threads().max(1);
    let chunk = (2 * threads as u32).max(4);
    let want_csv = csv_sink.is_some();
    for (t, task) in tasks.iter().enumerate() {
        let t0 = Instant::now();
        let mut r0 = 0;
        while r0 < opts.runs {
            let r1 = (r0 + chunk).min(opts.runs);
            let datasets: Vec<Result<(Prepared, Start), crate::Error>> =
                pool.install(|| (r0..r1).into_par_iter().map(|r| (task.make)(r)).collect());
            let datasets: Vec<(Prepared, Start)> =
                datasets.into_iter().collect::<Result<_, _>>()?;
            let jobs: Vec<(u32, usize)> = (r0..r1)
                .flat_map(|r| (0..task.variants.len()).map(move |v| (r, v)))
                .collect();
            let results: Vec<Result<RunResult, String>> = pool.install(|| {
                jobs.par_iter()
                    .map(|&(run, v)| {
                        let var = &task.variants[v];
                        let (prep, start) = &datasets[(run - r0) as usize];
                        let out = run_job(
                            prep,
                            start,
                            Some(&task.grid),
                            var.algo,
                            var.mode,
                            &var.name,
                            &var.params,
                            run,
                            want_csv,
                        )
                        .map_err(|e| format!("{} run {run} {}: {e}", task.name, var.name));
                        bar.inc(1);
                        out
                    })
                    .collect()
            });
            for (&(_, v), res) in jobs.iter().zip(results) {
                let res = res?;
                if let (Some(sink), Some(text)) = (csv_sink.as_mut(), res.csv.as_deref()) {
                    sink(text).map_err(|e| format!("writing estimates: {e}"))?;
                }
                accs[t][v].add(&res, &task.grid, &task.periods, &task.cells);
            }
            r0 = r1;
        }
        if lines {
            eprintln!(
                "{}",
                progress_line(
                    t + 1,
                    tasks.len(),
                    &task.name,
                    task.variants.len(),
                    opts.runs,
                    t0.elapsed()
                )
            );
        }
    }
    bar.finish_and_clear();
    Ok(accs)
}

/// One `summary.csv` row.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    /// Candidate name.
    pub algo: String,
    /// `None`: `all`.
    pub uav: Option<usize>,
    /// Period name.
    pub period: PeriodName,
    /// Mean of `RMS3D(t)` over the period, m.
    pub mean: f64,
    /// P95 of `RMS3D(t)` over the period, m.
    pub p95: f64,
    /// BCa CI95 of the mean per-run RMS, m (needs >= 2 runs).
    pub ci95: Option<(f64, f64)>,
    /// Against the reference (DGCC-AKF): `d_z`, label, `p_Holm`, `*`, `+`.
    pub cmp: Option<CmpMark>,
}

/// The comparison part of a summary row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CmpMark {
    /// Cohen's d_z of baseline - reference.
    pub dz: f64,
    /// Its label.
    pub effect: EffectLabel,
    /// Holm-adjusted p-value.
    pub p_holm: f64,
    /// `p_holm < 0.01`.
    pub significant: bool,
    /// `mean(d) < 0`.
    pub better: bool,
}

impl CmpMark {
    /// The cell label: `large *+` etc.
    pub fn label(&self) -> String {
        let mut s = self.effect.as_str().to_string();
        if self.significant {
            s.push_str(" *");
        }
        if self.better {
            s.push('+');
        }
        s
    }
}

fn fnv(parts: &[&str]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain([0xff]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// The summary rows of one task: per cell, per variant (in variant order);
/// comparisons of every other variant against the variant named
/// `reference` (Holm over them within the cell).
pub fn summarise(
    task: &Task<'_>,
    accs: &[Acc],
    reference: &str,
    seed: u64,
) -> Result<Vec<SummaryRow>, crate::Error> {
    let mut rows = Vec::new();
    let ref_idx = task.variants.iter().position(|v| v.name == reference);
    for (c, cell) in task.cells.iter().enumerate() {
        let period = &task.periods[cell.period];
        let uav_s = cell.uav.map_or("all".to_string(), |u| u.to_string());
        // Comparisons first, for the Holm family.
        let mut cmps: Vec<Option<stats::Comparison>> = vec![None; accs.len()];
        if let Some(r) = ref_idx {
            for (v, acc) in accs.iter().enumerate() {
                if v != r {
                    cmps[v] = stats::compare(&acc.per_run[c], &accs[r].per_run[c]).ok();
                }
            }
        }
        // The paper's algorithms form one Holm family; an extension (e.g.
        // dgcc-robust) is a family of its own, so that adding it leaves the
        // paper's marks unchanged.
        let paper = |v: usize| Algorithm::ALL.contains(&task.variants[v].algo);
        let mut marks: Vec<Option<CmpMark>> = vec![None; accs.len()];
        let mut families: Vec<Vec<(usize, stats::Comparison)>> = vec![
            cmps.iter()
                .enumerate()
                .filter_map(|(v, c)| c.filter(|_| paper(v)).map(|c| (v, c)))
                .collect(),
        ];
        families.extend(
            cmps.iter()
                .enumerate()
                .filter_map(|(v, c)| c.filter(|_| !paper(v)).map(|c| vec![(v, c)])),
        );
        for family in families.iter().filter(|f| !f.is_empty()) {
            let fam: Vec<stats::Comparison> = family.iter().map(|f| f.1).collect();
            let holm = stats::holm_family(&fam)?;
            for ((v, cmp), h) in family.iter().zip(holm) {
                marks[*v] = Some(CmpMark {
                    dz: cmp.d_z,
                    effect: cmp.effect,
                    p_holm: h.p_holm,
                    significant: h.significant,
                    better: cmp.better_than_reference,
                });
            }
        }
        for (v, acc) in accs.iter().enumerate() {
            let series = acc.rms3d(&task.grid, cell.uav);
            let ps = stats::period_stats(&series, &period.idx)
                .map_err(|e| format!("{} {} {}: {e}", task.variants[v].name, uav_s, period.name))?;
            let runs = &acc.per_run[c];
            let cfg = BcaConfig {
                seed: seed
                    ^ fnv(&[
                        &task.name,
                        &task.variants[v].name,
                        &uav_s,
                        period.name.as_str(),
                    ]),
                ..BcaConfig::default()
            };
            let ci95 = (runs.len() >= 2)
                .then(|| stats::bca_ci_mean(runs, &cfg).ok())
                .flatten()
                .map(|iv| (iv.lo, iv.hi));
            rows.push(SummaryRow {
                algo: task.variants[v].name.clone(),
                uav: cell.uav,
                period: period.name.clone(),
                mean: ps.mean,
                p95: ps.p95,
                ci95,
                cmp: marks[v],
            });
        }
    }
    Ok(rows)
}

// ------------------------------------------------ tasks of the simulated scenarios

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
    variants: Vec<Candidate>,
) -> Result<Task<'a>, crate::Error> {
    let epochs = (truth.len() / trajectory::UAVS) as u32;
    let ds0 = simulate_on_truth(&cfg, sc, truth.to_vec(), seed, 0)?;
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
            let ds = simulate_on_truth(&cfg, sc, truth.to_vec(), seed, k)?;
            let prep = Prepared::new(&ds, None)?;
            let start = Start::from_dataset(&ds, &prep)?;
            Ok((prep, start))
        }),
    })
}

/// First epoch of the turn evaluation: the end of Table 4's convergence (30 s).
pub const TURN_FROM_EPOCH: u32 = 300;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_line_says_what_ran_and_how_long() {
        assert_eq!(
            progress_line(5, 7, "exp1-faults", 8, 100, Duration::from_millis(52_349)),
            "dgcc: [5/7] exp1-faults: 8 variants x 100 runs done in 52.3 s"
        );
        assert_eq!(
            progress_line(1, 1, "exp1-faults (twin)", 1, 1, Duration::from_millis(40)),
            "dgcc: [1/1] exp1-faults (twin): 1 variant x 1 run done in 0.0 s"
        );
    }

    #[test]
    fn covariance_fields_keep_nine_significant_digits() {
        assert_eq!(
            cov_fields(&[4.0, 0.5, -0.0123456789, 2.25e-7, 0.0, 1234.56789]),
            ",4.00000000,0.500000000,-0.0123456789,0.000000225000000,0,1234.56789"
        );
    }

    #[test]
    fn sig9_has_nine_significant_digits() {
        assert_eq!(sig9(0.671234567891), "0.671234568");
        assert_eq!(sig9(1.0), "1.00000000");
        assert_eq!(sig9(0.5), "0.500000000");
        assert_eq!(sig9(12.5), "12.5000000");
    }
}
