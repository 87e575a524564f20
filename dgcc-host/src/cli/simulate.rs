//! `dgcc simulate`: a scenario (or one of its twins) as a docs/formats.md dataset.

use super::*;
use crate::sim::BaroModel;

/// `dgcc simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// exp1, exp2, exp3, exp4, a fault family (exp1-faults, faults-ref,
    /// faults-multi, faults-nlos), or lowalt (Exp. 1 a few hundred metres
    /// above the stations).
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
    /// Also write alt.csv: a barometric height of every UAV at every epoch,
    /// true height + a bias (N(0, 3^2) m at the start, random walk of
    /// 0.05 m/sqrt(s)) + N(0, 1) m noise, std_m = 1 (the bias is not in it).
    /// The other files are unchanged.
    #[arg(long)]
    pub baro: bool,
    /// Time-tag jitter J in milliseconds, 0 to 100 (0: off): every range is
    /// measured at its own time t_s + U(-J, +J) ms, from the true positions
    /// then, and ub.csv / uu.csv carry t_meas_s (format version 3).
    #[arg(long, default_value_t = 0.0)]
    pub jitter_ms: f64,
    /// Output dataset directory.
    #[arg(long)]
    pub out: PathBuf,
}

pub(super) fn cmd_simulate(a: &SimulateArgs) -> Result<(), Error> {
    let sc = scenario(&a.scenario)?;
    let (twin, flag) = match (a.no_faults, a.drop_faulty) {
        (true, _) => (Twin::NoFaults, "--no-faults"),
        (_, true) => (Twin::DropFaulty, "--drop-faulty"),
        _ => (Twin::Faulted, ""),
    };
    if twin != Twin::Faulted && !sc.is_fault_family() {
        return Err(Error::Invalid(format!(
            "{flag} needs a scenario with faults ({}); {} has none",
            Scenario::FAULT_FAMILIES.map(Scenario::name).join(", "),
            sc.name()
        )));
    }
    let cfg = SimConfig {
        twin,
        route: a.route,
        baro: a.baro.then(BaroModel::default),
        jitter_ms: a.jitter_ms,
        ..SimConfig::default()
    };
    let ds = simulate_with(&cfg, sc, a.seed, a.run, a.epochs)?;
    write_dataset(&ds, &a.out)?;
    println!(
        "dgcc: wrote {}{} (route {}, seed {}, run {}, {} epochs, {} U-B and {} U-U rows{}, {} height rows, {} periods, {} faults, format version {}) to {}",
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
        if a.jitter_ms > 0.0 {
            format!(" time-tagged within {} ms", a.jitter_ms)
        } else {
            String::new()
        },
        ds.alt.as_ref().map_or(0, Vec::len),
        ds.meta.periods.len(),
        ds.meta.faults.len(),
        ds.meta.format_version,
        a.out.display()
    );
    match Visibility::post_convergence(&ds) {
        Ok(v) => print!("{v}"),
        Err(e) => println!("dgcc: no visibility histogram: {e}"),
    }
    Ok(())
}
