//! `dgcc run`: algorithms over a dataset, with the replay Monte Carlo, the
//! fault-free twin and the clairvoyant twin.

use super::*;
use crate::montecarlo::MakeRun;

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
    /// The height aid: every algorithm also uses the dataset's alt.csv (one
    /// height row per UAV and epoch, its sensor offset estimated;
    /// docs/algorithm.md §12), and estimates.csv gains sigma_alt_m. The
    /// twins need alt.csv too. Off: the ranges only, as in the paper.
    #[arg(long)]
    pub height: bool,
    /// Ignore the ranges' time tags (`t_meas_s`, docs/formats.md): every
    /// range as if taken at its epoch (dt = 0), in every run and twin, to
    /// compare with and without the tags on the same data (spec §3).
    #[arg(long)]
    pub ignore_time_tags: bool,
    /// `global`: the paper's architecture, every UAV estimates the whole
    /// swarm (up to 8 UAVs). `local`: every UAV estimates its own state and
    /// uses its neighbours' broadcast estimates by covariance intersection
    /// in the U-U update (docs/algorithm.md "Local-state mode"; d-ekf,
    /// dg-akf, dgcc-akf and dgcc-robust; any swarm size up to 255, the 8
    /// nearest neighbours; the twins stay global).
    #[arg(long, default_value = "global", value_parser = ["global", "local"])]
    pub mode: String,
    /// Local mode: a neighbour not heard for this long leaves the table, s.
    #[arg(long, default_value_t = dgcc_core::LocalParams::<f64>::default().neighbour_timeout_s)]
    pub neighbour_timeout: f64,
    /// Local mode: split covariance intersection (Li and Nashashibi 2013)
    /// instead of plain CI in the U-U update: only the parts of the
    /// covariances that came from neighbours take CI weights (each message
    /// is then two 6-state frames).
    #[arg(long)]
    pub split_ci: bool,
    #[command(flatten)]
    pub params: ParamArgs,
}

/// The periods a dataset is evaluated over. A replay ([`Meta::replay`],
/// spec §9) is evaluated like the paper's Table 7: its fault windows for
/// every UAV, not only the faulted one (the dataset's `[[fault]]` entries,
/// not its periods, say whose rows the U-U redraw faults).
pub(super) fn replay_evaluation_periods(meta: &Meta) -> Vec<Period> {
    if !meta.replay {
        return meta.periods.clone();
    }
    meta.periods
        .iter()
        .map(|p| match p.name {
            PeriodName::UbAnomaly | PeriodName::UuFault => Period {
                uav: None,
                ..p.clone()
            },
            _ => p.clone(),
        })
        .collect()
}

/// The runs of a replay Monte Carlo (spec §9): run 0 is `ds` as recorded
/// (`prep`, `start`), run k >= 1 has every U-U row redrawn from the truth
/// with `seed`; `prep`'s [`TimeTags`] and height switch carry to every run.
fn replay_runs<'a>(ds: &'a Dataset, seed: u64, prep: Prepared, start: Start) -> Box<MakeRun<'a>> {
    Box::new(move |k| {
        if k == 0 {
            Ok((prep.clone(), start.clone()))
        } else {
            let uu = redraw_all(ds, seed, k)?;
            let mut redrawn = Prepared::with_time_tags(ds, Some(&uu), prep.time_tags)?;
            redrawn.set_height(prep.height_on())?;
            Ok((redrawn, start.clone()))
        }
    })
}

/// Largest truth difference accepted between a dataset and its twin, m
/// (both are written with 6 decimals).
pub(super) const TWIN_TRUTH_TOLERANCE_M: f64 = 1e-6;

/// The Monte Carlo task of a dataset's twin (`what`: `twin` or
/// `clairvoyant`, read from `path`) for `dgcc run --twin`: the faulted
/// task's grid, periods and cells, after checking that the twin has the
/// same UAVs, truth epochs and truth; run 0 as recorded, run k >= 1 with
/// every U-U row redrawn fault-free from the truth with the same seed (the
/// twin has no fault; the clairvoyant twin has no faulty row left), its
/// time tags used or ignored like the faulted task's (`time_tags`).
pub(super) fn dataset_twin_task<'a>(
    what: &str,
    path: &Path,
    ds: &'a Dataset,
    faulted: &Task<'_>,
    seed: u64,
    variants: Vec<Candidate>,
    time_tags: TimeTags,
    height: bool,
) -> Result<Task<'a>, Error> {
    let bad = |why: String| Error::Invalid(format!("--{what} {}: {why}", path.display()));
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
    let mut prep = Prepared::with_time_tags(ds, None, time_tags).map_err(|e| bad(e.to_string()))?;
    prep.set_height(height).map_err(|e| bad(e.to_string()))?;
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
        make: replay_runs(ds, seed, prep, start),
    })
}

