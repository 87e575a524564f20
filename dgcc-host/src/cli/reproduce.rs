//! `dgcc reproduce`: the paper's Tables 4-5 and Figures 6-8 by Monte Carlo,
//! and every fault family with its twins.

use super::*;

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

/// The fault scenarios `dgcc reproduce` runs with their fault-free twin
/// and clairvoyant twin (§11): every fault family.
pub const FAULT_FAMILIES: &[Scenario] = &Scenario::FAULT_FAMILIES;

pub(super) fn cmd_reproduce(a: &ReproduceArgs) -> Result<(), Error> {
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
    let truth = trajectory::generate(&RoutePlan::of(a.route), a.epochs)?;
    let vis =
        visibility::scenarios(&truth, a.seed).map(|v| visibility::report_md(&v, a.route.name()))?;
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
        let c = consistency::consistency_rows(task, &accs[t])?;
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
            let tr = turns::turn_rows(task, &accs[t])?;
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
