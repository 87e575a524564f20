//! `dgcc simulate`: a scenario (or one of its twins) as a docs/formats.md
//! dataset, flown by the paper's three UAVs or by a swarm (`--uavs`).

use super::*;
use crate::sim::{BaroModel, MAX_SWARM_UAVS, Pattern, UuLinks, simulate_swarm};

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
    #[arg(long, default_value_t = Route::Paper, conflicts_with = "uavs")]
    pub route: Route,
    /// A swarm of L UAVs (1 to 32) instead of the route's three: it flies
    /// --pattern, with the scenario's site, loss, mask and faults, and U-U
    /// rows only to each UAV's --uu-nearest nearest peers within
    /// --uu-range-m (directed: UAV i's rows to its own K nearest). The
    /// dataset is named SCENARIO-PATTERN-L.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_SWARM_UAVS as u64))]
    pub uavs: Option<u64>,
    /// The swarm's pattern (with --uavs): formation (a rigid hexagonal
    /// lattice, 400 m spacing, on a racetrack over the network at 4500 m) or
    /// search (two lines abreast, 1 km pitch, at 4400 / 4600 m, sweeping one
    /// box in lawnmower tracks from opposite corners: neighbours change).
    /// 90 m/s, bank <= 25 deg.
    #[arg(long, default_value_t = Pattern::Formation, requires = "uavs")]
    pub pattern: Pattern,
    /// The swarm's U-U range limit, metres (with --uavs).
    #[arg(long, default_value_t = UuLinks::DEFAULT_RANGE_M, requires = "uavs")]
    pub uu_range_m: f64,
    /// K: the U-U peers of each UAV per epoch, its K nearest within the
    /// range limit (with --uavs).
    #[arg(long, default_value_t = UuLinks::DEFAULT_NEAREST, requires = "uavs")]
    pub uu_nearest: usize,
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
        uu_links: a.uavs.map(|_| UuLinks {
            range_m: a.uu_range_m,
            nearest: a.uu_nearest,
        }),
        ..SimConfig::default()
    };
    let (ds, flown) = match a.uavs {
        None => (
            simulate_with(&cfg, sc, a.seed, a.run, a.epochs)?,
            format!("route {}", a.route),
        ),
        Some(l) => {
            let l = l as usize;
            let ds = simulate_swarm(&cfg, sc, a.pattern, l, a.seed, a.run, a.epochs)?;
            let per = ds.uu.len() as f64 / (f64::from(a.epochs) * l as f64);
            let flown = format!(
                "{l} UAVs in {} pattern, U-U to the {} nearest within {} m: {per:.2} peers per UAV-epoch",
                a.pattern, a.uu_nearest, a.uu_range_m
            );
            (ds, flown)
        }
    };
    write_dataset(&ds, &a.out)?;
    println!(
        "dgcc: wrote {}{} ({flown}, seed {}, run {}, {} epochs, {} U-B and {} U-U rows{}, {} height rows, {} periods, {} faults, format version {}) to {}",
        ds.meta.name,
        match twin {
            Twin::Faulted => "",
            Twin::NoFaults => ", fault-free twin",
            Twin::DropFaulty => ", clairvoyant twin",
        },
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