pub(super) fn cmd_run(a: &RunArgs) -> Result<(), Error> {
    let ds = read_dataset(&a.dataset)?;
    let algos = parse_algos(&a.algo)?;
    let mut params = a.params.params(ds.meta.rate_hz)?;
    params.local.neighbour_timeout_s = a.neighbour_timeout;
    params.local.split = a.split_ci;
    params
        .validate()
        .map_err(|e| format!("invalid filter parameters: {e:?}"))?;
    let mode = Mode::from_name(&a.mode).ok_or("--mode is global or local")?;
    if mode == Mode::Local {
        if let Some(bad) = algos.iter().find(|a| !dgcc_core::local::supported(**a)) {
            return Err(format!(
                "--mode local runs d-ekf, dg-akf, dgcc-akf and dgcc-robust; {} has no local-state form",
                bad.name()
            )
            .into());
        }
        if a.height {
            return Err("--mode local does not take --height".into());
        }
    }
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
            .any(|p| matches!(p.name, PeriodName::UuFault | PeriodName::Concurrent))
    {
        eprintln!(
            "dgcc: warning: {} has fault periods but declares no [[fault]]: the U-U redraw injects no fault \
             (faults are read from [[fault]] entries, format_version 2, not from period names)",
            a.dataset.display()
        );
    }
    let time_tags = if a.ignore_time_tags {
        TimeTags::Ignore
    } else {
        TimeTags::Use
    };
    let mut prep = Prepared::with_time_tags(&ds, None, time_tags)?;
    prep.set_height(a.height)?;
    let start = Start::from_dataset(&ds, &prep)?;
    make_dir(&a.out)?;
    println!("dgcc: {}: {}", ds.meta.name, start.describe());
    if a.ignore_time_tags {
        println!("dgcc: time tags ignored (--ignore-time-tags): every range taken at its epoch");
    }
    let variants = variants_in(&algos, params, mode);
    if mode == Mode::Local {
        println!(
            "dgcc: local-state mode (every UAV its own 6-state, U-U by covariance intersection)"
        );
    }
    let est_path = a.out.join("estimates.csv");
    let file = fs::File::create(&est_path).map_err(|e| Error::io(&est_path, e))?;
    let mut est = std::io::BufWriter::new(file);
    let io = |e| Error::io(&est_path, e);
    writeln!(est, "{}", montecarlo::estimates_header(a.height)).map_err(io)?;
    let last = prep.epochs.last().map_or(0, |e| e.epoch);
    let Some(grid) = Grid::from_dataset(&ds, start.epoch, last) else {
        for v in &variants {
            let r = montecarlo::run_job(
                &prep, &start, None, v.algo, v.mode, &v.name, &v.params, 0, true,
            )?;
            est.write_all(r.csv.unwrap_or_default().as_bytes())
                .map_err(io)?;
        }
        est.flush().map_err(io)?;
        println!("dgcc: no truth.csv: wrote {} only", est_path.display());
        return Ok(());
    };
    let periods = eval_periods(&replay_evaluation_periods(&ds.meta), &grid);
    let cells = cells(&periods, grid.uavs);
    let task = Task {
        name: ds.meta.name.clone(),
        grid,
        periods,
        cells,
        variants,
        make: replay_runs(&ds, a.seed, prep, start),
    };
    let opts = McOptions {
        runs: a.mc,
        jobs: a.jobs,
        progress: true,
    };
    // The twins are read and checked before anything runs.
    let read =
        |p: &Path| read_dataset(p).map_err(|e| Error::Invalid(format!("{}: {e}", p.display())));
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
                time_tags,
                a.height,
            )?);
        }
    }
    let mut sink = |s: &str| est.write_all(s.as_bytes());
    let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, Some(&mut sink))?;
    est.flush().map_err(io)?;
    let rows = montecarlo::summarise(&task, &accs[0], Algorithm::DgccAkf.name(), a.seed)?;
    write_file(&a.out.join("runs.csv"), &report::runs_csv(&task, &accs[0]))?;
    write_file(&a.out.join("summary.csv"), &report::summary_csv(&rows))?;
    write_file(
        &a.out.join("rms3d.csv"),
        &report::rms3d_csv(&task, &accs[0]),
    )?;
    let mut written = vec!["estimates.csv", "runs.csv", "summary.csv", "rms3d.csv"];
    let cons = consistency::consistency_rows(&task, &accs[0])?;
    write_consistency(&a.out, &task.name, &cons, a.mc as usize)?;
    written.extend(["consistency.csv", "consistency.md"]);
    if !twins.is_empty() {
        let twin_accs = montecarlo::monte_carlo(&twins, &opts, None)?;
        let run_of = |i: usize| TwinRun {
            task: &twins[i],
            accs: &twin_accs[i],
        };
        let clair = (twins.len() > 1).then(|| run_of(1));
        let cost = faultcost::fault_cost_rows(&task, &accs[0], &run_of(0), clair.as_ref())?;
        let md = write_fault_cost(&a.out, &task.name, &cost, a.mc as usize)?;
        println!("{md}");
        written.extend(["fault_cost.csv", "fault_cost.md"]);
    }
    if ds.meta.replay {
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
