//! `dgcc sweep`: the sensitivity of DGCC-AKF to its parameters (Fig. 9).

use super::*;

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

/// The swept values of Fig. 9 (five values over 0.1-0.7).
pub const SWEEP_VALUES: [f64; 5] = [0.1, 0.25, 0.4, 0.55, 0.7];

/// The process-noise reading of spec §8: sigma_qp per epoch, m.
pub const SIGMA_QP_VALUES: [f64; 4] = [10.0, 3.0, 1.0, 0.3];

/// Swept parameter names.
pub const SWEEP_PARAMS: [&str; 5] = ["alpha", "gamma", "lambda_min", "eta", "sigma_qp"];

/// Sets the swept parameter `name` (one of [`SWEEP_PARAMS`]) to `v`; any
/// other name is an error, not a silent write to another field.
pub(super) fn set_param(p: &mut Params<f64>, name: &str, v: f64) -> Result<(), Error> {
    match name {
        "alpha" => p.alpha = v,
        "gamma" => p.gamma = v,
        "lambda_min" => p.lambda_min = v,
        "eta" => p.eta = v,
        "sigma_qp" => p.sigma_qp = v,
        _ => {
            return Err(Error::Invalid(format!(
                "unknown sweep parameter {name:?} (one of {})",
                SWEEP_PARAMS.join(", ")
            )));
        }
    }
    Ok(())
}

/// The sweep's variants: (parameter, value, variant).
pub fn sweep_variants() -> Vec<(&'static str, f64, Candidate)> {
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
                Candidate {
                    name: format!("dgcc-akf@{name}={v}"),
                    algo: Algorithm::DgccAkf,
                    params: p,
                    mode: Default::default(),
                },
            ));
        }
    }
    out
}

pub(super) fn cmd_sweep(a: &SweepArgs) -> Result<(), Error> {
    if a.mc < 1 {
        return Err("--mc must be at least 1".into());
    }
    make_dir(&a.out)?;
    let t0 = Instant::now();
    let truth = trajectory::generate(&RoutePlan::of(a.route), a.epochs)?;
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
    let periods = [
        PeriodName::Normal,
        PeriodName::UuFault,
        PeriodName::UbFault,
        PeriodName::Concurrent,
        PeriodName::All,
    ];
    let mut csv = String::from(
        "parameter,value,period,mean_m,p95_m,floor_share_uu,floor_share_ub,mean_lambda_uu,mean_lambda_ub\n",
    );
    let mut points: Vec<crate::plots::SweepPoint> = Vec::new();
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.6}")).unwrap_or_default();
    for (v, (pname, value, _)) in sv.iter().enumerate() {
        let series = accs[v].rms3d(&task.grid, Some(2));
        for period in &periods {
            let Some(c) = task
                .cells
                .iter()
                .position(|c| c.uav == Some(2) && task.periods[c.period].name == *period)
            else {
                continue;
            };
            let ps = crate::stats::period_stats(&series, &task.periods[task.cells[c].period].idx)?;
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
                period: period.clone(),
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
